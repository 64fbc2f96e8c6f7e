"""Touching hands' blob cut into its two hands (tracking.merged)."""

from __future__ import annotations

import cv2
import numpy as np

from bimimic.tracking.merged import cut_along_edges, inscribed_discs, split_touching
from bimimic.tracking.skin import find_blobs


def _hand(mask: np.ndarray, p0, p1, r: int) -> np.ndarray:
    one = np.zeros_like(mask)
    cv2.line(one, p0, p1, 255, 2 * r)
    cv2.circle(one, p0, r, 255, -1)
    cv2.circle(one, p1, r, 255, -1)
    return one


def test_two_touching_hands_come_apart_at_their_own_centroids():
    mask = np.zeros((240, 320), np.uint8)
    a = _hand(mask, (100, 100), (150, 80), 12)  # the upper hand, across
    b = _hand(mask, (154, 100), (182, 142), 11)  # the lower one, touching its end
    both = a | b
    assert len(find_blobs(both)) == 1
    cut = split_touching(both, (60, 50, 230, 190), min_area=500)
    assert cut is not None
    blobs = find_blobs(cut)
    assert len(blobs) == 2
    truth = np.array([np.argwhere(m > 0).mean(axis=0)[::-1] for m in (a, b)])
    d = np.linalg.norm(blobs.centroids[:, None] - truth[None], axis=2)
    # each piece sits at one hand's own centroid, not between them
    assert d.min(axis=1).max() < 3.0
    assert sorted(d.argmin(axis=1)) == [0, 1]
    # nothing outside the blob changed, and the cut takes only a thin seam
    assert not (cut & ~both).any()
    assert (both > 0).sum() - (cut > 0).sum() < 0.06 * (both > 0).sum()


def test_one_hand_or_a_small_blob_is_left_alone():
    mask = np.zeros((240, 320), np.uint8)
    one = _hand(mask, (100, 100), (150, 80), 12)
    assert split_touching(one, (60, 50, 230, 190), min_area=500) is None
    # two hands lying on each other have one core: no cut is better than a wrong one
    overlap = one | _hand(mask, (105, 104), (152, 86), 12)
    assert split_touching(overlap, (60, 50, 230, 190), min_area=500) is None
    # a touching pair smaller than two hands' area is not cut either
    pair = one | _hand(mask, (154, 100), (182, 142), 11)
    assert split_touching(pair, (60, 50, 230, 190), min_area=1e5) is None
    # outside the box nothing is looked at
    assert split_touching(pair, (0, 0, 40, 40), min_area=500) is None


def _board_and_hand(hand_grey: int, rim: bool):
    """A skin-coloured board (grey 180) with a hand (a capsule) in front of its lower edge,
    the hand half over the board: one skin blob.  Returns the grey image, the mask, the
    hand's own mask."""
    rng = np.random.default_rng(0)
    grey = np.full((240, 320), 90, np.float64)  # the background, not skin
    mask = np.zeros((240, 320), np.uint8)
    cv2.rectangle(mask, (120, 40), (200, 130), 255, -1)
    grey[mask > 0] = 180
    hand = _hand(mask, (130, 130), (170, 140), 13)
    grey[hand > 0] = hand_grey
    if rim:  # the hand's outline, darker where it turns away from the light
        edge = cv2.morphologyEx(hand, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8))
        grey[edge > 0] -= 30
    grey += rng.normal(0.0, 2.0, grey.shape)  # sensor noise
    return np.clip(grey, 0, 255).astype(np.uint8), mask | hand, hand


def test_a_hand_merged_with_a_board_is_cut_out_along_its_outline():
    """The hand is 30 grey levels darker than the board: cut along the grey edges inside
    the blob, it is a blob of its own, centred on the hand (the merged blob's centroid lies
    ~30 px off), and the board is another."""
    for rim in (False, True):
        grey, mask, hand = _board_and_hand(150, rim)
        assert len(find_blobs(mask)) == 1
        merged = find_blobs(mask).centroids[0]
        truth = np.argwhere(hand > 0).mean(axis=0)[::-1]
        assert np.linalg.norm(merged - truth) > 25.0
        out = cut_along_edges(mask, grey, min_area=1000, edge_step=25.0)
        assert out is not None
        cut, region = out
        assert region[mask > 0].all() and not region[mask == 0].any()
        assert not (cut & ~mask).any()  # pixels only leave
        blobs = find_blobs(cut)
        assert len(blobs) == 2
        d = np.linalg.norm(blobs.centroids - truth[None], axis=1)
        assert d.min() < 3.0
        # the hand's piece keeps most of the hand: only its rim is cut
        k = int(np.argmin(d))
        assert blobs.areas[k] > 0.6 * (hand > 0).sum()


