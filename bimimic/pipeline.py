"""The stages of ``bimimic run`` over a project folder, with skip-if-unchanged and resume.

Stages, in order (Fig. 3 of the paper, plus the looking-at-it outputs)::

    calibrate -> track (per recording, in parallel) -> learn -> coordination
              -> reproduce -> figures -> rerun -> summary

Each stage hashes its inputs (file contents + options) and records the hash
and its outputs in ``OUT/manifest.json`` (:mod:`bimimic.manifest`) as soon as
it finishes, so a second run skips what is unchanged and a killed run resumes
without redoing finished recordings.  A stage whose code is not available, or
whose inputs are missing because an earlier stage failed, is reported as
skipped with the reason; nothing is ever faked.
"""

from __future__ import annotations

import json
import os
import time
import traceback
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bimimic.atomic import write_text_atomic
from bimimic.errors import InputError
from bimimic.manifest import FileHasher, Manifest
from bimimic.project import Project

#: bump when a stage's output format changes, so old outputs are redone
STAGE_VERSION = {
    "calibrate": 1,
    "track": 1,
    "learn": 1,
    "coordination": 1,
    "reproduce": 1,
    "figures": 2,
    "rerun": 1,
}

DEMO_DIR = "demonstrations"
RRD_DIR = "rerun"
TRAJ_DIR = "trajectories"
FIG_DIR = "figures"


class StageUnavailable(RuntimeError):
    """A stage cannot run (its module is not there, or an input is missing)."""


@dataclass
class StageResult:
    """What one stage did: ran / skipped (fresh) / unavailable / failed, and how long."""

    name: str
    status: str  # "ran" | "fresh" | "unavailable" | "failed"
    seconds: float = 0.0
    outputs: list[str] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
    message: str = ""


@dataclass
class RunOptions:
    """Command-line options of ``bimimic run``."""

    out: Path
    force: bool = False
    jobs: int | None = None
    particles: int | None = None
    seed: int = 0
    #: log every n-th image pair into the .rrd (1 = all)
    rrd_image_every: int = 1
    progress: bool = True
    log: Callable[[str], None] = print
    #: replaces :func:`track_one` (same signature; a module-level function when jobs > 1)
    tracker: Callable[..., dict[str, Any]] | None = None
    #: stop after this stage (None: run them all)
    until: str | None = None


@dataclass
class RunState:
    """What the stages hand each other within one run."""

    project: Project
    options: RunOptions
    manifest: Manifest
    hasher: FileHasher = field(default_factory=FileHasher)
    calibration: Path | None = None
    demos: dict[str, Path] = field(default_factory=dict)  # recording name -> .npz
    rrds: dict[str, Path] = field(default_factory=dict)  # recording name -> per-recording .rrd
    model: Path | None = None
    trajectories: dict[float, Path] = field(default_factory=dict)  # omega -> .npz
    results: list[StageResult] = field(default_factory=list)

    @property
    def out(self) -> Path:
        return self.options.out


def _import(module: str, *names: str) -> tuple[Any, ...]:
    """Import names from a stage module, or raise StageUnavailable naming what is missing."""
    import importlib

    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as err:
        raise StageUnavailable(f"{module} is not available ({err})") from err
    missing = [n for n in names if not hasattr(mod, n)]
    if missing:
        raise StageUnavailable(f"{module} lacks {', '.join(missing)}")
    return tuple(getattr(mod, n) for n in names)


def _rel(state: RunState, path: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(state.out.resolve()))
    except ValueError:
        return str(path)


# --------------------------------------------------------------------------- calibrate


def stage_calibrate(state: RunState) -> StageResult:
    """Stereo calibration from the ``[rig]`` chessboard pairs, or the given file."""
    project = state.project
    if not project.rig.chessboard:
        state.calibration = project.calibration_file()
        msg = (
            f"using {state.calibration}"
            if state.calibration
            else "each recording's own calibration"
        )
        return StageResult("calibrate", "fresh", message=msg)
    left, right = project.chessboard_images()
    out = state.out / "calibration.yml"
    digest = state.hasher.inputs(
        files=[*left, *right],
        board=project.rig.board,
        square=project.rig.square,
        v=STAGE_VERSION["calibrate"],
    )
    if not state.options.force and state.manifest.fresh("calibrate", digest):
        state.calibration = out
        return StageResult("calibrate", "fresh", outputs=[_rel(state, out)])
    calibrate_stereo, parse_board = _import(
        "bimimic.calibration.chessboard", "calibrate_stereo", "parse_board"
    )
    (write_opencv_yaml,) = _import("bimimic.calibration.formats", "write_opencv_yaml")
    try:
        board = parse_board(str(project.rig.board))
    except ValueError as err:
        raise InputError(f"[rig] board: {err}", project.config_path) from err
    result = calibrate_stereo(left, right, board, float(project.rig.square))
    write_opencv_yaml(result.rig, out, rms=result.rms)
    info = {
        "pairs_used": len(result.used),
        "pairs": len(result.pairs),
        "rms_px": float(result.rms),
        "baseline_mm": float(result.rig.baseline_m * 1000.0),
    }
    state.calibration = out
    state.manifest.record("calibrate", digest, [out], info)
    msg = f"RMS {info['rms_px']:.3f} px, baseline {info['baseline_mm']:.1f} mm"
    return StageResult("calibrate", "ran", outputs=[_rel(state, out)], info=info, message=msg)


