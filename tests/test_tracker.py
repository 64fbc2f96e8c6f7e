"""The stereo upper-body tracker end to end (Sec. 4): accuracy, gaps, errors, CLI."""

from __future__ import annotations

import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from _tracker_data import make_recording, truth

from bimimic.errors import InputError
from bimimic.tracking.options import FilterOptions, TrackerOptions
from bimimic.tracking.tracker import ARM_STATE_JOINTS, OUTPUT_POINTS, track_recording

FAST = TrackerOptions(filter=FilterOptions(particles=150, layers=1))


@pytest.fixture(scope="module")
def rec_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """40 frames (1.3 s) of a natural-speed pouring demonstration, no held objects."""
    return make_recording(tmp_path_factory.mktemp("trk") / "pouring_01", frames=40, objects=False)


@pytest.fixture(scope="module")
def tracked(rec_folder: Path):
    from bimimic.capture.recording import open_recording

    return track_recording(open_recording(rec_folder), FAST, seed=0)


@dataclass
class _EditedRecording:
    """A recording whose frames pass through ``edit(i, left, right)``; stops early if asked."""

    base: object
    edit: object = None
    end_at: int | None = None

    def __getattr__(self, name):
        return getattr(self.base, name)

    def frames(self, start=0, stop=None):
        for i, t, left, right in self.base.frames(start, stop):
            if self.end_at is not None and i >= self.end_at:
                raise InputError(
                    f"frames ended at {i}, expected {self.base.n_frames}", self.base.source
                )
            if self.edit is not None:
                left, right = self.edit(i, left.copy(), right.copy())
            yield i, t, left, right


def _hand_errors(out, folder: Path) -> dict[str, np.ndarray]:
    gt, _ = truth(folder)
    T = out.frames_expected
    return {
        a: np.linalg.norm(out.positions.points[f"{a}_hand"] - gt.points[f"{a}_hand"][:T], axis=1)
        for a in ("left", "right")
    }


def _late_error(rec, folder: Path, options: dict, seed: int, start: int = 45) -> float:
    """The right hand's mean error (m) from frame ``start`` on, tracked under ``options``."""
    e = _hand_errors(track_recording(rec, TrackerOptions.from_dict(options), seed=seed), folder)
    return float(np.nanmean(e["right"][start:]))


def test_tracks_short_recording(tracked, rec_folder: Path) -> None:
    e = _hand_errors(tracked, rec_folder)
    both = np.concatenate([e["left"], e["right"]])
    assert np.isfinite(both).mean() > 0.9  # initialised on the first frames, then valid
    assert np.nanmean(both) < 0.10  # m; see docs/TRACKING.md for the benchmark figures
    assert np.nanpercentile(both, 95) < 0.35
    # no left/right swap: each estimated hand is nearer its own true hand
    gt, _ = truth(rec_folder)
    for arm, other in (("left", "right"), ("right", "left")):
        d_other = np.linalg.norm(
            tracked.positions.points[f"{arm}_hand"] - gt.points[f"{other}_hand"][:40], axis=1
        )
        ok = np.isfinite(e[arm])
        assert np.all(e[arm][ok] < d_other[ok] + 0.05)


def test_angles_and_body_frame(tracked, rec_folder: Path) -> None:
    """Joints are theta3..theta6; the body-frame TCP is the FK of exactly those joints."""
    from bimimic.tracking.body.fk import forward_kinematics
    from bimimic.tracking.body.model import build_body_model
    from bimimic.tracking.tracker import Q_COLUMNS

    demo = tracked.demo
    _, gb = truth(rec_folder)
    body = build_body_model(float(demo.meta["body_height_m"]))
    for arm in ("left", "right"):
        s = demo.arm(arm)
        assert s.joint_names == ARM_STATE_JOINTS
        assert s.orientation is None  # theta7..9 are not observed
        ok = s.valid
        q = np.zeros((ok.sum(), 18))
        q[:, Q_COLUMNS[arm]] = s.joints[ok]
        np.testing.assert_allclose(
            forward_kinematics(body, q).points[f"{arm}_hand"], s.position[ok], atol=1e-9
        )
        names = list(gb.arm(arm).joint_names)
        true = gb.arm(arm).joints[:40, [names.index(n) for n in ARM_STATE_JOINTS]]
        err = np.degrees(np.abs(s.joints[ok] - true[ok]))
        assert np.mean(err) < 35.0  # loose here: see the benchmark for the measured MAE
    assert set(demo.confidence) >= {"ess", "best_loglik"}
    assert np.nanmin(demo.confidence["ess"]) >= 1.0


def test_frames_without_skin_are_marked(rec_folder: Path) -> None:
    from bimimic.capture.recording import open_recording

    def blank(i, left, right):
        if 12 <= i < 20:
            left[:] = 128
            right[:] = 128
        return left, right

    out = track_recording(_EditedRecording(open_recording(rec_folder), blank), FAST, seed=1)
    for arm in ("left", "right"):
        valid = out.demo.arm(arm).valid
        assert not valid[12:20].any()  # no blob and no edge: both cues lost
        assert np.isnan(out.demo.arm(arm).joints[12:20]).all()  # gaps are not filled
        assert valid[30:].mean() > 0.8  # the hands are found again
    e = _hand_errors(out, rec_folder)
    # re-acquired: by the end both hands are tracked again
    assert np.nanmean(np.concatenate([e["left"][-4:], e["right"][-4:]])) < 0.1


