"""Rerun logging of the tracking stage (Sec. 4, Fig. 5): images, cues, particles, 3D body.

Entity layout under ``entity`` (default ``tracking/<recording>``)::

    world                           3D space, the calibration's world frame
    world/cam_left|cam_right        rr.Transform3D (camera pose in world), static
    world/cam_*/image               rr.Pinhole + the compressed rr.EncodedImage per frame
    world/cam_*/image/contour       rr.LineStrips2D: projected model contour of the estimate
    world/cam_*/image/blobs         rr.Points2D: skin-blob centroids
    world/cam_*/image/blob_boxes    rr.Boxes2D: skin-blob boxes
    world/cam_*/image/particles     rr.Points2D: every particle's hands, projected
    world/points_3d                 rr.Points3D: every triangulated blob pair
    world/observed                  rr.Points3D: the identified c_i, labelled head / left / right
    world/body                      rr.Transform3D (body -> world) when known
    world/body/skeleton             rr.LineStrips3D between the FK points (body frame)
    world/body/limbs                rr.Capsules3D of the body model's limbs
    joints/<arm>_<joint>            rr.Scalars (rad) per frame
    torso/yaw, torso/yaw_shoulders  rr.Scalars (rad): the filter's yaw, and the one the
                                    shoulders' depth holds its prior to (debug records)
    confidence/<key>                rr.Scalars per frame

Timelines: ``frame`` (sequence) and ``time`` (duration, s).  The debug record
fields are read by name and are all optional (docs/PIPELINE.md).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: FK point chains drawn as the skeleton (tracking/body/fk.py point names)
SKELETON_CHAINS: tuple[tuple[str, ...], ...] = (
    ("head", "neck", "torso_bottom"),
    ("left_sc", "neck", "right_sc"),
    ("left_sc", "left_shoulder", "left_elbow", "left_wrist", "left_hand"),
    ("right_sc", "right_shoulder", "right_elbow", "right_wrist", "right_hand"),
)
ARM_COLORS = {"left": (40, 120, 230), "right": (230, 80, 40)}
HEAD_COLOR = (40, 180, 60)


def open_rrd(path: str | Path, recording_id: str | None = None, application_id: str = "bimimic"):
    """A RecordingStream that writes to ``path`` (no viewer needed)."""
    import rerun as rr

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(application_id, recording_id=recording_id or path.stem)
    rec.save(str(path))
    return rec


def merge_rrds(parts: Iterable[str | Path], out: str | Path, recording_id: str) -> Path:
    """Merge several .rrd files into one recording, written atomically."""
    from rerun.chunk import LazyChunkStream, RrdReader

    from bimimic.atomic import atomic_path

    streams = [RrdReader(str(p)).stream() for p in parts]
    if not streams:
        raise ValueError("no .rrd parts to merge")
    merged = streams[0] if len(streams) == 1 else LazyChunkStream.merge(*streams)
    with atomic_path(out, suffix=".rrd") as tmp:
        merged.write_rrd(str(tmp), application_id="bimimic", recording_id=recording_id)
    return Path(out)


def full_configuration(demo: Any) -> np.ndarray:
    """(T, 18) q from a demonstration's joint streams; joints it lacks are 0 (neutral)."""
    from bimimic.demonstration import ARM_JOINT_NAMES, ARMS

    q = np.zeros((demo.n_frames, 2 * len(ARM_JOINT_NAMES)))
    for a, arm in enumerate(ARMS):
        s = demo.arm(arm)
        if s.joints is None:
            continue
        for c, name in enumerate(s.joint_names):
            if name in ARM_JOINT_NAMES:
                q[:, a * len(ARM_JOINT_NAMES) + ARM_JOINT_NAMES.index(name)] = s.joints[:, c]
    return np.nan_to_num(q)


def skeleton_strips(points: dict[str, np.ndarray], i: int) -> list[np.ndarray]:
    """The skeleton chains of frame ``i`` (those whose points FK provides)."""
    return [
        np.stack([points[n][i] for n in chain])
        for chain in SKELETON_CHAINS
        if all(n in points for n in chain)
    ]


