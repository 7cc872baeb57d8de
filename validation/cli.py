"""`python3 -m validation score DIR`: score a regolith render folder against its ground truth;
`vbn DIR --method M`: score a feature tracker (validation/vbn.py); `vbn-baselines NAME OUT`.

Exit status: 0 done; 2 bad input (not a render folder, bad option); 1 anything else.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from . import plots as plots_mod
from . import report as report_mod
from .io import NotARender, Render
from .limb import LimbOptions
from .score import Options, score

DESCRIPTION = """\
Score a regolith render folder against its ground truth and write DIR/validation/:
report.csv (one row per frame), summary.md, plots (PNG) and limb_NNNNNN.csv.

Centroids: centre of brightness (Otsu, component nearest the prediction, moments), corrected
for phase by a table for the scene's photometric law and by rendering the model at the
predicted pose with regolith; the centre of the ellipse fitted to the lit limb. Limb: scan lines
along the Sun direction, dark-to-bright edges, Zernike-moment refinement and a photometric
profile fit, scored against limbs/NNNNNN.csv. Errors are estimate minus truth, px; image
(u, v) = (column, row) with the centre of the top-left pixel at (0, 0).
"""


EPILOG = """The rendered correction runs regolith: $REGOLITH_BIN, else target/release/regolith, else
`regolith` on the PATH; without one it is skipped and the summary says so.
Exit status: 0 done; 2 bad input (not a regolith render folder, bad option); 1 anything else.
"""


def parse_frames(text: str) -> list[int]:
    """'A..B' (inclusive), 'A,B,C' or a mix ('0..3,7')."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if ".." in part:
            a, b = part.split("..", 1)
            a, b = int(a), int(b)
            if b < a:
                raise ValueError(f"empty range {part}")
            out.extend(range(a, b + 1))
        else:
            out.append(int(part))
    if not out:
        raise ValueError("no frames")
    return out


def _frames_arg(text: str) -> list[int]:
    try:
        return parse_frames(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"--frames {text!r}: {e} (use A..B, A,B,C or a mix)")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python3 -m validation", description=DESCRIPTION,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser("limbgrid", add_help=False,
                   help="the lit-limb bias over law x bit depth x radius x phase "
                        "(python3 -m validation limbgrid --help)")
    s = sub.add_parser("score", help="score a render folder (python3 -m validation score --help)",
                       description=DESCRIPTION, epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("dir", metavar="DIR", help="the render folder (regolith render --out DIR)")
    s.add_argument("--frames", type=_frames_arg, metavar="A..B|A,B,...",
                   help="frame ids to score (default: all in frames.csv)")
    s.add_argument("--no-render-correction", action="store_true",
                   help="do not render the model for the phase correction (no regolith run)")
    s.add_argument("--render-spp", type=int, default=32, metavar="N",
                   help="samples per pixel of the rendered correction (default 32)")
    s.add_argument("--correction", choices=["auto", "table", "rendered", "ellipse"], default="auto",
                   help="phase-corrected method reported as centroid_err_px (default auto: rendered "
                        "when it ran, else table)")
    s.add_argument("--plots", type=int, default=4, metavar="N",
                   help="overlay plots for N frames (first, middle, last, worst...; default 4); "
                        "0: no plots at all")
    s.add_argument("--perturb-position-km", type=float, default=0.0, metavar="S",
                   help="predict from a perturbed pose: Gaussian position error, km per axis")
    s.add_argument("--perturb-attitude-deg", type=float, default=0.0, metavar="S",
                   help="... and attitude error, deg per axis")
    s.add_argument("--seed", type=int, default=0, help="seed of the pose perturbation (default 0)")
    s.add_argument("--limb-refine", choices=["profile", "zernike"], default="profile",
                   help="profile: Zernike then photometric profile fit (default); zernike: step model only")
    s.add_argument("--zernike-size", type=int, choices=[5, 7], default=7, help="Zernike mask size, px")
    s.add_argument("--match-px", type=float, default=1.0,
                   help="a limb point matches the true lit limb within this distance, px (default 1)")
    s.add_argument("--out", metavar="OUTDIR", help="output folder (default DIR/validation)")
    s.add_argument("--keep-render", metavar="FOLDER",
                   help="keep the rendered correction's scenario, trajectory and images in FOLDER")
    s.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    from . import vbn, vbn_baselines
    vbn.add_parser(sub)
    vbn_baselines.add_parser(sub)
    return p


def run(args, argv: list[str]) -> int:
    log = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    t0 = time.time()
    render = Render(args.dir)
    out = Path(args.out) if args.out else render.path / "validation"
    out.mkdir(parents=True, exist_ok=True)
    opts = Options(frames=args.frames, render_correction=not args.no_render_correction,
                   render_spp=args.render_spp, correction=args.correction,
                   perturb_position_km=args.perturb_position_km,
                   perturb_attitude_deg=args.perturb_attitude_deg, seed=args.seed,
                   match_px=args.match_px,
                   limb=LimbOptions(zernike_size=args.zernike_size, refine=args.limb_refine),
                   keep_render_dir=args.keep_render)
    log(f"scoring {render.path} ({len(render.frames)} frames) ...")
    rep, results, notes = score(render, opts, log)
    rep = report_mod.ordered(rep)
    rep.to_csv(out / "report.csv", index=False, float_format="%.6f")
    report_mod.write_limb_points(out, results)
    written = []
    if args.plots > 0 and not rep.empty:
        for fn, name in [(plots_mod.centroid_errors, "centroid_errors.png"),
                         (plots_mod.limb_vs_phase, "limb_vs_phase.png")]:
            p = fn(rep, out / name)
            if p:
                written.append(p)
        by_frame = {r.row["frame"]: r for r in results}
        for f in plots_mod.pick_overlays(rep, args.plots):
            res = by_frame[f]
            image = render.image(f)
            if image is not None:
                written.append(plots_mod.overlay(image, res, out / f"overlay_{f:06d}.png", render.max_dn))
    notes.append(f"scored in {time.time() - t0:.1f} s")
    text = report_mod.summary_markdown(render, rep, results, notes, opts, written, argv)
    (out / "summary.md").write_text(text)
    log(f"wrote {out}/report.csv, summary.md, {len(written)} plots")
    return 0


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "limbgrid":
        from . import limbgrid
        return limbgrid.main(argv[1:])
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "score":
            return run(args, argv)
        if args.command == "vbn":
            from . import vbn
            try:
                return vbn.run(args, argv)
            except Exception as e:  # noqa: BLE001 - bad input exits 2, the rest re-raises
                return vbn.handle(e)
        if args.command == "vbn-baselines":
            from . import vbn_baselines
            return vbn_baselines.run(args, argv)
    except NotARender as e:
        print(f"python3 -m validation: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 1
    return 1