def test_a_blob_of_one_shade_or_a_small_one_is_not_cut():
    """A hand the board's own shade has no edge inside the blob, and stays one with it (the
    cut takes its outer rim only); a blob under min_area is not looked at."""
    grey, mask, _ = _board_and_hand(180, False)
    cut, _ = cut_along_edges(mask, grey, min_area=1000, edge_step=25.0)
    blobs = find_blobs(cut)
    assert len(blobs) == 1
    assert blobs.areas[0] > 0.9 * (mask > 0).sum()
    grey, mask, _ = _board_and_hand(150, True)
    assert cut_along_edges(mask, grey, min_area=1e5, edge_step=25.0) is None


def test_a_poster_touching_the_face_is_cut_off_the_head():
    """At initialisation (2-3 parts, low fractions first) a wide skin-coloured poster
    touching the head leaves a head piece centred on the head, not between the two."""
    from bimimic.tracking.tracker import _SPLIT_MIN_AREA, _START_FRACTIONS

    mask = np.zeros((240, 320), np.uint8)
    head = np.zeros_like(mask)
    cv2.circle(head, (120, 90), 38, 255, -1)
    cv2.line(head, (120, 120), (120, 170), 255, 36)  # the neck, under the face
    poster = np.zeros_like(mask)
    cv2.rectangle(poster, (150, 40), (280, 118), 255, -1)  # wider than the head, touching it
    both = head | poster
    assert len(find_blobs(both)) == 1
    # the default (two hands) does not cut it: the head's core is too small a share
    assert split_touching(both, (0, 0, 320, 240), _SPLIT_MIN_AREA) is None
    cut = split_touching(both, (0, 0, 320, 240), _SPLIT_MIN_AREA, _START_FRACTIONS, 0.03, 3, 20)
    assert cut is not None
    blobs = find_blobs(cut)
    truth = np.argwhere(head > 0).mean(axis=0)[::-1]
    d = np.linalg.norm(blobs.centroids - truth, axis=1)
    merged = np.argwhere(both > 0).mean(axis=0)[::-1]
    assert np.linalg.norm(merged - truth) > 30  # the merged blob's centroid is no head
    assert d.min() < 8.0


def test_the_head_is_found_next_to_a_poster_touching_the_face(tmp_path):
    """A rendered recording whose first frame has a skin-coloured poster touching the
    face (synthetic seed 13, unscrewing no. 5): the merged blob is too large for a
    head, so another blob was taken (45 cm off); cut apart, the head is found.  The torso's
    outline (``torso_fit_at_start``, a default since) finds this head without the cut, so it
    is off in both arms of the test, which is about the cut, and the defaults checked too."""
    from bimimic.capture.recording import open_recording
    from bimimic.datasets.synth import SynthOptions, make_demo, write_recording
    from bimimic.motion_csv import read_joint_position_csv
    from bimimic.tracking.options import TrackerOptions
    from bimimic.tracking.tracker import BodyTracker

    folder = write_recording(
        make_demo("unscrewing", 13, 5, SynthOptions()), tmp_path / "unscrewing_05"
    )
    rec = open_recording(folder)
    truth = read_joint_position_csv(folder / "ground_truth.csv").points["head"][0]
    err = {}
    arms = {
        True: {"split_at_start": True, "torso_fit_at_start": False},
        False: {"split_at_start": False, "torso_fit_at_start": False},
        "defaults": {},
    }
    for name, identity in arms.items():
        opts = TrackerOptions.from_dict({"identity": identity})
        tracker = BodyTracker(rec.rig, rec.meta["body_height_m"], opts, 0, rec.fps)
        _, t, left, right = next(iter(rec.frames(0, 1)))
        res = tracker.step(0, t, left, right)
        err[name] = np.linalg.norm(tracker.to_world(res.points_track["head"]) - truth)
    assert err[False] > 0.2  # the scene does what it should: without the cut, a wrong head
    assert err[True] < 0.06
    assert err["defaults"] < 0.06


