"""The tracker's pixel sizes, given for 640-px-wide images, follow the rig's resolution."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from _tracker_data import make_recording, truth

from bimimic.tracking.options import PIXEL_AREAS, PIXEL_LENGTHS, TrackerOptions
from bimimic.tracking.tracker import BodyTracker, track_recording


def test_pixel_options_scale_with_the_width_and_metric_ones_do_not() -> None:
    given = TrackerOptions.from_dict({"skin": {"open_kernel": 7}, "gradient": {"dilate": 0}})
    assert given.scaled_to_width(640) is given
    half = given.scaled_to_width(320)
    assert half.skin.open_kernel == 4 and half.skin.close_kernel == 3  # 3.5, 2.5: half up
    assert half.gradient.dilate == 0  # off stays off
    assert half.skin.min_area == 15 and half.skin.max_area == 15000  # areas by the square
    assert half.stereo.one_view_min_area_px == pytest.approx(37.5)
    assert half.likelihood.region_cap_px == pytest.approx(9.0)
    assert half.stereo.refine_rows_px == 2 and isinstance(half.stereo.refine_rows_px, int)
    # every field that is not a pixel size is left as it was
    pixel = {(s, n) for t in (PIXEL_LENGTHS, PIXEL_AREAS) for s, names in t.items() for n in names}
    for section in dataclasses.fields(given):
        a, b = getattr(given, section.name), getattr(half, section.name)
        for f in dataclasses.fields(a):
            if (section.name, f.name) not in pixel:
                assert getattr(a, f.name) == getattr(b, f.name), (section.name, f.name)
    # down and up again gives the given sizes back; a tiny image keeps them at 1 px
    assert given.scaled_to_width(1280).scaled_to_width(320) == given
    tiny = given.scaled_to_width(64)
    assert tiny.skin.close_kernel == 1 and tiny.stereo.refine_rows_px == 1
    assert given.skin.open_kernel == 7  # the given options are not changed
    with pytest.raises(ValueError, match="image width must be > 0"):
        given.scaled_to_width(0)


def test_the_tracker_keeps_the_given_options_and_uses_the_scaled(tmp_path: Path) -> None:
    from bimimic.capture.recording import open_recording

    folder = make_recording(tmp_path / "small", frames=2, objects=False, scale=0.5)
    rec = open_recording(folder)
    assert rec.rig.left.width == 320
    given = TrackerOptions()
    tracker = BodyTracker(rec.rig, 1.75, given)
    assert tracker.options is given
    assert tracker.opts == given.scaled_to_width(320)


def test_a_320x240_recording_is_tracked_with_its_pixel_sizes_scaled(tmp_path: Path) -> None:
    """Pick-and-place no. 1 of synthesis seed 7001 at 320x240, as the benchmark renders it
    (an image-scale check set, not the benchmark's).  With the 640 px sizes on its
    half-size images (5 px openings, a 20 px epipolar band) the hands were lost within
    a second and swapped (272 mm over 150 frames, 173 swaps); scaled, 24 mm and none.
    Measured over frames 10-39 (left / right): 21 / 18 mm against 234 / 156 mm under
    tracker seed 0, and 21 / 31 mm against 21 / 62 mm under seed 1."""
    from bimimic.capture.recording import open_recording

    folder = make_recording(
        tmp_path / "pnp01", "pick-and-place", 7001, frames=40, benchmark=True, scale=0.5
    )
    rec = open_recording(folder)
    gt, _ = truth(folder)

    def late_errors(options: TrackerOptions) -> list[float]:
        out = track_recording(rec, options, seed=0)
        return [
            float(
                np.nanmean(
                    np.linalg.norm(
                        out.positions.points[f"{a}_hand"][10:] - gt.points[f"{a}_hand"][10:40],
                        axis=1,
                    )
                )
            )
            for a in ("left", "right")
        ]

    # the control: the sizes of a 640 px image, which 1280 -> 320 gives back.  The sleeve
    # cue is off in both: it keeps this recording's hands within 7 cm even with the
    # wrong sizes, and this test is about the sizes
    off = {"likelihood": {"sleeve_sigma_px": 0.0}}
    assert max(late_errors(TrackerOptions.from_dict(off).scaled_to_width(1280))) > 0.1
    assert max(late_errors(TrackerOptions.from_dict(off))) < 0.035
    assert max(late_errors(TrackerOptions())) < 0.035  # and the defaults
