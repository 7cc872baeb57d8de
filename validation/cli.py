"""`python3 -m validation COMMAND`: the one entry point of the validation suite.

Commands, by pipeline:
    score DIR            truthscore/: centroids and limbs of a render folder against its truth
    limbgrid             truthscore/limbgrid.py: the lit-limb bias over law x bit depth x radius x phase
    compare REAL... DIR  realframes/: real frames against a render folder
    refine REAL... DIR   realframes/: render-and-match pose refinement
    acquire REAL...      realframes/acquire.py: lost-in-space pose from frames, times, a field and a model
    vbn DIR --method M   vbn/: a feature tracker scored against the vision-navigation truth
    vbn-baselines NAME OUT  vbn/baselines.py: a named scenario rendered and the four baselines scored
    gap REALDIR RENDERDIR   vbn/gap.py: the sim-to-real gap of the VBN methods (real frames vs their render)
    coma-level REAL DIR  realframes/coma_level.py: how much dust coma a real frame can hold

Exit status: 0 done; 2 bad input (not a render folder, a mission product not imported, bad
option); 1 anything else.
"""
from __future__ import annotations

import argparse
import sys

from .render_folder import NotARender

DESCRIPTION = """\
regolith's validation suite. Commands: score (a render folder against its truth), limbgrid (the
lit-limb bias grid), compare and refine (real frames against a render folder: run `regolith
import FILE -o VIEW.csv --image-out DIR` first and pass DIR/NNNNNN.exr), vbn and vbn-baselines
(feature trackers against the vision-navigation truth), gap (those trackers on real frames and on
their render). `python3 -m validation COMMAND --help`.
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


def frames_arg(text: str) -> list[int]:
    """parse_frames as an argparse type (--frames of every command)."""
    try:
        return parse_frames(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"--frames {text!r}: {e} (use A..B, A,B,C or a mix)")


def logger(quiet: bool):
    """The commands' progress log: stderr, or nothing with -q."""
    return (lambda *a: None) if quiet else (lambda *a: print(*a, file=sys.stderr))


def build_parser() -> argparse.ArgumentParser:
    from .realframes import coma_level
    from .realframes import command as realframes_command
    from .truthscore import command as score_command
    from .vbn import baselines as vbn_baselines
    from .vbn import command as vbn_command
    from .vbn import gap as vbn_gap
    parser = argparse.ArgumentParser(prog="python3 -m validation", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser("limbgrid", add_help=False,
                   help="the lit-limb bias over law x bit depth x radius x phase "
                        "(python3 -m validation limbgrid --help)")
    score_command.add_parser(sub)
    realframes_command.add_parsers(sub)
    vbn_command.add_parser(sub)
    vbn_baselines.add_parser(sub)
    vbn_gap.add_parser(sub)
    coma_level.add_parser(sub)
    return parser


def main(argv=None) -> int:
    from .realframes.reader import BadRealFrame
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "limbgrid":
        from .truthscore import limbgrid
        return limbgrid.main(argv[1:])
    args = build_parser().parse_args(argv)
    try:
        if args.command == "score":
            from .truthscore import command
            return command.run(args, argv)
        if args.command == "compare":
            from .realframes import command
            return command.run_compare(args, argv)
        if args.command == "refine":
            from .realframes import command
            return command.run_refine(args, argv)
        if args.command == "acquire":
            from .realframes import command
            return command.run_acquire(args, argv)
        if args.command == "calibrate":
            from .realframes import command
            return command.run_calibrate(args, argv)
        if args.command == "vbn":
            from .vbn import command
            try:
                return command.run(args, argv)
            except Exception as e:  # noqa: BLE001 - bad input exits 2, the rest re-raises
                return command.handle(e)
        if args.command == "gap":
            from .vbn import gap
            try:
                return gap.run(args, argv)
            except Exception as e:  # noqa: BLE001 - bad input exits 2, the rest re-raises
                return gap.handle(e)
        if args.command == "coma-level":
            from .realframes import coma_level
            return coma_level.run(args)
        if args.command == "vbn-baselines":
            from .vbn import baselines
            return baselines.run(args, argv)
    except (NotARender, BadRealFrame) as e:
        print(f"python3 -m validation: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 1
    return 1
