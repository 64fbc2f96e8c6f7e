"""Benchmark: the skin masks' connected components, Grana's labelling against OpenCV's default.

``tracking.skin.components`` calls ``connectedComponentsWithStatsWithAlgorithm``
with ``CCL_GRANA``; the baseline is ``connectedComponentsWithStats`` (the
default algorithm), which the tracker used before.  Both run on the skin
masks of rendered frames of a hard synthetic demonstration (skin-coloured
distractors in the background), on one thread, and must give the same
labels, stats and centroids.  Times are the best of ``--repeat`` passes
over all masks, per mask.

Run: .venv/bin/python benchmarks/skin_components.py [--frames 20] [--repeat 5]
The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import timeit

import numpy as np


def arguments(doc: str, argv: list[str] | None) -> argparse.Namespace:
    """``--frames`` and ``--repeat`` of the skin benchmarks; OpenCV on one thread."""
    import cv2

    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--frames", type=int, default=20)
    p.add_argument("--repeat", type=int, default=5)
    cv2.setNumThreads(1)  # the tracker's figure is a one-core one
    return p.parse_args(argv)


def hard_frames(frames: int):
    """The demonstration and the left and right images of its first ``frames`` frames
    (a hard synthetic unscrewing demonstration: skin-coloured distractors)."""
    from bimimic.datasets.synth import SynthOptions, make_demo, render_frames

    demo = make_demo("unscrewing", 0, 1, SynthOptions(hard=True))
    images = []
    for i, left, right in render_frames(demo):
        if i >= frames:
            break
        images += [left, right]
    return demo, images


def best_per_item(fn, items: list, repeat: int) -> float:
    """Seconds per item: the best of ``repeat`` passes of ``fn`` over all items."""
    return min(timeit.repeat(lambda: [fn(x) for x in items], number=1, repeat=repeat)) / len(items)


def main(argv: list[str] | None = None) -> int:
    import cv2

    from bimimic.tracking.skin import components, skin_mask

    args = arguments(__doc__, argv)
    masks = [skin_mask(im) for im in hard_frames(args.frames)[1]]

    def default(m: np.ndarray):
        return cv2.connectedComponentsWithStats(m, connectivity=8)

    same = True
    for m in masks:
        a, b = default(m), components(m)
        same &= a[0] == b[0] and all(
            np.array_equal(x, y) for x, y in zip(a[1:], b[1:], strict=True)
        )

    t_default = best_per_item(default, masks, args.repeat)
    t_grana = best_per_item(components, masks, args.repeat)
    out = {
        "benchmark": "skin_components",
        "masks": len(masks),
        "size": list(masks[0].shape[::-1]),
        "default_ms": round(1000 * t_default, 3),
        "grana_ms": round(1000 * t_grana, 3),
        "speedup_grana_over_default": round(t_default / t_grana, 2),
        "identical": bool(same),
    }
    print(
        f"{len(masks)} skin masks {out['size'][0]}x{out['size'][1]}: default labelling "
        f"{out['default_ms']} ms, Grana's {out['grana_ms']} ms per mask -> "
        f"{out['speedup_grana_over_default']}x; identical labels, stats, centroids: {same}"
    )
    print(json.dumps(out))
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
