"""LearnedMovement: six HMMs, key points, common key points and temporal relations (Sec. 2.2-2.5).

Per arm and stream (TCP position, TCP orientation, joint angles) one left-right
HMM is trained on the key points of all demonstrations (each training sequence
is one demonstration's key-point values, Sec. 2.2) with N = ceil(f max_d k(d))
states (f = ``LearningOptions.state_factor``, by default the paper's 2;
1.5 measured better, docs/LEARNING.md).  A stream absent from every demonstration gets no HMM (so a movement
learned from joint-position data has two); a stream present in only some
demonstrations is an error naming them.  The Viterbi paths give the common
key points (Sec. 2.3) and the common key points of the two hand paths the
temporal relations (Sec. 2.5).  Beyond the paper, the demonstrations' mean
shape between consecutive common key points is stored for reproduction
(:func:`stream_shapes`, docs/REPRODUCTION.md).  Times are seconds since each demonstration's
first frame.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bimimic.atomic import atomic_path
from bimimic.demonstration import ARMS, Demonstration
from bimimic.errors import InputError
from bimimic.learning.common_key_points import CommonKeyPoint, common_key_points
from bimimic.learning.hmm import LeftRightGaussianHMM, default_n_states
from bimimic.learning.interpolation import segment_shapes
from bimimic.learning.key_points import StreamKeyPoints, demonstration_key_points
from bimimic.learning.options import LearningOptions
from bimimic.learning.temporal_coordination import TemporalRelation, temporal_coordination
from bimimic.npz_file import open_npz

FORMAT = "bimimic.learned_movement"
Key = tuple[str, str]
#: Samples per CKP-to-CKP piece of the stored mean shape (an extension, docs/REPRODUCTION.md).
SHAPE_SAMPLES = 32


def _name(demo: Demonstration, d: int) -> str:
    return demo.source or f"demonstration {d + 1}"


def _path(demo: Demonstration) -> Path | None:
    return Path(demo.source) if demo.source else None


def check_demonstrations(demos: Sequence[Demonstration], options: LearningOptions) -> list[Key]:
    """The (arm, stream) pairs to learn; raises InputError on unusable sets of demonstrations."""
    if len(demos) == 0:
        raise InputError("no demonstrations given")
    if len(demos) < 2:
        raise InputError(
            "common key points need at least 2 demonstrations, got 1 (Sec. 2.3)", _path(demos[0])
        )
    keys = []
    for arm in ARMS:
        for stream in options.streams:
            have = [demo.arm(arm).stream(stream) is not None for demo in demos]
            if not any(have):
                continue
            if not all(have):
                lacking = [
                    _name(d, i) for i, (d, h) in enumerate(zip(demos, have, strict=True)) if not h
                ]
                having = [
                    _name(d, i) for i, (d, h) in enumerate(zip(demos, have, strict=True)) if h
                ]
                raise InputError(
                    f"the {arm} {stream} stream is missing in {lacking} but present in {having}; "
                    "all demonstrations need the same streams",
                    _path(demos[have.index(False)]),
                )
            if stream == "joints":
                names = {demo.arm(arm).joint_names for demo in demos}
                if len(names) > 1:
                    raise InputError(
                        f"the {arm} joint columns differ between demonstrations: {sorted(names)}"
                    )
            keys.append((arm, stream))
    if not keys:
        raise InputError(
            f"the demonstrations have none of the streams {options.streams}", _path(demos[0])
        )
    return keys


@dataclass
class LearnedMovement:
    """One generalised two-arm movement learned from D demonstrations (Sec. 2.2-2.5)."""

    task: str
    models: dict[Key, LeftRightGaussianHMM]
    key_points: dict[Key, list[np.ndarray]]  # per demonstration, frame indices
    common: dict[Key, list[CommonKeyPoint]]  # sorted by mean_time
    relations: list[TemporalRelation]  # Table 1's preconditions (reduced)
    joint_names: dict[str, tuple[str, ...]]
    durations: np.ndarray  # (D,) s
    options: LearningOptions = field(default_factory=LearningOptions)
    all_relations: list[TemporalRelation] = field(default_factory=list)  # every coordinated pair
    key_point_times: dict[Key, list[np.ndarray]] = field(default_factory=dict)  # s
    key_point_values: dict[Key, list[np.ndarray]] = field(default_factory=dict)  # HMM observations
    states: dict[Key, list[np.ndarray]] = field(
        default_factory=dict
    )  # Viterbi state of each key point
    sources: list[str] = field(default_factory=list)
    # extension beyond the paper: per (arm, stream) the demonstrations' time-normalised
    # mean residual from the chord between consecutive CKPs, (n_ckp - 1, SHAPE_SAMPLES, k),
    # and how many demonstrations made each piece; empty for models saved without it
    shapes: dict[Key, np.ndarray] = field(default_factory=dict)
    shape_counts: dict[Key, np.ndarray] = field(default_factory=dict)

    @property
    def n_demos(self) -> int:
        return len(self.durations)

    @classmethod
    def fit(
        cls, demos: Sequence[Demonstration], options: LearningOptions | None = None
    ) -> LearnedMovement:
        """Key points -> HMMs -> common key points -> temporal relations (Sec. 2.1-2.5)."""
        options = options if options is not None else LearningOptions()
        keys = check_demonstrations(demos, options)
        streams = tuple(dict.fromkeys(s for _, s in keys))
        per_demo = []
        for d, demo in enumerate(demos):
            kps = demonstration_key_points(demo, options.thresholds, streams, options.observe)
            for key in keys:
                if len(kps[key].frames) == 0:
                    raise InputError(
                        f"the {key[0]} {key[1]} stream has no valid frame, so no key point",
                        _path(demo) or _name(demo, d),
                    )
            if all(len(kps[key].frames) <= 1 for key in keys):
                raise InputError(
                    "no key points beyond the first frame in any stream: the hands do not "
                    "move (by more than the key-point thresholds)",
                    _path(demo) or _name(demo, d),
                )
            per_demo.append(kps)
        models: dict[Key, LeftRightGaussianHMM] = {}
        common: dict[Key, list[CommonKeyPoint]] = {}
        states: dict[Key, list[np.ndarray]] = {}
        for key in keys:
            seqs: list[StreamKeyPoints] = [kps[key] for kps in per_demo]
            model, paths = train_stream(seqs, options, key[1])
            models[key] = model
            states[key] = paths
            common[key] = common_key_points(
                paths,
                [s.frames for s in seqs],
                [s.times for s in seqs],
                model.means_,
                options.q,
                observations=[s.values for s in seqs],
                variances=model.vars_,
            )
        shapes, shape_counts = {}, {}
        for key in keys:
            shapes[key], shape_counts[key] = stream_shapes(demos, key, common[key])
        reduced, full = temporal_coordination(
            common, len(demos), options.q, options.delta_s, options.coordination_streams
        )
        durations = np.array(
            [
                max(float(d.left.time[-1]), float(d.right.time[-1]))
                - min(float(d.left.time[0]), float(d.right.time[0]))
                for d in demos
            ]
        )
        tasks = {d.task for d in demos if d.task}
        return cls(
            task=tasks.pop() if len(tasks) == 1 else ", ".join(sorted(tasks)),
            models=models,
            key_points={k: [kps[k].frames for kps in per_demo] for k in keys},
            common=common,
            relations=reduced,
            joint_names={arm: demos[0].arm(arm).joint_names for arm in ARMS},
            durations=durations,
            options=options,
            all_relations=full,
            key_point_times={k: [kps[k].times for kps in per_demo] for k in keys},
            key_point_values={k: [kps[k].values for kps in per_demo] for k in keys},
            states=states,
            sources=[d.source for d in demos],
            shapes=shapes,
            shape_counts=shape_counts,
        )

    def unshared_streams(self) -> dict[Key, tuple[int, int]]:
        """(key points in all, HMM states) of the streams whose demonstrations have no more
        key points than their HMM has states: nothing makes them share a state, so how many
        common key points they have rests on where Baum-Welch happened to end
        (docs/LEARNING.md, "Two demonstrations are few")."""
        counts = {
            key: (sum(len(k) for k in kps), self.models[key].n_states)
            for key, kps in self.key_points.items()
        }
        return {key: c for key, c in counts.items() if c[0] <= c[1]}

    # ------------------------------------------------------------------ scoring
    def stream_scores(self, demo: Demonstration) -> dict[Key, tuple[float, int]]:
        """Per (arm, stream) of this model that the demo has: (log-likelihood of its key points, count)."""
        streams = tuple(dict.fromkeys(s for _, s in self.models))
        kps = demonstration_key_points(demo, self.options.thresholds, streams, self.options.observe)
        out = {}
        for key, model in self.models.items():
            if key not in kps or len(kps[key].frames) == 0:
                continue
            values = kps[key].values
            if values.shape[1] != model.means_.shape[1]:
                raise InputError(
                    f"the {key[0]} {key[1]} stream has {values.shape[1]} columns, the model {model.means_.shape[1]}",
                    _path(demo),
                )
            with np.errstate(divide="ignore"):
                out[key] = (float(model.score(values)), len(values))
        return out

    def score(self, demo: Demonstration) -> float:
        """Total log-likelihood of a demonstration's key points under the HMMs (sum over streams)."""
        scores = self.stream_scores(demo)
        if not scores:
            raise InputError("the demonstration has none of the model's streams", _path(demo))
        return float(sum(s for s, _ in scores.values()))

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> Path:
        """Write one ``.npz`` atomically (HMMs via to_dict, key points, CKPs, relations, options)."""
        path = Path(path)
        arrays: dict[str, np.ndarray] = {}
        hmm_scalars: dict[str, dict[str, Any]] = {}
        for (arm, stream), model in self.models.items():
            tag = f"{arm}/{stream}"
            scalars = {}
            for k, v in model.to_dict().items():
                if isinstance(v, np.ndarray):
                    arrays[f"hmm/{tag}/{k}"] = v
                else:
                    scalars[k] = v.item() if isinstance(v, np.generic) else v
            hmm_scalars[tag] = scalars
            for d, frames in enumerate(self.key_points[(arm, stream)]):
                arrays[f"kp/{tag}/{d}/frames"] = frames
                arrays[f"kp/{tag}/{d}/times"] = self.key_point_times[(arm, stream)][d]
                arrays[f"kp/{tag}/{d}/values"] = self.key_point_values[(arm, stream)][d]
                arrays[f"kp/{tag}/{d}/states"] = self.states[(arm, stream)][d]
            ckps = self.common[(arm, stream)]
            D, k = self.n_demos, model.means_.shape[1]
            arrays[f"ckp/{tag}/state"] = np.array([c.state for c in ckps], dtype=np.int64)
            arrays[f"ckp/{tag}/indices"] = np.array(
                [c.indices for c in ckps], dtype=np.int64
            ).reshape(-1, D)
            arrays[f"ckp/{tag}/frames"] = np.array(
                [c.frames for c in ckps], dtype=np.int64
            ).reshape(-1, D)
            arrays[f"ckp/{tag}/times"] = np.array(
                [c.times for c in ckps], dtype=np.float64
            ).reshape(-1, D)
            arrays[f"ckp/{tag}/mean_time"] = np.array([c.mean_time for c in ckps], dtype=np.float64)
            arrays[f"ckp/{tag}/value"] = np.array(
                [c.value for c in ckps], dtype=np.float64
            ).reshape(-1, k)
        for (arm, stream), res in self.shapes.items():
            arrays[f"shape/{arm}/{stream}/residual"] = np.asarray(res, dtype=np.float64)
            arrays[f"shape/{arm}/{stream}/count"] = np.asarray(
                self.shape_counts[(arm, stream)], dtype=np.int64
            )
        arrays["durations"] = np.asarray(self.durations, dtype=np.float64)
        header = {
            "format": FORMAT,
            "version": 1,
            "task": self.task,
            "keys": [list(k) for k in self.models],
            "hmm": hmm_scalars,
            "joint_names": {a: list(n) for a, n in self.joint_names.items()},
            "relations": [r.to_dict() for r in self.relations],
            "all_relations": [r.to_dict() for r in self.all_relations],
            "options": self.options.to_dict(),
            "sources": list(self.sources),
        }
        arrays["header"] = np.array(json.dumps(header))
        with atomic_path(path, suffix=".npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> LearnedMovement:
        """Read a movement written by :meth:`save` (errors name the file)."""
        path = Path(path)
        data, header = open_npz(path, "learned-movement")
        if header.get("format") != FORMAT:
            raise InputError(f"not a learned movement (format={header.get('format')!r})", path)
        try:
            durations = np.asarray(data["durations"], dtype=np.float64)
            D = len(durations)
            models, kp, kpt, kpv, st, common = {}, {}, {}, {}, {}, {}
            shapes, shape_counts = {}, {}
            for arm, stream in header["keys"]:
                key, tag = (arm, stream), f"{arm}/{stream}"
                prefix = f"hmm/{tag}/"
                d = dict(header["hmm"][tag])
                d.update({f[len(prefix) :]: data[f] for f in data.files if f.startswith(prefix)})
                models[key] = LeftRightGaussianHMM.from_dict(d)
                kp[key] = [data[f"kp/{tag}/{i}/frames"] for i in range(D)]
                kpt[key] = [data[f"kp/{tag}/{i}/times"] for i in range(D)]
                kpv[key] = [data[f"kp/{tag}/{i}/values"] for i in range(D)]
                st[key] = [data[f"kp/{tag}/{i}/states"] for i in range(D)]
                c = {
                    f: data[f"ckp/{tag}/{f}"]
                    for f in ("state", "indices", "frames", "times", "mean_time", "value")
                }
                common[key] = [
                    CommonKeyPoint(
                        int(c["state"][j]),
                        c["indices"][j],
                        c["frames"][j],
                        c["times"][j],
                        float(c["mean_time"][j]),
                        c["value"][j],
                    )
                    for j in range(len(c["state"]))
                ]
                # optional: models written before the stored shapes load without them
                if f"shape/{tag}/residual" in data.files:
                    shapes[key] = np.asarray(data[f"shape/{tag}/residual"], dtype=np.float64)
                    shape_counts[key] = np.asarray(data[f"shape/{tag}/count"], dtype=np.int64)
        except (KeyError, ValueError) as err:
            raise InputError(f"corrupt learned movement ({err})", path) from err
        return cls(
            task=header.get("task", ""),
            models=models,
            key_points=kp,
            common=common,
            relations=[TemporalRelation(**r) for r in header["relations"]],
            joint_names={a: tuple(n) for a, n in header["joint_names"].items()},
            durations=durations,
            options=LearningOptions.from_dict(header["options"]),
            all_relations=[TemporalRelation(**r) for r in header["all_relations"]],
            key_point_times=kpt,
            key_point_values=kpv,
            states=st,
            sources=list(header.get("sources", [])),
            shapes=shapes,
            shape_counts=shape_counts,
        )


def train_stream(
    seqs: Sequence[StreamKeyPoints], options: LearningOptions, stream: str = "position"
) -> tuple[LeftRightGaussianHMM, list[np.ndarray]]:
    """Baum-Welch on all demonstrations' key points of one stream, then each one's Viterbi path (Sec. 2.2)."""
    counts = [len(s.frames) for s in seqs]
    # the paper's N = 2 max_d k(d) (default_n_states) unless options ask otherwise
    n_states = (
        default_n_states(counts)
        if options.n_states is None and options.state_factor == 2.0
        else options.states_for(counts)
    )
    model = LeftRightGaussianHMM(
        n_states,
        init=options.init,
        self_transitions=options.self_transitions,
        max_jump=options.max_jump,
        last_state=options.hmm_last_state(),
        n_iter=options.n_iter,
        tol=options.tol,
        var_floor=options.stream_var_floor(stream),
        random_state=options.seed,
    )
    X = np.concatenate([s.values for s in seqs])
    model.fit(X, counts)
    _, path = model.decode(X, counts)
    return model, np.split(np.asarray(path, dtype=np.int64), np.cumsum(counts)[:-1])


def stream_shapes(
    demos: Sequence[Demonstration],
    key: Key,
    ckps: Sequence[CommonKeyPoint],
    n_samples: int = SHAPE_SAMPLES,
) -> tuple[np.ndarray, np.ndarray]:
    """The demonstrations' mean residual from the chord between consecutive CKPs (extension).

    Each demonstration's path between its frames of CKP j and j+1, on a normalised
    phase 0..1, minus its straight line (chord); averaged over the demonstrations
    that have both CKPs in order.  Added to linear interpolation between the CKPs
    it gives the demonstrated mean shape, which the paper's reproduction from key
    points alone drops (Sec. 2.4: a curved move has no key point inside).
    Returns ((n - 1, n_samples, k), counts (n - 1,)).
    """
    arm, stream = key
    k = len(ckps[0].value) if ckps else 0
    if len(ckps) < 2:
        return np.zeros((0, n_samples, k)), np.zeros(0, dtype=np.int64)
    per_demo = []
    for demo in demos:
        s = demo.arm(arm)
        values = np.asarray(s.stream(stream), dtype=np.float64)
        values = np.where(np.asarray(s.valid, dtype=bool)[:, None], values, np.nan)
        per_demo.append((s.time - s.time[0], values))
    frames = np.stack([np.asarray(c.frames, dtype=np.int64) for c in ckps])
    return segment_shapes(frames, per_demo, n_phase=n_samples)
