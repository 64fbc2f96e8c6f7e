"""``bimimic synth TASK -n N --seed S -o DIR``: synthetic stereo demonstrations with ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "Write N synthetic stereo recordings of a task (pick-and-place, pouring, unscrewing) with ground truth."

TASK_NAMES = ("pick-and-place", "pouring", "unscrewing")


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {value}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("task", choices=TASK_NAMES, help="the task of Sec. 5 of the paper")
    parser.add_argument(
        "-n", type=_positive_int, default=5, help="number of demonstrations (default 5)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="random seed (same seed, same recordings)"
    )
    parser.add_argument(
        "-o", "--out", type=Path, required=True, help="output folder for TASK_01 ..."
    )
    length = parser.add_mutually_exclusive_group()
    length.add_argument(
        "--frames", type=_positive_int, help="time-scale each whole demonstration to F frames"
    )
    length.add_argument(
        "--duration", type=_positive_float, help="time-scale each whole demonstration to S seconds"
    )
    parser.add_argument("--fps", type=_positive_float, default=30.0, help="frame rate (default 30)")
    parser.add_argument("--codec", choices=("MJPG", "FFV1"), default="MJPG", help="video codec")
    parser.add_argument(
        "--outlier", action="store_true", help="make the last demonstration a clear outlier"
    )
    hard = parser.add_mutually_exclusive_group()
    hard.add_argument(
        "--hard", dest="hard", action="store_const", const=True, help="every demonstration hard"
    )
    hard.add_argument(
        "--easy", dest="hard", action="store_const", const=False, help="no hard demonstrations"
    )
    parser.add_argument(
        "--no-objects", action="store_true", help="draw no box, bottle, glass or jar"
    )
    parser.add_argument(
        "--scale", type=_positive_float, default=1.0, help="image scale of the rig (0.5: 320x240)"
    )
    parser.add_argument(
        "--lens",
        choices=("6mm", "4mm"),
        default="6mm",
        help="ARMAR-III lenses: 6mm (default) or the wide-angle 4mm with its real distorted background",
    )
    parser.add_argument(
        "--shutter",
        type=float,
        default=0.0,
        help="exposure time as a fraction of the frame interval (0-1); > 0 adds motion blur",
    )
    parser.add_argument(
        "--proportions",
        type=float,
        default=0.0,
        metavar="SD",
        help="std of the person's own build: factors 1 +- SD on the upper arm, forearm, "
        "hand and shoulder width (0-0.2; 0: Winter's ratios, which the tracker assumes)",
    )
    parser.add_argument(
        "--baseline",
        type=float,
        default=None,
        metavar="M",
        help="another rig: the cameras M metres apart (0.02-1; default the real 0.11 m)",
    )
    parser.add_argument(
        "--toe-in",
        type=float,
        default=0.0,
        metavar="DEG",
        help="another rig: each camera turned inward by DEG degrees (-15..15; default 0)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from bimimic.datasets.synth import SynthOptions, synth_dataset
    from bimimic.errors import InputError

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError("output exists and is not a folder", out)
    try:  # SynthOptions checks the variations' ranges (--proportions, --baseline, --toe-in)
        options = SynthOptions(
            fps=args.fps,
            codec=args.codec,
            hard=args.hard,
            outlier=args.outlier,
            objects=not args.no_objects,
            frames=args.frames,
            duration_s=args.duration,
            scale=args.scale,
            lens=args.lens,
            shutter=args.shutter,
            proportions_sd=args.proportions,
            baseline_m=args.baseline,
            toe_in_deg=args.toe_in,
        )
    except ValueError as err:
        raise InputError(f"bad synthesis option: {err}") from err
    if not 0.0 <= args.shutter <= 1.0:
        raise InputError(f"--shutter must lie in [0, 1], got {args.shutter}")
    if args.frames is not None and args.frames < 2:
        raise InputError(f"--frames must be at least 2, got {args.frames}")
    folders = synth_dataset(args.task, args.n, args.seed, out, options, progress=not args.quiet)
    for folder in folders:
        print(folder)
    return 0
