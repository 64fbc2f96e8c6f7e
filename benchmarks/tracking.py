"""Benchmark of the markerless stereo tracker (Sec. 4) against a naive blob baseline.

Synthetic recordings of all three tasks (seeds never used while tuning,
hard conditions mixed in by the generator: skin-coloured background objects,
hands in front of the torso, arms above the shoulders, turned bodies, other
body heights) are tracked; the ground truth (read only here, never by the
tracker) scores them.  Printed, for the tracker and, in the same run, for
the baseline (skin blobs triangulated, no model, no filter):

- mean and 95th-percentile 3D hand error (mm, world frame) over the frames each method
  reports (and the share of frames it reports);
- shoulder and elbow angle MAE (degrees; tracker only: the baseline has no model);
- the torso's yaw error (degrees: the shoulders' line about the camera's vertical);
- left/right swaps (frames where the reported left hand lies nearer the true
  right hand, and vice versa, by more than 5 cm);
- fps at 640x480 and the time per stage (cues, prediction, likelihood, resampling).

The recordings keep the tasks' natural speed (hands at most ~0.75 m/s);
``--frames F`` tracks only the first F frames of each (0: all).

Usage: ``python benchmarks/tracking.py [--frames 120] [--demos 5] [--seed 1000]
[--particles 200] [--layers 3] [--tasks pouring ...] [--data DIR] [-j JOBS]
[--synth JSON]``; ``--synth`` makes the recordings under other conditions
(``{"scale": 0.5}``: 320x240, ``{"proportions_sd": 0.05}``: a person's own
build, ``{"shutter": 0.5}``, ``{"lens": "4mm"}``, ``{"fps": 15}``).
With ``-j`` the recordings run in parallel processes, each on one thread
(fps stays a one-core figure).  The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ARMS = ("left", "right")
SHOULDER = ("shoulder_flexion", "shoulder_abduction", "shoulder_rotation")


def naive_baseline(recording, max_frames: int | None = None) -> dict[str, np.ndarray]:
    """Skin blobs triangulated, no model, no filter: per frame the two largest
    pairs below the highest one are the hands, the person's left at larger x."""
    from bimimic.tracking.blobs import match_stereo_blobs
    from bimimic.tracking.skin import skin_blobs

    rig = recording.rig
    track_rig = rig.in_left_frame()
    Rw, tw = rig.left.R.T, -rig.left.R.T @ rig.left.t
    T = recording.n_frames if max_frames is None else min(max_frames, recording.n_frames)
    out = {a: np.full((T, 3), np.nan) for a in ARMS}
    for i, _, left, right in recording.frames(0, T):
        bl, _ = skin_blobs(left)
        br, _ = skin_blobs(right)
        obs = match_stereo_blobs(track_rig, bl, br)
        if len(obs) < 2:
            continue
        order = np.argsort(-obs.areas)[:3]
        head = order[np.argmin(obs.points[order, 1])]
        hands = [k for k in order if k != head][:2]
        if len(hands) == 2:
            a, b = hands
            lh, rh = (a, b) if obs.points[a, 0] > obs.points[b, 0] else (b, a)
            out["left"][i] = obs.points[lh] @ Rw.T + tw
            out["right"][i] = obs.points[rh] @ Rw.T + tw
    return out


def hand_errors(est: dict[str, np.ndarray], truth: dict[str, np.ndarray]) -> dict[str, object]:
    """Errors (m) over the frames with an estimate, coverage, and left/right swaps."""
    errs = []
    covered = []
    swaps = swaps_apart = 0
    # where the true hands are 15 cm or more apart, "nearer the other hand" is an
    # identity swap; closer together (hands touching) it may be plain error
    apart = np.linalg.norm(truth["left"] - truth["right"], axis=1) >= 0.15
    for arm, other in (("left", "right"), ("right", "left")):
        e = np.linalg.norm(est[arm] - truth[arm], axis=1)
        e_other = np.linalg.norm(est[arm] - truth[other], axis=1)
        ok = np.isfinite(e)
        errs.append(e[ok])
        covered.append(ok)
        swapped = ok & (e_other + 0.05 < e)
        swaps += int(np.sum(swapped))
        swaps_apart += int(np.sum(swapped & apart))
    e = np.concatenate(errs)
    return {
        "errors": e,
        "coverage": float(np.mean(np.concatenate(covered))),
        "swaps": swaps,
        "swaps_apart": swaps_apart,
    }


