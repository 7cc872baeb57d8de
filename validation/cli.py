"""`python3 -m validation score DIR`: score a regolith render folder against its ground truth;
`compare REAL... DIR`: real frames against a render; `refine REAL... DIR`: render-and-match pose;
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
from .realframe import BadRealFrame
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
    c = sub.add_parser("compare", help="real frames against a render folder (python3 -m validation compare --help)",
                       description=COMPARE_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("paths", nargs="+", metavar="REAL... DIR",
                   help="real frame(s) (FITS, PDS3 .img/.lbl, PNG/TIFF; or a folder of them), then the render folder")
    _compare_options(c)
    c.add_argument("--no-register", action="store_true", help="compare at the nominal pose (no registration)")
    c.add_argument("--no-figures", action="store_true", help="write no figures")
    c.add_argument("--peer", action="append", default=[], metavar="IMAGE",
                   help="a peer tool's render of the same view (repeatable): scored against the real "
                        "frame and against DIR's frame, same rules (shadow IoU by the rule on both); "
                        "written to DIR/compare/peer.csv and the summary")
    c.add_argument("--out", metavar="OUTDIR", help="output folder (default DIR/compare)")
    c.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors and the last line")
    r = sub.add_parser("refine", help="render-and-match pose refinement (python3 -m validation refine --help)",
                       description=REFINE_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("paths", nargs="+", metavar="REAL... DIR", help="real frame(s), then the render folder")
    r.add_argument("--frames", type=_frames_arg, metavar="A..B|A,B,...", help="render frame ids")
    r.add_argument("--levels", default="4,2,1", help="binnings coarse to fine (default 4,2,1)")
    r.add_argument("--max-size", type=int, default=512, help="the finest level's larger side at most, px (512)")
    r.add_argument("--spp", type=int, default=16, help="samples per pixel of the trial renders (16)")
    r.add_argument("--bounces", type=int, default=2, help="bounces of the trial renders (2)")
    r.add_argument("--iterations", type=int, default=6,
                   help="Gauss-Newton iterations per level (6; 0: attitude and range only)")
    r.add_argument("--spin-axis", default="0,0,1", help="the body's spin axis, body frame (default 0,0,1)")
    r.add_argument("--no-phase", action="store_true", help="keep the body's rotation phase")
    r.add_argument("--phase-sigma-deg", type=float, default=1.0,
                   help="prior on the body's rotation phase: the rotation model's uncertainty, deg (1)")
    r.add_argument("--position-sigma-km", type=float, default=0.0,
                   help="prior on the camera's lateral position, km; 0 (default): held on the nominal ray")
    r.add_argument("--min-gain", type=float, default=0.1,
                   help="share of the registered solution's misfit (1 - NCC) the full one must remove (0.1)")
    r.add_argument("--no-covariance", action="store_true", help="skip the observability analysis (14 renders)")
    r.add_argument("--orientation", default="auto", help="as for compare")
    r.add_argument("--real-unit", choices=["I/F", "DN"], help="the real frame's unit")
    r.add_argument("--threads", type=int, help="threads of each trial render")
    r.add_argument("--out", metavar="OUTDIR", help="output folder (default DIR/refine)")
    r.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors and the last line")
    from . import vbn, vbn_baselines
    vbn.add_parser(sub)
    vbn_baselines.add_parser(sub)
    return p


REFINE_DESCRIPTION = """\
Render-and-match refinement of a frame's pose from the folder's nominal rows, coarse to fine,
by rendering with regolith ($REGOLITH_BIN or target/release/regolith): camera attitude and range
from the registration (the "registered" solution: nominal + registration; "pointed": the
attitude from a translation alone), then the body's rotation phase (and, with
--position-sigma-km, the lateral position) by Gauss-Newton with priors (the "full" solution),
kept only if it removes --min-gain of the better base's misfit without losing IoU and within 3
sigma of its priors. Writes DIR/refine/: trajectory.csv (the kept rows, the trajectory CSV in
the body frame), trajectory_pointed.csv, trajectory_registered.csv, trajectory_full.csv,
report.csv (per frame: the nominal offset, each solution's correction in px, deg and km, their
NCC, SSIM, IoU and shadow IoU, the 1-sigma of each unknown and their correlations) and
summary.md. Render the refined rows with `regolith render SCENARIO --trajectory
DIR/refine/trajectory.csv` and compare again.
"""


def run_refine(args, argv: list[str]) -> int:
    from . import refine as ref
    log = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    if len(args.paths) < 2:
        print("python3 -m validation refine: error: give REAL... DIR", file=sys.stderr)
        return 2
    try:
        levels = tuple(int(x) for x in args.levels.split(",") if x.strip())
        axis = tuple(float(x) for x in args.spin_axis.split(","))
        if not levels or any(b < 1 for b in levels) or len(axis) != 3 or not any(axis):
            raise ValueError
    except ValueError:
        print("python3 -m validation refine: error: --levels N,N,... (>= 1) and --spin-axis X,Y,Z (not 0)",
              file=sys.stderr)
        return 2
    render = Render(args.paths[-1])
    reals = _real_paths(args.paths[:-1])
    out = Path(args.out) if args.out else render.path / "refine"
    if args.phase_sigma_deg <= 0 or args.position_sigma_km < 0 or args.iterations < 0:
        print("python3 -m validation refine: error: --phase-sigma-deg > 0, --position-sigma-km >= 0, "
              "--iterations >= 0", file=sys.stderr)
        return 2
    opts = ref.RefineOptions(levels=levels, max_size=args.max_size, spp=args.spp, bounces=args.bounces,
                             iterations=args.iterations, spin_axis=axis, fit_phase=not args.no_phase,
                             phase_sigma_deg=args.phase_sigma_deg, position_sigma_km=args.position_sigma_km,
                             min_gain=args.min_gain, covariance=not args.no_covariance,
                             orientation=args.orientation, real_unit=args.real_unit, threads=args.threads)
    try:
        rep = ref.run(reals, render, args.frames, opts, out, log, argv)
    except ref.RenderFailed as e:
        print(f"python3 -m validation refine: error: {e}", file=sys.stderr)
        return 1
    log(f"wrote {out}/trajectory.csv, report.csv and summary.md")
    print(ref.one_line(rep))
    return 0


COMPARE_DESCRIPTION = """\
Compare real frames with frames of a regolith render folder and write DIR/compare/: report.csv
(shift_u_px, shift_v_px, iou, ncc, ssim, shadow_iou, gain, limb and texture columns), summary.md
and figures (real | render | difference, blink GIF, overlay, histograms and power spectra).
REAL k goes with the k-th frame of DIR (or of --frames); one REAL goes with the first frame, or
with each of --frames. The last line printed is a one-line summary.
"""


def _compare_options(c):
    from .realframe import ORIENTATIONS
    c.add_argument("--frames", type=_frames_arg, metavar="A..B|A,B,...", help="render frame ids")
    c.add_argument("--motion", choices=["translation", "euclidean", "similarity"], default="translation",
                   help="registration model: translation (default), euclidean (+ rotation), similarity (+ scale)")
    c.add_argument("--orientation", choices=ORIENTATIONS, default="auto",
                   help="how the real frame's stored raster is turned into a top-down image "
                        "(auto: FITS rows reversed unless its WCS is mirrored; PDS3 display directions; "
                        "PNG as stored)")
    c.add_argument("--real-unit", choices=["I/F", "DN"], help="the real frame's unit (default: from its header)")
    c.add_argument("--shadow-fraction", type=float, default=0.05,
                   help="shadow rule: below this fraction of the silhouette's bright end (default 0.05)")
    c.add_argument("--match-px", type=float, default=2.0, help="limb match distance, px (default 2)")


def _real_paths(items: list[str]) -> list[Path]:
    out: list[Path] = []
    for it in items:
        p = Path(it)
        if p.is_dir():
            exts = {".fit", ".fits", ".fts", ".img", ".lbl", ".png", ".tif", ".tiff"}
            out.extend(sorted(q for q in p.iterdir() if q.suffix.lower() in exts))
        else:
            out.append(p)
    return out


def run_compare(args, argv: list[str]) -> int:
    from . import compare as cmp
    log = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    if len(args.paths) < 2:
        print("python3 -m validation compare: error: give REAL... DIR", file=sys.stderr)
        return 2
    render = Render(args.paths[-1])
    reals = _real_paths(args.paths[:-1])
    if not reals:
        print("python3 -m validation compare: error: no real frame given", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else render.path / "compare"
    opts = cmp.CompareOptions(motion=args.motion, register=not args.no_register,
                              shadow_fraction=args.shadow_fraction, orientation=args.orientation,
                              real_unit=args.real_unit, match_px=args.match_px, figures=not args.no_figures)
    peers = [Path(x) for x in args.peer]
    missing = [str(x) for x in peers if not x.is_file()]
    if missing:
        print(f"python3 -m validation compare: error: --peer {missing[0]}: no such file", file=sys.stderr)
        return 2
    df = cmp.run(reals, render, args.frames, opts, out, log, argv, peers)
    log(f"wrote {out}/report.csv and summary.md")
    print(cmp.one_line(df))
    return 0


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
        if args.command == "compare":
            return run_compare(args, argv)
        if args.command == "refine":
            return run_refine(args, argv)
        if args.command == "vbn":
            from . import vbn
            try:
                return vbn.run(args, argv)
            except Exception as e:  # noqa: BLE001 - bad input exits 2, the rest re-raises
                return vbn.handle(e)
        if args.command == "vbn-baselines":
            from . import vbn_baselines
            return vbn_baselines.run(args, argv)
    except (NotARender, BadRealFrame) as e:
        print(f"python3 -m validation: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 1
    return 1
