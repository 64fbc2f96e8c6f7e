"""Benchmark: the likelihood's inner loop, fused numba sampling against numpy (Sec. 4's g_m).

Per frame and layer the tracker projects every particle's contour points
into both cameras and reads the gradient image there.  ``sample_image``
(tracking/contour.py: one numba loop doing the camera transform, OpenCV's
distortion, the intrinsics and the bilinear look-up) against the numpy path
``bilinear_lookup(image, project_points(view, X))`` on the same points: 200
particles x 180 contour points (the default), on the ARMAR-III 4 mm lens
(strong distortion), 640x480 uint8 image.  Times are the best of
``--repeat`` runs; numba compile time is excluded (warm-up call).

Also the contour points themselves: ``silhouette_points`` (one offset
direction per limb, axis x (start - centre)) against the same
points with ``np.cross`` at every sample, for 200 particles x 8 limbs x 5
samples per edge (the default).

And what the likelihood calls: each limb's mean gradient on its contour,
``cone_contour_means`` (the points and the look-up in one numba loop)
against ``sample_image(silhouette_points(...)).mean(...)`` on the same limbs.

Run: .venv/bin/python benchmarks/contour_sampling.py [--particles 200] [--points 180] [--repeat 20]
The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import timeit

import numpy as np


def _best(fn, repeat: int) -> float:
    """Best wall time of ``repeat`` calls (s)."""
    return min(timeit.repeat(fn, number=1, repeat=repeat))


def _versus(reference, fast, repeat: int) -> tuple[float, float, float]:
    """(largest |difference| of the results, best time of the reference, of the fast one)."""
    diff = float(np.abs(reference() - fast()).max())  # also the numba warm-up
    return diff, _best(reference, repeat), _best(fast, repeat)


def _record(out: dict, keys: tuple[str, str, str, str], label: str, result) -> None:
    """Store one ``_versus`` result under ``keys`` (reference ms, fast ms, ratio, difference); print it."""
    diff, t_ref, t_fast = result
    values = (round(1000 * t_ref, 3), round(1000 * t_fast, 3), round(t_ref / t_fast, 2), diff)
    out.update(dict(zip(keys, values, strict=True)))
    print(
        f"{label}: {out[keys[0]]} ms, {out[keys[1]]} ms -> {out[keys[2]]}x "
        f"(max |difference| {diff:.1e})"
    )


def _silhouette_per_sample(start, end, r_start, r_end, centre, samples):
    """The reference: the offset direction axis x (p - centre) at every sample p."""
    t = (np.arange(samples) + 0.5) / samples
    axis = end - start
    p = start[:, :, None, :] + t[None, None, :, None] * axis[:, :, None, :]
    r = r_start[:, None] + t[None, :] * (r_end - r_start)[:, None]
    n = np.cross(axis[:, :, None, :], p - centre)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    off = r[None, :, :, None] * n
    return np.concatenate([p + off, p - off], axis=2)


def main(argv: list[str] | None = None) -> int:
    from bimimic.calibration.rig import armar_wide_rig
    from bimimic.tracking.contour import (
        ViewGeometry,
        bilinear_lookup,
        cone_contour_means,
        project_points,
        sample_image,
        silhouette_points,
    )

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--particles", type=int, default=200)
    p.add_argument("--points", type=int, default=180)
    p.add_argument("--repeat", type=int, default=20)
    args = p.parse_args(argv)

    rig = armar_wide_rig().in_left_frame()
    view = ViewGeometry.of(rig.left, np.eye(3), np.zeros(3))
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (rig.left.size[1], rig.left.size[0]), dtype=np.uint8)
    X = rng.uniform([-0.6, -0.6, 1.6], [0.6, 0.6, 2.4], (args.particles, args.points, 3))

    out = {
        "benchmark": "contour_sampling",
        "particles": args.particles,
        "points_per_particle": args.points,
    }
    _record(
        out,
        ("numpy_ms", "numba_ms", "speedup_numba_over_numpy", "max_abs_difference"),
        f"{args.particles} particles x {args.points} points: numpy, fused numba",
        _versus(
            lambda: bilinear_lookup(image, project_points(view, X)),
            lambda: sample_image(view, image, X),
            args.repeat,
        ),
    )
    start = rng.uniform([-0.6, -0.6, 1.6], [0.6, 0.6, 2.4], (args.particles, 8, 3))
    end = start + rng.normal(0.0, 0.3, start.shape)
    r0, r1 = rng.uniform(0.03, 0.1, 8), rng.uniform(0.03, 0.1, 8)
    centre = np.array([0.05, 0.0, 0.0])
    sil_args = (start, end, r0, r1, centre, 5)
    _record(
        out,
        (
            "silhouette_per_sample_ms",
            "silhouette_ms",
            "speedup_silhouette",
            "silhouette_max_abs_difference",
        ),
        f"silhouette points, {args.particles} particles x 8 limbs x 10: "
        "per-sample np.cross, one direction per limb",
        _versus(
            lambda: _silhouette_per_sample(*sil_args),
            lambda: silhouette_points(*sil_args),
            args.repeat,
        ),
    )
    limbs = (start, end, r0, r1)
    _record(
        out,
        (
            "contour_means_two_steps_ms",
            "contour_means_fused_ms",
            "speedup_contour_means",
            "contour_means_max_abs_difference",
        ),
        f"limb contour means, {args.particles} particles x 8 limbs: "
        "points then sample_image, fused",
        _versus(
            lambda: sample_image(view, image, silhouette_points(*limbs, view.centre, 5)).mean(
                axis=2, dtype=np.float64
            ),
            lambda: cone_contour_means(view, image, *limbs, 5),
            args.repeat,
        ),
    )
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
