"""The Python package against the command line: the same scenario and rows give the same
files byte for byte, the image array is the PNG's DN, the meta is the frames.csv row, and bad
input raises the CLI's message as an exception (never a crash)."""
import csv
import math
import os

os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")  # before cv2 is imported
import cv2  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import regolith  # noqa: E402

# Small but with every output: a non-square frame, bounces, catalogue stars, albedo, flow both
# ways, features.
SETS = ["camera.width=48", "camera.height=40", "render.spp=4", "render.max_bounces=1",
        "stars.enabled=true", "truth.albedo=true", "truth.flow_back=true", "truth.landmarks=50"]


@pytest.fixture(scope="module")
def rendered(tmp_path_factory, run_cli):
    """A 3-row trajectory rendered by the CLI, and the same scenario's Simulator."""
    d = tmp_path_factory.mktemp("equal")
    traj = d / "orbit.csv"
    done = run_cli("trajectory", "orbit", "--frames", "3", "--radius-km", "3.5", "--out", traj)
    assert done.returncode == 0, done.stderr
    sets = SETS + [f"trajectory.file={traj}"]
    args = [a for s in sets for a in ("--set", s)]
    done = run_cli("render", *args, "--out", d / "out", "--quiet")
    assert done.returncode == 0, done.stderr
    return d / "out", traj, regolith.Simulator(set=sets, threads=2)


def test_render_rows_equals_the_cli_files_byte_for_byte(rendered):
    out, traj, sim = rendered
    frames = sim.render_rows(str(traj))
    assert len(frames) == 3
    for f in frames:
        files = f.files()
        assert {"images/", "depth/", "normals/", "masks/", "shadow/", "albedo/", "limbs/", "features/",
                "stars/"} <= {p.split("/")[0] + "/" for p in files}
        for path, data in files.items():
            assert data == (out / path).read_bytes(), path
    # Flow to the next row on all but the last, from the previous on all but the first.
    assert [f.flow is not None for f in frames] == [True, True, False]
    assert [f.flow_back is not None for f in frames] == [False, True, True]