def test_the_face_is_the_inscribed_disc_of_a_blob_merged_with_a_box_behind_it():
    """A box beside the face, narrower than it, makes one blob with the face; the blob's
    largest inscribed disc is the face, and small blobs stay whole.  (Where a box
    behind the neck meets the chin the disc lies at the junction: docs/TRACKING.md.)"""
    mask = np.zeros((240, 320), np.uint8)
    face = np.zeros_like(mask)
    cv2.circle(face, (160, 80), 38, 255, -1)
    cv2.line(face, (160, 110), (160, 160), 255, 36)
    box = np.zeros_like(mask)
    cv2.rectangle(box, (190, 55), (310, 105), 255, -1)  # 50 px tall: narrower than the face
    hand = np.zeros_like(mask)
    cv2.circle(hand, (40, 200), 15, 255, -1)  # 700 px: under the area limit
    both = face | box | hand
    merged = find_blobs(both)
    assert len(merged) == 2
    face_centre = np.array([160.0, 80.0])
    assert np.linalg.norm(merged.centroids[0] - face_centre) > 30  # no face point
    out = inscribed_discs(both, 1500)
    blobs = find_blobs(out)
    assert len(blobs) == 2
    assert np.linalg.norm(blobs.centroids[0] - face_centre) < 4.0
    assert abs(blobs.areas[0] - np.pi * 38**2) < 0.1 * np.pi * 38**2
    assert np.array_equal(out & hand, hand)  # the small blob is kept as it is
    assert not (out & ~both).any()  # nothing is added


def _first_head_error(folder, identity: dict) -> float:
    """World distance (m) of the first frame's head estimate from the true head."""
    from bimimic.capture.recording import open_recording
    from bimimic.motion_csv import read_joint_position_csv
    from bimimic.tracking.options import TrackerOptions
    from bimimic.tracking.tracker import BodyTracker

    rec = open_recording(folder)
    truth = read_joint_position_csv(folder / "ground_truth.csv").points["head"][0]
    opts = TrackerOptions.from_dict({"identity": identity})
    tracker = BodyTracker(rec.rig, rec.meta["body_height_m"], opts, 0, rec.fps)
    _, t, left, right = next(iter(rec.frames(0, 1)))
    res = tracker.step(0, t, left, right)
    if "head" not in res.points_track:
        return float("nan")  # not started: no head found
    return float(np.linalg.norm(tracker.to_world(res.points_track["head"]) - truth))


def test_a_face_merged_with_a_box_in_one_view_is_cut_off(tmp_path):
    """First frame of synthetic seed 11, pouring no. 4 (as the benchmark renders it): the
    face is one blob with a skin-coloured box in the left view and with another object in
    the right, so the pair's centroids put the head 55 cm too near, within the head-size
    limits.  Its two blobs differ in area by 1.63x (a face's agree within 1.18 on the
    tuning renders): cut apart, the head is found.  The torso's outline (a default since)
    finds it too, so it is off in both arms, and the defaults are checked as well."""
    from _tracker_data import make_recording

    folder = make_recording(tmp_path / "p04", "pouring", 11, frames=1, demo_no=4, benchmark=True)
    off = {"torso_fit_at_start": False}
    assert _first_head_error(folder, {"head_area_ratio": 0.0, **off}) > 0.3  # the scene's trap
    assert _first_head_error(folder, {"head_area_ratio": 1.5, **off}) < 0.1
    assert _first_head_error(folder, {}) < 0.1


def test_a_face_merged_with_a_box_behind_it_is_found_as_its_inscribed_disc(tmp_path):
    """First frame of synthetic seed 14, pick-and-place no. 2: a box behind the neck is one
    blob with the face in both views, too large for a head, and no cut into distance-
    transform cores leaves a face-sized piece, so the head was put 54 cm behind the person.
    The blob's inscribed disc is the face."""
    from _tracker_data import make_recording

    folder = make_recording(
        tmp_path / "pp02", "pick-and-place", 14, frames=1, demo_no=2, benchmark=True
    )
    assert _first_head_error(folder, {"disc_at_start": False}) > 0.3
    assert _first_head_error(folder, {"disc_at_start": True}) < 0.12


