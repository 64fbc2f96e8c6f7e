"""A stereo recording: the calibrated rig plus lazily read, synchronized frame pairs.

A recording folder (INTERFACES.md "Stereo recording folder") holds

- ``left.avi`` + ``right.avi`` (any video suffix OpenCV reads), or ``left/`` +
  ``right/`` folders of numbered images, or ``stereo.avi`` (left | right side
  by side);
- ``calibration.yml`` / ``.yaml`` (OpenCV) or ``calibration.txt`` (IVT);
- optional ``recording.toml``: ``fps`` (default 30.0), ``body_height_m``
  (default 1.75), ``task``, ``demo``, an optional ``[body]`` table of the
  demonstrator's measured segment lengths (:data:`BODY_LENGTH_KEYS`, metres),
  and any other keys, kept in ``meta``;
- optional ``timestamps.csv`` / ``timestamps.txt``: one time (s) per frame,
  strictly increasing; otherwise the time of frame i is i / fps.
"""

from __future__ import annotations

import math
import tomllib
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bimimic.calibration.formats import read_calibration
from bimimic.calibration.rig import StereoRig
from bimimic.capture.readers import (
    VIDEO_SUFFIXES,
    ImageFolderSource,
    PairReader,
    SideBySideReader,
    TwoStreamReader,
    open_source,
)
from bimimic.errors import InputError

DEFAULT_FPS = 30.0
DEFAULT_META: dict[str, Any] = {"body_height_m": 1.75}
CALIBRATION_NAMES = ("calibration.yml", "calibration.yaml", "calibration.txt")
TIMESTAMP_NAMES = ("timestamps.csv", "timestamps.txt")


@dataclass
class Recording:
    """Rig + synchronized frame pairs (read lazily) + time stamps + metadata."""

    rig: StereoRig
    source: Path
    n_frames: int
    fps: float
    timestamps: np.ndarray
    meta: dict[str, Any]
    reader: PairReader | None = field(default=None, repr=False)

    def frames(
        self, start: int = 0, stop: int | None = None
    ) -> Iterator[tuple[int, float, np.ndarray, np.ndarray]]:
        """Yield ``(i, t, left_bgr, right_bgr)`` for frames ``start`` .. ``stop - 1``.

        A frame that cannot be decoded before the expected count raises
        InputError naming the file and the frame index.
        """
        reader = self._reader()
        stop = self.n_frames if stop is None else min(stop, self.n_frames)
        start = max(0, start)
        i = start
        for left, right in reader.pairs(start, stop):
            yield i, float(self.timestamps[i]), left, right
            i += 1
        if i < stop:
            raise InputError(
                f"frames ended at {i}, expected {stop} ({reader.describe()})", self.source
            )

    def frame(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Frame pair ``i`` (seeks if needed; sequential calls do not seek)."""
        if not 0 <= i < self.n_frames:
            raise IndexError(f"frame {i} out of range 0..{self.n_frames - 1} in {self.source}")
        return self._reader().pair(i)

    def __len__(self) -> int:
        return self.n_frames

    @property
    def duration_s(self) -> float:
        """Time from the first to the last frame (s)."""
        return float(self.timestamps[-1] - self.timestamps[0]) if self.n_frames else 0.0

    @property
    def size(self) -> tuple[int, int]:
        """Frame size (w, h) of one camera."""
        return self.rig.left.size

    def _reader(self) -> PairReader:
        if self.reader is None:
            raise RuntimeError("this Recording has no frame reader")
        return self.reader


# --------------------------------------------------------------------------- helpers


def read_timestamps(path: str | Path) -> np.ndarray:
    """One time (s) per line; a header line and ``#`` comments are skipped; CSV: ``time`` column."""
    path = Path(path)
    if not path.is_file():
        raise InputError("timestamps file not found", path)
    lines = [ln.strip() for ln in path.read_text().splitlines()]
    lines = [ln for ln in lines if ln and not ln.startswith("#")]
    col = 0
    if lines:
        head = [c.strip().lower() for c in lines[0].replace(";", ",").split(",")]
        try:
            float(head[0])
        except ValueError:
            col = head.index("time") if "time" in head else 0
            lines = lines[1:]
    values = []
    for n, ln in enumerate(lines):
        cells = ln.replace(";", ",").split(",") if "," in ln or ";" in ln else ln.split()
        try:
            values.append(float(cells[col]))
        except (ValueError, IndexError) as err:
            raise InputError(f"bad time stamp on data line {n + 1}: {ln!r}", path) from err
    t = np.asarray(values, dtype=np.float64)
    if t.size == 0:
        raise InputError("no time stamps in the file", path)
    if not np.all(np.isfinite(t)):
        raise InputError("time stamps must be finite", path)
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0])
        raise InputError(
            f"time stamps must increase strictly: line {k + 2} ({t[k + 1]}) <= line {k + 1} ({t[k]})",
            path,
        )
    return t


#: ``[body]`` keys of recording.toml: the demonstrator's measured lengths (m), for
#: the body model in place of Winter's ratios of the height (``tracking.body.model``)
BODY_LENGTH_KEYS: tuple[str, ...] = ("upper_arm_m", "forearm_m", "hand_m", "shoulder_width_m")


