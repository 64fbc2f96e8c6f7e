"""``bimimic track``: markerless stereo tracking of recordings into demonstrations (Sec. 4)."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "Track stereo recordings (skin blobs + gradient cue + particle filter) into demonstrations."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "recordings", nargs="+", type=Path, metavar="REC", help="recording folder(s)"
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="OUT",
        help="one recording: a .npz or .csv file (or a folder); several: a folder, "
        "one OUT/<recording name>.npz each",
    )
    parser.add_argument("--particles", type=int, default=None, help="particles (default 200)")
    parser.add_argument(
        "--layers", type=int, default=None, help="annealing layers per frame (default 3)"
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed of the particle filter")
    parser.add_argument(
        "--max-frames", type=int, default=None, help="track only the first F frames"
    )
    parser.add_argument(
        "-j", "--jobs", type=int, default=1, help="recordings tracked in parallel (processes)"
    )
    parser.add_argument(
        "--positions-csv",
        type=Path,
        default=None,
        metavar="FILE",
        help="also write shoulders, elbows, wrists, hands and head (world frame) as a "
        "joint-position CSV; with several recordings FILE is a folder (FILE/<name>.csv)",
    )
    parser.add_argument(
        "--rrd", type=Path, default=None, help="write a Rerun recording of the tracking"
    )
    parser.add_argument(
        "--config", type=Path, default=None, help="config.toml with a [tracking] table"
    )


def _options(args: argparse.Namespace):
    from bimimic.errors import InputError
    from bimimic.tracking.options import TrackerOptions

    opts = TrackerOptions()
    if args.config is not None:
        from bimimic.config import load_config

        table = load_config(args.config).get("tracking", {}) or {}
        try:
            opts = TrackerOptions.from_dict(table)
        except (TypeError, ValueError) as err:
            raise InputError(f"[tracking]: {err}", args.config) from err
    if args.particles is not None:
        if args.particles < 2:
            raise InputError(f"--particles must be at least 2, got {args.particles}")
        opts.filter.particles = args.particles
    if args.layers is not None:
        if args.layers < 1:
            raise InputError(f"--layers must be at least 1, got {args.layers}")
        opts.filter.layers = args.layers
    return opts


def _outputs(args: argparse.Namespace) -> list[tuple[Path, Path, Path | None]]:
    from bimimic.errors import InputError

    recs = args.recordings
    names = [r.resolve().name for r in recs]
    if len(set(names)) != len(names):
        raise InputError("two recordings share a folder name; their outputs would collide")
    out = args.output
    single_file = len(recs) == 1 and out.suffix.lower() in (".npz", ".csv")
    if len(recs) > 1 and out.suffix.lower() in (".npz", ".csv"):
        raise InputError("with several recordings -o must be a folder", out)
    result = []
    for rec, name in zip(recs, names, strict=True):
        demo_path = out if single_file else out / f"{name}.npz"
        pos = args.positions_csv
        if pos is not None and (len(recs) > 1 or pos.suffix.lower() != ".csv"):
            pos = pos / f"{name}.csv"
        result.append((rec, demo_path, pos))
    return result


def _one_opencv_thread() -> None:
    """A worker's set-up: the recordings are the parallel unit, so OpenCV's pool would oversubscribe."""
    import cv2

    cv2.setNumThreads(1)


def track_one(
    rec_path: Path,
    demo_path: Path,
    positions_path: Path | None,
    options,
    seed: int,
    max_frames: int | None,
    want_debug: bool,
    show_progress: bool = False,
):
    """Track one recording and write its outputs; returns (name, frames, valid share, debug)."""
    from tqdm import tqdm

    from bimimic.capture.recording import open_recording
    from bimimic.demonstration import save_npz
    from bimimic.motion_csv import write_demonstration_csv, write_joint_position_csv
    from bimimic.tracking.tracker import track_recording

    rec = open_recording(rec_path)
    total = rec.n_frames if max_frames is None else min(rec.n_frames, max_frames)
    with tqdm(
        total=total, desc=rec_path.name, unit="frame", disable=not show_progress, leave=False
    ) as bar:
        out = track_recording(rec, options, seed, max_frames, want_debug, progress=bar.update)
    if demo_path.suffix.lower() == ".csv":
        write_demonstration_csv(out.demo, demo_path)
    else:
        save_npz(out.demo, demo_path)
    if positions_path is not None:
        write_joint_position_csv(positions_path, out.positions)
    valid = float(sum(out.demo.arm(a).valid.mean() for a in ("left", "right")) / 2)
    return (
        rec_path,
        out.frames_tracked,
        valid,
        out.ended_early,
        (out.debug if want_debug else None),
        out.demo,
    )


def _log_rrd(path: Path, results) -> None:
    try:
        from bimimic.viz import rerun_tracking
    except ImportError:
        print("note: bimimic.viz.rerun_tracking is not available; --rrd skipped")
        return
    if not hasattr(rerun_tracking, "log_tracking"):
        print("note: bimimic.viz.rerun_tracking.log_tracking is missing; --rrd skipped")
        return
    from bimimic.capture.recording import open_recording

    rec = rerun_tracking.open_rrd(path) if hasattr(rerun_tracking, "open_rrd") else None
    for rec_path, _, _, _, debug, demo in results:
        rerun_tracking.log_tracking(
            rec, open_recording(rec_path), demo, debug, entity=f"tracking/{rec_path.name}"
        )


def run(args: argparse.Namespace) -> int:
    from bimimic.errors import InputError

    opts = _options(args)
    jobs = _outputs(args)
    want_debug = args.rrd is not None
    for rec, _, _ in jobs:
        if not rec.is_dir():
            raise InputError("recording folder not found", rec)
    results = []
    if args.jobs > 1 and len(jobs) > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        from tqdm import tqdm

        # spawned, not forked: a forked child inherits OpenCV's and numba's
        # thread pools half-alive, and resizing OpenCV's there hangs
        spawn = mp.get_context("spawn")
        with ProcessPoolExecutor(args.jobs, spawn, _one_opencv_thread) as pool:
            futures = [
                pool.submit(track_one, r, d, p, opts, args.seed, args.max_frames, want_debug)
                for r, d, p in jobs
            ]
            for fut in tqdm(futures, desc="track", unit="recording"):
                results.append(fut.result())
    else:
        for r, d, p in jobs:
            results.append(
                track_one(r, d, p, opts, args.seed, args.max_frames, want_debug, show_progress=True)
            )
    for (rec_path, frames, valid, ended, _, demo), (_, demo_path, pos) in zip(
        results, jobs, strict=True
    ):
        note = f" (video ended early: {ended})" if ended else ""
        if demo.meta.get("start", "first") != "first":
            note += f" (start: {demo.meta['start']})"
        extra = f", positions {pos}" if pos is not None else ""
        print(
            f"{rec_path.name}: {frames} frames, {100 * valid:.0f}% valid -> {demo_path}{extra}{note}"
        )
    if args.rrd is not None:
        _log_rrd(args.rrd, results)
    return 0