def test_hand_leaving_the_image_is_survived(rec_folder: Path, tracked) -> None:
    """The person's left hand (image right) is cut out of both views for 10 frames."""
    from bimimic.calibration.rig import project
    from bimimic.capture.recording import open_recording

    gt, _ = truth(rec_folder)
    rec = open_recording(rec_folder)

    def cut(i, left, right):
        if 10 <= i < 20:
            for img, cam in ((left, rec.rig.left), (right, rec.rig.right)):
                u = project(cam, gt.points["left_hand"][i][None])[0, 0]
                img[:, int(u) - 40 :] = 90  # as if the image ended left of the hand
        return left, right

    out = track_recording(_EditedRecording(rec, cut), FAST, seed=2)
    assert np.isnan(out.observed["left"][10:20]).all()  # the c_i term dropped out
    # found again, about as often as without the cut
    seen = np.isfinite(out.observed["left"][25:, 0]).mean()
    assert seen > 0.5 and seen >= np.isfinite(tracked.observed["left"][25:, 0]).mean() - 0.25
    e = _hand_errors(out, rec_folder)
    e_uncut = _hand_errors(tracked, rec_folder)
    assert np.nanmean(e["left"][22:]) < np.nanmean(e_uncut["left"][22:]) + 0.08
    assert (
        np.nanmean(e["right"]) < np.nanmean(e_uncut["right"]) + 0.05
    )  # the other arm is not disturbed


def test_video_that_ends_early(rec_folder: Path) -> None:
    from bimimic.capture.recording import open_recording

    out = track_recording(_EditedRecording(open_recording(rec_folder), end_at=15), FAST, seed=0)
    assert out.frames_tracked == 15 and out.frames_expected == 40
    assert "ended" in out.ended_early
    for arm in ("left", "right"):
        s = out.demo.arm(arm)
        assert len(s) == 40
        assert not s.valid[15:].any() and np.isnan(s.position[15:]).all()
    assert np.isnan(out.positions.points["head"][15:]).all()


def _cli(argv: list[str]) -> int:
    from bimimic.cli import main

    return main(argv)


def test_cli_writes_demonstration_and_positions(rec_folder: Path, tmp_path: Path) -> None:
    from bimimic.demonstration import load_npz
    from bimimic.motion_csv import read_joint_position_csv

    out = tmp_path / "demo.npz"
    pos = tmp_path / "pos.csv"
    rc = _cli(
        [
            "track",
            str(rec_folder),
            "-o",
            str(out),
            "--positions-csv",
            str(pos),
            "--max-frames",
            "8",
            "--particles",
            "60",
            "--layers",
            "1",
        ]
    )
    assert rc == 0
    demo = load_npz(out)
    assert demo.n_frames == 8 and demo.left.joint_names == ARM_STATE_JOINTS
    jp = read_joint_position_csv(pos)
    assert set(OUTPUT_POINTS) <= set(jp.points)
    gt, _ = truth(rec_folder)
    d = np.linalg.norm(jp.points["head"] - gt.points["head"][:8], axis=1)
    assert np.nanmedian(d) < 0.25  # world frame like the ground truth (a wrong frame is metres off)


def test_cli_several_recordings_and_csv(rec_folder: Path, tmp_path: Path) -> None:
    a, b = tmp_path / "rec_a", tmp_path / "rec_b"
    shutil.copytree(rec_folder, a)
    shutil.copytree(rec_folder, b)
    out = tmp_path / "demos"
    rc = _cli(
        [
            "track",
            str(a),
            str(b),
            "-o",
            str(out),
            "--max-frames",
            "5",
            "--particles",
            "40",
            "--layers",
            "1",
            "-j",
            "2",
        ]
    )
    assert rc == 0
    assert (out / "rec_a.npz").is_file() and (out / "rec_b.npz").is_file()
    csv = tmp_path / "one.csv"
    assert _cli(["track", str(a), "-o", str(csv), "--max-frames", "5", "--particles", "40"]) == 0
    assert csv.read_text().startswith("time,left_x,left_y,left_z")


