"""Benchmark: projecting points into a camera, the compiled loop against numpy.

``calibration.rig.project_camera_points`` is called a few dozen times per
tracked frame, mostly for a handful of points (the hands' and the head's
discs, the shoulders' rows, the stereo pairs' search starts), where numpy's
two dozen temporaries cost far more than the arithmetic.  The numba loop
does numpy's arithmetic in numpy's order, so the pixels are equal bit for
bit (``tests/test_rig.py``); the baseline is the numpy path of the same
function (``rig.numba = None``), in the same run.

Also the contour loop's distortion: the ARMAR-III plumb-bob model (k1, k2,
p1, p2) through the short formula against the full rational/thin-prism
formula, which divides by a denominator that is exactly 1 there
(``tracking.contour.cone_contour_means``: 200 particles x 8 limbs x 5
samples per edge, one 640x480 uint8 image).

Run: .venv/bin/python benchmarks/projection.py [--repeat 2000]
The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import timeit

import numpy as np


def _best_us(fn, number: int, repeat: int = 5) -> float:
    """Best mean time of one call over ``repeat`` rounds of ``number`` calls (us)."""
    return 1e6 * min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=2000, help="calls per timing round")
    args = p.parse_args(argv)

    import bimimic.calibration.rig as rig_module
    import bimimic.tracking.contour as contour
    from bimimic.calibration.rig import default_rig

    cam = default_rig().in_left_frame().left
    rng = np.random.default_rng(0)
    rows = []
    for n in (3, 30, 3000):
        X = rng.normal([0.0, 0.0, 2.0], [0.4, 0.3, 0.3], (n, 3))
        number = max(10, args.repeat // max(1, n // 30))
        compiled = rig_module.project_camera_points(cam, X)
        t_fast = _best_us(lambda X=X: rig_module.project_camera_points(cam, X), number)
        saved, rig_module.numba = rig_module.numba, None
        try:
            reference = rig_module.project_camera_points(cam, X)
            t_ref = _best_us(lambda X=X: rig_module.project_camera_points(cam, X), number)
        finally:
            rig_module.numba = saved
        same = bool(np.array_equal(compiled, reference, equal_nan=True))
        rows.append({"points": n, "numpy_us": t_ref, "compiled_us": t_fast, "bit_equal": same})
        print(
            f"project_camera_points, {n:4d} points: numpy {t_ref:8.1f} us, compiled "
            f"{t_fast:7.1f} us, {t_ref / t_fast:5.1f}x, bit for bit equal: {same}"
        )

    # the contour loop: the same limbs under a plumb-bob camera and under the
    # full formula, forced by a rational k6 too small to move a pixel's value
    from bimimic.calibration.rig import Camera

    image = rng.integers(0, 256, (cam.size[1], cam.size[0]), dtype=np.uint8)
    start = rng.normal([0.0, 0.0, 2.0], [0.2, 0.15, 0.1], (200, 8, 3))  # in the image
    end = start + rng.normal(0.0, 0.15, start.shape)
    r0, r1 = np.full(8, 0.05), np.full(8, 0.04)
    calls = {}
    for name, dist in (("plumb_bob", cam.dist), ("full_formula", [*cam.dist, 0, 0, 0, 1e-300])):
        c = Camera(cam.K, np.asarray(dist, float), cam.R, cam.t, cam.size)
        view = contour.ViewGeometry.of(c, np.eye(3), np.zeros(3))
        calls[name] = lambda view=view: contour.cone_contour_means(
            view, image, start, end, r0, r1, 5
        )
    equal = bool(np.array_equal(calls["plumb_bob"](), calls["full_formula"]()))
    # alternated, best of each: the machine's speed drifts between rounds
    times = {name: np.inf for name in calls}
    for _ in range(5):
        for name, call in calls.items():
            times[name] = min(times[name], _best_us(call, max(10, args.repeat // 20), 1))
    print(
        f"cone_contour_means, 200 x 8 limbs x 10 samples: full formula "
        f"{times['full_formula']:.0f} us, plumb bob {times['plumb_bob']:.0f} us, "
        f"{times['full_formula'] / times['plumb_bob']:.2f}x, bit for bit equal: {equal}"
    )
    print(
        json.dumps(
            {
                "benchmark": "projection",
                "project_camera_points": rows,
                "cone_contour_means_us": times,
                "cone_contour_ratio": round(times["full_formula"] / times["plumb_bob"], 2),
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