def _first_hands_error(folder, identity: dict) -> float:
    """The larger world distance (m) of the first frame's hand estimates from the true hands."""
    from bimimic.capture.recording import open_recording
    from bimimic.motion_csv import read_joint_position_csv
    from bimimic.tracking.options import TrackerOptions
    from bimimic.tracking.tracker import BodyTracker

    rec = open_recording(folder)
    truth = read_joint_position_csv(folder / "ground_truth.csv").points
    opts = TrackerOptions.from_dict({"identity": identity})
    tracker = BodyTracker(rec.rig, rec.meta["body_height_m"], opts, 0, rec.fps)
    _, t, left, right = next(iter(rec.frames(0, 1)))
    res = tracker.step(0, t, left, right)
    return max(
        float(np.linalg.norm(tracker.to_world(res.points_track[n]) - truth[n][0]))
        for n in ("left_hand", "right_hand")
    )


def test_a_person_in_skin_coloured_clothes_is_found_by_colour(tmp_path):
    """First frame of synthetic seed 30, pick-and-place no. 1 (not a hard recording): a
    taupe shirt lies inside IVT's skin range, so face, shirt, sleeves and hands are one
    blob too large for a head, and no head is found (the tracker waited 25 frames, then
    started 0.4 m off).  Split by hue and saturation, the skin's colour holds face and
    hands as blobs of their own."""
    from _tracker_data import make_recording

    folder = make_recording(
        tmp_path / "pp01", "pick-and-place", 30, frames=1, demo_no=1, benchmark=True
    )
    assert not np.isfinite(_first_head_error(folder, {"colour_split_at_start": False}))
    assert _first_head_error(folder, {"colour_split_at_start": True}) < 0.1
    assert _first_hands_error(folder, {"colour_split_at_start": True}) < 0.15  # 0.103 measured


def test_a_box_is_not_the_head_of_a_person_in_skin_coloured_clothes(tmp_path):
    """First frame of synthetic seed 17, unscrewing no. 4: a charcoal shirt inside IVT's range
    makes the person one blob, and the first look takes a head-sized box for the head, with
    no hand (0.34 m off).  A head with no hand sends the first look to the colour split.
    The torso searched round that box finds the person's outline far off it, which
    ``torso_fit_away`` takes since: either mechanism alone finds the head."""
    from _tracker_data import make_recording

    folder = make_recording(tmp_path / "u04", "unscrewing", 17, frames=1, demo_no=4, benchmark=True)
    neither = {"colour_split_at_start": False, "torso_fit_away": False}
    assert _first_head_error(folder, neither) > 0.25
    assert _first_head_error(folder, {**neither, "colour_split_at_start": True}) < 0.1
    assert _first_head_error(folder, {**neither, "torso_fit_away": True}) < 0.1


