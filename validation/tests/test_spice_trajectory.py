"""`regolith trajectory spice` (rsspice, pure Rust) against CSPICE (spiceypy) on kernels this
test writes itself: an LSK, an SCLK, an FK (a PCK-class body frame and a CK camera frame), a text
PCK (Eros's IAU rotation), an SPK (type 9: the spacecraft about Eros, Eros about the Sun) and a CK
(type 3: the camera attitude). Positions must agree to 1 m... in fact to 1e-6 km, attitudes to
1e-9 rad, and a meta-kernel must give the same rows."""
import csv
import math
import subprocess

import numpy as np
import pytest

spice = pytest.importorskip("spiceypy")

from conftest import regolith_bin  # noqa: E402

LEAPS = [(10, "1972-JAN-1"), (11, "1972-JUL-1"), (12, "1973-JAN-1"), (13, "1974-JAN-1"), (14, "1975-JAN-1"),
         (15, "1976-JAN-1"), (16, "1977-JAN-1"), (17, "1978-JAN-1"), (18, "1979-JAN-1"), (19, "1980-JAN-1"),
         (20, "1981-JUL-1"), (21, "1982-JUL-1"), (22, "1983-JUL-1"), (23, "1985-JUL-1"), (24, "1988-JAN-1"),
         (25, "1990-JAN-1"), (26, "1991-JAN-1"), (27, "1992-JUL-1"), (28, "1993-JUL-1"), (29, "1994-JUL-1"),
         (30, "1996-JAN-1"), (31, "1997-JUL-1"), (32, "1999-JAN-1"), (33, "2006-JAN-1"), (34, "2009-JAN-1"),
         (35, "2012-JUL-1"), (36, "2015-JUL-1"), (37, "2017-JAN-1")]

SC, CAM_FRAME_ID = -999, -999100
T0, T1 = "2000-02-25T05:00:00", "2000-02-25T06:00:00"


def write_text_kernels(d):
    lsk = d / "test.tls"
    pairs = ",\n".join(f"  {n}, @{day}" for n, day in LEAPS)
    lsk.write_text("KPL/LSK\n\\begindata\nDELTET/DELTA_T_A = 32.184\nDELTET/K = 1.657D-3\nDELTET/EB = 1.671D-2\n"
                   "DELTET/M = ( 6.239996D0 1.99096871D-7 )\n"
                   f"DELTET/DELTA_AT = (\n{pairs} )\n\\begintext\n")
    sclk = d / "test.tsc"
    sclk.write_text("KPL/SCLK\n\\begindata\nSCLK_KERNEL_ID = ( @2000-01-01/00:00 )\nSCLK_DATA_TYPE_999 = ( 1 )\n"
                    "SCLK01_TIME_SYSTEM_999 = ( 1 )\nSCLK01_N_FIELDS_999 = ( 1 )\nSCLK01_MODULI_999 = ( 1000000000000 )\n"
                    "SCLK01_OFFSETS_999 = ( 0 )\nSCLK01_OUTPUT_DELIM_999 = ( 1 )\nSCLK_PARTITION_START_999 = ( 0.0 )\n"
                    "SCLK_PARTITION_END_999 = ( 1.0D12 )\nSCLK01_COEFFICIENTS_999 = ( 0.0 0.0 1.0 )\n\\begintext\n")
    fk = d / "test.tf"
    fk.write_text("KPL/FK\n\\begindata\nNAIF_BODY_NAME += ( 'TESTSC' )\nNAIF_BODY_CODE += ( -999 )\n"
                  "FRAME_TEST_EROS_FIXED = 1400433\nFRAME_1400433_NAME = 'TEST_EROS_FIXED'\nFRAME_1400433_CLASS = 2\n"
                  "FRAME_1400433_CLASS_ID = 2000433\nFRAME_1400433_CENTER = 2000433\n"
                  f"FRAME_TEST_CAM = {CAM_FRAME_ID}\nFRAME_{CAM_FRAME_ID}_NAME = 'TEST_CAM'\nFRAME_{CAM_FRAME_ID}_CLASS = 3\n"
                  f"FRAME_{CAM_FRAME_ID}_CLASS_ID = {CAM_FRAME_ID}\nFRAME_{CAM_FRAME_ID}_CENTER = -999\n"
                  f"CK_{CAM_FRAME_ID}_SCLK = -999\nCK_{CAM_FRAME_ID}_SPK = -999\n\\begintext\n")
    pck = d / "test.tpc"
    pck.write_text("KPL/PCK\n\\begindata\nBODY2000433_POLE_RA = ( 11.35 0.0 0.0 )\nBODY2000433_POLE_DEC = ( 17.22 0.0 0.0 )\n"
                   "BODY2000433_PM = ( 326.07 1639.38864745 0.0 )\n\\begintext\n")
    return [lsk, sclk, fk, pck]


