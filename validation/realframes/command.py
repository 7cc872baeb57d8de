"""`python3 -m validation compare REAL... DIR` and `refine REAL... DIR`: their options and runs
(validation/cli.py dispatches here).

REAL: a raster (PNG/TIFF/PGM/EXR), typically DIR/NNNNNN.exr of `regolith import FILE -o VIEW.csv
--image-out DIR`, or such a folder. A FITS or PDS3 product is refused with exit 2 and that
command (reader.py): the importer is the one reader of mission formats.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..cli import frames_arg, logger
from ..render_folder import Render
from . import reader

COMPARE_DESCRIPTION = """\
Compare real frames with frames of a regolith render folder and write DIR/compare/: report.csv
(shift_u_px, shift_v_px, iou, ncc, ssim, shadow_iou, gain, limb and texture columns), summary.md
and figures (real | render | difference, blink GIF, overlay, histograms and power spectra).
REAL k goes with the k-th frame of DIR (or of --frames); one REAL goes with the first frame, or
with each of --frames. The last line printed is a one-line summary.

REAL is a raster: the DIR/NNNNNN.exr that `regolith import FILE -o VIEW.csv --image-out DIR`
writes (the product's own values in the render's orientation; DIR/real.csv gives the unit), a
folder of them, or a plain PNG/TIFF (a peer's render). FITS and PDS3 products go through
`regolith import` first (the one reader of mission formats): given here, they exit 2.
"""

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
DIR/refine/trajectory.csv` and compare again. NCC, SSIM and the IoUs are compare's (one
evaluate()): at the nominal pose, `ncc_nominal` is compare's `ncc` with --motion similarity.
REAL as for compare.
"""


CALIBRATE_DESCRIPTION = """\
Fit a body's procedural detail and photometry (the scenario keys given with --param; without
one, the family's defaults: calibrate.default_parameters) to the
texture statistics of real frames seen from DIR's view(s): PSD slope, high-frequency power,
histogram W1, shadow fraction and ORB keypoint density (compare's, with the render's noise matched
to the real frame's), searched coordinate by coordinate by rendering DIR's rows with regolith.
Cross-validated: with several pairs the first --fit-frames are fitted and the rest scored; with
one, the body's left half is fitted and its right half scored. Writes DIR/calibrate/:
scenario.toml (DIR's scenario with the fitted keys, and trajectory.csv beside it), report.csv
(frame, part, statistic, real, before, after), params.csv, trials.csv, summary.md.
"""


ACQUIRE_DESCRIPTION = """\
Lost-in-space pose acquisition of frames that carry no geometry (a mission TIFF, an archive
without its kernels): from the frames, their times, the camera's field and the shape model
(body frame, +z the spin pole, spinning at the rate of --rotation or --period-h), a global search
over the camera's direction in the body frame and its roll by the silhouette, and over the Sun
(phase and image azimuth) by the lit side and the shading, with every frame tied by the spin
(one camera direction in space, one roll, one Sun); then the finalists rendered with regolith
($REGOLITH_BIN or target/release/regolith) and scored by compare's evaluation. Writes CSV (the
body-frame trajectory rows, as `regolith import` writes them), CSV.toml (the scenario fragment:
`regolith render CSV.toml --model PLY --out DIR` renders the fitted views), CSV.report.csv
(every distinct solution with its scores: mirror and near-symmetric solutions are listed; a
warning when the runner-up scores within 0.02 of the best), CSV.frames.csv (the best solution's
rendered IoU and NCC per frame) and CSV.summary.md. The last line printed is a summary.
"""


def add_parsers(sub) -> None:
    acquire = sub.add_parser("acquire", help="lost-in-space pose acquisition from frames, times, a field and "
                             "a shape model (python3 -m validation acquire --help)",
                             description=ACQUIRE_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    acquire.add_argument("paths", nargs="+", metavar="REAL", help="the frames (PNG/TIFF/EXR), in time order")
    acquire.add_argument("--model", required=True, metavar="PLY", help="the shape model (PLY or OBJ, km, body frame)")
    acquire.add_argument("--fov-deg", type=float, required=True, help="the camera's full field across the width, deg")
    acquire.add_argument("--times", required=True, metavar="T1,T2,...",
                         help="each frame's time: ISO-8601 UTC (2018-07-10T06:05:08Z) or seconds")
    acquire.add_argument("--rotation", default="ryugu", help="rotation preset of the spin rate (default ryugu; "
                         "67p, eros, bennu, ryugu, itokawa)")
    acquire.add_argument("--period-h", type=float, help="the spin period, h (instead of the preset's)")
    acquire.add_argument("--range-km", type=float, help="the range (default: from the silhouette's size)")
    acquire.add_argument("--work-px", type=int, default=128, help="the search's grid, larger side, px (128)")
    acquire.add_argument("--render-px", type=int, default=256, help="the finalists' renders, larger side, px (256)")
    acquire.add_argument("--directions", type=int, default=2000, help="camera directions of the coarse search (2000)")
    acquire.add_argument("--candidates", type=int, default=4, help="distinct candidates fitted locally (4)")
    acquire.add_argument("--spp", type=int, default=8, help="samples per pixel of the finalists' renders (8)")
    acquire.add_argument("--no-render", action="store_true", help="quick scores only (no regolith render)")
    acquire.add_argument("--orientation", choices=reader.ORIENTATIONS, default="auto", help="as for compare")
    acquire.add_argument("--threads", type=int, help="renderer threads")
    acquire.add_argument("-o", "--out", required=True, metavar="CSV", help="the trajectory CSV to write")
    acquire.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors and the last line")

    compare = sub.add_parser("compare",
                             help="real frames against a render folder (python3 -m validation compare --help)",
                             description=COMPARE_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    compare.add_argument("paths", nargs="+", metavar="REAL... DIR",
                         help="real frame(s) (DIR/NNNNNN.exr of regolith import --image-out, PNG/TIFF; or a "
                              "folder of them), then the render folder")
    compare.add_argument("--frames", type=frames_arg, metavar="A..B|A,B,...", help="render frame ids")
    compare.add_argument("--motion", choices=["translation", "euclidean", "similarity"], default="translation",
                         help="registration model: translation (default), euclidean (+ rotation), "
                              "similarity (+ scale)")
    compare.add_argument("--orientation", choices=reader.ORIENTATIONS, default="auto",
                         help="a flip of the real raster as read (auto, as-stored: none; regolith import "
                              "--image-out already wrote it in the render's orientation)")
    compare.add_argument("--real-unit", choices=["I/F", "DN"],
                         help="the real frame's unit (default: from real.csv beside it, else DN)")
    compare.add_argument("--shadow-fraction", type=float, default=0.05,
                         help="shadow rule: below this fraction of the silhouette's bright end (default 0.05)")
    compare.add_argument("--match-px", type=float, default=2.0, help="limb match distance, px (default 2)")
    compare.add_argument("--no-register", action="store_true", help="compare at the nominal pose (no registration)")
    compare.add_argument("--no-figures", action="store_true", help="write no figures")
    calibrate = sub.add_parser("calibrate", help="fit the family and photometry to real frames' texture "
                               "(python3 -m validation calibrate --help)", description=CALIBRATE_DESCRIPTION,
                               formatter_class=argparse.RawDescriptionHelpFormatter)
    calibrate.add_argument("paths", nargs="+", metavar="REAL... DIR", help="real frame(s), then the render folder")
    calibrate.add_argument("--frames", type=frames_arg, metavar="A..B|A,B,...", help="render frame ids")
    calibrate.add_argument("--param", action="append", default=[], metavar="KEY=LOW:HIGH[:log][:int]",
                           help="a scenario key to fit over a range (repeatable; log: searched in log)")
    calibrate.add_argument("--fit-frames", type=int, help="pairs fitted (the rest scored; default all but the last)")
    calibrate.add_argument("--sweeps", type=int, default=2, help="coordinate sweeps (default 2)")
    calibrate.add_argument("--max-renders", type=int, default=80, help="stop after this many renders (default 80)")
    calibrate.add_argument("--spp", type=int, help="samples per pixel of the candidates (default DIR's)")
    calibrate.add_argument("--threads", type=int, help="renderer threads")
    calibrate.add_argument("--out", help="output folder (default DIR/calibrate)")
    calibrate.add_argument("-q", "--quiet", action="store_true", help="print only the last line")
    compare.add_argument("--no-noise-match", action="store_true",
                         help="texture statistics of the render as it is (default: its noise raised to the real frame's)")
    compare.add_argument("--peer", action="append", default=[], metavar="IMAGE",
                         help="a peer tool's render of the same view (repeatable): scored against the real "
                              "frame and against DIR's frame, same rules (shadow IoU by the rule on both); "
                              "written to DIR/compare/peer.csv and the summary")
    compare.add_argument("--allow-aspect-change", action="store_true",
                         help="resample a real frame whose aspect ratio is not the render's (default: refused, "
                              "exit 2; a frame of another size but the same aspect is resampled and said so)")
    compare.add_argument("--out", metavar="OUTDIR", help="output folder (default DIR/compare)")
    compare.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors and the last line")

    refine = sub.add_parser("refine", help="render-and-match pose refinement (python3 -m validation refine --help)",
                            description=REFINE_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    refine.add_argument("paths", nargs="+", metavar="REAL... DIR", help="real frame(s), then the render folder")
    refine.add_argument("--frames", type=frames_arg, metavar="A..B|A,B,...", help="render frame ids")
    refine.add_argument("--levels", default="4,2,1", help="binnings coarse to fine (default 4,2,1)")
    refine.add_argument("--max-size", type=int, default=512, help="the finest level's larger side at most, px (512)")
    refine.add_argument("--spp", type=int, default=16, help="samples per pixel of the trial renders (16)")
    refine.add_argument("--bounces", type=int, default=2, help="bounces of the trial renders (2)")
    refine.add_argument("--iterations", type=int, default=6,
                        help="Gauss-Newton iterations per level (6; 0: attitude and range only)")
    refine.add_argument("--spin-axis", default="0,0,1", help="the body's spin axis, body frame (default 0,0,1)")
    refine.add_argument("--no-phase", action="store_true", help="keep the body's rotation phase")
    refine.add_argument("--phase-sigma-deg", type=float, default=1.0,
                        help="prior on the body's rotation phase: the rotation model's uncertainty, deg (1)")
    refine.add_argument("--position-sigma-km", type=float, default=0.0,
                        help="prior on the camera's lateral position, km; 0 (default): held on the nominal ray")
    refine.add_argument("--min-gain", type=float, default=0.1,
                        help="share of the registered solution's misfit (1 - NCC) the full one must remove (0.1)")
    refine.add_argument("--no-covariance", action="store_true", help="skip the observability analysis (14 renders)")
    refine.add_argument("--orientation", default="auto", help="as for compare")
    refine.add_argument("--real-unit", choices=["I/F", "DN"], help="the real frame's unit")
    refine.add_argument("--threads", type=int, help="threads of each trial render")
    refine.add_argument("--sequence", action="store_true",
                        help="one fit over all frames with a shared rotation model (spin rate, pole, phase), "
                             "aspect and Sun; per frame attitude and range (sequence.py)")
    refine.add_argument("--pole", choices=["fixed", "free"], default="fixed",
                        help="--sequence: the spin axis held (--spin-axis) or fitted (default fixed)")
    refine.add_argument("--spin-deg-per-day", type=float,
                        help="--sequence: the rows' spin rate, deg/day (default: from the rows, a hovering camera)")
    refine.add_argument("--aspect-sigma-deg", type=float, default=5.0,
                        help="--sequence: prior on the camera's shared direction seen from the body, deg (5)")
    refine.add_argument("--sun-sigma-deg", type=float, default=10.0,
                        help="--sequence: prior on the Sun's direction, deg (10)")
    refine.add_argument("--no-sun", action="store_true", help="--sequence: hold the Sun's direction")
    refine.add_argument("--rounds", type=int, default=3, help="--sequence: spin / shading rounds per level (3)")
    refine.add_argument("--keypoint-aspect", action="store_true",
                        help="--sequence: fit the shared view to the keypoints' motion first (Nelder-Mead, renders)")
    refine.add_argument("--out", metavar="OUTDIR", help="output folder (default DIR/refine)")
    refine.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors and the last line")


def _error(command: str, message: str) -> int:
    print(f"python3 -m validation {command}: error: {message}", file=sys.stderr)
    return 2


def _reals_and_render(paths: list[str]) -> tuple[list[Path], Render]:
    """The real frames (each checked readable before any work) and the render folder; raises
    BadRealFrame or NotARender (exit 2)."""
    render = Render(paths[-1])
    reals = reader.real_paths(paths[:-1])
    if not reals:
        raise reader.BadRealFrame("no real frame given")
    for p in reals:
        reader.check_readable(p)
    return reals, render


def run_compare(args, argv: list[str]) -> int:
    from . import compare
    log = logger(args.quiet)
    if len(args.paths) < 2:
        return _error("compare", "give REAL... DIR")
    reals, render = _reals_and_render(args.paths)
    out = Path(args.out) if args.out else render.path / "compare"
    opts = compare.CompareOptions(motion=args.motion, register=not args.no_register,
                                  shadow_fraction=args.shadow_fraction, orientation=args.orientation,
                                  real_unit=args.real_unit, match_px=args.match_px, figures=not args.no_figures,
                                  match_noise=not args.no_noise_match,
                                  allow_aspect_change=args.allow_aspect_change)
    peers = [Path(x) for x in args.peer]
    missing = [str(x) for x in peers if not x.is_file()]
    if missing:
        return _error("compare", f"--peer {missing[0]}: no such file")
    for p in peers:
        reader.check_readable(p)
    df = compare.run(reals, render, args.frames, opts, out, log, argv, peers)
    log(f"wrote {out}/report.csv and summary.md")
    print(compare.one_line(df))
    return 0


def run_refine(args, argv: list[str]) -> int:
    from . import refine, refine_report
    log = logger(args.quiet)
    if len(args.paths) < 2:
        return _error("refine", "give REAL... DIR")
    try:
        levels = tuple(int(x) for x in args.levels.split(",") if x.strip())
        axis = tuple(float(x) for x in args.spin_axis.split(","))
        if not levels or any(b < 1 for b in levels) or len(axis) != 3 or not any(axis):
            raise ValueError
    except ValueError:
        return _error("refine", "--levels N,N,... (>= 1) and --spin-axis X,Y,Z (not 0)")
    reals, render = _reals_and_render(args.paths)
    out = Path(args.out) if args.out else render.path / "refine"
    if args.phase_sigma_deg <= 0 or args.position_sigma_km < 0 or args.iterations < 0:
        return _error("refine", "--phase-sigma-deg > 0, --position-sigma-km >= 0, --iterations >= 0")
    opts = refine.RefineOptions(levels=levels, max_size=args.max_size, spp=args.spp, bounces=args.bounces,
                                iterations=args.iterations, spin_axis=axis, fit_phase=not args.no_phase,
                                phase_sigma_deg=args.phase_sigma_deg, position_sigma_km=args.position_sigma_km,
                                min_gain=args.min_gain, covariance=not args.no_covariance,
                                orientation=args.orientation, real_unit=args.real_unit, threads=args.threads)
    if args.sequence:
        return run_sequence(args, opts, reals, render, out, log, argv)
    try:
        rep = refine.run(reals, render, args.frames, opts, out, log, argv)
    except refine.RenderFailed as e:
        print(f"python3 -m validation refine: error: {e}", file=sys.stderr)
        return 1
    log(f"wrote {out}/trajectory.csv, report.csv and summary.md")
    print(refine_report.one_line(rep))
    return 0


def run_sequence(args, ropts, reals, render, out: Path, log, argv: list[str]) -> int:
    from . import sequence, sequence_report
    if args.aspect_sigma_deg <= 0 or args.sun_sigma_deg <= 0 or args.rounds < 1:
        return _error("refine", "--aspect-sigma-deg > 0, --sun-sigma-deg > 0, --rounds >= 1")
    opts = sequence.SequenceOptions(refine=ropts, pole=args.pole, nominal_spin_deg_per_day=args.spin_deg_per_day,
                                    fit_sun=not args.no_sun, aspect_sigma_deg=args.aspect_sigma_deg,
                                    sun_sigma_deg=args.sun_sigma_deg, rounds=args.rounds,
                                    keypoint_aspect=args.keypoint_aspect)
    try:
        _, rep = sequence.run(reals, render, args.frames, opts, out, log, argv)
    except sequence.SequenceError as e:
        return _error("refine", str(e))
    except sequence.RenderFailed as e:
        print(f"python3 -m validation refine: error: {e}", file=sys.stderr)
        return 1
    log(f"wrote {out}/trajectory.csv, report.csv and summary.md")
    print(sequence_report.one_line(rep))
    return 0


def run_calibrate(args, argv: list[str]) -> int:
    from . import calibrate
    log = logger(args.quiet)
    if len(args.paths) < 2:
        return _error("calibrate", "give REAL... DIR")
    reals, render = _reals_and_render(args.paths)
    out = Path(args.out) if args.out else render.path / "calibrate"
    if args.sweeps < 1 or args.max_renders < 2:
        return _error("calibrate", "--sweeps >= 1 and --max-renders >= 2")
    try:
        params = [calibrate.Parameter.parse(p) for p in args.param]
        report = calibrate.run(reals, render, args.frames, params, out, args.fit_frames, args.sweeps,
                               args.max_renders, args.spp, args.threads, log, argv)
    except calibrate.CalibrationError as e:
        return _error("calibrate", str(e))
    except calibrate.RenderFailed as e:
        print(f"python3 -m validation calibrate: error: {e}", file=sys.stderr)
        return 1
    fit = report[report["part"] == "fit"]
    log(f"wrote {out}/scenario.toml, report.csv, params.csv and summary.md")
    print(f"calibrate: {len(fit['frame'].unique())} frame(s) fitted; wrote {out}/scenario.toml")
    return 0


def _times(text: str) -> tuple[list[float], list[str] | None]:
    """--times: seconds past the first (and the ISO texts for the rows' time column, or None)."""
    from datetime import datetime, timezone
    parts = [p.strip() for p in text.split(",") if p.strip()]
    try:
        secs = [float(p) for p in parts]
        return [s - secs[0] for s in secs], None
    except ValueError:
        pass
    stamps = []
    for p in parts:
        try:
            t = datetime.fromisoformat(p.replace("Z", "+00:00").replace("z", "+00:00"))
        except ValueError:
            raise ValueError(f"--times: {p!r} is neither an ISO-8601 UTC time (2018-07-10T06:05:08Z) nor seconds")
        stamps.append(t if t.tzinfo else t.replace(tzinfo=timezone.utc))
    iso = [t.astimezone(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ") for t in stamps]
    return [(t - stamps[0]).total_seconds() for t in stamps], iso


def run_acquire(args, argv: list[str]) -> int:
    from . import acquire
    from .trial import RenderFailed
    from ..geometry.mesh import BadMesh
    log = logger(args.quiet)
    reals = reader.real_paths(args.paths)
    if not reals:
        return _error("acquire", "no frame given")
    for p in reals:
        reader.check_readable(p)
    if not (0 < args.fov_deg < 180):
        return _error("acquire", f"--fov-deg {args.fov_deg}: expected a field between 0 and 180 deg")
    try:
        times_s, iso = _times(args.times)
    except ValueError as e:
        return _error("acquire", str(e))
    if len(times_s) != len(reals):
        return _error("acquire", f"--times gives {len(times_s)} time(s) for {len(reals)} frame(s): one per frame")
    if args.period_h is not None:
        if not args.period_h > 0:
            return _error("acquire", f"--period-h {args.period_h}: expected a period > 0 h")
        rate = 360.0 / (args.period_h * 3600.0)
    elif (preset := acquire.rotation_preset(args.rotation)) is not None:
        rate = preset["w1_deg_per_day"] / 86400.0
    else:
        return _error("acquire", f"--rotation {args.rotation!r}: not a rotation preset of regolith "
                                 "(`regolith rotation NAME`: 67p, eros, bennu, ryugu, itokawa), or give --period-h")
    if args.range_km is not None and not args.range_km > 0:
        return _error("acquire", f"--range-km {args.range_km}: expected a range > 0 km")
    if min(args.work_px, args.render_px) < 32 or args.directions < 100 or args.candidates < 1 or args.spp < 1:
        return _error("acquire", "--work-px and --render-px >= 32, --directions >= 100, --candidates >= 1, --spp >= 1")
    model = Path(args.model)
    if not model.is_file():
        return _error("acquire", f"--model {model}: no such file")
    opts = acquire.AcquireOptions(fov_deg=args.fov_deg, times_s=times_s, spin_deg_per_s=rate,
                                  range_km=args.range_km, work_px=args.work_px, directions=args.directions,
                                  candidates=args.candidates, render=not args.no_render, spp=args.spp,
                                  threads=args.threads, orientation=args.orientation)
    out = Path(args.out)
    try:
        report = acquire.run(reals, model, opts, out, iso, args.rotation.lower(), args.render_px, argv, log)
    except BadMesh as e:
        return _error("acquire", str(e))
    except RenderFailed as e:
        print(f"python3 -m validation acquire: error: {e}", file=sys.stderr)
        return 1
    b = report.iloc[0]
    log(f"wrote {out}, {out.with_suffix('.toml')}, {out.with_suffix('.report.csv')} and {out.with_suffix('.summary.md')}")
    print(f"acquire: {len(reals)} frame(s): camera lat {b.cam_lat_deg:+.2f} lon {b.cam_lon_deg:+.2f} deg, roll "
          f"{b.roll_deg:+.2f} deg, range {b.range_km:.3f} km, Sun phase {b.sun_phase_deg:.1f} deg azimuth "
          f"{b.sun_azimuth_deg:.1f} deg; IoU {b.iou_rendered:.4f} (quick {b.iou_quick:.4f}); "
          f"{len(report)} distinct solution(s)")
    return 0