def score_recording(
    folder: Path, particles: int, layers: int, frames: int | None, seed: int, options: str = "{}"
):
    import cv2

    from bimimic.capture.recording import open_recording
    from bimimic.motion_csv import read_hand_pose_csv, read_joint_position_csv
    from bimimic.tracking.options import TrackerOptions
    from bimimic.tracking.tracker import track_recording

    cv2.setNumThreads(1)  # OpenCV's own thread pool too: fps is a one-core figure
    rec = open_recording(folder)
    T = rec.n_frames if frames is None else min(frames, rec.n_frames)
    gt = read_joint_position_csv(folder / "ground_truth.csv")
    gt_body = read_hand_pose_csv(folder / "ground_truth_body.csv")
    truth = {a: gt.points[f"{a}_hand"][:T] for a in ARMS}
    opts = TrackerOptions.from_dict(json.loads(options))
    opts.filter.particles, opts.filter.layers = particles, layers
    t0 = time.perf_counter()
    out = track_recording(rec, opts, seed=seed, max_frames=T)
    wall = time.perf_counter() - t0
    est = {a: out.positions.points[f"{a}_hand"] for a in ARMS}
    res = hand_errors(est, truth)
    # learning consumes the hands in the BODY frame (relative to the estimated torso)
    body_err = [
        np.linalg.norm(out.demo.arm(a).position - gt_body.arm(a).position[:T], axis=1) for a in ARMS
    ]
    res["body_errors"] = np.concatenate([e[np.isfinite(e)] for e in body_err])
    mid = 0.5 * (out.positions.points["left_shoulder"] + out.positions.points["right_shoulder"])
    mid_gt = 0.5 * (gt.points["left_shoulder"][:T] + gt.points["right_shoulder"][:T])
    e = np.linalg.norm(mid - mid_gt, axis=1)
    res["torso_errors"] = e[np.isfinite(e)]
    e = np.linalg.norm(out.positions.points["head"] - gt.points["head"][:T], axis=1)
    res["head_errors"] = e[np.isfinite(e)]
    # the torso's yaw: the shoulders' line about the left camera's vertical (the person
    # stands upright in it), estimate against truth
    yaw = [
        np.arctan2(d[:, 2], d[:, 0])
        for d in (
            (p["left_shoulder"][:T] - p["right_shoulder"][:T]) @ rec.rig.left.R.T
            for p in (out.positions.points, gt.points)
        )
    ]
    e = np.abs(np.angle(np.exp(1j * (yaw[0] - yaw[1]))))
    res["yaw_errors"] = e[np.isfinite(e)]
    ang = {"shoulder": [], "elbow": []}
    for arm in ARMS:
        s = out.demo.arm(arm)
        g = gt_body.arm(arm)
        names = list(g.joint_names)
        for c, name in enumerate(s.joint_names):
            d = np.abs(s.joints[:, c] - g.joints[:T, names.index(name)])
            d = d[np.isfinite(d)]
            ang["elbow" if name == "elbow_flexion" else "shoulder"].append(d)
    t1 = time.perf_counter()
    base = hand_errors(naive_baseline(rec, T), truth)
    base_wall = time.perf_counter() - t1
    return {
        "tracker": res,
        "baseline": base,
        "angles": {k: np.concatenate(v) for k, v in ang.items()},
        "timings": out.timings_s,
        "start": out.demo.meta.get("start", "first"),
        "image_size": list(rec.rig.left.size),
        "wall": wall,
        "base_wall": base_wall,
        "frames": T,
        "hard": bool(rec.meta.get("hard", False)),
    }


def _job(
    task: str,
    demo: int,
    seed: int,
    root: str,
    particles: int,
    layers: int,
    frames: int | None,
    options: str = "{}",
    tracker_seed: int = 0,
    synth: str = "{}",
):
    """Synthesize (unless present) and score one recording; runs in a worker process."""
    from bimimic.datasets.synth import SynthOptions, make_demo, write_recording

    folder = Path(root) / task / f"{task}_{demo:02d}"
    if not (folder / "ground_truth.csv").is_file():
        write_recording(make_demo(task, seed, demo, SynthOptions(**json.loads(synth))), folder)
    return folder, score_recording(
        folder, particles, layers, frames, seed=tracker_seed, options=options
    )