def open_with_calibration(folder: str | Path, calibration: str | Path | None):
    """Open a recording folder; a project calibration replaces (or stands in for) its own."""
    (open_recording,) = _import("bimimic.capture.recording", "open_recording")
    if calibration is None:
        return open_recording(folder)
    import dataclasses

    from bimimic.capture import recording as capture

    folder = Path(folder)
    own = [n for n in capture.CALIBRATION_NAMES if (folder / n).is_file()]
    if own:
        (read_calibration,) = _import("bimimic.calibration.formats", "read_calibration")
        return dataclasses.replace(open_recording(folder), rig=read_calibration(calibration))

    def find(stem: str) -> Path | None:
        if (folder / stem).is_dir():
            return folder / stem
        return next(
            (
                folder / f"{stem}{x}"
                for x in capture.VIDEO_SUFFIXES
                if (folder / f"{stem}{x}").is_file()
            ),
            None,
        )

    meta = {}
    if (folder / "recording.toml").is_file():
        meta = capture.read_recording_toml(folder / "recording.toml")
    fps = float(meta.pop("fps", capture.DEFAULT_FPS))
    ts = next((folder / n for n in capture.TIMESTAMP_NAMES if (folder / n).is_file()), None)
    left, right = find("left"), find("right")
    if left is None and right is None:
        left = find("stereo")
    if left is None:
        raise InputError(
            "no frames: expected left + right (videos or folders) or stereo.avi", folder
        )
    return capture.open_recording_paths(left, right, calibration, fps=fps, timestamps=ts, meta=meta)


# --------------------------------------------------------------------------- track


def tracking_options(table: dict[str, Any], particles: int | None, path: Path | None = None):
    """``[tracking]`` -> the tracker's TrackerOptions, with ``--particles`` applied."""
    (TrackerOptions,) = _import("bimimic.tracking.options", "TrackerOptions")
    import dataclasses

    try:
        opts = TrackerOptions.from_dict(table)
    except (TypeError, ValueError) as err:
        raise InputError(f"[tracking]: {err}", path) from err
    if particles is not None:
        opts = dataclasses.replace(
            opts, filter=dataclasses.replace(opts.filter, particles=int(particles))
        )
    return opts


