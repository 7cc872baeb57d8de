"""The calibration study (docs/real-calibration.md): on each real frame, the plain shape model,
the body's preset family and the preset calibrated against the frame, scored where the fit did
not look.

    python3 docs/calibration_study.py OUT [--max-renders N] [--sweeps N] [--spp N] [--only NAME]

From the repository root, with regolith built (REGOLITH_BIN or target/release/regolith). OUT is a
scratch folder. Per frame (FRAMES): `regolith import` the product (view and real image), render
the view plain (`--family none`) and with the body's preset, then `python3 -m validation
calibrate` the preset with its default parameters (calibrate.default_parameters), fitted on the
body's left half. Every render is then scored by calibrate's own statistics (one
implementation: calibrate.Calibration.evaluate, which renders at the same spp and applies
compare's evaluation with the noise matched):
- on the held-out right half: plain, preset, calibrated;
- across frames of the same body (Bennu's MapCam and TAGCAMS frames): the values fitted on one
  frame rendered on the other, scored on its whole body.
It writes OUT/calibration-study.csv (every score) and the tables of docs/real-calibration.md
between its `<!-- CALIBRATION TABLE -->` and `<!-- CALIBRATION PARAMS -->` markers.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from validation.realframes import calibrate, reader  # noqa: E402
from validation.render_folder import Render  # noqa: E402

D = ROOT / "data" / "real"


@dataclass
class Frame:
    name: str            # the study's name for it
    label: str           # as the table shows it
    family: str          # the body preset
    model: str           # models/...
    product: list[str]   # regolith import's arguments
    sensor: str          # a --set for the sensor


FRAMES = [
    Frame("67p-navcam", "67P Rosetta NavCam", "67p", "67p.ply",
          [str(D / "ROS_CAM1_20141024T113435F.FIT"), "--bin", "4"], "sensor.noise=false"),
    Frame("bennu-mapcam", "Bennu OSIRIS-REx MapCam", "bennu", "bennu.ply",
          [str(D / "ocams20190314t190123s972_map_iofl2pan_77236.png"), str(D / "M605862153F5.SUM"), "--bin", "4"],
          "sensor.model=ideal"),
    Frame("bennu-tagcams", "Bennu OSIRIS-REx TAGCAMS NavCam", "bennu", "bennu.ply",
          [str(D / "20200303T213031S138_ncm_L0-reduced.cub")], "sensor.model=ideal"),
    Frame("eros-msi", "Eros NEAR MSI", "eros", "eros.ply", [str(D / "m0126865998f4_2p_iof.lbl")],
          "sensor.model=ideal"),
]
CROSS = [("bennu-mapcam", "bennu-tagcams"), ("bennu-tagcams", "bennu-mapcam")]  # (fitted on, scored on)
GOAL_NAMES = ["PSD slope", "HF ratio", "W1", "shadow", "keypoints", "NCC", "shift"]


def run(*args, cwd=None):
    done = subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"calibration_study: {' '.join(map(str, args))} failed:\n{done.stderr[-2000:]}")
    return done.stdout


def prepare(frame: Frame, out: Path, binary: str, spp: int) -> dict[str, Path]:
    """Import, and render plain and preset: the folders of the frame's study."""
    name = frame.name
    run(binary, "import", *frame.product, "-o", out / f"{name}.csv", "--image-out", out / f"{name}-real", "-q")
    folders = {}
    for body, family in (("plain", "none"), ("preset", frame.family)):
        folder = out / f"{name}-{body}"
        run(binary, "render", out / f"{name}.toml", "--model", ROOT / "models" / frame.model, "--family", family,
            "--out", folder, "--spp", spp, "--set", frame.sensor, "--quiet", "--force")
        folders[body] = folder
    return folders


def scores(folder: Path, real: Path, values: dict, spp: int, pixels: dict | None = None) -> tuple[dict, dict]:
    """calibrate's statistics of `folder`'s scenario with `values` set, per region, on the real
    pixels `pixels` (calibrate.RealPixels per pair; None: this render's own), and those pixels."""
    scratch = Path(tempfile.mkdtemp(prefix="regolith-calstudy-"))
    try:
        render = Render(folder)
        cal = calibrate.Calibration(render, [(reader.read(real), render.frame_ids()[0])], [], scratch, spp,
                                    pixels=dict(pixels or {}))
        return cal.evaluate(values), cal.pixels
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def goals(s: dict, plain: dict) -> dict[str, tuple[bool, float]]:
    """Each goal of issue 19 (docs/real-calibration.md): (met, the misfit in the goal's terms)."""
    d_psd = s["psd_slope_render"] - s["psd_slope_real"]
    hf = s["hf_power_ratio"]
    d_shadow = s["shadow_fraction_render"] - s["shadow_fraction_real"]
    kp = s["keypoint_density_render"] / s["keypoint_density_real"] - 1 if s["keypoint_density_real"] > 0 else float("nan")
    d_ncc = s["ncc"] - plain["ncc"]
    d_shift = s["shift_px"] - plain["shift_px"]
    return {"PSD slope": (abs(d_psd) <= 0.25, d_psd), "HF ratio": (0.7 <= hf <= 1.4, hf),
            "W1": (s["hist_w1_sigma"] <= 0.2, s["hist_w1_sigma"]), "shadow": (abs(d_shadow) <= 0.03, d_shadow),
            "keypoints": (abs(kp) <= 0.25, kp), "NCC": (d_ncc >= -0.01, d_ncc), "shift": (abs(d_shift) <= 0.5, d_shift)}


