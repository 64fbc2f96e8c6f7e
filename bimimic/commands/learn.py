"""``bimimic learn DEMO... -o MODEL``: key points, HMMs, common key points, temporal relations (Sec. 2)."""

from __future__ import annotations

import argparse
import sys

HELP = "Learn one movement from demonstrations (.npz, hand-pose CSV, joint-position CSV, assembly .txt)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("demos", nargs="+", metavar="DEMO", help="demonstration files (at least 2)")
    parser.add_argument(
        "-o", "--output", required=True, metavar="MODEL", help="learned movement .npz"
    )
    parser.add_argument(
        "--config", metavar="TOML", help="config.toml with [key_points] and [learning]"
    )
    parser.add_argument(
        "--q", type=float, help="fraction of demonstrations sharing a common key point (0.8)"
    )
    parser.add_argument(
        "--delta", type=float, metavar="S", help="simultaneity threshold in s (0.2)"
    )
    parser.add_argument(
        "--states", type=int, metavar="N", help="HMM states (default: see --state-factor)"
    )
    parser.add_argument(
        "--state-factor",
        type=float,
        metavar="F",
        help="HMM states N = ceil(F * max key points) when --states is not given "
        "(default 2, the paper's; 1.5 measured better and the built-in sample's: "
        "docs/LEARNING.md)",
    )
    parser.add_argument("--init", choices=("paper", "segment"), help="HMM initialisation (segment)")
    parser.add_argument(
        "--last-state",
        choices=("absorbing", "terminal"),
        help="the HMMs' last state: absorbing (a_NN = 1) or terminal (no successor); "
        "default terminal with --init paper, else absorbing",
    )
    parser.add_argument("--task", default="", help="task name stored in the model")
    parser.add_argument(
        "--frame", default="world", help="frame of joint-position CSV input (world|camera|body)"
    )


def run(args: argparse.Namespace) -> int:
    import warnings

    from bimimic.config import load_config
    from bimimic.datasets.motion import load_any_demonstration
    from bimimic.errors import InputError
    from bimimic.learning.movement import LearnedMovement
    from bimimic.learning.options import LearningOptions
    from bimimic.motion_csv import load_demonstration

    config = load_config(args.config) if args.config else {}
    try:
        options = LearningOptions.from_config(
            config, args.config, q=args.q, delta_s=args.delta, n_states=args.states, init=args.init,
            last_state=args.last_state, state_factor=args.state_factor,
        )  # fmt: skip
    except ValueError as err:
        raise InputError(str(err), args.config) from err
    demos = []
    for path in args.demos:
        if path.lower().endswith(".csv"):
            demos.append(load_demonstration(path, task=args.task, frame=args.frame))
        else:
            demos.append(load_any_demonstration(path, task=args.task))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # HMM notes on unused states
        movement = LearnedMovement.fit(demos, options)
    if args.task:
        movement.task = args.task
    movement.save(args.output)
    print(
        f"learned {movement.task or 'movement'} from {len(demos)} demonstrations -> {args.output}"
    )
    for key, kps in movement.key_points.items():
        counts = ", ".join(str(len(k)) for k in kps)
        model = movement.models[key]
        print(
            f"  {key[0]:5s} {key[1]:11s} key points [{counts}]  states {model.n_states}  "
            f"common key points {len(movement.common[key])}"
        )
    print(
        f"  temporal relations: {len(movement.relations)} (of {len(movement.all_relations)} ordered pairs)"
    )
    for (arm, stream), (total, n_states) in movement.unshared_streams().items():
        print(
            f"note: the {arm} {stream} stream has {total} key points in all for its "
            f"{n_states} HMM states: nothing makes the demonstrations share a state, "
            "so how many common key points it has may be chance; record more "
            "demonstrations (or give fewer states: --states, --state-factor)",
            file=sys.stderr,
        )
    return 0