def track_one(
    folder: str,
    out_npz: str,
    out_rrd: str | None,
    table: dict[str, Any],
    particles: int | None,
    seed: int,
    calibration: str | None,
    image_every: int = 1,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Track one recording folder (worker process): write its .npz and its .rrd."""
    t0 = time.perf_counter()
    (track_recording,) = _import("bimimic.tracking.tracker", "track_recording")
    from bimimic.demonstration import save_npz

    recording = open_with_calibration(folder, calibration)
    options = tracking_options(table, particles)
    out = track_recording(
        recording, options=options, seed=seed, collect_debug=out_rrd is not None, progress=progress
    )
    demo, debug = out.demo, out.debug
    save_npz(demo, out_npz)
    if out_rrd is not None:
        from bimimic.atomic import atomic_path
        from bimimic.viz.rerun_tracking import log_tracking, open_rrd

        with atomic_path(out_rrd, suffix=".rrd") as tmp:
            rec = open_rrd(tmp, recording_id=Path(folder).name)
            log_tracking(
                rec,
                recording,
                demo,
                debug,
                entity=f"tracking/{Path(folder).name}",
                image_every=image_every,
            )
            rec.flush()
            del rec
    return {
        "frames": int(demo.n_frames),
        "frames_tracked": int(out.frames_tracked),
        "ended_early": out.ended_early,
        "seconds": time.perf_counter() - t0,
        "tracker_seconds": {k: round(float(v), 3) for k, v in out.timings_s.items()},
        **confidence_summary(demo),
    }


def confidence_summary(demo: Any) -> dict[str, float]:
    """Mean per-frame tracking confidence and the share of valid hand samples."""
    out: dict[str, float] = {}
    for key, value in getattr(demo, "confidence", {}).items():
        value = np.asarray(value, dtype=np.float64)
        if value.ndim == 1 and value.size and np.isfinite(value).any():
            out[f"confidence_{key}_mean"] = float(np.nanmean(value))
    for arm in ("left", "right"):
        valid = demo.arm(arm).valid
        out[f"{arm}_valid_share"] = float(np.mean(valid)) if len(valid) else 0.0
    return out


def import_demonstration(src: Path, out_npz: Path, task: str = "") -> dict[str, Any]:
    """A demonstration file given as a recording (.npz, hand-pose CSV): checked and copied."""
    from bimimic.demonstration import load_npz, save_npz

    t0 = time.perf_counter()
    if src.suffix.lower() == ".npz":
        demo = load_npz(src)
    else:
        from bimimic import motion_csv

        loader = getattr(motion_csv, "load_demonstration", None) or motion_csv.read_hand_pose_csv
        demo = loader(src)
    if task and not demo.task:
        demo.task = task
    save_npz(demo, out_npz)
    return {
        "frames": int(demo.n_frames),
        "seconds": time.perf_counter() - t0,
        "imported": True,
        **confidence_summary(demo),
    }


def stage_track(state: RunState) -> StageResult:
    """Track every recording (Sec. 4) into ``demonstrations/<name>.npz``, in parallel."""
    t0 = time.perf_counter()
    sources = state.project.recording_folders()
    table = state.project.stages["tracking"]
    folders = [f for f in sources if f.is_dir()]
    if folders:
        tracking_options(table, state.options.particles, state.project.config_path)
        if state.options.tracker is None:
            _import("bimimic.tracking.tracker", "track_recording")
            _import("bimimic.capture.recording", "open_recording")
    todo: list[tuple[str, Path, Path, str]] = []
    infos: dict[str, dict[str, Any]] = {}
    for i, src in enumerate(sources):
        name = src.name if src.is_dir() else src.stem
        npz = state.out / DEMO_DIR / f"{name}.npz"
        key = f"track/{name}"
        state.demos[name] = npz
        if src.is_file():
            digest = state.hasher.inputs(
                files=[src], task=state.project.task, v=STAGE_VERSION["track"]
            )
            if state.options.force or not state.manifest.fresh(key, digest):
                info = import_demonstration(src, npz, state.project.task)
                state.manifest.record(key, digest, [npz], info)
                infos[name] = {**info, "status": "imported"}
            else:
                infos[name] = {**state.manifest.info(key), "status": "fresh"}
            continue
        state.rrds[name] = state.out / RRD_DIR / f"{name}.rrd"
        digest = state.hasher.inputs(
            folders=[src],
            files=[state.calibration] if state.calibration else [],
            tracking=table,
            particles=state.options.particles,
            seed=state.options.seed + i,
            image_every=state.options.rrd_image_every,
            v=STAGE_VERSION["track"],
        )
        if not state.options.force and state.manifest.fresh(key, digest):
            infos[name] = {**state.manifest.info(key), "status": "fresh"}
        else:
            todo.append((key, src, npz, digest))
    if todo:
        _run_tracking_jobs(state, todo, sources, infos)
    ran = any(info.get("status") != "fresh" for info in infos.values())
    return StageResult(
        "track",
        "ran" if ran else "fresh",
        seconds=time.perf_counter() - t0,
        outputs=[_rel(state, p) for p in state.demos.values()],
        info={"recordings": infos},
    )


def _run_tracking_jobs(
    state: RunState,
    todo: list[tuple[str, Path, Path, str]],
    folders: list[Path],
    infos: dict[str, dict[str, Any]],
) -> None:
    from tqdm import tqdm

    table = state.project.stages["tracking"]
    calib = str(state.calibration) if state.calibration else None
    jobs = max(1, min(state.options.jobs or default_jobs(len(todo)), len(todo)))
    index = {f.name: i for i, f in enumerate(folders)}
    track = state.options.tracker or track_one

    def args(folder: Path, npz: Path) -> tuple:
        rrd = state.rrds[folder.name]
        return (
            str(folder),
            str(npz),
            str(rrd),
            table,
            state.options.particles,
            state.options.seed + index[folder.name],
            calib,
            state.options.rrd_image_every,
        )

    bar = tqdm(
        total=len(todo), desc="track", unit="rec", disable=not state.options.progress, leave=False
    )
    errors: list[str] = []

    def done(key: str, folder: Path, npz: Path, digest: str, info: dict[str, Any]) -> None:
        # One manifest entry per finished recording: a killed run resumes here.
        state.manifest.record(key, digest, [npz, state.rrds[folder.name]], info)
        infos[folder.name] = {**info, "status": "ran"}
        bar.update(1)

    if jobs == 1:
        for key, folder, npz, digest in todo:
            kwargs = {}
            if state.options.tracker is None and state.options.progress:
                frames = tqdm(desc=folder.name, unit="frame", leave=False)
                kwargs["progress"] = frames.update
            try:
                info = track(*args(folder, npz), **kwargs)
            finally:
                if kwargs:
                    frames.close()
            done(key, folder, npz, digest, info)
    else:
        import multiprocessing as mp

        # spawn, not fork: the parent may hold threads (numba, rerun) that fork would copy.
        with ProcessPoolExecutor(jobs, mp_context=mp.get_context("spawn")) as pool:
            futures = {
                pool.submit(track, *args(folder, npz)): (key, folder, npz, digest)
                for key, folder, npz, digest in todo
            }
            for fut in as_completed(futures):
                key, folder, npz, digest = futures[fut]
                try:
                    done(key, folder, npz, digest, fut.result())
                except InputError:
                    raise
                except Exception as err:  # keep the others going; report at the end
                    errors.append(f"{folder}: {type(err).__name__}: {err}")
                    traceback.print_exc()
    bar.close()
    if errors:
        raise RuntimeError("tracking failed for " + "; ".join(errors))


# --------------------------------------------------------------------------- learn


#: the [coordination] keys; every other LearningOptions field but the key-point and
#: stream ones is an [hmm] key (hmm_keys), so new HMM options need no change here
COORDINATION_KEYS = ("q", "delta_s", "coordination_streams")


def hmm_keys() -> tuple[str, ...]:
    """The [hmm] keys: LearningOptions' fields that are not key-point, stream or coordination ones."""
    import dataclasses

    from bimimic.learning.options import LearningOptions

    other = {"thresholds", "streams", "observe", *COORDINATION_KEYS}
    return tuple(f.name for f in dataclasses.fields(LearningOptions) if f.name not in other)


def learning_config(project: Project) -> dict[str, Any]:
    """``[key_points]`` + ``[hmm]`` + ``[coordination]`` (+ ``[learning]``) as LearningOptions' config."""
    merged: dict[str, Any] = dict(project.stages.get("learning", {}))
    for name, keys in (("hmm", hmm_keys()), ("coordination", COORDINATION_KEYS)):
        table = dict(project.stages.get(name, {}))
        if name == "coordination" and "delta" in table:
            table["delta_s"] = table.pop("delta")
        unknown = sorted(set(table) - set(keys))
        if unknown:
            raise InputError(
                f"[{name}] has unknown keys {unknown}; known keys are {sorted(keys)}",
                project.config_path,
            )
        twice = sorted(set(table) & set(merged))
        if twice:
            raise InputError(
                f"{twice} given both in [{name}] and in [learning]", project.config_path
            )
        merged.update(table)
    return {"key_points": project.stages.get("key_points", {}), "learning": merged}


def learning_options(project: Project):
    """The learning core's LearningOptions from the project (errors name config.toml)."""
    (LearningOptions,) = _import("bimimic.learning.options", "LearningOptions")
    try:
        return LearningOptions.from_config(learning_config(project), project.config_path)
    except (TypeError, ValueError) as err:
        raise InputError(f"learning options: {err}", project.config_path) from err


def stage_learn(state: RunState) -> StageResult:
    """Key points, HMMs, common key points, temporal relations (Sec. 2.1-2.5) -> model.npz."""
    if not state.demos:
        raise StageUnavailable("no demonstrations (tracking did not run)")
    missing = [str(p) for p in state.demos.values() if not p.exists()]
    if missing:
        raise StageUnavailable(f"demonstrations missing: {missing}")
    (LearnedMovement,) = _import("bimimic.learning.movement", "LearnedMovement")
    options = learning_options(state.project)
    out = state.out / "model.npz"
    digest = state.hasher.inputs(
        files=sorted(state.demos.values()),
        task=state.project.task,
        options=learning_config(state.project),
        v=STAGE_VERSION["learn"],
    )
    if not state.options.force and state.manifest.fresh("learn", digest):
        state.model = out
        return StageResult(
            "learn", "fresh", outputs=[_rel(state, out)], info=state.manifest.info("learn")
        )
    from bimimic.demonstration import load_npz

    demos = [load_npz(state.demos[name]) for name in sorted(state.demos)]
    for d in demos:
        if state.project.task and not d.task:
            d.task = state.project.task
    movement = LearnedMovement.fit(demos, options)
    movement.save(out)
    state.model = out
    info = movement_summary(movement)
    state.manifest.record("learn", digest, [out], info)
    return StageResult("learn", "ran", outputs=[_rel(state, out)], info=info)


def movement_summary(movement: Any) -> dict[str, Any]:
    """Key-point and common-key-point counts per (arm, stream), relation count."""
    kp = {
        f"{arm}/{stream}": [int(len(k)) for k in ks]
        for (arm, stream), ks in sorted(movement.key_points.items())
    }
    ckp = {f"{arm}/{stream}": len(c) for (arm, stream), c in sorted(movement.common.items())}
    return {
        "demonstrations": int(len(movement.durations)),
        "key_points": kp,
        "common_key_points": ckp,
        "relations": len(movement.relations),
        # no more key points than HMM states: nothing made them share one (docs/LEARNING.md)
        "unshared_streams": sorted(
            f"{arm}/{stream}" for arm, stream in movement.unshared_streams()
        ),
    }


# --------------------------------------------------------------------------- coordination


def stage_coordination(state: RunState) -> StageResult:
    """Table 1: the temporal relations as coordination.md and coordination.csv (Sec. 2.5)."""
    if state.model is None or not state.model.exists():
        raise StageUnavailable("no learned model")
    md_out, csv_out = state.out / "coordination.md", state.out / "coordination.csv"
    digest = state.hasher.inputs(files=[state.model], v=STAGE_VERSION["coordination"])
    if not state.options.force and state.manifest.fresh("coordination", digest):
        return StageResult(
            "coordination", "fresh", outputs=[_rel(state, md_out), _rel(state, csv_out)]
        )
    (LearnedMovement,) = _import("bimimic.learning.movement", "LearnedMovement")
    write_csv, to_markdown = _import(
        "bimimic.learning.temporal_coordination", "write_relations_csv", "relations_markdown"
    )
    from bimimic.viz.figures import table1_markdown

    movement = LearnedMovement.load(state.model)
    write_csv(csv_out, movement.relations)
    every = getattr(movement, "all_relations", None) or movement.relations
    text = (
        f"# Temporal coordination: {movement.task or 'task'} (Table 1)\n\n"
        + table1_markdown(movement)
        + "\n## Every coordinated pair (before reduction)\n\n"
        + to_markdown(movement.common, every)
    )
    write_text_atomic(md_out, text)
    state.manifest.record("coordination", digest, [md_out, csv_out])
    return StageResult("coordination", "ran", outputs=[_rel(state, md_out), _rel(state, csv_out)])


# --------------------------------------------------------------------------- reproduce


def stage_reproduce(state: RunState) -> StageResult:
    """The generalized movement for the configured omega and for Fig. 7's omegas (Sec. 2.4)."""
    if state.model is None or not state.model.exists():
        raise StageUnavailable("no learned model")
    opts = state.project.reproduction
    omegas = sorted({float(opts.omega), *(float(w) for w in opts.compare_omegas)})
    main_npz, main_csv = state.out / "trajectory.npz", state.out / "trajectory.csv"
    per_omega = {w: state.out / TRAJ_DIR / f"omega_{w:g}.npz" for w in omegas}
    outputs = [main_npz, main_csv, *per_omega.values()]
    digest = state.hasher.inputs(
        files=[state.model],
        omega=opts.omega,
        omegas=omegas,
        interp=opts.interp,
        rate_hz=opts.rate_hz,
        v=STAGE_VERSION["reproduce"],
    )
    done = {**per_omega, float(opts.omega): main_npz}
    if not state.options.force and state.manifest.fresh("reproduce", digest):
        state.trajectories = done
        return StageResult(
            "reproduce",
            "fresh",
            outputs=[_rel(state, p) for p in outputs],
            info=state.manifest.info("reproduce"),
        )
    (LearnedMovement,) = _import("bimimic.learning.movement", "LearnedMovement")
    (reproduce,) = _import("bimimic.learning.reproduction", "reproduce")
    from bimimic.learning.trajectory import save_trajectory

    movement = LearnedMovement.load(state.model)
    info: dict[str, Any] = {}
    import warnings

    for w in omegas:
        with warnings.catch_warnings():
            # Reproduction's warnings also land in traj.meta["notes"], which the summary lists.
            warnings.simplefilter("ignore")
            traj = reproduce(
                movement, omega=w, interp=opts.interp, rate_hz=opts.rate_hz, shape=opts.shape
            )
        save_trajectory(traj, per_omega[w])
        if w == float(opts.omega):
            save_trajectory(traj, main_npz)
            save_trajectory(traj, main_csv)
            info = trajectory_summary(traj)
    state.trajectories = done
    state.manifest.record("reproduce", digest, outputs, info)
    return StageResult("reproduce", "ran", outputs=[_rel(state, p) for p in outputs], info=info)


def trajectory_summary(traj: Any) -> dict[str, Any]:
    """Duration, samples, omega and the waits reproduction inserted."""
    meta = dict(traj.meta)
    out: dict[str, Any] = {
        "duration_s": float(traj.duration),
        "samples": int(len(traj.time)),
        "omega": meta.get("omega"),
        "interp": meta.get("interp"),
    }
    for key in ("waits", "advances", "notes", "ik"):
        if key in meta:
            out[key] = meta[key]
    return _jsonable(out)


# --------------------------------------------------------------------------- figures


def stage_figures(state: RunState) -> StageResult:
    """Figs. 6-10 as PNGs and Table 1 as Markdown under ``figures/``."""
    if state.model is None or not state.model.exists():
        raise StageUnavailable("no learned model")
    if not state.trajectories or not all(p.exists() for p in state.trajectories.values()):
        raise StageUnavailable("no reproduced trajectories")
    from bimimic.viz import figures

    fig_dir = state.out / FIG_DIR
    digest = state.hasher.inputs(
        files=[state.model, *sorted(state.demos.values()), *state.trajectories.values()],
        v=STAGE_VERSION["figures"],
    )
    if not state.options.force and state.manifest.fresh("figures", digest):
        entry = state.manifest.entries["figures"]
        return StageResult("figures", "fresh", outputs=entry["outputs"])
    written = figures.write_all_figures(
        model_path=state.model,
        demo_paths=[state.demos[n] for n in sorted(state.demos)],
        trajectory_paths=state.trajectories,
        out_dir=fig_dir,
        main_omega=float(state.project.reproduction.omega),
    )
    state.manifest.record("figures", digest, list(written.values()))
    return StageResult("figures", "ran", outputs=[_rel(state, p) for p in written.values()])


# --------------------------------------------------------------------------- rerun


def stage_rerun(state: RunState) -> StageResult:
    """One ``bimimic.rrd``: every recording's tracking plus the learning and reproduction."""
    from bimimic.viz.rerun_learning import write_learning_rrd
    from bimimic.viz.rerun_tracking import merge_rrds

    out = state.out / "bimimic.rrd"
    parts = [p for n, p in sorted(state.rrds.items()) if p.exists()]
    have_learning = state.model is not None and state.model.exists()
    if not parts and not have_learning:
        raise StageUnavailable("nothing to log (no tracking, no model)")
    learning_rrd = state.out / RRD_DIR / "learning.rrd"
    inputs = list(parts)
    if have_learning:
        inputs += [state.model, *sorted(state.demos.values()), *state.trajectories.values()]
    digest = state.hasher.inputs(files=inputs, v=STAGE_VERSION["rerun"])
    if not state.options.force and state.manifest.fresh("rerun", digest):
        return StageResult("rerun", "fresh", outputs=[_rel(state, out)])
    if have_learning:
        write_learning_rrd(
            learning_rrd,
            model_path=state.model,
            demo_paths={n: state.demos[n] for n in sorted(state.demos)},
            trajectory_paths={w: p for w, p in state.trajectories.items() if p.exists()},
        )
        parts.append(learning_rrd)
    merge_rrds(parts, out, recording_id=f"bimimic-{state.project.root.name}")
    state.manifest.record("rerun", digest, [out])
    return StageResult("rerun", "ran", outputs=[_rel(state, out)])


# --------------------------------------------------------------------------- run + summary

STAGES: tuple[tuple[str, Callable[[RunState], StageResult]], ...] = (
    ("calibrate", stage_calibrate),
    ("track", stage_track),
    ("learn", stage_learn),
    ("coordination", stage_coordination),
    ("reproduce", stage_reproduce),
    ("figures", stage_figures),
    ("rerun", stage_rerun),
)


#: the stages whose outputs each stage reads; it is skipped when one of them did not complete
NEEDS: dict[str, tuple[str, ...]] = {
    "track": ("calibrate",),
    "learn": ("calibrate", "track"),
    "coordination": ("learn",),
    "reproduce": ("learn",),
    "figures": ("learn", "reproduce"),
    "rerun": ("calibrate",),  # logs whatever tracking and learning completed
}


def run_pipeline(project: Project, options: RunOptions) -> list[StageResult]:
    """Run every stage in order; bad input raises InputError, other failures are reported."""
    if options.until is not None and options.until not in dict(STAGES):
        raise ValueError(f"until must be one of {[n for n, _ in STAGES]}, got {options.until!r}")
    options.out.mkdir(parents=True, exist_ok=True)
    state = RunState(project=project, options=options, manifest=Manifest(options.out))
    t_run = time.perf_counter()
    broken: list[str] = []
    for name, fn in STAGES:
        t0 = time.perf_counter()
        blocked = [b for b in broken if b in NEEDS.get(name, ())]
        try:
            if blocked:
                raise StageUnavailable(f"{', '.join(blocked)} did not complete")
            result = fn(state)
        except InputError:
            raise
        except StageUnavailable as err:
            result = StageResult(name, "unavailable", message=str(err))
        except Exception as err:
            traceback.print_exc()
            result = StageResult(name, "failed", message=f"{type(err).__name__}: {err}")
        result.seconds = time.perf_counter() - t0
        if result.status in ("failed", "unavailable"):
            broken.append(name)
        entry = state.manifest.entries.get(name)
        if entry is not None and result.status == "ran":
            entry["seconds"] = result.seconds  # so that a later summary can say what it cost
            state.manifest.save()
        elif entry is not None and result.status == "fresh" and "seconds" in entry:
            result.message = result.message or f"done before in {entry['seconds']:.1f} s"
        state.results.append(result)
        options.log(_stage_line(result))
        if name == options.until:
            break
    total = time.perf_counter() - t_run
    write_summary(state, total)
    return state.results


def _stage_line(r: StageResult) -> str:
    word = {"ran": "done", "fresh": "up to date", "unavailable": "skipped", "failed": "FAILED"}
    msg = f" ({r.message})" if r.message else ""
    return f"[{r.name:>12}] {word.get(r.status, r.status):<10} {r.seconds:7.2f} s{msg}"


def _jsonable(obj: Any) -> Any:
    return json.loads(
        json.dumps(obj, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
    )


def write_summary(state: RunState, total_s: float) -> tuple[Path, Path]:
    """``summary.md`` + ``summary.json``: where each output is and the key figures."""
    results = {r.name: r for r in state.results}
    data: dict[str, Any] = {
        "project": str(state.project.root),
        "config": str(state.project.config_path),
        "out": str(state.out),
        "task": state.project.task,
        "total_seconds": total_s,
        "stages": {
            r.name: {
                "status": r.status,
                "seconds": r.seconds,
                "outputs": r.outputs,
                "message": r.message,
                "info": r.info,
            }
            for r in state.results
        },
    }
    data = _jsonable(data)
    lines = [
        f"# bimimic run: {state.project.task or state.project.root.name}",
        "",
        f"Project `{state.project.root}`, outputs in `{state.out}`, total {total_s:.1f} s."
        + (
            f"  Open the recording with `rerun {state.out / 'bimimic.rrd'}`."
            if results.get("rerun") and results["rerun"].status in ("ran", "fresh")
            else ""
        ),
        "",
        "## Stages",
        "",
        "| stage | status | time (s) | outputs | note |",
        "|---|---|---:|---|---|",
    ]
    for r in state.results:
        outs = ", ".join(f"`{o}`" for o in r.outputs[:4]) + (" ..." if len(r.outputs) > 4 else "")
        lines.append(f"| {r.name} | {r.status} | {r.seconds:.2f} | {outs} | {r.message} |")
    track = results.get("track")
    if track and track.info.get("recordings"):
        lines += [
            "",
            "## Tracking",
            "",
            "| recording | frames | status | time (s) | confidence (means) | valid L / R |",
            "|---|---:|---|---:|---|---|",
        ]
        for name, info in sorted(track.info["recordings"].items()):
            conf = ", ".join(
                f"{k[len('confidence_') : -len('_mean')]} {v:.3g}"
                for k, v in info.items()
                if k.startswith("confidence_")
            )
            lines.append(
                f"| {name} | {info.get('frames', '')} | {info.get('status', '')} | "
                f"{info.get('seconds', float('nan')):.1f} | {conf} | "
                f"{info.get('left_valid_share', float('nan')):.0%} / "
                f"{info.get('right_valid_share', float('nan')):.0%} |"
            )
    learn = results.get("learn")
    if learn and learn.info.get("key_points"):
        lines += [
            "",
            "## Key points and common key points",
            "",
            "| arm / stream | key points per demonstration | common key points |",
        ]
        lines.append("|---|---|---:|")
        for key, counts in learn.info["key_points"].items():
            lines.append(
                f"| {key} | {', '.join(map(str, counts))} | "
                f"{learn.info['common_key_points'].get(key, 0)} |"
            )
        lines.append("")
        unshared = learn.info.get("unshared_streams", [])
        if unshared:
            lines.append(
                f"Note: {', '.join(unshared)} had no more key points in all than HMM states, so "
                "nothing made the demonstrations share a state and their common key points may "
                "be chance: record more demonstrations (docs/LEARNING.md)."
            )
            lines.append("")
        lines.append(f"Temporal relations found: {learn.info.get('relations', 0)}.")
    table1 = state.out / FIG_DIR / "table1.md"
    if table1.exists():
        lines += [
            "",
            "## Temporal coordination (Table 1)",
            "",
            table1.read_text().split("\n", 2)[-1].strip(),
            "",
            "Every coordinated pair: `coordination.md`; CSV: `coordination.csv`.",
        ]
    rep = results.get("reproduce")
    if rep and rep.info:
        lines += [
            "",
            "## Reproduction",
            "",
            f"omega = {rep.info.get('omega')}, {rep.info.get('interp')} interpolation: "
            f"{rep.info.get('duration_s', float('nan')):.2f} s, {rep.info.get('samples')} samples.",
        ]
        waits = rep.info.get("waits") or []
        lines.append(f"Waits inserted to keep the temporal relations: {len(waits)}.")
        for wait in waits:
            lines.append(f"- {_describe_wait(wait)}")
        for note in rep.info.get("notes") or []:
            lines.append(f"- note: {note}")
    md, js = state.out / "summary.md", state.out / "summary.json"
    write_text_atomic(md, "\n".join(lines) + "\n")
    write_text_atomic(js, json.dumps(data, indent=1))
    return md, js


def _describe_wait(wait: Any) -> str:
    """``the left hand holds 0.40 s at 3.10 s so that its CKP 3 comes after right CKP 2``."""
    try:
        return (
            f"the {wait['arm']} hand holds {wait['wait_s']:.2f} s at {wait['hold_at_s']:.2f} s so "
            f"that its {wait['stream']} CKP {wait['ckp'] + 1} is {wait['relation']} the "
            f"{wait['other_arm']} {wait['other_stream']} CKP {wait['other_ckp'] + 1}"
        )
    except (KeyError, TypeError):
        return str(wait)


def default_jobs(n: int) -> int:
    """min(2, n) worker processes, but no more than the CPUs there are."""
    return max(1, min(2, n, os.cpu_count() or 1))


# --------------------------------------------------------------------------- the built-in sample

#: The built-in sample (``bimimic run`` with no project).  The clip length and
#: particle count are chosen so that the whole run fits in 2 minutes on 2 cores
#: (benchmarks/run_sample.py measures it; docs/PIPELINE.md gives the figures).
SAMPLE = {
    "task": "pouring",
    "n": 5,
    "seed": 7,
    "duration_s": 8.0,  # each demonstration time-scaled to this length
    "fps": 15.0,
    "particles": 150,
    "scale": 1.0,  # image scale of the synthetic rig (0.5: 320x240)
}


def sample_config(sample: dict[str, Any]) -> dict[str, Any]:
    """The sample project's config.toml content (every stage's defaults, named)."""
    return {
        "task": sample["task"],
        "rig": {},
        "recordings": {"paths": ["recordings/*"]},
        "tracking": {"filter": {"particles": int(sample["particles"])}},
        "key_points": {},
        # measured better than the paper's defaults on tracked and clean demonstrations
        # (docs/LEARNING.md, docs/REPRODUCTION.md); delete them for the paper's rules
        "hmm": {"state_factor": 1.5},
        "coordination": {"q": 0.8, "delta_s": 0.2},
        "reproduction": {"omega": 0.0, "interp": "linear", "rate_hz": 30.0, "shape": True},
    }


SAMPLE_COMMENTS = {
    "rig": "no calibration here: each recording folder has its own calibration.yml",
    "recordings": "one folder per demonstration (left.avi, right.avi, calibration.yml, recording.toml)",
    "tracking": "tracker options (bimimic.tracking.options); the sample uses few particles to stay fast",
    "key_points": "key-point thresholds epsilon_1..15 (Sec. 2.1); empty = the defaults",
    "hmm": "HMM options (Sec. 2.2). state_factor = 1.5: N = ceil(1.5 max_d k(d)) states instead of\nthe paper's 2 max_d k(d), measured better (docs/LEARNING.md); remove it for the paper's rule",
    "coordination": "q: share of demonstrations a common key point needs; delta_s: simultaneity (s)",
    "reproduction": "omega = 0: hand-path HMMs + IK, 1: joint-angle HMMs (Sec. 2.4).\nshape = true adds the demonstrations' mean shape between common key points to the\nlinear interpolation (beyond the paper, docs/REPRODUCTION.md); false = the paper's",
}


def prepare_sample(
    root: str | Path,
    force: bool = False,
    progress: bool = True,
    sample: dict[str, Any] | None = None,
    log: Callable[[str], None] = print,
) -> Path:
    """Synthesize the sample project into ``root`` (config.toml + recordings/) unless up to date."""
    from bimimic.project import CONFIG_NAME, dump_config

    sample = SAMPLE if sample is None else sample
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    manifest = Manifest(root)
    key = "synth"
    digest = FileHasher().inputs(sample=sample, v=2)
    rec_dir = root / "recordings"
    config_path = root / CONFIG_NAME
    fresh = manifest.fresh(key, digest)
    if not fresh or not config_path.exists():
        # else an edited config.toml (say, another omega) is kept, even with --force
        write_text_atomic(config_path, dump_config(sample_config(sample), SAMPLE_COMMENTS))
    if fresh and not force:
        return root
    try:
        synth_dataset, SynthOptions = _import(
            "bimimic.datasets.synth", "synth_dataset", "SynthOptions"
        )
    except StageUnavailable as err:
        raise InputError(f"cannot build the sample: {err}", root) from err
    t0 = time.perf_counter()
    folders = synth_dataset(
        sample["task"],
        int(sample["n"]),
        int(sample["seed"]),
        rec_dir,
        options=SynthOptions(
            fps=float(sample["fps"]),
            duration_s=float(sample["duration_s"]),
            scale=float(sample.get("scale", 1.0)),
        ),
        progress=progress,
    )
    folders = [Path(f) for f in folders]
    manifest.record(key, digest, folders, {"seconds": time.perf_counter() - t0})
    log(f"[{'synth':>12}] done       {time.perf_counter() - t0:7.2f} s ({len(folders)} recordings)")
    return root
