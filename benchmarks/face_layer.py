"""Benchmark: the face layer's plane sweep (a hand in front of the face found by its disparity).

``tracking.depth_layers.nearer_layer`` computes the right image's local
means and variances once over the region every shifted box covers, so a
depth hypothesis costs one box filter.  The baseline is the direct way:
``local_ncc`` (five box filters) per hypothesis on the shifted patch, the
same decision rule after it.  Both run on one synthetic scene on the
ARMAR-III head's calibration (a textured face plane at 2.2 m, a textured
hand square at 1.9 m, the tracker's look-up box of ~110 x 110 px and its
depth range), and must find the same point.  Times are the best of
``--repeat`` calls.

Run: .venv/bin/python benchmarks/face_layer.py [--repeat 30] [--box 110]
The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import timeit

import cv2
import numpy as np


def _scene(rig, box_px: int, rng: np.random.Generator):
    """Grey images of a textured face plane and a hand square nearer, and the look-up box."""
    from bimimic.calibration.rig import project, undistort_points

    z_face, z_hand = 2.2, 1.9
    c = np.array([[320.0, 240.0]])
    xy = undistort_points(rig.left, c)[0]

    def shift(z):
        return project(rig.right, np.array([[xy[0] * z, xy[1] * z, z]]))[0] - c[0]

    def moved(img, s):
        M = np.float32([[1, 0, s[0]], [0, 1, s[1]]])
        return cv2.warpAffine(img, M, (640, 480), flags=cv2.INTER_LINEAR)

    tex = [
        cv2.GaussianBlur(rng.uniform(0, 255, (480, 640)).astype(np.float32), (0, 0), 1.2)
        for _ in range(2)
    ]
    inside = np.zeros((480, 640), np.float32)
    inside[215:265, 295:345] = 1
    left = np.where(inside > 0, tex[1], tex[0])
    s_face, s_hand = shift(z_face), shift(z_hand)
    right = np.where(moved(inside, s_hand) > 0.5, moved(tex[1], s_hand), moved(tex[0], s_face))
    h = box_px // 2
    box = (320 - h, 240 - h, 320 + h, 240 + h)
    greys = (left.astype(np.uint8), right.astype(np.uint8))
    return greys, box, (z_hand - 0.2, z_face - 0.15), z_face, z_hand


def _direct(rig, greys, mask, box, depths, far_depth, window=7, min_px=20):
    """The same sweep with ``local_ncc`` per hypothesis (five box filters each)."""
    from bimimic.tracking import depth_layers as dl

    L, R = greys
    pad = window // 2 + 1
    x0, y0, x1, y1 = box[0] - pad, box[1] - pad, box[2] + pad, box[3] + pad
    centre = np.array([(x0 + x1 - 1) / 2.0, (y0 + y1 - 1) / 2.0])
    ends = dl._shift_at(rig, centre, np.array(depths, float))
    face = dl._shift_at(rig, centre, np.array([far_depth]))[0]
    n = int(np.ceil(abs(ends[0, 0] - ends[1, 0]))) + 1
    shifts = np.round(ends[0][None] + np.linspace(0, 1, n)[:, None] * (ends[1] - ends[0])[None])
    shifts = np.unique(shifts.astype(int), axis=0)
    shifts = shifts[np.linalg.norm(shifts - face[None], axis=1) >= 2.0]
    a = L[y0:y1, x0:x1].astype(np.float32)
    h, w = a.shape

    def ncc(s):
        b = R[y0 + s[1] : y0 + s[1] + h, x0 + s[0] : x0 + s[0] + w].astype(np.float32)
        return dl.local_ncc(a, b, window)[0]

    fi = np.round(face).astype(int)
    at_face = np.max([ncc(fi + [du, 0]) for du in (-1, 0, 1)], axis=0)
    stack = np.stack([ncc(s) for s in shifts])
    best = stack.max(axis=0)
    gx = np.abs(cv2.Sobel(a, cv2.CV_32F, 1, 0, ksize=3, scale=0.125))
    texture = cv2.boxFilter(gx, -1, (window, window))
    skin = cv2.dilate(mask[y0:y1, x0:x1], np.ones((5, 5), np.uint8)) > 0
    sel = skin & (texture >= 2.0) & (best >= 0.6) & (best >= at_face + 0.1)
    sel[:pad] = sel[-pad:] = False
    sel[:, :pad] = sel[:, -pad:] = False
    return dl._layer_point(rig, sel, stack, shifts, (x0, y0), min_px)


def _best(fn, repeat: int) -> float:
    return min(timeit.repeat(fn, number=1, repeat=repeat))


def main(argv: list[str] | None = None) -> int:
    from bimimic.calibration.rig import default_rig
    from bimimic.tracking.depth_layers import nearer_layer

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=30)
    p.add_argument("--box", type=int, default=110, help="look-up box side (px)")
    args = p.parse_args(argv)

    rig = default_rig().in_left_frame()
    greys, box, depths, z_face, z_hand = _scene(rig, args.box, np.random.default_rng(0))
    mask = np.full((480, 640), 255, np.uint8)
    fast = nearer_layer(rig, greys, mask, box, depths, z_face)
    slow = _direct(rig, greys, mask, box, depths, z_face)
    if fast is None or slow is None:
        print("the hand was not found")
        return 1
    diff_mm = 1000 * float(np.linalg.norm(fast[0] - slow[0]))
    t_fast = _best(lambda: nearer_layer(rig, greys, mask, box, depths, z_face), args.repeat)
    t_slow = _best(lambda: _direct(rig, greys, mask, box, depths, z_face), args.repeat)
    print(f"look-up box {args.box} px, hand at {z_hand} m, face at {z_face} m")
    print(f"nearer_layer: {1000 * t_fast:.2f} ms, hand depth {fast[0][2]:.3f} m, {fast[1]} px")
    print(f"local_ncc per hypothesis (baseline): {1000 * t_slow:.2f} ms, {slow[1]} px")
    print(f"speed-up {t_slow / t_fast:.2f}x, points {diff_mm:.1f} mm apart")
    out = {
        "benchmark": "face_layer",
        "box_px": args.box,
        "fast_ms": round(1000 * t_fast, 3),
        "baseline_ms": round(1000 * t_slow, 3),
        "speedup": round(t_slow / t_fast, 2),
        "hand_depth_m": round(float(fast[0][2]), 4),
        "true_hand_depth_m": z_hand,
        "points_apart_mm": round(diff_mm, 2),
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
