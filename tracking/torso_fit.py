"""The torso found by its outline at the start: Sec. 4's gradient cue on the torso, neck and head alone.

At initialisation the head is a skin blob, and a skin-coloured board or box
beside the face, or a hand taken for the face, puts the whole body where
the person is not.  The person's torso, neck and head outline is a far
stronger cue than any one blob: on the first frames of the synthetic
recordings the mean gradient on the model's torso, neck and head contours
peaks within 1-2 cm of the true torso over a search of +-0.5 m, 0.75-0.81
there against at most 0.65 anywhere else.  The peak is narrow (1 cm off
in x already costs a third of it), so the search runs coarse to fine: a
grid around each candidate head on a blurred gradient image, then a fine
grid round the best coarse cells on the gradient image itself.

With the body upright and at yaw 0 the torso, neck and head are rigid and
rotationally symmetric about the vertical, so their contours move with the
torso's origin alone: no kinematics is needed, only the limbs' offsets.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from bimimic.tracking.contour import ViewGeometry, limb_contour_means


@dataclass(frozen=True)
class OutlineModel:
    """The torso, neck and head volumes as offsets from the body's origin (tracking frame, yaw 0)."""

    cone_start: np.ndarray  # (C, 3)
    cone_end: np.ndarray  # (C, 3)
    cone_r: tuple[np.ndarray, np.ndarray]  # (C,) radii at start and end
    sphere_centre: np.ndarray  # (S, 3)
    sphere_r: np.ndarray  # (S,)
    samples: int  # contour samples per silhouette line


@dataclass(frozen=True)
class TorsoFit:
    """The best torso found: its origin (tracking frame) and the outline's mean gradient there."""

    origin: np.ndarray
    score: float


def outline_scores(
    model: OutlineModel, views: list[ViewGeometry], images: list[np.ndarray], origins: np.ndarray
) -> np.ndarray:
    """(P,) mean gradient on the torso, neck and head contours with the body at ``origins`` (P, 3)."""
    o = origins[:, None, :]
    return limb_contour_means(
        views,
        images,
        o + model.cone_start,
        o + model.cone_end,
        model.cone_r,
        o + model.sphere_centre,
        model.sphere_r,
        model.samples,
    ).mean(axis=1)


def _grid(half_xy: float, step_xy: float, half_z: float, step_z: float) -> np.ndarray:
    a = np.arange(-half_xy, half_xy + 1e-9, step_xy)
    z = np.arange(-half_z, half_z + 1e-9, step_z)
    return np.stack(np.meshgrid(a, a, z, indexing="ij"), axis=-1).reshape(-1, 3)


#: coarse: +-0.3 m sideways and up, +-0.2 m in depth, round a candidate
_COARSE = _grid(0.3, 0.03, 0.2, 0.1)
#: dense: the coarse grid at half its steps, for a guess that may lie anywhere
#: in it (the blurred outline's peak is ~3 cm wide sideways, ~6 cm in depth)
DENSE = _grid(0.3, 0.015, 0.2, 0.05)
#: fine: +-3 cm round each of the best coarse cells (one coarse cell and its edges)
_FINE = _grid(0.03, 0.01, 0.1, 0.05)
#: finest, round the best fine cell: the outline's peak is as narrow as 1 cm
#: sideways but ~6 cm wide in depth, where the fine grid's steps are 5 cm
_FINEST = _grid(0.01, 0.005, 0.03, 0.01)


def blurred(gradients: list[np.ndarray], sigma_px: float) -> list[np.ndarray]:
    """The gradient images widened for the coarse search (a peak a coarse cell can land in)."""
    return [cv2.GaussianBlur(g, (0, 0), sigma_px) for g in gradients]


def fit_torso(
    model: OutlineModel,
    views: list[ViewGeometry],
    gradients: list[np.ndarray],
    coarse: list[np.ndarray],
    origin: np.ndarray,
    keep: int = 20,
    grid: np.ndarray | None = None,
) -> TorsoFit:
    """The torso's origin nearest the best outline round ``origin`` (a guess from a head blob).

    A coarse grid on the ``coarse`` (blurred) images, then a fine grid round
    its ``keep`` best cells on ``gradients`` (the blurred landscape has
    several maxima: a board's edges, the table's; the sharp one only one),
    then a finer one round the best.  ``grid``: the coarse offsets (default
    +-0.3 m sideways and up, +-0.2 m in depth, at 3 and 10 cm; :data:`DENSE`
    halves the steps, at about 3x the time).
    """
    cells = origin + (_COARSE if grid is None else grid)
    best = cells[np.argsort(outline_scores(model, views, coarse, cells))[-keep:]]
    fine = (best[:, None, :] + _FINE[None]).reshape(-1, 3)
    s = outline_scores(model, views, gradients, fine)
    finest = fine[int(np.argmax(s))] + _FINEST
    s = outline_scores(model, views, gradients, finest)
    k = int(np.argmax(s))
    return TorsoFit(finest[k].copy(), float(s[k]))


def local_outline_score(
    model: OutlineModel, views: list[ViewGeometry], gradients: list[np.ndarray], origin: np.ndarray
) -> float:
    """The best outline score within one coarse cell of ``origin`` (the fine grid alone)."""
    return float(outline_scores(model, views, gradients, origin + _FINE).max())