def read_recording_toml(path: str | Path) -> dict[str, Any]:
    """``recording.toml`` -> meta dict with ``fps`` and ``body_height_m`` checked."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            meta = tomllib.load(fh)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"invalid TOML ({err})", path) from err
    for key, lo, hi in (("fps", 1e-3, 1e4), ("body_height_m", 0.3, 3.0)):
        if key in meta:
            v = meta[key]
            if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
                raise InputError(f"{key} must be a number in {lo}..{hi}, got {v!r}", path)
            meta[key] = float(v)
    if "body" in meta:
        body = meta["body"]
        if not isinstance(body, dict):
            raise InputError(f"[body] must be a table of lengths, got {body!r}", path)
        unknown = sorted(set(body) - set(BODY_LENGTH_KEYS))
        if unknown:
            raise InputError(
                f"[body] unknown keys {unknown}; known: {list(BODY_LENGTH_KEYS)}", path
            )
        for key, v in body.items():
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0.02 <= v <= 1.0:
                raise InputError(f"[body] {key} must be a length in 0.02..1.0 m, got {v!r}", path)
        meta["body"] = {k: float(v) for k, v in body.items()}
    return meta


def _find_calibration(folder: Path) -> Path:
    for name in CALIBRATION_NAMES:
        if (folder / name).is_file():
            return folder / name
    raise InputError(f"no calibration file ({' or '.join(CALIBRATION_NAMES)})", folder)


def _find_video(folder: Path, stem: str) -> Path | None:
    for suffix in VIDEO_SUFFIXES:
        p = folder / f"{stem}{suffix}"
        if p.is_file():
            return p
    return None


def _build(
    reader: PairReader,
    rig: StereoRig,
    calibration_path: Path | None,
    source: Path,
    fps: float,
    timestamps: np.ndarray | None,
    timestamps_path: Path | None,
    trim: bool,
    meta: dict[str, Any],
) -> Recording:
    if reader.size != rig.left.size or reader.size != rig.right.size:
        raise InputError(
            f"calibration image size {rig.left.size[0]}x{rig.left.size[1]} "
            f"({calibration_path or 'rig'}) differs from the frames' "
            f"{reader.size[0]}x{reader.size[1]} ({reader.describe()})",
            calibration_path or source,
        )
    n = reader.n_frames
    if timestamps is None:
        t = np.arange(n, dtype=np.float64) / fps
    else:
        t = np.asarray(timestamps, dtype=np.float64).ravel()
        where = timestamps_path or source
        if t.size != n:
            if trim and t.size > n:
                warnings.warn(
                    f"{where}: {t.size} time stamps for {n} frames; using the first {n}",
                    stacklevel=3,
                )
                t = t[:n]
            else:
                raise InputError(
                    f"{t.size} time stamps for {n} frames ({reader.describe()})", where
                )
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InputError("time stamps must be finite and increase strictly", where)
    meta = {**DEFAULT_META, **meta, "fps": float(fps)}
    return Recording(
        rig=rig, source=source, n_frames=n, fps=float(fps), timestamps=t, meta=meta, reader=reader
    )


# --------------------------------------------------------------------------- openers


def open_recording(folder: str | Path, trim: bool = False, count_frames: bool = False) -> Recording:
    """Open a recording folder (layouts in the module docstring); frames are read lazily."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("recording folder not found", folder)
    calibration = _find_calibration(folder)
    left_v, right_v = _find_video(folder, "left"), _find_video(folder, "right")
    stereo_v = _find_video(folder, "stereo")
    reader: PairReader
    if left_v is not None or right_v is not None:
        if left_v is None or right_v is None:
            have = left_v or right_v
            raise InputError(f"{have.name} has no partner video (left.* and right.*)", folder)
        reader = TwoStreamReader(
            open_source(left_v, count_frames), open_source(right_v, count_frames), trim
        )
    elif (folder / "left").is_dir() or (folder / "right").is_dir():
        if not ((folder / "left").is_dir() and (folder / "right").is_dir()):
            raise InputError("needs both image folders left/ and right/", folder)
        reader = TwoStreamReader(
            ImageFolderSource(folder / "left"), ImageFolderSource(folder / "right"), trim
        )
    elif stereo_v is not None:
        reader = SideBySideReader(open_source(stereo_v, count_frames))
    else:
        have = sorted(p.name for p in folder.iterdir())
        raise InputError(
            f"no frames: expected left.avi + right.avi, left/ + right/ or stereo.avi (found {have})",
            folder,
        )
    meta: dict[str, Any] = {}
    toml_path = folder / "recording.toml"
    if toml_path.is_file():
        meta = read_recording_toml(toml_path)
    fps = float(meta.pop("fps", DEFAULT_FPS))
    ts_path = next((folder / n for n in TIMESTAMP_NAMES if (folder / n).is_file()), None)
    timestamps = read_timestamps(ts_path) if ts_path is not None else None
    rig = read_calibration(calibration)
    return _build(reader, rig, calibration, folder, fps, timestamps, ts_path, trim, meta)


def open_recording_paths(
    left: str | Path,
    right: str | Path | None,
    calibration: str | Path | StereoRig,
    fps: float = DEFAULT_FPS,
    timestamps: str | Path | np.ndarray | None = None,
    trim: bool = False,
    meta: dict[str, Any] | None = None,
    count_frames: bool = False,
) -> Recording:
    """Open explicit paths: two videos or image folders, or (``right=None``) one side-by-side video."""
    if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive number, got {fps!r}", left)
    reader: PairReader
    if right is None:
        reader = SideBySideReader(open_source(left, count_frames))
    else:
        reader = TwoStreamReader(
            open_source(left, count_frames), open_source(right, count_frames), trim
        )
    if isinstance(calibration, StereoRig):
        rig, cal_path = calibration, None
    else:
        cal_path = Path(calibration)
        rig = read_calibration(cal_path)
    ts_path = None
    if timestamps is not None and not isinstance(timestamps, np.ndarray):
        ts_path = Path(timestamps)
        timestamps = read_timestamps(ts_path)
    return _build(
        reader, rig, cal_path, Path(left).parent, fps, timestamps, ts_path, trim, dict(meta or {})
    )
