"""What `refine --sequence` writes in DIR/refine/: trajectory.csv (the fitted rows: the contract's
CSV in the body frame, with the folder's times), report.csv (one row per frame; the rotation
model repeated on every row), summary.md."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from .. import markdown
from ..geometry import attitude_difference_deg
from ..geometry.moves import phase_between
from ..render_folder import Render
from .refine_report import pose_row, write_trajectory

DAY_S = 86400.0


def spin_columns(result) -> dict:
    """The rotation model as report columns: rate and 1-sigma (deg/day), period (h), pole."""
    rate = math.degrees(result.model.rate_rad_s) * DAY_S
    sig = math.degrees(result.spin.sigma["spin"]) if result.spin is not None else float("nan")
    period = 360.0 / abs(rate) * 24.0 if rate else float("inf")
    return dict(spin_deg_per_day=rate, spin_sigma_deg_per_day=sig,
                period_h=period, period_sigma_h=period * sig / abs(rate) if rate else float("nan"),
                nominal_spin_deg_per_day=math.degrees(result.nominal_rate_rad_s) * DAY_S,
                pole_x=result.model.axis[0], pole_y=result.model.axis[1], pole_z=result.model.axis[2],
                phase_deg=math.degrees(result.shared.get("phase", 0.0)),
                aspect_a_deg=math.degrees(result.shared.get("orbit_a", 0.0)),
                aspect_b_deg=math.degrees(result.shared.get("orbit_b", 0.0)),
                sun_lon_deg=math.degrees(result.shared.get("sun_lon", 0.0)),
                sun_el_deg=math.degrees(result.shared.get("sun_el", 0.0)))


def report_rows(result) -> pd.DataFrame:
    rows = []
    model = spin_columns(result)
    for n, f in enumerate(result.frames):
        a, b = result.start_poses[n], result.poses[n]
        s0, s1 = result.start_scores[n], result.scores[n]
        kp = result.spin.per_frame.get(n, (0, float("nan"))) if result.spin is not None else (0, float("nan"))
        rows.append(dict(frame=f, real=result.names[n] if result.names else "", time_s=float(result.times_s[n]),
                         ncc_start=s0.ncc, iou_start=s0.iou, shadow_iou_start=s0.shadow_iou,
                         ncc=s1.ncc, iou=s1.iou, shadow_iou=s1.shadow_iou, misfit=s1.misfit,
                         residual_shift_px=float(np.hypot(s1.registration.shift_u_px, s1.registration.shift_v_px)),
                         attitude_change_deg=attitude_difference_deg(a.cam_from_body, b.cam_from_body),
                         range_change_pct=100 * (np.linalg.norm(b.cam_body_km) / np.linalg.norm(a.cam_body_km) - 1),
                         view_change_deg=float(np.degrees(np.arccos(np.clip(
                             a.cam_body_km @ b.cam_body_km / np.linalg.norm(a.cam_body_km)
                             / np.linalg.norm(b.cam_body_km), -1, 1)))),
                         body_turn_deg=phase_between(a, b, result.model.axis),
                         keypoints=kp[0], keypoint_rms_px=kp[1], **model))
    return pd.DataFrame(rows)


def summary(render: Render, result, rep: pd.DataFrame, opts, argv) -> str:
    m = spin_columns(result)
    lines = [f"# Sequence fit of {render.path}", ""]
    if argv is not None:
        lines += ["    python3 -m validation " + " ".join(argv), ""]
    sp = result.spin
    lines += [f"Spin: **{m['spin_deg_per_day']:.3f} +- {m['spin_sigma_deg_per_day']:.3f} deg/day** "
              f"(period {m['period_h']:.5f} +- {m['period_sigma_h']:.5f} h; the rows' start "
              f"{m['nominal_spin_deg_per_day']:.3f} deg/day, from {result.rate_source}), about the pole "
              f"({m['pole_x']:+.5f}, {m['pole_y']:+.5f}, {m['pole_z']:+.5f}) (body frame, "
              f"{opts.pole}).", ""]
    if sp is not None:
        lines += [f"From {sp.matches} keypoints matched between the real frames in {sp.pairs} pairs (RMS "
                  f"{sp.rms_px:.3f} px of the {result.level_px[0]} x {result.level_px[1]} grid); the 1-sigma is "
                  "the larger of the least squares' and a leave-one-pair-out jackknife's. A drift of the camera "
                  "around the body in space would read as spin: the camera's path is the rows'.", ""]
    else:
        lines += ["No pair of frames had enough keypoint matches: the spin is the rows'.", ""]
    lines += [f"Shared: phase {m['phase_deg']:+.3f} deg, aspect {m['aspect_a_deg']:+.3f}, {m['aspect_b_deg']:+.3f} deg, "
              f"Sun longitude {m['sun_lon_deg']:+.3f} deg, elevation {m['sun_el_deg']:+.3f} deg (from the start).", ""]
    cols = ["frame", "real", "time_s", "ncc_start", "iou_start", "ncc", "iou", "shadow_iou", "residual_shift_px",
            "attitude_change_deg", "range_change_pct", "view_change_deg", "keypoints", "keypoint_rms_px"]
    lines += markdown.table(cols, [[markdown.cell(r[c], 4) if not isinstance(r[c], str) else r[c] for c in cols]
                                   for _, r in rep.iterrows()])
    lines += ["", f"Scores at the finest level ({result.level_px[0]} x {result.level_px[1]}, the trial renders: "
              f"{opts.refine.spp} spp, {opts.refine.bounces} bounces), after a similarity registration; "
              "corrections from the folder's rows.", ""]
    return "\n".join(lines)


def one_line(rep: pd.DataFrame) -> str:
    r = rep.iloc[0]
    return (f"refine --sequence: {len(rep)} frames: spin {r.spin_deg_per_day:.3f} +- {r.spin_sigma_deg_per_day:.3f} "
            f"deg/day (period {r.period_h:.4f} h); IoU {rep.iou.min():.4f}-{rep.iou.max():.4f}, "
            f"NCC {rep.ncc.mean():.4f} (start: IoU {rep.iou_start.min():.4f}-{rep.iou_start.max():.4f})")


def write(out: Path, render: Render, result, opts, argv) -> pd.DataFrame:
    out.mkdir(parents=True, exist_ok=True)
    write_trajectory(out / "trajectory.csv", render, [pose_row(render, f, p) for f, p in zip(result.frames, result.poses)],
                     "sequence fit (refine --sequence)")
    rep = report_rows(result)
    tmp = out / "report.csv.tmp"
    rep.to_csv(tmp, index=False, float_format="%.9g")
    tmp.replace(out / "report.csv")
    (out / "summary.md").write_text(summary(render, result, rep, opts, argv))
    return rep
