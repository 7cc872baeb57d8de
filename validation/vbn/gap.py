"""`python3 -m validation gap REALDIR RENDERDIR`: the sim-to-real gap of the VBN methods.

The same methods (vbn's: orb, sift, akaze, klt) run on the real frames and on regolith's render
of their fitted trajectory, both scored by vbn's one scoring against the render's truth (flow
from frame i to i+1, relative pose from frames.csv): the real frames as
realimages.prepare makes them (paired in order, resampled to the render's size, gain-matched);
on both sides the observations off the body in the render's mask are dropped and counted.
Writes RENDERDIR/gap/: gap.csv (method, statistic, real, render, ratio = real / render),
summary.md, gap_tracks_<method>.png (the real and rendered sequences side by side with the
tracks drawn), and real/ and render/ (each side's vbn report.csv, matches.csv, tracks).
Exit status: 0 done; 2 bad input (a count mismatch, not a render folder, no truth); 1 else.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from ..cli import frames_arg, logger  # noqa: E402
from ..markdown import cell, table  # noqa: E402
from ..realframes.reader import ORIENTATIONS, BadRealFrame  # noqa: E402
from ..render_folder import NotARender, Render  # noqa: E402
from . import report as rep_mod  # noqa: E402
from .command import check_truth, evaluate, method_label, split_methods, write_outputs  # noqa: E402
from .methods import BadTracks, Options  # noqa: E402
from .realimages import SequenceMismatch, prepare  # noqa: E402

# gap.csv's statistics: (name, the method_stats key, what it is)
STATISTICS = [
    ("matches_per_pair", "matches", "matches per frame pair (on the body)"),
    ("inlier_1px", "inlier_1px", "share of the matches with truth within 1 px of the flow truth"),
    ("inlier_3px", "inlier_3px", "share within 3 px"),
    ("track_mean", "track_mean", "mean length of the tracks matched at least once, frames"),
    ("rot_err_deg", "rot_median", "relative-pose rotation error, median over the pairs, deg"),
]
COLUMNS = ["method", "statistic", "real", "render", "ratio"]
RATIO_BAND = (0.75, 1.33)
BAD_INPUT = (BadTracks, NotARender, SequenceMismatch, BadRealFrame)

DESCRIPTION = """\
The sim-to-real gap of the VBN methods: run the same methods on the real frames (REALDIR) and on
regolith's render of their fitted trajectory (RENDERDIR, truth.flow on), both scored by vbn's
scoring against RENDERDIR's truth, and write RENDERDIR/gap/gap.csv (method, statistic, real,
render, ratio = real / render), summary.md, gap_tracks_<method>.png and each side's vbn tables.

The real frames pair with frames.csv's rows in order (sorted by name; a folder of regolith
import's output in its real.csv order); a different count exits 2. They are resampled to the
render's size (their matches are in the render's pixels) and gain-matched at the 99th
percentile. Observations off the body in the render's mask are dropped on both sides and counted.
"""


def add_parser(sub) -> None:
    parser = sub.add_parser("gap", help="the sim-to-real gap of the VBN methods (python3 -m validation gap --help)",
                            description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
                            epilog="Exit status: 0 done; 2 bad input; 1 anything else.")
    parser.add_argument("real", metavar="REALDIR", help="the real frames (a folder of PNG/TIFF/EXR, sorted by name)")
    parser.add_argument("dir", metavar="RENDERDIR", help="regolith's render of their trajectory (truth.flow on)")
    parser.add_argument("--method", default="all", metavar="M", help="orb, sift, akaze, klt, all or a comma list (default all)")
    parser.add_argument("--frames", type=frames_arg, metavar="A..B|A,B,...", help="frame ids to score (default: all)")
    parser.add_argument("--features", type=int, default=2000, help="detections per frame (default 2000)")
    parser.add_argument("--ratio", type=float, default=0.8, help="Lowe ratio of the descriptor matching (default 0.8)")
    parser.add_argument("--orientation", choices=ORIENTATIONS, default="auto", help="of the real frames, as for compare")
    parser.add_argument("--out", metavar="OUTDIR", help="output folder (default RENDERDIR/gap)")
    parser.add_argument("--no-plots", action="store_true", help="no figures")
    parser.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors and the last line")


def gap_table(real: dict[str, dict], render: dict[str, dict]) -> pd.DataFrame:
    """gap.csv: one row per method and statistic; ratio NaN where the render's value is 0 or absent."""
    rows = []
    for m in render:
        for name, key, _ in STATISTICS:
            a, b = real[m].get(key, np.nan), render[m].get(key, np.nan)
            ratio = a / b if np.isfinite(a) and np.isfinite(b) and b != 0 else np.nan
            rows.append({"method": m, "statistic": name, "real": a, "render": b, "ratio": ratio})
    return pd.DataFrame(rows, columns=COLUMNS)