def write_binary_kernels(d, text):
    for k in text:
        spice.furnsh(str(k))
    et0, et1 = spice.str2et(T0) - 600.0, spice.str2et(T1) + 600.0
    epochs = np.linspace(et0, et1, 41)
    # The spacecraft on a slow inclined arc about Eros (J2000, km); Eros on a straight line about the Sun.
    states = []
    for t in epochs:
        a = 2e-4 * (t - et0)
        p = np.array([350.0 * math.cos(a), 350.0 * math.sin(a) * 0.8, 350.0 * math.sin(a) * 0.6 + 40.0])
        v = np.array([-350.0 * math.sin(a), 280.0 * math.cos(a), 210.0 * math.cos(a)]) * 2e-4
        states.append(np.concatenate([p, v]))
    spk = d / "test.bsp"
    h = spice.spkopn(str(spk), "regolith test", 0)
    spice.spkw09(h, SC, 2000433, "J2000", et0, et1, "sc about eros", 7, len(epochs), states, epochs)
    sun_states = [np.array([-1.23e8 + 20.0 * (t - et0), -1.56e8 + 5.0 * (t - et0), -1.1e8, 20.0, 5.0, 0.0]) for t in epochs]
    spice.spkw09(h, 2000433, 10, "J2000", et0, et1, "eros about sun", 7, len(epochs), sun_states, epochs)
    spice.spkcls(h)
    ck = d / "test.bc"
    h = spice.ckopn(str(ck), "regolith test", 0)
    ticks = epochs.copy()  # the SCLK: 1 tick per second from et 0
    quats = []
    for t in epochs:
        ang = 1e-3 * (t - et0)
        m = spice.rotate(0.3 + ang, 3) @ spice.rotate(1.1, 1) @ spice.rotate(0.2 * ang, 2)
        quats.append(spice.m2q(m))
    spice.ckw03(h, ticks[0], ticks[-1], CAM_FRAME_ID, "J2000", False, "camera", len(ticks), ticks, quats,
                np.zeros((len(ticks), 3)), 1, [ticks[0]])
    spice.ckcls(h)
    spice.kclear()
    return [spk, ck]


@pytest.fixture(scope="module")
def kernels(tmp_path_factory):
    d = tmp_path_factory.mktemp("spice")
    text = write_text_kernels(d)
    return d, text + write_binary_kernels(d, text)


def run_spice(out, kernel_args, extra=()):
    args = [str(regolith_bin()), "trajectory", "spice", "--kernels", *map(str, kernel_args), "--observer", "TESTSC",
            "--target", "EROS", "--body-frame", "TEST_EROS_FIXED", "--camera-frame", "TEST_CAM", "--start", T0,
            "--stop", T1, "--step-s", "300", "-o", str(out), *extra]
    return subprocess.run(args, capture_output=True, text=True)


def read_rows(path):
    return list(csv.DictReader(line for line in open(path) if not line.startswith("#")))


def test_rows_match_cspice(kernels, tmp_path):
    d, ks = kernels
    out = tmp_path / "t.csv"
    done = run_spice(out, ks)
    assert done.returncode == 0, done.stderr
    rows = read_rows(out)
    assert len(rows) == 13
    for k in ks:
        spice.furnsh(str(k))
    try:
        worst_p, worst_q = 0.0, 0.0
        for r in rows:
            et = float(r["et"])
            cam, _ = spice.spkpos("TESTSC", et, "TEST_EROS_FIXED", "NONE", "EROS")
            sun, _ = spice.spkpos("SUN", et, "TEST_EROS_FIXED", "NONE", "EROS")
            m = spice.pxform("TEST_EROS_FIXED", "TEST_CAM", et)
            got_cam = np.array([float(r[c]) for c in ("cam_x", "cam_y", "cam_z")])
            got_sun = np.array([float(r[c]) for c in ("sun_x", "sun_y", "sun_z")])
            worst_p = max(worst_p, np.abs(got_cam - cam).max(), np.abs(got_sun - sun).max() / np.linalg.norm(sun) * 1e3)
            q = np.array([float(r[c]) for c in ("q_cam_w", "q_cam_x", "q_cam_y", "q_cam_z")])
            w, x, y, z = q / np.linalg.norm(q)
            got_m = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                              [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                              [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
            worst_q = max(worst_q, np.abs(got_m - m).max())
        # Same SPICELIB, two ports: agreement at the level of double rounding.
        assert worst_p < 1e-6, worst_p
        assert worst_q < 1e-9, worst_q
        # The first row's et is str2et's.
        assert abs(float(rows[0]["et"]) - spice.str2et(T0)) < 1e-6
    finally:
        spice.kclear()


def test_meta_kernel_and_roll(kernels, tmp_path):
    d, ks = kernels
    mk = d / "test.tm"
    # One file a line: text kernel lines end at 132 characters.
    names = "\n".join(f"  '{k}'" for k in ks)
    mk.write_text(f"KPL/MK\n\\begindata\nKERNELS_TO_LOAD = (\n{names} )\n\\begintext\n")
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert run_spice(a, ks).returncode == 0
    assert run_spice(b, [mk]).returncode == 0
    ra, rb = read_rows(a), read_rows(b)
    assert ra == rb
    # A 180-deg roll about the boresight flips x and y of the camera, keeps z.
    c = tmp_path / "c.csv"
    assert run_spice(c, ks, ["--camera-roll-deg", "180"]).returncode == 0
    r0, r1 = ra[0], read_rows(c)[0]
    q0 = np.array([float(r0[k]) for k in ("q_cam_w", "q_cam_x", "q_cam_y", "q_cam_z")])
    q1 = np.array([float(r1[k]) for k in ("q_cam_w", "q_cam_x", "q_cam_y", "q_cam_z")])
    # q1 = Rz(180) q0: the scalar part of q0^-1 q1 is 0 and its vector along the camera z.
    w0, v0 = q0[0], q0[1:]
    w1, v1 = q1[0], q1[1:]
    rel_w = w0 * w1 + v0 @ v1
    assert abs(rel_w) < 1e-9


def test_bad_spice_input_exits_2(kernels, tmp_path):
    d, ks = kernels
    out = tmp_path / "x.csv"
    done = run_spice(out, ks[:-1])  # no CK: the camera frame has no attitude data
    assert done.returncode == 2 and "TEST_CAM" in done.stderr, done.stderr
    done = run_spice(out, [d / "missing.bsp"])
    assert done.returncode == 2 and "missing.bsp" in done.stderr
    assert not out.exists()
