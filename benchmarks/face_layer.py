"""Benchmark: the face layer's plane sweep (a hand in front of the face found by its disparity).

``tracking.depth_layers.sweep_ncc`` computes the right image's local means
and variances once over the region every shifted box covers, so a depth
hypothesis costs one box filter; the baseline ``sweep_ncc_direct`` runs
``local_ncc`` (five box filters) on each shifted patch.  Both score the
same hypotheses on one scene on the ARMAR-III head's calibration
(``datasets.stereo_planes``: a textured face plane at 2.2 m, a textured
hand square at 1.9 m; the tracker's look-up box of ~110 x 110 px, one
hypothesis per pixel of disparity over the hand's depths and three at the
face's), and must agree away from the box's edge.  The whole
``nearer_layer`` call (sweep, selection, point) is timed too.  Times are
the best of ``--repeat`` calls.

Run: .venv/bin/python benchmarks/face_layer.py [--repeat 30] [--box 110]
The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import timeit

import numpy as np


def _best(fn, repeat: int) -> float:
    return min(timeit.repeat(fn, number=1, repeat=repeat))


def main(argv: list[str] | None = None) -> int:
    from bimimic.calibration.rig import default_rig
    from bimimic.datasets.stereo_planes import textured_planes
    from bimimic.tracking.depth_layers import (
        nearer_layer,
        sweep_ncc,
        sweep_ncc_direct,
        sweep_shifts,
    )

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=30)
    p.add_argument("--box", type=int, default=110, help="look-up box side (px)")
    args = p.parse_args(argv)

    rig = default_rig().in_left_frame()
    z_face, z_hand = 2.2, 1.9
    greys = textured_planes(rig, (295, 215, 345, 265), z_face, z_hand, np.random.default_rng(0))
    mask = np.full((480, 640), 255, np.uint8)
    h = args.box // 2
    look = (320 - h, 240 - h, 320 + h, 240 + h)
    depths = (z_hand - 0.2, z_face - 0.15)

    # the hypotheses nearer_layer scores: the face's +-1 px, one per px over the hand's depths
    x0, y0, x1, y1 = look[0] - 4, look[1] - 4, look[2] + 4, look[3] + 4  # padded, as it does
    box = (x0, y0, x1, y1)
    face, hand = sweep_shifts(rig, np.array([(x0 + x1 - 1) / 2, (y0 + y1 - 1) / 2]), depths, z_face)
    hyps = np.concatenate([face, hand])

    L, R = greys
    fast = sweep_ncc(L, R, box, hyps, 7)
    direct = sweep_ncc_direct(L, R, box, hyps, 7)
    diff = float(np.abs(fast[:, 4:-4, 4:-4] - direct[:, 4:-4, 4:-4]).max())
    found = nearer_layer(rig, greys, mask, look, depths, z_face)
    if found is None:
        print("the hand was not found")
        return 1
    t_fast = _best(lambda: sweep_ncc(L, R, box, hyps, 7), args.repeat)
    t_direct = _best(lambda: sweep_ncc_direct(L, R, box, hyps, 7), args.repeat)
    t_layer = _best(lambda: nearer_layer(rig, greys, mask, look, depths, z_face), args.repeat)
    print(
        f"look-up box {args.box} px, {len(hyps)} hypotheses, hand at {z_hand} m, face at {z_face} m"
    )
    print(f"sweep_ncc (shared statistics): {1000 * t_fast:.2f} ms")
    print(f"sweep_ncc_direct (baseline, local_ncc per shift): {1000 * t_direct:.2f} ms")
    print(f"speed-up {t_direct / t_fast:.2f}x, largest NCC difference inside {diff:.1e}")
    print(
        f"nearer_layer in all: {1000 * t_layer:.2f} ms, hand depth {found[0][2]:.3f} m, {found[1]} px"
    )
    out = {
        "benchmark": "face_layer",
        "box_px": args.box,
        "hypotheses": len(hyps),
        "sweep_ms": round(1000 * t_fast, 3),
        "baseline_ms": round(1000 * t_direct, 3),
        "speedup": round(t_direct / t_fast, 2),
        "max_ncc_difference": diff,
        "nearer_layer_ms": round(1000 * t_layer, 3),
        "hand_depth_m": round(float(found[0][2]), 4),
        "true_hand_depth_m": z_hand,
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