def tracks_figure(real_src, render_src, real_obs: pd.DataFrame, render_obs: pd.DataFrame,
                  real_matches: pd.DataFrame, render_matches: pd.DataFrame, frames: list[int], method: str,
                  path: Path) -> Path:
    """Two rows (real, render) x the frames: each image with the tracks up to that frame drawn,
    each step coloured by its error against the flow truth (green < 1 px, orange < 3 px, red
    beyond, grey no truth)."""
    n = len(frames)
    fig, axes = plt.subplots(2, n, figsize=(3.2 * n, 7.0), squeeze=False, layout="constrained")
    for row, (src, obs, mm, label) in enumerate([(real_src, real_obs, real_matches, "real"),
                                                 (render_src, render_obs, render_matches, "render")]):
        err = {}
        if len(mm):
            for t, f, e in zip(mm["track_id"], mm["frame"], mm["err_px"]):
                err[(int(t), int(f))] = e
        obs = obs.sort_values(["track_id", "frame"])
        for col, f in enumerate(frames):
            ax = axes[row, col]
            im = src.image(f)
            if im is not None:
                ax.imshow(im / max(src.max_dn, 1), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
            seen = obs[obs["frame"] <= f]
            segs, cols = [], []
            for t, g in seen.groupby("track_id"):
                if len(g) < 2 or int(g["frame"].iloc[-1]) != f:
                    continue
                xy = g[["u", "v"]].to_numpy()
                fr = g["frame"].to_numpy()
                for k in range(len(g) - 1):
                    e = err.get((int(t), int(fr[k])), np.nan)
                    segs.append(xy[k:k + 2])
                    cols.append("0.6" if not np.isfinite(e) else "lime" if e < 1 else "orange" if e < 3 else "red")
            if segs:
                ax.add_collection(LineCollection(segs, colors=cols, linewidths=0.8))
            ax.set_title(f"{label} frame {f}: {len(segs)} track steps", fontsize=8)
            ax.set_axis_off()
    fig.suptitle(f"{method}: real (top) and rendered (bottom) sequences, tracks coloured by error vs the flow "
                 "truth (green < 1 px, orange < 3 px, red beyond, grey no truth)", fontsize=9)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def summary(render: Render, real_dir, table_df: pd.DataFrame, real_stats, render_stats, notes, plots, argv) -> str:
    lines = [f"# Sim-to-real gap: `{real_dir}` against `{render.path}`", "",
             f"`{rep_mod.argv_text(argv)}`", "",
             f"{len(render.frames)} frames, {render.width} x {render.height} px; family "
             f"{(render.manifest.get('body', {}) or {}).get('family', 'none')}. Both sides scored by vbn against the "
             "render's truth; ratio = real / render.", ""]
    rows = [[r.method, r.statistic, cell(r.real, 4), cell(r.render, 4), cell(r.ratio, 3),
             "" if not np.isfinite(r.ratio) else ("yes" if RATIO_BAND[0] <= r.ratio <= RATIO_BAND[1] else "no")]
            for r in table_df.itertuples()]
    lines += table(["method", "statistic", "real", "render", "ratio", f"in [{RATIO_BAND[0]}, {RATIO_BAND[1]}]"], rows)
    lines += ["", "## Off the body", ""]
    lines += table(["method", "real: dropped / observations", "render: dropped / observations"],
                   [[m, f"{real_stats[m].get('off_body', 0)} / {real_stats[m].get('observations', 0)}",
                     f"{render_stats[m].get('off_body', 0)} / {render_stats[m].get('observations', 0)}"]
                    for m in render_stats])
    lines += ["", "## Statistics", ""] + [f"- `{n}`: {what}" for n, _, what in STATISTICS]
    lines += ["", "## Notes", ""] + [f"- {n}" for n in notes]
    if plots:
        lines += ["", "## Figures", ""] + [f"![{p.name}]({p.name})" for p in plots]
    return "\n".join(lines) + "\n"


def run(args, argv) -> int:
    log = logger(args.quiet)
    render = Render(args.dir)
    truth, frames = check_truth(render, args.frames)
    opts = Options(features=args.features, ratio=args.ratio)
    out = Path(args.out) if args.out else render.path / "gap"
    sides = {"real": out / "real", "render": out / "render"}
    for d in sides.values():
        d.mkdir(parents=True, exist_ok=True)
    real_src = prepare(render, args.real, sides["real"] / "work", args.orientation)
    sources = {"real": real_src, "render": render}
    notes = [f"real frame {f}: {p} (gain {real_src.gains[f]:.4g})" for f, p in real_src.sources.items()]
    results = {"real": {}, "render": {}}
    for m in split_methods(args.method):
        name = method_label(m)
        for side in ("render", "real"):
            log(f"{name}: {side} ...")
            results[side][name], n = evaluate(sources[side], truth, frames, m, opts, sides[side], body_only=True)
            notes += [f"{side}: {x}" for x in n]
    for side in sides:
        write_outputs(sources[side], results[side], sides[side], no_plots=True)
    real_stats = {m: r.stats for m, r in results["real"].items()}
    render_stats = {m: r.stats for m, r in results["render"].items()}
    gap = gap_table(real_stats, render_stats)
    gap.to_csv(out / "gap.csv", index=False, float_format="%.6g")
    plots = []
    if not args.no_plots:
        for m in render_stats:
            a, b = results["real"][m], results["render"][m]
            plots.append(tracks_figure(real_src, render, a.tracks, b.tracks, a.matches, b.matches, frames, m,
                                       out / f"gap_tracks_{m}.png"))
    (out / "summary.md").write_text(summary(render, args.real, gap, real_stats, render_stats, notes, plots, argv))
    inside = gap["ratio"].between(*RATIO_BAND)
    print(f"gap: {len(render_stats)} methods, {int(inside.sum())} of {int(gap['ratio'].notna().sum())} ratios in "
          f"[{RATIO_BAND[0]}, {RATIO_BAND[1]}]; wrote {out / 'gap.csv'}")
    return 0


def handle(exc: Exception) -> int:
    """Exit status for the errors a gap run raises on bad input (vbn's, and a count mismatch)."""
    if isinstance(exc, BAD_INPUT):
        print(f"python3 -m validation gap: error: {exc}", file=sys.stderr)
        return 2
    raise exc