def _versions() -> dict[str, str]:
    """The packages whose last bits the figures hang on (the filter is chaotic: a change
    in the 16th digit of a projection moves a particle, and with it every later frame)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in ("numpy", "opencv-python-headless", "scipy", "numba"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "none"
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=120, help="frames tracked per recording (0: all)")
    p.add_argument("--demos", type=int, default=5, help="demonstrations per task")
    p.add_argument(
        "--seed", type=int, default=1000, help="synthesis seed (>= 1000: never tuned on)"
    )
    p.add_argument("--particles", type=int, default=200)
    p.add_argument("--layers", type=int, default=3)
    p.add_argument("--tasks", nargs="+", default=["pick-and-place", "pouring", "unscrewing"])
    p.add_argument("--data", type=Path, default=None, help="keep the recordings in this folder")
    p.add_argument("-j", "--jobs", type=int, default=1, help="parallel worker processes")
    p.add_argument(
        "--options",
        default="{}",
        help='tracker options as JSON, e.g. {"likelihood": {"sigma_d": 0.03}}',
    )
    p.add_argument(
        "--synth",
        default="{}",
        help='the recordings\' SynthOptions as JSON, e.g. {"scale": 0.5} (320x240), '
        '{"proportions_sd": 0.05}, {"shutter": 0.5}, {"lens": "4mm"}, {"fps": 15}; '
        "a --data folder keeps what it was made with",
    )
    p.add_argument(
        "--tracker-seed",
        type=int,
        default=0,
        help="the particle filter's seed (others show how much a figure is chance)",
    )
    args = p.parse_args(argv)
    frames = args.frames or None
    from bimimic.datasets.synth import SynthOptions

    try:
        SynthOptions(**json.loads(args.synth))
    except (ValueError, TypeError) as err:  # bad JSON is a ValueError too
        p.error(f"--synth {args.synth!r}: {err}")

    tmp = None
    root = args.data
    if root is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench-tracking-")
        root = Path(tmp.name)
    jobs = [(t, d) for t in args.tasks for d in range(1, args.demos + 1)]
    common = (
        args.seed,
        str(root),
        args.particles,
        args.layers,
        frames,
        args.options,
        args.tracker_seed,
        args.synth,
    )
    results = []
    if args.jobs > 1:
        import os
        from concurrent.futures import ProcessPoolExecutor

        for var in (
            "OMP_NUM_THREADS",
            "OPENBLAS_NUM_THREADS",
            "MKL_NUM_THREADS",
            "NUMBA_NUM_THREADS",
        ):
            os.environ[var] = "1"  # one core per recording: fps stays a one-core figure
        import multiprocessing as mp

        # spawned: the recordings may have just been rendered here, with OpenCV's
        # thread pool running, and a forked child that resizes it hangs
        with ProcessPoolExecutor(args.jobs, mp.get_context("spawn")) as pool:
            futs = [pool.submit(_job, t, d, *common) for t, d in jobs]
            outs = [f.result() for f in futs]
    else:
        outs = [_job(t, d, *common) for t, d in jobs]
    for f, r in outs:
        e, b = r["tracker"]["errors"], r["baseline"]["errors"]
        print(
            f"{f.name:18s} hard={int(r['hard'])} tracker {1000 * e.mean():6.1f} mm "
            f"(cover {r['tracker']['coverage']:.2f}, swaps {r['tracker']['swaps']}, "
            f"body {1000 * r['tracker']['body_errors'].mean():6.1f} mm, "
            f"torso {1000 * r['tracker']['torso_errors'].mean():5.1f} mm, "
            f"yaw {np.degrees(r['tracker']['yaw_errors'].mean()):4.1f} deg, "
            f"MAE {np.degrees(r['angles']['shoulder'].mean()):4.1f}/"
            f"{np.degrees(r['angles']['elbow'].mean()):4.1f} deg)  "
            f"baseline {1000 * b.mean() if len(b) else float('nan'):6.1f} mm "
            f"(cover {r['baseline']['coverage']:.2f}, swaps {r['baseline']['swaps']})  "
            f"{r['frames'] / r['wall']:.1f} fps"
            + ("" if r["start"] == "first" else f"  (start: {r['start']})"),
            flush=True,
        )
        results.append(r)
    by_task = {}
    for (f, _), r in zip(outs, results, strict=True):
        by_task.setdefault(f.parent.name, []).append(r)
    per_task = {}
    for task, rs in by_task.items():
        t_e = np.concatenate([r["tracker"]["errors"] for r in rs]) * 1000
        b_e = np.concatenate([r["baseline"]["errors"] for r in rs]) * 1000
        per_task[task] = {
            "tracker_hand_mean_mm": round(float(t_e.mean()), 2),
            "baseline_hand_mean_mm": round(float(b_e.mean()), 2) if len(b_e) else None,
            "tracker_swaps": int(sum(r["tracker"]["swaps"] for r in rs)),
        }
        print(
            f"task {task:15s} tracker {t_e.mean():6.1f} mm, baseline "
            f"{b_e.mean() if len(b_e) else float('nan'):6.1f} mm, tracker swaps "
            f"{per_task[task]['tracker_swaps']}"
        )
    te = np.concatenate([r["tracker"]["errors"] for r in results]) * 1000
    be = np.concatenate([r["baseline"]["errors"] for r in results]) * 1000
    tb = np.concatenate([r["tracker"]["body_errors"] for r in results]) * 1000
    tt = np.concatenate([r["tracker"]["torso_errors"] for r in results]) * 1000
    th = np.concatenate([r["tracker"]["head_errors"] for r in results]) * 1000
    ty = np.degrees(np.concatenate([r["tracker"]["yaw_errors"] for r in results]))
    sh = np.degrees(np.concatenate([r["angles"]["shoulder"] for r in results]))
    el = np.degrees(np.concatenate([r["angles"]["elbow"] for r in results]))
    n_frames = sum(r["frames"] for r in results)
    wall = sum(r["wall"] for r in results)
    stages = {
        k: 1000 * sum(r["timings"][k] for r in results) / n_frames for k in results[0]["timings"]
    }
    summary = {
        "benchmark": "tracking",
        "recordings": len(results),
        "starts_checked": sum(r["start"] != "first" for r in results),
        "starts_second": sum(r["start"].startswith("second") for r in results),
        "frames": n_frames,
        "particles": args.particles,
        "layers": args.layers,
        "seed": args.seed,
        "synth": json.loads(args.synth),
        "tracker_hand_mean_mm": round(float(te.mean()), 2),
        "tracker_hand_p95_mm": round(float(np.percentile(te, 95)), 2),
        "tracker_body_hand_mean_mm": round(float(tb.mean()), 2),
        "tracker_body_hand_p95_mm": round(float(np.percentile(tb, 95)), 2),
        "tracker_torso_mean_mm": round(float(tt.mean()), 2),
        "tracker_head_mean_mm": round(float(th.mean()), 2),
        "tracker_torso_yaw_mean_deg": round(float(ty.mean()), 2),
        "tracker_coverage": round(float(np.mean([r["tracker"]["coverage"] for r in results])), 3),
        "tracker_swaps": int(sum(r["tracker"]["swaps"] for r in results)),
        "tracker_swaps_hands_apart": int(sum(r["tracker"]["swaps_apart"] for r in results)),
        "shoulder_mae_deg": round(float(sh.mean()), 2),
        "elbow_mae_deg": round(float(el.mean()), 2),
        "baseline_hand_mean_mm": round(float(be.mean()), 2) if len(be) else None,
        "baseline_hand_p95_mm": round(float(np.percentile(be, 95)), 2) if len(be) else None,
        "baseline_coverage": round(float(np.mean([r["baseline"]["coverage"] for r in results])), 3),
        "baseline_swaps": int(sum(r["baseline"]["swaps"] for r in results)),
        "baseline_swaps_hands_apart": int(sum(r["baseline"]["swaps_apart"] for r in results)),
        "hand_error_ratio_baseline_over_tracker": round(float(be.mean() / te.mean()), 2)
        if len(be)
        else None,
        "fps": round(n_frames / wall, 2),
        "image_sizes": sorted({tuple(r["image_size"]) for r in results}),
        "baseline_fps": round(n_frames / sum(r["base_wall"] for r in results), 2),
        "ms_per_frame_by_stage": {k: round(v, 2) for k, v in stages.items()},
        "per_task": per_task,
        "versions": _versions(),
    }
    print(
        f"\ntracker : hand {summary['tracker_hand_mean_mm']} mm mean, {summary['tracker_hand_p95_mm']} mm p95, "
        f"shoulder MAE {summary['shoulder_mae_deg']} deg, elbow MAE {summary['elbow_mae_deg']} deg, "
        f"swaps {summary['tracker_swaps']} ({summary['tracker_swaps_hands_apart']} with the hands >= 15 cm apart), {summary['fps']} fps at {' / '.join(f'{w}x{h}' for w, h in summary['image_sizes'])} ({args.particles} particles x {args.layers} layers)"
    )
    print(
        f"tracker (body frame, what learning uses): hand {summary['tracker_body_hand_mean_mm']} mm mean, "
        f"{summary['tracker_body_hand_p95_mm']} mm p95; torso (shoulder midpoint) "
        f"{summary['tracker_torso_mean_mm']} mm, head {summary['tracker_head_mean_mm']} mm mean, "
        f"torso yaw {summary['tracker_torso_yaw_mean_deg']} deg mean"
    )
    print(
        f"starts: {summary['starts_checked']} checked against a second start, "
        f"{summary['starts_second']} tracked from it (tracking/start_check.py)"
    )
    print(
        f"baseline: hand {summary['baseline_hand_mean_mm']} mm mean, {summary['baseline_hand_p95_mm']} mm p95, "
        f"coverage {summary['baseline_coverage']}, swaps {summary['baseline_swaps']} ({summary['baseline_swaps_hands_apart']} apart)"
    )
    print("ms per frame by stage:", summary["ms_per_frame_by_stage"])
    print("packages:", ", ".join(f"{k} {v}" for k, v in summary["versions"].items()))
    if tmp is not None:
        tmp.cleanup()
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