def table(df: pd.DataFrame) -> str:
    head = ("| frame | body | scored on | PSD slope real / render | HF power ratio | W1 (sigma) | "
            "shadow fraction real / render | ORB keypoints per 10^4 px real / render | NCC | shift px | goals met |\n"
            + "|---" * 11 + "|")
    lines = [head]
    for r in df.itertuples():
        met = sum(bool(getattr(r, f"met_{g.replace(' ', '_')}")) for g in GOAL_NAMES)
        lines.append(f"| {r.label} | {r.body} | {r.scored_on} | {r.psd_slope_real:.2f} / {r.psd_slope_render:.2f} | "
                     f"{r.hf_power_ratio:.2f} | {r.hist_w1_sigma:.2f} | {r.shadow_fraction_real:.3f} / "
                     f"{r.shadow_fraction_render:.3f} | {r.keypoint_density_real:.0f} / {r.keypoint_density_render:.0f} | "
                     f"{r.ncc:.3f} | {r.shift_px:.2f} | {met} of 7{'' if met == 7 else ': misses ' + r.misses} |")
    return "\n".join(lines)


def params_table(fitted: dict[str, pd.DataFrame]) -> str:
    lines = ["| frame | key | preset | fitted |", "|---|---|---|---|"]
    for name, p in fitted.items():
        for r in p.itertuples():
            lines.append(f"| {name} | `{r.key}` | {r.start:.4g} | {r.fitted:.4g} |")
    return "\n".join(lines)


def write_page(df: pd.DataFrame, fitted: dict[str, pd.DataFrame]) -> None:
    page = ROOT / "docs" / "real-calibration.md"
    text = page.read_text()
    for marker, body in (("CALIBRATION TABLE", table(df)), ("CALIBRATION PARAMS", params_table(fitted))):
        pattern = re.compile(rf"(<!-- {marker} -->\n)(.*?)(<!-- /{marker} -->)", re.S)
        if not pattern.search(text):
            raise SystemExit(f"calibration_study: {page}: no <!-- {marker} --> ... <!-- /{marker} --> markers")
        text = pattern.sub(lambda m: m.group(1) + body + "\n" + m.group(3), text)
    page.write_text(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out")
    ap.add_argument("--max-renders", type=int, default=90)
    ap.add_argument("--sweeps", type=int, default=2)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--only", action="append", help="a frame name (repeatable; default all)")
    args = ap.parse_args(argv)
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    binary = os.environ.setdefault("REGOLITH_BIN", str(ROOT / "target" / "release" / "regolith"))
    frames = [f for f in FRAMES if not args.only or f.name in args.only]
    rows, fitted, folders = [], {}, {}
    for frame in frames:
        print(f"== {frame.name}", flush=True)
        folders[frame.name] = prepare(frame, out, binary, args.spp)
        real = out / f"{frame.name}-real" / "000000.exr"
        cal_out = folders[frame.name]["preset"] / "calibrate"
        run(sys.executable, "-m", "validation", "calibrate", real, folders[frame.name]["preset"], "--sweeps", args.sweeps,
            "--max-renders", args.max_renders, "--spp", args.spp, "--out", cal_out, "-q", cwd=ROOT)
        p = pd.read_csv(cal_out / "params.csv")
        fitted[frame.name] = p
        values = {r.key: r.fitted for r in p.itertuples()}
        # Every row on the real pixels the calibration fixed (its start: the preset's render).
        preset, pixels = scores(folders[frame.name]["preset"], real, {}, args.spp)
        plain, _ = scores(folders[frame.name]["plain"], real, {}, args.spp, pixels)
        calibrated, _ = scores(folders[frame.name]["preset"], real, values, args.spp, pixels)
        for body, s in (("plain", plain), (f"{frame.family} preset", preset), (f"{frame.family} calibrated", calibrated)):
            rows.append(row(frame, body, "right half (held out)", s[(0, "right")], plain[(0, "right")]))
        if not args.only:
            pd.DataFrame(rows).to_csv(out / "calibration-study.csv", index=False)
    for fit_on, score_on in CROSS:
        if fit_on in fitted and score_on in fitted:
            frame = next(f for f in frames if f.name == score_on)
            real = out / f"{score_on}-real" / "000000.exr"
            values = {r.key: r.fitted for r in fitted[fit_on].itertuples()}
            _, pixels = scores(folders[score_on]["preset"], real, {}, args.spp)
            plain = scores(folders[score_on]["plain"], real, {}, args.spp, pixels)[0][(0, "all")]
            s = scores(folders[score_on]["preset"], real, values, args.spp, pixels)[0][(0, "all")]
            rows.append(row(frame, f"{frame.family} calibrated on {fit_on}", "whole body (another frame)", s, plain))
    df = pd.DataFrame(rows)
    df.to_csv(out / "calibration-study.csv", index=False)
    for name, p in fitted.items():
        p.to_csv(out / f"{name}-params.csv", index=False)
    print(table(df))
    if not args.only:
        write_page(df, fitted)
    return 0


def row(frame: Frame, body: str, scored_on: str, s: dict, plain: dict) -> dict:
    g = goals(s, plain)
    misses = ", ".join(f"{k} ({v:+.3g})" for k, (ok, v) in g.items() if not ok)
    return {"frame": frame.name, "label": frame.label, "body": body, "scored_on": scored_on,
            **{k: s[k] for k in ("psd_slope_real", "psd_slope_render", "hf_power_ratio", "hist_w1_sigma",
                                 "shadow_fraction_real", "shadow_fraction_render", "keypoint_density_real",
                                 "keypoint_density_render", "ncc", "shift_px")},
            **{f"met_{k.replace(' ', '_')}": ok for k, (ok, _) in g.items()},
            **{f"misfit_{k.replace(' ', '_')}": v for k, (_, v) in g.items()}, "misses": misses}


if __name__ == "__main__":
    sys.exit(main())
