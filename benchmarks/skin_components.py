"""Benchmark: the skin masks' connected components, Grana's labelling against OpenCV's default.

``tracking.skin.components`` calls ``connectedComponentsWithStatsWithAlgorithm``
with ``CCL_GRANA``; the baseline is ``connectedComponentsWithStats`` (the
default algorithm), which the tracker used before.  Both run on the skin
masks of rendered frames of a hard synthetic demonstration (skin-coloured
distractors in the background), on one thread, and must give the same
labels, stats and centroids.  Times are the best of ``--repeat`` passes
over all masks, per mask.

Second, ``tracking.skin.find_blobs``, which labels only the bounding box of
the mask's pixels, against labelling the whole mask (what it did before), on
the masks the tracker blobs (static skin removed: ``BodyTracker`` with
``collect_masks`` over the same frames); the blobs must be identical.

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


def tracker_masks(demo, images: list) -> list:
    """The skin masks the tracker finds its blobs in (static skin removed), both views."""
    from bimimic.tracking.tracker import BodyTracker

    tracker = BodyTracker(
        demo.rig, demo.conditions.height_m, collect_debug=True, collect_masks=True
    )
    masks = []
    for i in range(len(images) // 2):
        res = tracker.step(i, i / 30.0, images[2 * i], images[2 * i + 1])
        if res.debug is not None and res.debug.masks is not None:
            masks += list(res.debug.masks)
    return masks


def whole_mask_blobs(mask: np.ndarray, opts):
    """``find_blobs`` as it was: the whole mask labelled (the baseline)."""
    from bimimic.tracking.skin import blobs_of_components, components

    _, _, stats, cents = components(mask)
    return blobs_of_components(stats, cents, opts)


def best_per_item(fn, items: list, repeat: int) -> float:
    """Seconds per item: the best of ``repeat`` passes of ``fn`` over all items."""
    return min(timeit.repeat(lambda: [fn(x) for x in items], number=1, repeat=repeat)) / len(items)


def main(argv: list[str] | None = None) -> int:
    import cv2

    from bimimic.tracking.options import SkinOptions
    from bimimic.tracking.skin import components, find_blobs, skin_mask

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
    tracked = tracker_masks(*hard_frames(args.frames))
    opts = SkinOptions()
    same_blobs = True
    for m in tracked:
        a, b = whole_mask_blobs(m, opts), find_blobs(m, opts)
        same_blobs &= all(
            np.array_equal(x, y)
            for x, y in zip(
                (a.centroids, a.areas, a.boxes), (b.centroids, b.areas, b.boxes), strict=True
            )
        )
    t_whole = best_per_item(lambda m: whole_mask_blobs(m, opts), tracked, args.repeat)
    t_box = best_per_item(lambda m: find_blobs(m, opts), tracked, args.repeat)
    same &= same_blobs
    out = {
        "benchmark": "skin_components",
        "masks": len(masks),
        "size": list(masks[0].shape[::-1]),
        "default_ms": round(1000 * t_default, 3),
        "grana_ms": round(1000 * t_grana, 3),
        "speedup_grana_over_default": round(t_default / t_grana, 2),
        "tracker_masks": len(tracked),
        "blobs_whole_mask_ms": round(1000 * t_whole, 3),
        "blobs_bounding_box_ms": round(1000 * t_box, 3),
        "speedup_box_over_whole": round(t_whole / t_box, 2),
        "identical": bool(same),
    }
    print(
        f"{len(masks)} skin masks {out['size'][0]}x{out['size'][1]}: default labelling "
        f"{out['default_ms']} ms, Grana's {out['grana_ms']} ms per mask -> "
        f"{out['speedup_grana_over_default']}x; identical labels, stats, centroids: {same}"
    )
    print(
        f"{len(tracked)} tracker masks (static skin removed): blobs of the whole mask "
        f"{out['blobs_whole_mask_ms']} ms, of its pixels' bounding box "
        f"{out['blobs_bounding_box_ms']} ms -> {out['speedup_box_over_whole']}x; "
        f"identical blobs: {same_blobs}"
    )
    print(json.dumps(out))
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