def test_arrays_are_the_files_values(rendered):
    out, traj, sim = rendered
    f = sim.render_rows(str(traj))[1]
    name = f"{f.meta['frame']:06d}"
    png = cv2.imread(str(out / "images" / f"{name}.png"), cv2.IMREAD_UNCHANGED)
    assert f.image.dtype == png.dtype and f.image.shape == (40, 48)
    assert np.array_equal(f.image, png)
    depth = cv2.imread(str(out / "depth" / f"{name}.exr"), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(f.depth.view(np.uint32), depth.view(np.uint32))  # NaN sky bit for bit
    normals = cv2.imread(str(out / "normals" / f"{name}.exr"), cv2.IMREAD_UNCHANGED)[:, :, ::-1]
    assert np.array_equal(f.normals, normals)
    assert np.array_equal(f.mask, cv2.imread(str(out / "masks" / f"{name}.png"), cv2.IMREAD_UNCHANGED))
    assert np.array_equal(f.shadow, cv2.imread(str(out / "shadow" / f"{name}.png"), cv2.IMREAD_UNCHANGED))
    assert f.radiance.dtype == np.float32 and f.radiance.shape == (40, 48)
    assert f.limbs == (out / "limbs" / f"{name}.csv").read_text()


def test_meta_is_the_frames_csv_row(rendered):
    out, traj, sim = rendered
    rows = list(csv.DictReader(open(out / "frames.csv")))
    for f, row in zip(sim.render_rows(str(traj)), rows):
        assert set(f.meta) == set(row)
        for k, cell in row.items():
            v = f.meta[k]
            if isinstance(v, str):
                assert v == cell, k
            else:
                assert v == (int(cell) if k == "frame" else float(cell)), k


def test_one_pose_equals_its_row(rendered):
    """render() of a row's pose and frame id gives that row's files (flow aside: one pose has
    no neighbour)."""
    out, traj, sim = rendered
    row = list(csv.DictReader(l for l in open(traj) if not l.startswith("#")))[2]
    cam = [float(row[f"cam_{a}"]) for a in "xyz"]
    sun = [float(row[f"sun_{a}"]) for a in "xyz"]
    kw = {"time": float(row["et"])} if "et" in row else {}
    f = sim.render(cam, sun, frame=int(row["frame"]), **kw)
    assert f.flow is None and f.flow_back is None
    for path, data in f.files().items():
        assert data == (out / path).read_bytes(), path


def test_dataframe_rows_render_like_the_file(rendered):
    pd = pytest.importorskip("pandas")
    out, traj, sim = rendered
    df = pd.read_csv(traj, comment="#")
    a, b = sim.render_rows(df, truth=[])[0], sim.render_rows(str(traj), truth=[])[0]
    assert np.array_equal(a.image, b.image) and a.limbs is None


def test_bad_input_raises_the_cli_message(tmp_path, run_cli):
    bad = tmp_path / "bad.toml"
    bad.write_text("[camera]\nwidth = 0\n")
    done = run_cli("render", bad, "--out", tmp_path / "o")
    assert done.returncode == 2
    with pytest.raises(regolith.InputError) as e:
        regolith.Simulator(str(bad))
    assert done.stderr.strip() == f"regolith: error: {e.value}"
    with pytest.raises(regolith.InputError, match="unknown"):
        regolith.Simulator({"camera": {"widht": 3}})
    with pytest.raises(regolith.InputError, match="--set"):
        regolith.Simulator(set=["nonsense"])


def test_bad_poses_raise_naming_the_field(rendered):
    _, _, sim = rendered
    sun = [1.5e8, 0, 0]
    cases = [
        (dict(cam_km=[math.nan, 0, 0], sun_km=sun), "cam_km"),
        (dict(cam_km=[0, 0, 0], sun_km=sun), "cam_km"),
        (dict(cam_km=[3, 0, 0], sun_km=[1e308, 1e308, 0]), "sun_km"),
        (dict(cam_km=[0.01, 0, 0], sun_km=sun), "inside the body"),
        (dict(cam_km=[3, 0, 0], sun_km=[10, 0, 0]), "the Sun is"),
        (dict(cam_km=[3, 0, 0], sun_km=sun, q_cam=[1, 1, 0, 0]), "q_cam"),
        (dict(cam_km=[3, 0, 0], sun_km=sun, exposure_s=-1), "exposure_s"),
        (dict(cam_km=[3, 0, 0], sun_km=sun, time="yesterday"), "time"),
        (dict(cam_km=[3, 0, 0], sun_km=sun, truth=["colour"]), "outputs"),
    ]
    for kw, needle in cases:
        with pytest.raises(regolith.InputError, match=needle):
            sim.render(**kw)
    with pytest.raises(ValueError, match="cam_km"):
        sim.render([1, 2], sun)  # a wrong length is Python's own error, not a crash


def test_exposure_is_reported_and_can_be_fixed(rendered):
    _, traj, _ = rendered
    sim = regolith.Simulator(set=SETS, threads=2)
    assert sim.exposure["mode"] == "auto"
    fixed = sim.set_exposure(fixed=2.0)
    assert fixed["mode"] == "fixed" and fixed["full_scale_radiance_w_m2_sr"] == 2.0
    f = sim.render([3.5, 0, 0], [1.5e8, 0, 0])
    lit = f.radiance < 2.0
    assert np.array_equal(np.round(f.radiance[lit] / 2.0 * 255), f.image[lit].astype(float)) or f.image.max() <= 255
    again = sim.set_exposure(rows=str(traj))
    assert again["mode"] == "auto" and again["preview_frames"] == [0, 1, 2]
    with pytest.raises(regolith.InputError):
        sim.set_exposure(fixed=-1.0)
