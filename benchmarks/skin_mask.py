"""Benchmark: the skin mask in the person's colours, IVT's range asked in the face box only.

Once the tracker knows the person's skin range (narrowed from the face,
``tracking.skin.person_skin``), ``skin_mask(..., person, grow_box)`` is
IVT's range AND the person's (grown by hysteresis inside the face box).
Where the person's range lies inside IVT's, IVT's adds nothing outside the
face box, so it is now asked there only; the baseline, measured in the same
run, asks it over the whole frame as the tracker did before.  Both run on
rendered frames of a hard synthetic demonstration, on one thread, and must
give identical masks.  Times are the best of ``--repeat`` passes, per image.

Run: .venv/bin/python benchmarks/skin_mask.py [--frames 20] [--repeat 5]
The last line printed is one JSON object.
"""

from __future__ import annotations

import json

import numpy as np
from skin_components import arguments, best_per_item, hard_frames  # benchmarks/ is sys.path[0]


def main(argv: list[str] | None = None) -> int:
    import cv2

    from bimimic.calibration.rig import project
    from bimimic.tracking import skin
    from bimimic.tracking.options import SkinOptions

    args = arguments(__doc__, argv)
    demo, images = hard_frames(args.frames)
    opts = SkinOptions()
    head = demo.world_point("head")[0]
    uv = project(demo.rig.left, head[None])[0]
    person = skin.person_skin(images[0], skin.skin_mask(images[0], opts), uv, 20.0, opts)
    u, v = (int(round(x)) for x in uv)
    box = (u - 60, v - 60, u + 60, v + 60)

    def before(bgr: np.ndarray) -> np.ndarray:
        hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
        core = skin._in_ranges(hsv, person)
        x0, y0, x1, y1 = box
        g = 2 * opts.person_grow_px + 1
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (g, g))
        core[y0:y1, x0:x1] = cv2.dilate(core[y0:y1, x0:x1], k)
        mask = cv2.bitwise_and(skin._in_ranges(hsv, opts), core)
        for size, op in ((opts.open_kernel, cv2.MORPH_OPEN), (opts.close_kernel, cv2.MORPH_CLOSE)):
            k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
            mask = cv2.morphologyEx(mask, op, k)
        return mask

    def now(bgr: np.ndarray) -> np.ndarray:
        return skin.skin_mask(bgr, opts, person, box)

    same = all(np.array_equal(before(im), now(im)) for im in images)

    t_before = best_per_item(before, images, args.repeat)
    t_now = best_per_item(now, images, args.repeat)
    out = {
        "benchmark": "skin_mask",
        "images": len(images),
        "person_range_inside_ivt": bool(skin._within(person, opts)),
        "before_ms": round(1000 * t_before, 3),
        "now_ms": round(1000 * t_now, 3),
        "speedup": round(t_before / t_now, 2),
        "identical": bool(same),
    }
    print(
        f"{len(images)} images: skin mask in the person's colours, IVT's range over the frame "
        f"{out['before_ms']} ms, in the face box only {out['now_ms']} ms per image -> "
        f"{out['speedup']}x; identical masks: {same}"
    )
    print(json.dumps(out))
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
