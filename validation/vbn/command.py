"""`python3 -m validation vbn DIR --method M`: run a feature detector/tracker over a render
folder and score it against the vision-navigation truth (flow/, features/, landmarks.csv).

Writes DIR/vbn/: report.csv (one row per method and frame; pair columns refer to frame ->
next_frame), matches.csv (every scored match), tracks_<method>.csv (the method's tracks in the
documented CSV), summary.md and plots; with --images REALDIR the real frames' (DIR/vbn-real/). Exit status: 0 done; 2 bad input (not a render folder,
no truth, a bad tracks CSV, a failing command); 1 anything else.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..cli import frames_arg, logger
from ..realframes.reader import ORIENTATIONS, BadRealFrame
from ..render_folder import NotARender, Render
from . import report as rep_mod
from .methods import METHODS, BadTracks, Options, run_method
from .realimages import SequenceMismatch, on_body, prepare
from .scoring import score, track_lengths
from .truth import Truth

DESCRIPTION = """\
Score feature detection, matching and tracking over a regolith sequence against its truth and
write DIR/vbn/ (report.csv, matches.csv, tracks_<method>.csv, summary.md, plots).

Methods: orb, sift, akaze, klt (OpenCV baselines), all (the four), a comma list of them,
cmd:"COMMAND" (your method: a shell command with {dir}, {images}, {list}, {frames},
{manifest}, {landmarks} and {tracks} replaced by paths; it reads the images and writes {tracks},
a CSV with columns frame, track_id, u, v[, landmark_id]), or tracks:FILE.csv (tracks already
written). Scores: per match the error against the flow truth and the inlier rates at 1 and 3 px;
track lengths; relative pose per frame pair (essential matrix, recoverPose) against the true
one; landmark identification against landmarks.csv (rate, precision, position error, PnP pose).