def test_cli_calibration_size_mismatch(rec_folder: Path, tmp_path: Path, capsys) -> None:
    from bimimic.calibration.formats import read_calibration, write_opencv_yaml

    bad = tmp_path / "bad"
    shutil.copytree(rec_folder, bad)
    rig = read_calibration(bad / "calibration.yml")
    write_opencv_yaml(rig.scaled(0.5), bad / "calibration.yml")
    rc = _cli(["track", str(bad), "-o", str(tmp_path / "x.npz")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "calibration.yml" in err and "320x240" in err


def test_frame_size_checked_per_frame(rec_folder: Path) -> None:
    """A recording built from paths (no folder check) with the wrong frame size fails clearly."""
    import cv2

    from bimimic.capture.recording import open_recording

    def shrink(i, left, right):
        return cv2.resize(left, (320, 240)), cv2.resize(right, (320, 240))

    with pytest.raises(InputError, match="320x240.*calibration says 640x480"):
        track_recording(_EditedRecording(open_recording(rec_folder), shrink), FAST, max_frames=2)


@pytest.mark.parametrize("arm", ["left", "right"])
def test_fusion_ik_reaches_the_hand(arm: str) -> None:
    """Prioritized fusion's closed form puts the TCP exactly on the hand for every swivel,
    one swivel gives back the original arm, and the elbow flexion agrees with the body
    model's own swivel IK for the same wrist."""
    from bimimic.tracking.body.fk import forward_kinematics
    from bimimic.tracking.body.ik import arm_ik_swivel
    from bimimic.tracking.body.model import build_body_model
    from bimimic.tracking.fusion import arm_from_hand
    from bimimic.tracking.tracker import Q_COLUMNS

    body = build_body_model(1.7)
    rng = np.random.default_rng(4)
    cols = Q_COLUMNS[arm]
    lim = body.joint_limits[cols]
    q = np.zeros((20, 18))
    q[:, cols] = rng.uniform(lim[:, 0] + 0.2, lim[:, 1] - 0.2, (20, 4))
    pts = forward_kinematics(body, q).points
    sw = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    for k in range(20):
        hand = np.repeat(pts[f"{arm}_hand"][k][None], len(sw), axis=0)
        q4, _ = arm_from_hand(body, arm, hand, sw)
        qq = np.zeros((len(sw), 18))
        qq[:, cols] = q4
        p = forward_kinematics(body, qq).points
        np.testing.assert_allclose(p[f"{arm}_hand"], hand, atol=1e-9)
        best = np.linalg.norm(p[f"{arm}_elbow"] - pts[f"{arm}_elbow"][k], axis=1).argmin()
        assert np.abs(q4[best] - q[k, cols]).max() < np.radians(2.0)  # 1 deg swivel grid
        ref, _ = arm_ik_swivel(body, arm, pts[f"{arm}_wrist"][k][None], np.zeros(1))
        assert abs(ref[0, 3] - q4[best, 3]) < 1e-6  # the hand fixes the elbow flexion


def test_nearest_on_segment_against_brute_force() -> None:
    """The hand-axis point nearest to c_i equals a dense sampling of each segment."""
    from bimimic.tracking.likelihood import nearest_on_segment

    rng = np.random.default_rng(5)
    start, end = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    c = rng.normal(size=3) * 2.0
    got = nearest_on_segment(start, end, c)
    t = np.linspace(0.0, 1.0, 20001)
    dense = start[:, None] + t[None, :, None] * (end - start)[:, None]
    ref = dense[np.arange(50), np.linalg.norm(dense - c, axis=2).argmin(axis=1)]
    np.testing.assert_allclose(got, ref, atol=2e-4)
    # a degenerate segment is its point
    np.testing.assert_allclose(nearest_on_segment(start, start, c), start)


def test_hand_axis_options_still_track(rec_folder: Path) -> None:
    """hand_axis / hand_surface_radii / refine_depth come from a [tracking] table and still track."""
    from bimimic.capture.recording import open_recording

    opts = TrackerOptions.from_dict(
        {
            "likelihood": {"hand_axis": True, "hand_surface_radii": 0.785},
            "stereo": {"refine_depth": False},
            "filter": {"particles": 60, "layers": 1},
        }
    )
    assert opts.likelihood.hand_axis and not opts.stereo.refine_depth
    out = track_recording(open_recording(rec_folder), opts, seed=0, max_frames=8)
    err = _hand_errors(out, rec_folder)
    for arm in ("left", "right"):
        assert np.isfinite(err[arm][2:]).all()
        assert np.median(err[arm]) < 0.2, arm


def _torso_errors(out, folder: Path) -> np.ndarray:
    """(T,) distance (m) of the estimated body origin (shoulder midpoint) from the true one."""
    gt, _ = truth(folder)
    T = out.frames_expected
    P, G = out.positions.points, gt.points
    mid = 0.5 * (P["left_shoulder"] + P["right_shoulder"])
    return np.linalg.norm(mid - 0.5 * (G["left_shoulder"][:T] + G["right_shoulder"][:T]), axis=1)


def test_body_frame_hands_and_torso(tracked, rec_folder: Path) -> None:
    """Learning uses the hands relative to the estimated torso: both stay close to the truth."""
    _, gb = truth(rec_folder)
    e = np.concatenate(
        [
            np.linalg.norm(tracked.demo.arm(a).position - gb.arm(a).position[:40], axis=1)
            for a in ("left", "right")
        ]
    )
    assert np.nanmean(e) < 0.06  # measured 0.046-0.049 m (0.057-0.062 without the torso anchor)
    assert np.nanmean(_torso_errors(tracked, rec_folder)) < 0.025  # measured 0.011-0.012 m


def test_head_gate_keeps_the_torso_when_the_head_point_jumps(rec_folder: Path) -> None:
    """A head point ~25 cm nearer the cameras (here: the face shifted 5 px in the right
    image, as when a hand or the held glass merges with the face) is not the head: the
    anchored torso stays, where without the anchor it follows the wrong point."""
    from bimimic.calibration.rig import project
    from bimimic.capture.recording import open_recording

    rec = open_recording(rec_folder)
    gt, _ = truth(rec_folder)
    uv = np.round(project(rec.rig.right, gt.points["head"][:40])).astype(int)

    def edit(i, left, right):
        if i >= 15:
            u, v = uv[i]
            box = right[max(0, v - 45) : v + 90, max(0, u - 45) : u + 45]
            box[:] = np.roll(box, -5, axis=1)
        return left, right

    def torso_error(fo: FilterOptions) -> tuple[float, np.ndarray]:
        out = track_recording(_EditedRecording(rec, edit), TrackerOptions(filter=fo), seed=0)
        return float(np.nanmedian(_torso_errors(out, rec_folder)[20:])), out.observed["head"]

    err, head = torso_error(FilterOptions(particles=150, layers=1))
    assert err < 0.04  # measured 0.031 m (0.020 without the skin-region cue, 0.009 before it)
    assert np.isnan(head[20:, 0]).mean() > 0.8  # the jumped head point was rejected
    # control: without the anchor and its gate the torso follows the wrong head point
    off = FilterOptions(
        particles=150, layers=1, torso_anchor_s=0.0, head_anchor_gate_m=0.0, torso_velocity=True
    )
    assert torso_error(off)[0] > 0.1  # measured 0.22 m


def test_torso_prior_is_the_gaussian_around_the_anchor(rec_folder: Path) -> None:
    """The torso prior's log density differences match scipy's normal distributions."""
    from scipy.stats import norm

    from bimimic.capture.recording import open_recording
    from bimimic.tracking.tracker import BodyTracker

    fo = FilterOptions(torso_prior_m=0.03, torso_prior_yaw=0.15, torso_prior_after_s=0.5)
    tr = BodyTracker(open_recording(rec_folder).rig, 1.75, TrackerOptions(filter=fo), seed=0)
    rng = np.random.default_rng(3)
    anchor = np.array([0.05, -0.1, 2.1, 0.2])
    states = np.zeros((50, 12))
    states[:, :4] = anchor + rng.normal(0.0, [0.05, 0.05, 0.05, 0.3], (50, 4))
    states[:, 4:] = rng.normal(0.0, 1.0, (50, 8))  # the arms do not enter the torso prior
    tr._anchor, tr._anchor_n = anchor, 30  # 1 s of tracking at 30 fps
    ref = norm.logpdf(states[:, :3], anchor[:3], 0.03).sum(axis=1)
    ref += norm.logpdf(states[:, 3], anchor[3], 0.15)
    got = tr._torso_prior(states)
    np.testing.assert_allclose(got - got[0], ref - ref[0], rtol=1e-9, atol=1e-9)
    tr._anchor_n = 10  # before torso_prior_after_s the anchor still settles: no prior
    np.testing.assert_array_equal(tr._torso_prior(states), 0.0)


def test_hidden_head_with_hands_in_view_does_not_restart(rec_folder: Path) -> None:
    """The face and neck painted over from frame 8 on (as when both forearms are raised
    in front of it): while the hands are tracked the filter carries on; with the old rule
    (the head's absence alone restarts it) it starts again from the blobs left."""
    from bimimic.calibration.rig import project
    from bimimic.capture.recording import open_recording

    rec = open_recording(rec_folder)
    gt, _ = truth(rec_folder)

    def hide(i, left, right):
        if i >= 8:
            for img, cam in ((left, rec.rig.left), (right, rec.rig.right)):
                u, v = np.round(project(cam, gt.points["head"][i][None])[0]).astype(int)
                img[max(0, v - 60) : v + 75, max(0, u - 45) : u + 45] = 128
        return left, right

    def run(needs_hands_lost: bool):
        fo = FilterOptions(
            particles=150, layers=1, reinit_after=10, reinit_needs_hands_lost=needs_hands_lost
        )
        out = track_recording(_EditedRecording(rec, hide), TrackerOptions(filter=fo), seed=0)
        return out, _hand_errors(out, rec_folder)

    out, e = run(True)
    assert np.isnan(out.observed["head"][12:, 0]).all()  # the head is really gone
    for arm in ("left", "right"):
        assert out.demo.arm(arm).valid[20:].all()
        assert np.nanmean(e[arm][20:]) < 0.06
    head_err = np.linalg.norm(out.positions.points["head"] - gt.points["head"][:40], axis=1)
    assert np.nanmax(head_err[8:]) < 0.05  # measured 0.01 m
    # control, the old rule: it restarts at frame ~19 and takes a hand for the head
    old, e_old = run(False)
    head_old = np.linalg.norm(old.positions.points["head"] - gt.points["head"][:40], axis=1)
    assert np.nanmedian(head_old[22:]) > 0.2  # measured 0.22-0.50 m
    # measured 0.47-0.74 m, then lost; 0.18 m since the restart's first look takes a
    # hand found as a speck again in the person's colours (identity.person_look_specks)
    assert np.nanmean(e_old["left"][20:]) > 0.1


def _board_late_errors(tmp_path: Path, static_layer: bool) -> list[float]:
    """Right-hand error (m) over frames 25-39 of the board recording, tracker seeds 0-2."""
    from bimimic.capture.recording import open_recording

    folder = make_recording(tmp_path / "board", frames=40, objects=False, box_behind="right")
    rec = open_recording(folder)
    opts = TrackerOptions.from_dict(
        {"identity": {"static_layer": static_layer}, "filter": {"particles": 150, "layers": 1}}
    )
    out = []
    for seed in (0, 1, 2):
        e = _hand_errors(track_recording(rec, opts, seed=seed), folder)["right"]
        out.append(float(np.nanmean(e[25:])))
    return out


def test_a_hand_before_a_skin_coloured_board_is_lost_without_the_static_layer(
    tmp_path: Path,
) -> None:
    """The right hand starts in front of a skin-coloured wooden board 0.8 m behind it: one
    blob with it, so static background from the first frame; without the static layer
    the arm is left to chance and tracks the wrong point (measured 0.45-0.48 m)."""
    assert min(_board_late_errors(tmp_path, False)) > 0.25


@pytest.mark.xfail(
    strict=True,
    reason="known limit (docs/TRACKING.md): the static layer's points for this arm lie "
    "0.2-0.4 m off the hand from its first look on and the track keeps to them, "
    "0.36-0.43 m off under tracker seeds 0-2; an earlier version passed under seed 0 only",
)
def test_a_hand_before_a_skin_coloured_board_is_found_by_its_disparity(tmp_path: Path) -> None:
    """With the static layer the hand is found by its disparity under every tracker seed."""
    assert max(_board_late_errors(tmp_path, True)) < 0.1


def test_a_hand_touching_a_skin_coloured_box_at_the_start_is_found_in_the_persons_colours(
    tmp_path: Path,
) -> None:
    """The right hand starts in front of a cardboard box in IVT's skin range: one blob with
    it, too large for a hand, so the first look misses it and all of it starts as static
    background.  In the person's own colours, learnt from the face, the box drops out and
    the hand is found on the first frame (measured 0.05-0.06 m over frames 0-9 under seeds
    0-2); without that second look the arm is left to chance until the static layer finds
    the hand (0.19-0.47 m)."""
    from bimimic.capture.recording import open_recording

    folder = make_recording(
        tmp_path / "box",
        frames=10,
        objects=False,
        box_behind="right",
        box_kind="cardboard",
        box_seed=1,
    )
    rec = open_recording(folder)
    err = {}
    for look in (True, False):
        opts = TrackerOptions.from_dict(
            {"identity": {"person_skin_look": look}, "filter": {"particles": 150, "layers": 1}}
        )
        err[look] = [
            float(np.nanmean(_hand_errors(track_recording(rec, opts, seed=s), folder)["right"]))
            for s in (0, 1)
        ]
    assert min(err[False]) > 0.15  # the control: the scene hides the hand at the start
    assert max(err[True]) < 0.08


def test_short_recording_within_the_targets(rec_folder: Path, tracked) -> None:
    """The issue's targets on this 40-frame recording: mean hand error <= 25 mm and
    shoulder / elbow MAE <= 5 deg (over 3 tracker seeds; no swaps: the test above).  Measured
    21.1 / 22.5 / 24.2 mm and 3.0-5.3 deg per joint at 150 particles x 1 layer; the
    benchmark's hard recordings do not meet them (docs/TRACKING.md)."""
    from bimimic.capture.recording import open_recording

    _, gb = truth(rec_folder)
    rec = open_recording(rec_folder)
    hand, angles = [], []
    for seed in (0, 1, 2):
        out = tracked if seed == 0 else track_recording(rec, FAST, seed=seed)
        e = _hand_errors(out, rec_folder)
        hand.append(np.nanmean(np.concatenate([e["left"], e["right"]])))
        for arm in ("left", "right"):
            names = list(gb.arm(arm).joint_names)
            true = gb.arm(arm).joints[:40, [names.index(n) for n in ARM_STATE_JOINTS]]
            angles.append(np.degrees(np.abs(out.demo.arm(arm).joints - true)))
    assert np.mean(hand) <= 0.025 and max(hand) < 0.03
    mae = np.nanmean(np.concatenate(angles), axis=0)  # per joint, theta3..theta6
    assert np.all(mae <= 5.0), mae


def test_the_first_look_releases_only_the_persons_colours_of_its_blobs(rec_folder: Path) -> None:
    """A hand's blob at initialisation that holds part of a skin-coloured box leaves the
    static map only where it has the person's colours: the box's part stays background.
    Without person masks the whole box (+4 px) is released, as before."""
    from bimimic.capture.recording import open_recording
    from bimimic.tracking.blobs import StereoBlobs
    from bimimic.tracking.skin import Blobs
    from bimimic.tracking.tracker import BodyTracker

    rec = open_recording(rec_folder)
    w, h = rec.rig.left.size
    blob = Blobs(np.array([[120.0, 110.0]]), np.array([2000.0]), np.array([[100, 90, 40, 40]]))
    obs = StereoBlobs(
        np.zeros((1, 3)),
        np.array([0]),
        np.array([0]),
        np.array([2000.0]),
        np.zeros(1),
        np.full(1, 0.05),
        np.ones(1),
    )
    person = np.zeros((h, w), np.uint8)
    person[90:130, 100:120] = 255  # the hand: the box's left half
    for masks in (None, (person, person)):
        tr = BodyTracker(rec.rig, rec.meta["body_height_m"], TrackerOptions(), 0, rec.fps)
        tr._persist = [np.full((h, w), 90, np.uint16) for _ in range(2)]
        tr._static_skin = np.ones((h, w), bool)
        tr._release_blobs((blob, blob), obs, {"left": 0}, masks)
        for cam in (0, 1):
            assert np.all(tr._persist[cam][90:130, 100:120] == 0)  # the hand is released
            box_part = tr._persist[cam][90:130, 121:140]
            assert np.all(box_part == 0) if masks is None else np.all(box_part == 90)
        assert tr._static_skin[100, 130] == (masks is not None)
        assert tr._persist[0][200, 300] == 90  # outside the box nothing changes


def test_a_hand_hidden_behind_a_bottle_does_not_stray_onto_the_neck(tmp_path: Path) -> None:
    """Synthetic seed 11, pouring no. 5 (as the benchmark renders it): from frame ~66 the
    left hand is behind the bottle in the left view.  With the skin-region term still
    asked there, the particles that strayed onto the neck won and the track took a piece
    of the neck (0.40-0.46 m off over frames 75-89 under tracker seeds 0-2); with no term
    in the view that does not see the hand, it stays (0.02-0.03 m).  The torso fit at the
    start and the yaw from the shoulders' depth (defaults since) start or turn this
    recording's torso elsewhere, and the control then no longer strays (0.035 m with the
    yaw): both are off in both arms of this test, which is about the term."""
    from bimimic.capture.recording import open_recording

    folder = make_recording(tmp_path / "p05", "pouring", 11, frames=90, demo_no=5, benchmark=True)
    rec = open_recording(folder)

    def late_error(skip: bool, seed: int) -> float:
        opts = TrackerOptions.from_dict(
            {
                "likelihood": {"region_skip_hidden": skip},
                "identity": {"torso_fit_at_start": False},
                "filter": {"shoulder_yaw": False},
            }
        )
        return float(
            np.nanmean(_hand_errors(track_recording(rec, opts, seed=seed), folder)["left"][75:])
        )

    assert late_error(False, 0) > 0.25  # the control: the scene does what it should
    assert max(late_error(True, s) for s in (0, 1)) < 0.06


def test_a_hand_taken_from_a_board_at_the_start_is_handed_over_once_it_moves(
    tmp_path: Path,
) -> None:
    """Synthetic seed 16, pouring no. 1 (as the benchmark renders it): the right arm cuts a
    skin-coloured board behind it into two hand-sized pieces, and the first look takes
    one of them, 0.32 m from the hand, for the right hand.  The real hand starts as static
    background and, once it moves, is a blob the track never takes (0.52-0.53 m off over
    frames 45-59 under tracker seeds 0-2).  A track that has not moved since the start is handed over to a
    moving, free, hand-sized point on its side (0.02-0.03 m)."""
    from bimimic.capture.recording import open_recording

    folder = make_recording(tmp_path / "p01", "pouring", 16, frames=60, demo_no=1, benchmark=True)
    rec = open_recording(folder)

    def late_error(handover_s: float, seed: int) -> float:
        return _late_error(rec, folder, {"identity": {"still_handover_s": handover_s}}, seed)

    assert late_error(0.0, 0) > 0.3  # the control: the board's piece all along
    assert max(late_error(1.0, s) for s in (0, 1)) < 0.1


def test_a_still_hand_before_the_board_the_start_took_is_handed_over(tmp_path: Path) -> None:
    """Synthetic seed 9300, pouring no. 3 (as the benchmark renders it): at the first frame
    the right hand's right-view blob is one with a striped board behind it (3,800 px
    against 2,310), and the start takes the board's pair, 0.25 m behind the hand.  From
    frame ~6 the hand is a free pair of its own, 4-5 cm from the truth, but it stays
    still, so it is static skin, and the hand-over since the start waits for fresh skin;
    once the hand moves, the board piece's point moves too, and the window has closed.
    A free point 15 cm or more in front of a track still since the start is taken though
    it is static skin (the real hand in front of the board): over frames 42-49, 0.33 m
    off without it under tracker seeds 1-2 (0.11 m under seed 0, where the arm drifts part
    of the way back), 0.016-0.019 m with it under seeds 0-2."""
    from bimimic.capture.recording import open_recording

    folder = make_recording(tmp_path / "p03", "pouring", 9300, frames=50, demo_no=3, benchmark=True)
    rec = open_recording(folder)

    def late_error(front_m: float, seed: int) -> float:
        return _late_error(rec, folder, {"identity": {"still_front_m": front_m}}, seed, 42)

    assert late_error(0.0, 1) > 0.2  # the control: the board's piece all along
    assert max(late_error(0.15, s) for s in (0, 1)) < 0.06
    assert TrackerOptions().identity.still_front_m == 0.15


def test_a_start_hand_merged_with_a_board_is_cut_out_along_its_outline(tmp_path: Path) -> None:
    """Synthetic seed 2000, unscrewing no. 5 (as the benchmark renders it): the right hand
    rests, for its first 78 frames, in front of a pink board between arm and torso, one
    blob with it in both views (0.045 H, where a hand's is at most 0.028 H), its centroid
    28 px high and its pair 19 cm too deep.  Without the cut the track stays on that
    point (measured 0.16-0.17 m over frames 5-39 under tracker seeds 0-2, though the start
    is checked against a second).  Cut along the grey edges inside the blob, the hand is
    a piece of its own in each view, paired at its depth (5 mm under seeds 0-2)."""
    from bimimic.capture.recording import open_recording

    folder = make_recording(
        tmp_path / "u05", "unscrewing", 2000, frames=40, demo_no=5, benchmark=True
    )
    rec = open_recording(folder)

    def error(cut: bool, seed: int) -> float:
        opts = {"identity": {"edge_cut_at_start": cut}}
        e = _hand_errors(track_recording(rec, TrackerOptions.from_dict(opts), seed=seed), folder)
        return float(np.nanmean(e["right"][5:]))

    assert error(False, 0) > 0.1  # the control: the merged blob's point all along
    assert max(error(True, s) for s in (0, 1)) < 0.03


def test_a_hand_track_come_to_rest_on_a_board_is_handed_over_to_the_moving_hand(
    tmp_path: Path,
) -> None:
    """Synthetic seed 13, pouring no. 2 (as the benchmark renders it): the right hand's blob
    at the start is one with a striped, skin-coloured board between arm and torso, and
    its point (0.22 m off, at the board's depth) drifts onto the board within 12 frames
    and stays there: the board, released with the hand's blob, is kept as the person's
    skin near the estimate.  The track moved, so the stillness since the start never
    counts (0.5-0.6 m off over frames 48-59).  A track that came to rest, on skin that has
    been skin since the first frame, is handed over like one that never moved: at frame
    ~42 or ~55 (tracker seeds 1 and 0; when depends on the packages' last bits), then
    within a centimetre.  The start's check and its cut along the edges are off in both:
    either finds this hand from the start (tests/test_start_check.py), and this test is
    about the hand-over."""
    from bimimic.capture.recording import open_recording

    folder = make_recording(tmp_path / "p02", "pouring", 13, frames=75, demo_no=2, benchmark=True)
    rec = open_recording(folder)

    def late_error(again_s: float, seed: int) -> float:
        opts = {
            "identity": {
                "still_again_s": again_s,
                "start_check_s": 0.0,
                "edge_cut_at_start": False,
            }
        }
        return _late_error(rec, folder, opts, seed, 60)

    assert late_error(0.0, 0) > 0.3  # the control: the board all along
    assert max(late_error(0.5, s) for s in (0, 1)) < 0.06
    assert TrackerOptions().identity.still_again_s == 0.5


def test_a_hand_at_rest_in_front_of_a_board_keeps_its_track(tmp_path: Path) -> None:
    """Synthetic seed 32, pouring no. 1 (as the benchmark renders it): the left hand rests
    from frame ~22 in front of a skin-coloured board that has been skin since the first
    frame, 4 cm from its point, while a free piece of skin shows up behind the torso.
    Handed over to it, the hand was 0.21-0.35 m off from frame 53 on; the point a track
    come to rest is handed over to must lie 15 cm or more in front of it (body frame:
    skin-coloured background is behind the person), so it keeps its track."""
    from bimimic.capture.recording import open_recording

    folder = make_recording(tmp_path / "p01", "pouring", 32, frames=60, demo_no=1, benchmark=True)
    rec = open_recording(folder)
    e = _hand_errors(track_recording(rec, TrackerOptions(), seed=0), folder)
    assert float(np.nanmean(e["left"][54:])) < 0.1


def test_skin_since_the_first_frame_is_what_stayed_skin_in_every_frame(rec_folder: Path) -> None:
    """The left image's map of skin since the first frame: the first frame's skin, less
    every pixel that was not skin in a later frame; a frame with no skin at all (a
    dropout) changes nothing."""
    from bimimic.capture.recording import open_recording
    from bimimic.tracking.tracker import BodyTracker

    rec = open_recording(rec_folder)
    w, h = rec.rig.left.size
    tr = BodyTracker(rec.rig, rec.meta["body_height_m"], TrackerOptions(), 0, rec.fps)
    wall = np.full((h, w, 3), 60, np.uint8)
    skin = (110, 130, 180)  # BGR, inside IVT's skin range
    first, later = wall.copy(), wall.copy()
    first[100:160, 100:200] = skin
    later[100:160, 150:260] = skin
    for img in (first, wall, later):
        tr.cues(img, img)
    kept = tr._skin_since_first
    assert kept[130, 170] and kept[110, 190]  # skin in both frames with skin
    assert not kept[130, 120]  # skin first, then not
    assert not kept[130, 240]  # skin only later
    assert kept.sum() < 60 * 50


def test_hands_inside_a_blob_of_clothes_at_the_start_are_found_in_the_persons_colours(
    tmp_path: Path,
) -> None:
    """Synthetic seed 17, pick-and-place no. 3 (as the benchmark renders it): a greyish-pink shirt
    and sleeves lie in IVT's skin range, so the first look sees head, torso, arms and hands
    as one blob and takes two specks (radius < 0.012 H) for the hands; the big blob becomes
    static background and the real hands stay unseen (0.20-0.58 m off over frames 10-19
    under tracker seeds 0-1).  A speck counts as a missing hand for the second look in the
    person's own colours, where the shirt drops out (0.02-0.06 m).  The colour split at the
    start (``colour_split_at_start``, a default since) finds the hands at once here, so it
    is off in both arms of the test, which is about the specks."""
    from bimimic.capture.recording import open_recording

    folder = make_recording(
        tmp_path / "pp03", "pick-and-place", 17, frames=20, demo_no=3, benchmark=True
    )
    rec = open_recording(folder)

    def late_error(identity: dict, seed: int) -> float:
        opts = TrackerOptions.from_dict({"identity": identity})
        e = _hand_errors(track_recording(rec, opts, seed=seed), folder)
        return float(max(np.nanmean(e[a][10:]) for a in ("left", "right")))

    def specks(on: bool) -> dict:
        return {"person_look_specks": on, "colour_split_at_start": False}

    assert late_error(specks(False), 0) > 0.3  # the control: the first look's specks
    assert max(late_error(specks(True), s) for s in (0, 1)) < 0.1
    assert late_error({}, 0) < 0.1  # the defaults


def _yaw_errors_deg(out, rec, folder: Path) -> np.ndarray:
    """Per frame, the estimated torso's yaw minus the true one (deg), from the shoulders'
    line about the left camera's vertical."""
    gt, _ = truth(folder)
    T = out.frames_expected

    def yaw(points: dict) -> np.ndarray:
        d = (points["left_shoulder"][:T] - points["right_shoulder"][:T]) @ rec.rig.left.R.T
        return np.degrees(np.arctan2(d[:, 2], d[:, 0]))

    return yaw(out.positions.points) - yaw(gt.points)


def test_a_turned_body_is_turned_by_its_shoulders_depth(tmp_path: Path) -> None:
    """Synthetic seed 12, pouring no. 1 (as the benchmark renders it): the person stands
    turned by 18.4 deg.  The torso and head are rotationally symmetric, so only the
    shoulders show it, by about one pixel of disparity each; the filter kept the body
    facing the cameras (19 deg off over frames 85-99).  The sleeves' outer edges below
    both shoulders, in both views, give each shoulder's depth, and their difference the
    yaw (1.1-1.5 deg off under tracker seeds 0 and 1)."""
    from bimimic.capture.recording import open_recording

    folder = make_recording(tmp_path / "p01", "pouring", 12, frames=100, demo_no=1, benchmark=True)
    rec = open_recording(folder)

    def late_yaw_error(on: bool, seed: int) -> float:
        opts = TrackerOptions.from_dict({"filter": {"shoulder_yaw": on}})
        out = track_recording(rec, opts, seed=seed)
        return float(np.nanmean(np.abs(_yaw_errors_deg(out, rec, folder)[85:])))

    assert late_yaw_error(False, 0) > 10.0  # the control: facing the cameras
    assert max(late_yaw_error(True, s) for s in (0, 1)) < 4.0
    assert TrackerOptions().filter.shoulder_yaw


def test_a_measured_build_in_recording_toml_gives_the_persons_angles(tmp_path: Path) -> None:
    """Synthesis seed 7006, pouring no. 3, whose person has a hand 0.94 and shoulders 0.92
    times Winter's (``bimimic synth --proportions 0.05``; docs/TRACKING.md "A person's own
    build").  From the height alone the tracker reaches the same hands with other angles:
    9.5 deg mean over theta3..theta6 of both arms (150 frames, tracker seed 0).  With the
    measured lengths in recording.toml's ``[body]``: 6.4 deg (nos. 1 and 2: 6.2 -> 5.3
    and 6.4 -> 5.4 deg)."""
    import tomllib

    from bimimic.capture.recording import open_recording
    from bimimic.tracking.body.model import LENGTH_RATIOS, RATIOS

    folder = make_recording(
        tmp_path / "p02",
        "pouring",
        7006,
        frames=150,
        demo_no=3,
        benchmark=True,
        proportions_sd=0.05,
    )
    meta = tomllib.loads((folder / "recording.toml").read_text())
    H, own = meta["body_height_m"], meta["proportions"]
    _, gb = truth(folder)

    def mean_angle_error(out) -> float:
        errors = []
        for arm in ("left", "right"):
            names = list(gb.arm(arm).joint_names)
            true = gb.arm(arm).joints[:150, [names.index(n) for n in ARM_STATE_JOINTS]]
            errors.append(np.abs(out.demo.arm(arm).joints - true))
        return float(np.degrees(np.nanmean(np.concatenate(errors))))

    plain = track_recording(open_recording(folder), seed=0)
    assert "body_proportions" not in plain.demo.meta
    # what a user writes after measuring the demonstrator
    lengths = {k: RATIOS[r] * H * own[r] for k, r in LENGTH_RATIOS.items()}
    with open(folder / "recording.toml", "a") as fh:
        fh.write("\n[body]\n" + "".join(f"{k} = {v}\n" for k, v in lengths.items()))
    measured = track_recording(open_recording(folder), seed=0)
    assert measured.demo.meta["body_proportions"] == pytest.approx(own)
    assert mean_angle_error(plain) > 8.0
    assert mean_angle_error(measured) < 0.8 * mean_angle_error(plain)


def test_bad_body_lengths_name_recording_toml(rec_folder: Path, tmp_path: Path) -> None:
    from bimimic.capture.recording import BODY_LENGTH_KEYS, open_recording
    from bimimic.tracking.body.model import LENGTH_RATIOS

    assert set(BODY_LENGTH_KEYS) == set(LENGTH_RATIOS)  # what capture reads, the model takes

    for body, words in (
        ("shin_m = 0.4", "[body] unknown keys ['shin_m']"),
        ("forearm_m = -0.2", "[body] forearm_m must be a length in 0.02..1.0 m"),
        ('forearm_m = "long"', "[body] forearm_m must be a length"),
    ):
        folder = tmp_path / f"bad{len(words)}"
        shutil.copytree(rec_folder, folder)
        with open(folder / "recording.toml", "a") as fh:
            fh.write(f"\n[body]\n{body}\n")
        with pytest.raises(InputError, match=re.escape(words)) as err:
            open_recording(folder)
        assert "recording.toml" in str(err.value)
    # a length that is no person's at this height: an error before any frame is tracked
    folder = tmp_path / "giant"
    shutil.copytree(rec_folder, folder)
    with open(folder / "recording.toml", "a") as fh:
        fh.write("\n[body]\nupper_arm_m = 0.95\n")
    with pytest.raises(InputError, match=r"times Winter's") as err:
        track_recording(open_recording(folder), FAST, seed=0)
    assert "recording.toml" in str(err.value)


def test_a_diverging_rig_pairs_the_hands_where_the_head_says_the_person_is(
    tmp_path: Path,
) -> None:
    """Synthesis seed 7008, pick-and-place no. 2, through a rig of cameras 0.2 m apart and
    each turned 3 deg outward (``SynthOptions(baseline_m=0.2, toe_in_deg=-3)``): the person,
    at 2.7 m, has negative disparity.  With no depth window at the first frame the hands'
    blobs pair crosswise, at depths that such a rig makes plausible, the real head
    explains no hand, and a small skin-coloured thing 0.6 m off was taken for the head
    (a blob of the real background frame, whose pair keeps the ARMAR-III rig's disparity
    and so lands near the person through this rig):
    head 617 / 615 mm off over the first 30 frames (tracker seeds 0 / 1).  The head-sized
    pair tried with the blobs paired again in its own depth window
    (``identity.sized_head_look``): 7.6 / 8.3 mm, hands 42-45 and 23 mm.  Turned inward
    instead (3 deg), the same demonstration starts right either way (head 11 / 13 mm)."""
    from bimimic.capture.recording import open_recording

    folder = make_recording(
        tmp_path / "pnp02",
        "pick-and-place",
        7008,
        frames=30,
        demo_no=2,
        benchmark=True,
        baseline_m=0.2,
        toe_in_deg=-3.0,
    )
    rec = open_recording(folder)
    R, T = rec.rig.relative_pose
    assert np.linalg.norm(T) == pytest.approx(0.2) and R[0, 2] == pytest.approx(
        -np.sin(np.radians(6.0))
    )
    gt, _ = truth(folder)

    def head_error(on: bool) -> float:
        opts = TrackerOptions.from_dict({"identity": {"sized_head_look": on}})
        head = track_recording(rec, opts, seed=0).positions.points["head"]
        return float(np.nanmean(np.linalg.norm(head - gt.points["head"][:30], axis=1)))

    assert head_error(False) > 0.3  # the control: a head taken from the background
    assert head_error(True) < 0.03
    assert TrackerOptions().identity.sized_head_look
