"""compare on the real frame's own grid: a frame of another size is resampled to the render's
and that is printed and recorded; one whose aspect ratio differs (a render of another camera's
grid, e.g. the NEAR MSI's 537 x 244 detector against a 537 x 412 square-pixel product) is
refused (exit 2) unless --allow-aspect-change."""
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from scenes import synthetic
from validation.realframes.compare import aspect_changes
from validation.render_folder import Render

ROOT = Path(__file__).resolve().parents[2]


def compare(real: Path, body, out: Path, *extra):
    return subprocess.run([sys.executable, "-m", "validation", "compare", str(real), str(body), "--real-unit", "I/F",
                           "--no-figures", "--out", str(out), *extra], capture_output=True, text=True, cwd=ROOT)


def test_aspect_change_is_told_from_whole_bins():
    # Bins of 2 (537 x 244 to 268 x 122: the floor moves the ratio by 0.2 %) keep the aspect;
    # the MSI's lines resampled to square pixels (244 to 412 rows) do not; nor does 1 px in 100
    # more than a pixel's worth.
    assert not aspect_changes((244, 537), 268, 122)
    assert not aspect_changes((128, 128), 256, 256)
    assert aspect_changes((244, 537), 537, 412)
    assert aspect_changes((100, 100), 100, 102)


def test_a_frame_of_another_size_is_resampled_and_said(body, tmp_path):
    """The render's frame at twice its size: resampled back (printed in the log, `resampled`, `real_size`
    and a note in the summary), and the scores are the same frame's (shift within 0.1 px, IoU and NCC near 1)."""
    r = Render(body)
    real = synthetic(r, [[1, 0, 0.0], [0, 1, 0.0]], gain=1.0, offset=0.0)
    big = cv2.resize(real.astype(np.float32), (2 * r.width, 2 * r.height), interpolation=cv2.INTER_LINEAR)
    path = tmp_path / "big.tif"
    cv2.imwrite(str(path), big)
    done = compare(path, body, tmp_path / "cmp")
    assert done.returncode == 0, done.stderr
    assert f"big.tif {2 * r.width} x {2 * r.height} resampled to the render's {r.width} x {r.height}" in done.stderr
    row = pd.read_csv(tmp_path / "cmp" / "report.csv").iloc[0]
    assert bool(row.resampled) and row.real_size == f"{2 * r.width}x{2 * r.height}"
    # Up by interpolation then down by area averaging blurs the 128 px limb a little: measured
    # IoU 0.962, NCC 0.997.
    assert abs(row.shift_u_px) < 0.1 and abs(row.shift_v_px) < 0.1, row
    assert row.iou > 0.95 and row.ncc > 0.99, row
    assert "resampled to the render's" in (tmp_path / "cmp" / "summary.md").read_text()
    # The render's own size: nothing resampled.
    same = tmp_path / "same.tif"
    cv2.imwrite(str(same), real.astype(np.float32))
    done = compare(same, body, tmp_path / "cmp2")
    assert done.returncode == 0 and "resampled" not in done.stderr, done.stderr
    assert not bool(pd.read_csv(tmp_path / "cmp2" / "report.csv").iloc[0].resampled)


def test_a_change_of_aspect_ratio_is_refused_unless_asked(body, tmp_path):
    r = Render(body)
    real = synthetic(r, [[1, 0, 0.0], [0, 1, 0.0]], gain=1.0, offset=0.0)
    tall = cv2.resize(real.astype(np.float32), (r.width, int(r.height * 1.69)), interpolation=cv2.INTER_LINEAR)
    path = tmp_path / "tall.tif"
    cv2.imwrite(str(path), tall)
    out = tmp_path / "cmp"
    done = compare(path, body, out, "-q")
    assert done.returncode == 2, done.stderr
    for needle in ("tall.tif", "aspect ratio", "--allow-aspect-change", f"{r.width} x {r.height}"):
        assert needle in done.stderr, (needle, done.stderr)
    assert not (out / "report.csv").exists()
    done = compare(path, body, out, "--allow-aspect-change")
    assert done.returncode == 0, done.stderr
    assert "aspect ratio changed" in done.stderr and "aspect ratio changed" in (out / "summary.md").read_text()
    # Stretched and squeezed back: the same frame (the old, silent behaviour, now asked for).
    row = pd.read_csv(out / "report.csv").iloc[0]
    assert abs(row.shift_v_px) < 0.2 and row.iou > 0.97, row