--images REALDIR: the methods run on real frames instead, scored against DIR's truth (DIR is
regolith's render of their fitted trajectory): paired in order with frames.csv, resampled to
DIR's size, gain-matched; observations off the body in DIR's masks dropped and counted
(report.csv's off_body). `python3 -m validation gap` runs both sides and writes their ratios.
"""


def add_parser(sub) -> None:
    parser = sub.add_parser("vbn", help="score a detector/tracker over a sequence (python3 -m validation vbn --help)",
                            description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
                            epilog="Exit status: 0 done; 2 bad input; 1 anything else.")
    parser.add_argument("dir", metavar="DIR", help="the render folder (regolith render --out DIR, truth on)")
    parser.add_argument("--method", default="orb", metavar="M",
                        help="orb, sift, akaze, klt, all, a comma list, cmd:\"COMMAND\" or tracks:FILE.csv (default orb)")
    parser.add_argument("--frames", type=frames_arg, metavar="A..B|A,B,...", help="frame ids to score (default: all)")
    parser.add_argument("--features", type=int, default=2000, help="detections per frame of the baselines (default 2000)")
    parser.add_argument("--ratio", type=float, default=0.8, help="Lowe ratio of the descriptor matching (default 0.8)")
    parser.add_argument("--radius-px", type=float, default=3.0,
                        help="landmark association and identification radius, px (default 3)")
    parser.add_argument("--reference-frame", type=int, metavar="F",
                        help="frame the landmark catalogue is built from (default: the first scored)")
    parser.add_argument("--images", metavar="REALDIR",
                        help="run the methods on these real frames instead (paired in order with DIR's frames, "
                             "resampled to DIR's size, scored against DIR's truth; matches off the body in DIR's "
                             "masks dropped and counted); default output DIR/vbn-real")
    parser.add_argument("--orientation", choices=ORIENTATIONS, default="auto", help="of the --images frames, as for compare")
    parser.add_argument("--out", metavar="OUTDIR", help="output folder (default DIR/vbn, DIR/vbn-real with --images)")
    parser.add_argument("--no-plots", action="store_true", help="no figures")
    parser.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors and the last line")


def split_methods(text: str) -> list[str]:
    if text.startswith(("cmd:", "tracks:")):
        return [text]
    out = []
    for m in text.split(","):
        m = m.strip()
        if m == "all":
            out += METHODS
        elif m:
            out.append(m)
    return list(dict.fromkeys(out))


def method_label(m: str) -> str:
    return "cmd" if m.startswith("cmd:") else "tracks" if m.startswith("tracks:") else m


@dataclass
class MethodResult:
    """One method over one image source: its per-frame report, scored matches, track lengths,
    the summary statistics (report.method_stats) and the off-body counts (None: not filtered)."""
    report: pd.DataFrame
    matches: pd.DataFrame
    lengths: np.ndarray
    stats: dict
    tracks: pd.DataFrame
    off_body: pd.DataFrame | None = None


def evaluate(source, truth: Truth, frames: list[int], method: str, opts: Options, out: Path,
             body_only: bool = False) -> tuple[MethodResult, list[str]]:
    """Runs `method` on `source`'s images (a Render, or realimages.RealImages: the real frames
    in the render's geometry) and scores its tracks against `truth`. body_only: observations
    off the body in the render's mask are dropped before scoring (counted in off_body)."""
    name = method_label(method)
    t0 = time.time()
    tracks = run_method(method, source, frames, truth, opts, out / "work")
    off = None
    if body_only:
        tracks.obs, off = on_body(tracks.obs, truth.render)
    tracks.obs.to_csv(out / f"tracks_{name}.csv", index=False, float_format="%.4f")
    rep, matches = score(truth.render, truth, tracks, frames, opts.radius_px)
    seconds = time.time() - t0
    rep.insert(0, "method", name)
    if off is not None:
        rep = rep.merge(off[["frame", "off_body"]], on="frame", how="left")
    if len(matches):
        matches.insert(0, "method", name)
    lengths = track_lengths(tracks.obs)
    stats = rep_mod.method_stats(rep, matches, lengths, seconds)
    if off is not None:
        stats["off_body"] = int(off["off_body"].sum())
        stats["observations"] = int(off["observations"].sum())
    notes = [f"{name}: {n}" for n in tracks.notes]
    if tracks.catalogue is not None:
        notes.append(f"{name}: catalogue of {len(tracks.catalogue)} landmarks from frame {tracks.reference}")
    if off is not None:
        notes.append(f"{name}: {stats['off_body']} of {stats['observations']} observations off the body in the "
                     "render's mask, dropped before scoring")
    return MethodResult(rep, matches, lengths, stats, tracks.obs, off), notes


def check_truth(render: Render, frames: list[int] | None) -> tuple[Truth, list[int]]:
    """The folder's truth and the frames to score; NotARender on what cannot be scored."""
    truth = Truth(render)
    if not (truth.has_flow or truth.has_features):
        raise NotARender(f"{render.path}: no flow/ and no features/ (render with truth.flow and truth.features on)")
    frames = frames or render.frame_ids()
    missing = [f for f in frames if f not in render.frames.index]
    if missing:
        raise NotARender(f"--frames: frame {missing[0]} is not in {render.path / 'frames.csv'}")
    if len(frames) < 2:
        raise NotARender("--frames: at least two frames are needed")
    return truth, frames


def write_outputs(source, results: dict[str, MethodResult], out: Path, no_plots: bool) -> tuple[pd.DataFrame, list]:
    """report.csv, matches.csv and the figures of a run; returns the report and the plots."""
    report = rep_mod.ordered(pd.concat([r.report for r in results.values()], ignore_index=True))
    report.to_csv(out / "report.csv", index=False, float_format="%.6g")
    tables = [r.matches for r in results.values() if len(r.matches)]
    matches = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
    matches.to_csv(out / "matches.csv", index=False, float_format="%.4f")
    plots = []
    if no_plots:
        return report, plots
    lengths = {m: r.lengths for m, r in results.items()}
    for p in (rep_mod.error_plots(report, out / "vbn_errors.png"), rep_mod.track_plot(lengths, out / "track_lengths.png")):
        if p:
            plots.append(p)
    for name in results:
        mm = matches[matches["method"] == name] if len(matches) else matches
        if len(mm):
            f = int(mm["frame"].iloc[0])
            sub = mm[mm["frame"] == f]
            title = f"{name}: matches frame {f} -> {int(sub['next_frame'].iloc[0])}, coloured by error vs flow truth"
            p = rep_mod.match_overlay(source.image(int(sub["next_frame"].iloc[0])), sub, title,
                                      out / f"matches_{name}.png", source.max_dn)
            if p:
                plots.append(p)
    return report, plots


def run(args, argv) -> int:
    log = logger(args.quiet)
    render = Render(args.dir)
    truth, frames = check_truth(render, args.frames)
    opts = Options(features=args.features, ratio=args.ratio, radius_px=args.radius_px, reference=args.reference_frame)
    out = Path(args.out) if args.out else render.path / ("vbn-real" if args.images else "vbn")
    out.mkdir(parents=True, exist_ok=True)
    source, notes = render, []
    if args.images:
        source = prepare(render, args.images, out / "work", args.orientation)
        notes.append(f"images: the real frames of {args.images} (paired in order with frames.csv, resampled to "
                     f"{render.width} x {render.height} px, gain-matched at the 99th percentile), scored against "
                     f"{render.path}'s truth")
    results = {}
    for m in split_methods(args.method):
        name = method_label(m)
        log(f"{name}: running over {len(frames)} frames ...")
        results[name], n = evaluate(source, truth, frames, m, opts, out, body_only=bool(args.images))
        notes += n
        s = results[name].stats
        log(f"{name}: {s['matches']:.0f} matches/pair, median error {s['err_median']:.3f} px, "
            f"rotation error {s['rot_median']:.4f} deg, {s['seconds']:.1f} s")
    report, plots = write_outputs(source, results, out, args.no_plots)
    stats = {m: r.stats for m, r in results.items()}
    (out / "summary.md").write_text(rep_mod.summary_markdown(render, report, stats, notes, opts, plots, argv))
    for name, s in stats.items():
        print(f"vbn {name}: matches/pair {s['matches']:.0f}, median err {s['err_median']:.3f} px, "
              f"inliers<1px {s['inlier_1px']:.3f}, rot err {s['rot_median']:.4f} deg, "
              f"t dir err {s['tdir_median']:.2f} deg, TRN id rate {s['trn_id_rate']:.3f}")
    log(f"wrote {out}/report.csv, matches.csv, summary.md, {len(plots)} plots")
    return 0


def handle(exc: Exception) -> int:
    """Exit status for the errors a vbn run raises on bad input."""
    if isinstance(exc, (BadTracks, NotARender, SequenceMismatch, BadRealFrame)):
        print(f"python3 -m validation vbn: error: {exc}", file=sys.stderr)
        return 2
    raise exc