def _capsules(body: Any, points: dict[str, np.ndarray], i: int):
    """Capsules3D of the body model's limbs at frame ``i`` (None if limbs are unknown)."""
    import rerun as rr

    limbs = getattr(body, "limbs", None) or ()
    trans, lengths, radii, quats = [], [], [], []
    for limb in limbs:
        start, end = getattr(limb, "start", None), getattr(limb, "end", None)
        if start not in points or end not in points:
            continue
        p0, p1 = points[start][i], points[end][i]
        d = p1 - p0
        n = float(np.linalg.norm(d))
        if n < 1e-9:
            continue
        trans.append(p0)
        lengths.append(n)
        radii.append(0.5 * (float(limb.r_start) + float(limb.r_end)))
        quats.append(_quat_z_to(d / n))
    if not trans:
        return None
    return rr.Capsules3D(
        lengths=lengths,
        radii=radii,
        translations=trans,
        quaternions=[rr.Quaternion(xyzw=q) for q in quats],
        colors=[(180, 180, 200, 120)] * len(trans),
    )


def _quat_z_to(v: np.ndarray) -> np.ndarray:
    """xyzw quaternion rotating +z onto the unit vector ``v`` (capsules run along +z)."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, v))
    if c < -1 + 1e-9:
        return np.array([1.0, 0.0, 0.0, 0.0])
    axis = np.cross(z, v)
    q = np.array([*axis, 1.0 + c])
    return q / np.linalg.norm(q)


def body_points(body: Any, q: np.ndarray) -> dict[str, np.ndarray] | None:
    """FK points (body frame) of every configuration in ``q``, or None without FK."""
    try:
        from bimimic.tracking.body.fk import forward_kinematics
    except ImportError:
        return None
    return dict(forward_kinematics(body, q).points)


def build_body(height_m: float) -> Any:
    """The body model, or None when bimimic.tracking.body is not available."""
    try:
        from bimimic.tracking.body.model import build_body_model
    except ImportError:
        return None
    return build_body_model(float(height_m))


def _log_cameras(rec: Any, root: str, rig: Any) -> None:
    import rerun as rr

    for side in ("left", "right"):
        cam = getattr(rig, side)
        R, t = np.asarray(cam.R), np.asarray(cam.t)
        # Camera pose in the world: x_world = R^T (x_cam - t).
        rec.log(
            f"{root}/world/cam_{side}",
            rr.Transform3D(translation=-R.T @ t, mat3x3=R.T),
            static=True,
        )
        w, h = cam.size
        rec.log(
            f"{root}/world/cam_{side}/image",
            rr.Pinhole(
                image_from_camera=np.asarray(cam.K), resolution=[w, h], image_plane_distance=0.3
            ),
            static=True,
        )


def _arr(d: Any, name: str, cols: int | None = None) -> np.ndarray | None:
    v = getattr(d, name, None)
    if v is None:
        return None
    v = np.asarray(v, dtype=np.float64)
    if cols is not None:
        if v.size == 0:
            return np.zeros((0, cols))
        v = v.reshape(-1, cols)
        v = v[np.isfinite(v).all(axis=1)]
    return v


def _log_debug_frame(rec: Any, root: str, rig: Any, d: Any) -> None:
    """The 2D overlays and 3D points of one FrameDebug."""
    import rerun as rr

    for side in ("left", "right"):
        img = f"{root}/world/cam_{side}/image"
        blobs = _arr(d, f"blobs_{side}", 2)
        if blobs is not None:
            rec.log(f"{img}/blobs", rr.Points2D(blobs, radii=4.0, colors=(255, 220, 0)))
        boxes = _arr(d, f"blob_boxes_{side}", 4)
        if boxes is not None:
            rec.log(
                f"{img}/blob_boxes",
                rr.Boxes2D(array=boxes, array_format=rr.Box2DFormat.XYXY, colors=(255, 220, 0)),
            )
        contour = getattr(d, f"contour_{side}", None)
        if contour is not None:
            strips = [np.asarray(c, dtype=np.float64).reshape(-1, 2) for c in contour]
            rec.log(f"{img}/contour", rr.LineStrips2D(strips, colors=(0, 255, 255), radii=0.8))
    hands = _arr(d, "particle_hands")
    if hands is not None and hands.size:
        from bimimic.calibration.rig import project

        hands = hands.reshape(-1, 2, 3)
        for side in ("left", "right"):
            cam = getattr(rig, side)
            for a, arm in enumerate(("left", "right")):
                uv = project(cam, hands[:, a])
                rec.log(
                    f"{root}/world/cam_{side}/image/particles/{arm}",
                    rr.Points2D(uv, radii=1.0, colors=ARM_COLORS[arm]),
                )
    pts = _arr(d, "points_3d", 3)
    if pts is not None:
        rec.log(f"{root}/world/points_3d", rr.Points3D(pts, radii=0.02, colors=(255, 220, 0)))
    observed = getattr(d, "observed", None) or {}
    named = [(k, np.asarray(v, dtype=np.float64)) for k, v in observed.items() if v is not None]
    named = [(k, v) for k, v in named if v.shape == (3,) and np.isfinite(v).all()]
    if named:
        colors = {"head": HEAD_COLOR, **ARM_COLORS}
        rec.log(
            f"{root}/world/observed",
            rr.Points3D(
                [v for _, v in named],
                radii=0.03,
                labels=[k for k, _ in named],
                colors=[colors.get(k, (255, 255, 255)) for k, _ in named],
            ),
        )
    pose = _arr(d, "body_to_world")
    if pose is not None and pose.shape == (4, 4):
        rec.log(f"{root}/world/body", rr.Transform3D(translation=pose[:3, 3], mat3x3=pose[:3, :3]))


def log_series(
    rec: Any, entity: str, frames: np.ndarray, times: np.ndarray, values: np.ndarray
) -> None:
    """One scalar time series on the ``frame`` and ``time`` timelines, sent as columns."""
    import rerun as rr

    values = np.asarray(values, dtype=np.float64)
    keep = np.isfinite(values)
    if not keep.any():
        return
    rec.send_columns(
        entity,
        indexes=[
            rr.TimeColumn("frame", sequence=np.asarray(frames)[keep]),
            rr.TimeColumn("time", duration=np.asarray(times, dtype=np.float64)[keep]),
        ],
        columns=rr.Scalars.columns(scalars=values[keep]),
    )


def log_tracking(
    rec: Any,
    recording: Any,
    demo: Any,
    debug: Sequence[Any] | None = None,
    *,
    entity: str = "tracking/demo",
    body: Any = None,
    image_every: int = 1,
    jpeg_quality: int = 75,
) -> None:
    """Log one tracked recording: both images with the cues drawn over them, the cameras,
    the triangulated points, the estimated 3D body and the joint / confidence series."""
    import rerun as rr

    from bimimic.demonstration import ARMS

    root = entity.rstrip("/")
    rig = recording.rig
    _log_cameras(rec, root, rig)
    if body is None:
        body = build_body(float((getattr(recording, "meta", {}) or {}).get("body_height_m", 1.75)))
    q = full_configuration(demo)
    pts = body_points(body, q) if body is not None else None
    n = demo.n_frames
    times = np.asarray(demo.left.time, dtype=np.float64)
    by_frame = {}
    for k, d in enumerate(debug or ()):
        by_frame[int(getattr(d, "frame", k))] = d
    image_every = max(1, int(image_every))
    for i, t, left, right in recording.frames(0, n):
        if i >= n:
            break
        rec.set_time("frame", sequence=int(i))
        rec.set_time("time", duration=float(times[i]) if i < len(times) else float(t))
        if i % image_every == 0:
            for side, img in (("left", left), ("right", right)):
                rec.log(
                    f"{root}/world/cam_{side}/image",
                    rr.Image(img, color_model="BGR").compress(jpeg_quality=jpeg_quality),
                )
        if i in by_frame:
            _log_debug_frame(rec, root, rig, by_frame[i])
        if pts is not None:
            strips = skeleton_strips(pts, i)
            rec.log(
                f"{root}/world/body/skeleton",
                rr.LineStrips3D(strips, radii=0.008, colors=(220, 220, 220)),
            )
            caps = _capsules(body, pts, i)
            if caps is not None:
                rec.log(f"{root}/world/body/limbs", caps)
    frames = np.arange(n)
    for arm in ARMS:
        s = demo.arm(arm)
        if s.joints is None:
            continue
        for c, name in enumerate(s.joint_names):
            log_series(rec, f"{root}/joints/{arm}_{name}", frames, times, s.joints[:, c])
    for key in ("torso_yaw", "yaw_shoulders"):
        yaw = np.full(n, np.nan)
        for i, d in by_frame.items():
            if 0 <= i < n:
                yaw[i] = float(getattr(d, key, np.nan))
        name = "yaw" if key == "torso_yaw" else key
        log_series(rec, f"{root}/torso/{name}", frames, times, yaw)
    for key, value in (getattr(demo, "confidence", None) or {}).items():
        value = np.asarray(value, dtype=np.float64)
        if value.ndim == 1 and len(value) == n:
            log_series(rec, f"{root}/confidence/{key}", frames, times, value)