def test_bad_new_options_are_clear_errors():
    import pytest

    from bimimic.tracking.options import TrackerOptions

    for bad, msg in (
        ({"identity": {"head_radius_h": 0.05}}, "head_radius_h must be two numbers"),
        ({"identity": {"head_radius_h": [0.08, 0.04]}}, "head_radius_h must be two numbers"),
        ({"identity": {"disc_radius_h": [0.08, 0.04]}}, "disc_radius_h must be two numbers"),
        ({"identity": {"head_area_ratio": 0.5}}, "head_area_ratio must be >= 1"),
        ({"identity": {"face_piece_depth_noise_m": 0.0}}, "face_piece_depth_noise_m"),
        ({"filter": {"smooth_s": -0.1}}, "smooth_s must be >= 0"),
        ({"likelihood": {"end_on_scale": -1}}, "end_on_scale must be >= 0"),
        ({"identity": {"acquire_apart_m": -0.1}}, "acquire_apart_m must be >= 0"),
        ({"identity": {"speck_radius_h": -0.01}}, "speck_radius_h must be >= 0"),
        ({"identity": {"speck_near_m": -1.0}}, "speck_near_m must be >= 0"),
        ({"identity": {"speck_radius_h": "small"}}, "speck_radius_h must be float"),
        ({"identity": {"face_layer": "yes"}}, "face_layer must be 'off', 'add' or 'replace'"),
        ({"identity": {"merged_radius_h": 0.2}}, r"merged_radius_h must be in \(0, 0.1\)"),
        ({"identity": {"edge_step": 0}}, "edge_step must be positive"),
        ({"identity": {"edge_cut_at_start": "on"}}, "edge_cut_at_start must be bool"),
        # a value of the wrong type is an error, not silently truthy or truncated
        ({"identity": {"static_layer": "yes"}}, r"static_layer must be bool .* got 'yes'"),
        ({"filter": {"reinit_needs_hands_lost": 1}}, "reinit_needs_hands_lost must be bool"),
        ({"filter": {"particles": 200.5}}, "particles must be int"),
        ({"filter": {"particles": True}}, "particles must be int"),
        ({"likelihood": {"sigma_d": "0.1"}}, "sigma_d must be float"),
        ({"stereo": {"one_view": "yes"}}, "one_view must be bool"),
        ({"stereo": {"one_view_radius_h": 0.5}}, "one_view_radius_h must be two numbers"),
        ({"stereo": {"one_view_radius_h": [0.04, 0.02]}}, "one_view_radius_h must be two"),
        ({"stereo": {"one_view_min_growth": 0}}, "one_view_min_growth must be > 0"),
        ({"identity": {"colour_split_at_start": "on"}}, "colour_split_at_start must be bool"),
        ({"identity": {"torso_fit_at_start": "on"}}, "torso_fit_at_start must be bool"),
        ({"identity": {"torso_fit_margin": 1.5}}, r"torso_fit_margin must be in \[0, 1\]"),
        ({"identity": {"torso_fit_above_m": [0.3, -0.1]}}, r"torso_fit_above_m must be metres"),
        ({"identity": {"torso_fit_away": 1}}, "torso_fit_away must be bool"),
        ({"identity": {"torso_fit_large": "yes"}}, "torso_fit_large must be bool"),
        ({"identity": {"face_layer_defer_m": -0.1}}, "face_layer_defer_m must be >= 0"),
        ({"identity": {"still_handover_s": -1.0}}, "still_handover_s must be >= 0"),
        ({"identity": {"still_again_s": -0.5}}, "still_again_s must be >= 0"),
        ({"identity": {"still_front_m": -0.1}}, "still_front_m must be >= 0"),
        ({"identity": {"still_m": 0.0}}, "still_m must be positive"),
        ({"identity": {"handover_frames": 0}}, "handover_frames must be >= 1"),
        ({"filter": {"shoulder_yaw": "on"}}, "shoulder_yaw must be bool"),
        ({"filter": {"shoulder_yaw_prior": 0.0}}, "shoulder_yaw_prior must be > 0"),
        ({"filter": {"shoulder_yaw_min": 0}}, "shoulder_yaw_min and shoulder_yaw_window"),
        ({"filter": {"shoulder_yaw_window": 0}}, "shoulder_yaw_min and shoulder_yaw_window"),
        ({"filter": {"shoulder_yaw_first": 11}}, r"shoulder_yaw_first must be in \[1, "),
        ({"filter": {"shoulder_yaw_first": 0}}, r"shoulder_yaw_first must be in \[1, "),
        ({"filter": {"sleeve_threshold": -5.0}}, "sleeve_threshold must be > 0"),
    ):
        with pytest.raises(ValueError, match=msg):
            TrackerOptions.from_dict(bad)
    ok = TrackerOptions.from_dict({"identity": {"head_radius_h": [0.04, 0.09]}})
    assert tuple(ok.identity.head_radius_h) == (0.04, 0.09)
    ok = TrackerOptions.from_dict({"stereo": {"one_view_radius_h": [0.02, 0.05]}})
    assert ok.stereo.one_view_radius_h == (0.02, 0.05)
    # an int where a float is expected is fine (TOML writes 1 for 1.0)
    assert TrackerOptions.from_dict({"likelihood": {"sigma_d": 1}}).likelihood.sigma_d == 1
