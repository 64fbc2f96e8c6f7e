"""Tracker options: one dataclass per stage (Sec. 4, after Azad et al.).

Every field has a default that works on the shipped 640x480 ARMAR-III rig;
``TrackerOptions.from_dict`` builds the whole set from a ``[tracking]``
config table (unknown keys are rejected by :func:`bimimic.config.section`).
Pixel sizes are given for a 640-px-wide image: the tracker scales them to
its rig's images (:meth:`TrackerOptions.scaled_to_width`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any


@dataclass
class SkinOptions:
    """HSV skin ranges; the default is IVT's ``skin 1 16 20 128 25 255``."""

    hue_centre: int = 1  # OpenCV hue scale 0..179, wraps around 0
    hue_tolerance: int = 16
    sat_min: int = 20
    sat_max: int = 128
    val_min: int = 25
    val_max: int = 255
    open_kernel: int = 5  # removes speckle and thin lines (px, 0 = off)
    close_kernel: int = 5  # fills holes in a hand (px, 0 = off)
    min_area: int = 60  # px, smaller components are noise
    max_area: int = 60000  # px, larger ones are background (a wall, a table)
    max_blobs: int = 12  # the largest ones are kept per image
    #: pixels skin-coloured this long without a break are static background (0 = off)
    static_skin_s: float = 1.0
    #: after initialisation, narrow hue and saturation to the face's colour
    #: (``skin.person_skin``): median +- person_sigmas robust std, with floors
    person: bool = True
    person_sigmas: float = 3.0
    person_hue_floor: float = 6.0  # half widths at least
    person_sat_floor: float = 25.0
    person_grow_px: int = 3  # IVT-range pixels this near the person's colour are kept


@dataclass
class StereoMatchOptions:
    """Blob correspondence between the two images (epipolar + size + depth)."""

    max_epipolar_px: float = 20.0
    max_area_ratio: float = 3.0  # larger / smaller
    max_aspect_ratio: float = 4.0  # of the bounding boxes' w/h, larger / smaller (a hand merged with a held object in one view changes shape)
    min_depth_m: float = 0.4
    max_depth_m: float = 5.0
    #: depth of each pair from the median of the centroid, skin-mask NCC and
    #: grey NCC disparities (blobs.refine_stereo_depth); False: centroids only
    refine_depth: bool = True
    refine_search_px: int = 12  # NCC search along the rows around the centroids' disparity
    refine_rows_px: int = 4  # and across them (the rig is row-aligned to a few px)
    #: a pair whose blobs differ in area by this ratio (one merged with
    #: background skin in its view) takes its depth from the smaller blob's
    #: grey NCC along its own epipolar line, where that is nearer
    #: (blobs.lopsided_depths); 0 = off, the default: better points, but the
    #: tracking as a whole moved both ways (1.4 and 1.8 measured, docs/TRACKING.md)
    lopsided_ratio: float = 0.0
    #: pairs must lie within arm's reach + this in front of the person's depth
    #: (the head's at initialisation, the torso's while tracking) and at most
    #: ``window_behind_m`` behind it; False: only min/max_depth_m
    depth_window: bool = True
    #: a compact blob with no pair whose other view merged it with background
    #: skin gets a point from its grey NCC along the epipolar line
    #: (blobs.one_view_pairs)
    one_view: bool = True
    one_view_min_ncc: float = 0.6
    one_view_min_growth: float = 1.25  # the other view's blob there, against this one
    one_view_min_area_px: float = 150.0
    one_view_max_elongation: float = 3.0
    one_view_min_overlap: float = 0.6  # of its skin pixels that land on skin in the other view
    #: its point must lie this far in front of the person's depth (the head's
    #: at initialisation, the torso's while tracking)
    one_view_front_m: float = 0.1
    #: and its metric radius within these fractions of the body height (a hand's)
    one_view_radius_h: tuple[float, float] = (0.017, 0.04)
    #: the depth window's reach in front of and behind the person (``depth_window``)
    window_front_m: float = 0.25
    window_behind_m: float = 0.5

    def __post_init__(self) -> None:
        r = self.one_view_radius_h
        r = tuple(r) if isinstance(r, (list, tuple)) else (r,)
        if len(r) != 2 or not 0 <= r[0] < r[1]:
            raise ValueError(f"one_view_radius_h must be two numbers 0 <= low < high, got {r!r}")
        self.one_view_radius_h = (float(r[0]), float(r[1]))
        if not 0 < self.one_view_min_growth:
            raise ValueError(f"one_view_min_growth must be > 0, got {self.one_view_min_growth}")
        if not (self.lopsided_ratio == 0 or self.lopsided_ratio >= 1):
            raise ValueError(f"lopsided_ratio must be >= 1 (0 = off), got {self.lopsided_ratio}")


@dataclass
class IdentityOptions:
    """Constant-velocity Kalman filters that keep head / hand identities."""

    gate_m: float = 0.25  # a point further than this from the prediction is not that entity
    #: the gate of an unseen track grows by 10 % per frame up to this factor
    gate_growth_max: float = 1.5
    #: the assignment may leave an entity unmatched (at the cost of its gate)
    #: rather than give it the other hand's point so that all are matched
    unmatched_option: bool = True
    #: pair the hand blobs again with the model's head and neck cut out of the
    #: masks where a hand is near the head (a hand merged with the face)
    split_head: bool = True
    #: a piece left of the cut-out face is a tracked hand's only within this of
    #: the body model's predicted hand
    split_near_m: float = 0.12
    #: touching hands' blob is cut into two hands where its distance transform
    #: shows two cores (``tracking.merged``); the pieces follow ``split_near_m``
    split_touching: bool = True
    #: at initialisation, where the head found is not head-sized, large blobs with
    #: 2-3 distance-transform cores are cut and the head looked for again (a
    #: skin-coloured poster touching the face)
    split_at_start: bool = True
    #: at initialisation, hands not found are looked for again in the person's
    #: own skin colours, once the face has given them (a hand touching a
    #: skin-coloured box is one blob with it in the default range)
    person_skin_look: bool = True
    #: ... also for a hand that the first look found as a speck (radius under
    #: ``speck_radius_h``): the real hands were inside a blob of clothes in
    #: IVT's range, which then became static background
    person_look_specks: bool = True
    #: a hand track whose point has stayed within ``still_m`` of where it started
    #: for this long (s) is handed over to a free, compact, hand-sized point on its
    #: side within reach, on fresh (not static) skin, seen ``handover_frames``
    #: frames running: the start took a piece of skin-coloured background, and the
    #: real hand, static background itself at the first frame, appears once it
    #: moves (0 = off; a board piece's point wanders 3-4 cm as the arm cuts it)
    still_handover_s: float = 1.0
    still_m: float = 0.08
    #: ... and a track that moved and then stayed within ``still_m`` for this
    #: long (s), on skin that has been skin since the first frame, to a point
    #: 15 cm or more in front of it (body frame): the start's point drifted from
    #: a merged blob's centre onto the skin-coloured board behind the hand,
    #: which the track then keeps as the person's skin (0 = off: only the
    #: stillness since the start counts; 1 s until the 17th session, 0.5 s fixed
    #: two recordings of 165 and changed no other, docs/TRACKING.md)
    still_again_s: float = 0.5
    handover_frames: int = 3
    #: a track still since the start is handed over to a point on static skin
    #: too where that point lies this far (m) or more in front of it (body
    #: frame): the real hand, still itself, is static skin, and the board the
    #: start took lies behind it (0 = off; the 15 cm of ``still_again_s``)
    still_front_m: float = 0.15
    #: the blobs picked at initialisation leave the static map only where they
    #: have the person's own colours (not the piece of a box a hand merged with)
    release_person_skin: bool = True
    #: at initialisation, where the head found has no hand (or no head is found),
    #: the large blobs are split in two by colour (``tracking.clothes``) and head
    #: and hands looked for in each colour: clothes in the skin range made the
    #: person one blob
    colour_split_at_start: bool = True
    #: at initialisation, the torso is searched for by its outline (the gradient
    #: cue on the torso, neck and head contours, ``tracking.torso_fit``) round
    #: every head-sized-or-smaller pair; where another candidate's outline beats
    #: the chosen head's by ``torso_fit_margin``, its torso is taken instead; a
    #: head point 6-12 cm off its fitted torso's head (or further, on its ray)
    #: starts the particles and the head's track at the fit and is no head point
    #: until it stays near the model's head (a board beside the face, a hand
    #: taken for the face, a head pair at a wrong depth)
    torso_fit_at_start: bool = True
    torso_fit_margin: float = 0.1
    #: the torso is also fitted round points this far (m) above the chosen head,
    #: and taken by the same margin (a hand taken for a face that is one blob
    #: with the boards beside it, no candidate itself)
    torso_fit_above_m: tuple[float, ...] = (0.3, 0.6)
    #: a pair too large for a head (a person in skin-coloured clothes is one
    #: blob) is a guess too, searched round on the dense grid (``torso_fit.DENSE``)
    torso_fit_large: bool = True
    #: where the chosen head's own fit lands more than 12 cm off it and off its ray,
    #: that outline is taken if it beats the torso right under the head by the margin
    torso_fit_away: bool = True
    #: the metric radius (a disc of the blob's area) of a face with neck, / H
    head_radius_h: tuple[float, float] = (0.045, 0.08)
    #: at initialisation, where the head found is not head-sized and no cut gives
    #: a head-sized one, every large blob is cut to its largest inscribed disc and
    #: the head looked for again among those (a face merged with a box behind it
    #: on both sides), the face disc's metric radius / H within ``disc_radius_h``
    disc_at_start: bool = True
    #: at initialisation, where the head found is not head-sized and no cut gives
    #: one, each head-sized pair is tried with the blobs paired again in its own
    #: depth window (hands paired crosswise on a wide or converging rig)
    sized_head_look: bool = True
    disc_radius_h: tuple[float, float] = (0.035, 0.07)
    #: at initialisation, a head pair whose two blobs' areas differ by more than
    #: this ratio merged with something in one view (a face's blobs agree within
    #: 1.35 on the tuning renders' first frames, 1.63 for a face merged with a
    #: box in one view) and is cut as a head that is not head-sized is (0 = off)
    head_area_ratio: float = 1.5
    #: depth noise (Kalman measurement) of a piece left of the cut-out face:
    #: the head and neck cut out cover different parts of a hand ~30 cm in
    #: front of them in the two views, so the pieces' disparity is off by
    #: pixels; 1 m = their depth is hardly used, the track's own carries on
    face_piece_depth_noise_m: float = 1.0
    #: a hand near the face is also looked for by its disparity: the skin
    #: pixels that match the right image better at a hand's depth than at the
    #: face's (tracking.depth_layers); "off", "add" (one more piece) or
    #: "replace" (the face's cut-out pieces are dropped where it finds the hand)
    face_layer: str = "replace"
    #: a face-layer point within this (m) of a hand-sized whole pair is dropped:
    #: the hand's own blob is seen (0 = off)
    face_layer_defer_m: float = 0.12
    #: a hand in front of skin-coloured background (static skin) is looked for
    #: by its disparity too, around a tracked hand and, for an arm without a
    #: hand, in the background skin within its reach (tracking.depth_layers)
    static_layer: bool = True
    process_noise: float = 2.0  # m/s^2 white acceleration (std)
    measurement_noise_m: float = 0.015  # across the view (x, y of the left camera)
    depth_noise_m: float = 0.03  # along it (z)
    #: a hand's c_i is its Kalman-filtered position, not the raw triangulated point
    filtered_points: bool = True
    model_weight: float = 0.5  # blend of body-model and Kalman prediction for hands
    lost_after: int = 15  # frames without a match before the track is dropped
    merge_area_ratio: float = 1.4  # a blob this much larger than a hand may hold both hands
    #: ... if both predicted hands lie within this of it (and of each other, x2)
    touch_m: float = 0.12
    #: a blob both hands share: "centroid" = it is both hands' c_i; "drop" = neither's
    shared_blob: str = "drop"
    head_merge_ratio: float = 1.35  # a head blob this much larger than usual holds a hand too
    #: a tracked hand takes a blob of a smaller metric radius than this (a
    #: fraction of the body height: 2 cm at 1.7 m, where a hand's is 3-6 cm)
    #: only within ``speck_near_m`` of where it is expected (0 = off): a speck
    #: further off is not the hand, whose own blob has merged with the other
    #: hand's or the face's (seed 13 unscrewing_05: 46 -> 24.5 mm)
    speck_radius_h: float = 0.012
    speck_near_m: float = 0.08
    #: the head's skin blob (face + neck, hair on top) centres this fraction of
    #: the body height below the head sphere's centre (measured on renders, ~0.04)
    head_blob_drop_h: float = 0.04
    max_hand_elongation: float = 3.5  # bounding-box long / short side of a newly found hand
    #: the largest radius / H of a hand taken at (re-)initialisation
    start_hand_radius_h: float = 0.05
    #: the start checked against a second one (``tracker.track_recording``): where
    #: a hand taken at the first start is larger than ``start_check_radius_h``
    #: (a hand merged with skin-coloured background: its centroid and depth lie
    #: between the two), the first ``start_check_s`` s are tracked again with
    #: hands capped at that radius, and the second start is kept where its mean
    #: gradient cue of an arm (frames 5 on) beats the first's by
    #: ``start_check_margin`` and neither arm's falls by as much (0 s = off)
    start_check_s: float = 1.0
    start_check_radius_h: float = 0.034
    start_check_margin: float = 0.08
    #: a start hand larger than ``merged_radius_h`` (a hand's blob is at most
    #: 0.028 H on its own: 180 arm starts of seeds 1000-3000 and 11-13), or none,
    #: or a speck, is looked for again in the masks cut along the grey edges
    #: inside their large blobs (a grey step of ``edge_step`` levels), and cut out
    #: so every frame while it rests where it started (``tracker._hands_cut_by_edges``)
    edge_cut_at_start: bool = True
    merged_radius_h: float = 0.028
    edge_step: float = 25.0
    acquire_m: float = 0.4  # a lost hand is re-acquired within this of the model's hand
    #: ... but never at a point this near a point a tracked hand took (0 = off)
    acquire_apart_m: float = 0.12
    max_behind_torso_m: float = (
        0.2  # a hand is never further from the cameras than this behind its shoulder
    )

    def __post_init__(self) -> None:
        if self.shared_blob not in ("centroid", "drop"):
            raise ValueError(f"shared_blob must be 'centroid' or 'drop', got {self.shared_blob!r}")
        for name in ("head_radius_h", "disc_radius_h"):
            r = getattr(self, name)
            r = tuple(r) if isinstance(r, (list, tuple)) else (r,)
            if len(r) != 2 or not 0 < r[0] < r[1]:
                raise ValueError(f"{name} must be two numbers 0 < low < high, got {r!r}")
        if not (self.head_area_ratio == 0 or self.head_area_ratio >= 1):
            raise ValueError(f"head_area_ratio must be >= 1 (0 = off), got {self.head_area_ratio}")
        if self.face_layer not in ("off", "add", "replace"):
            raise ValueError(
                f"face_layer must be 'off', 'add' or 'replace', got {self.face_layer!r}"
            )
        if not self.face_layer_defer_m >= 0:
            raise ValueError(
                f"face_layer_defer_m must be >= 0 (0 = off), got {self.face_layer_defer_m}"
            )
        if self.face_piece_depth_noise_m <= 0:
            raise ValueError("face_piece_depth_noise_m must be positive")
        if not self.acquire_apart_m >= 0:
            raise ValueError(f"acquire_apart_m must be >= 0 (0 = off), got {self.acquire_apart_m}")
        if not self.speck_radius_h >= 0:
            raise ValueError(f"speck_radius_h must be >= 0 (0 = off), got {self.speck_radius_h}")
        if not self.still_handover_s >= 0:
            raise ValueError(
                f"still_handover_s must be >= 0 (0 = off), got {self.still_handover_s}"
            )
        if not self.still_again_s >= 0:
            raise ValueError(f"still_again_s must be >= 0 (0 = off), got {self.still_again_s}")
        if not self.still_m > 0:
            raise ValueError(f"still_m must be positive, got {self.still_m}")
        if not self.still_front_m >= 0:
            raise ValueError(f"still_front_m must be >= 0 (0 = off), got {self.still_front_m}")
        if not self.handover_frames >= 1:
            raise ValueError(f"handover_frames must be >= 1, got {self.handover_frames}")
        above = tuple(self.torso_fit_above_m)
        if not all(isinstance(v, (int, float)) and 0 < v <= 2 for v in above):
            raise ValueError(f"torso_fit_above_m must be metres in (0, 2], got {above!r}")
        if not 0 <= self.torso_fit_margin <= 1:
            raise ValueError(f"torso_fit_margin must be in [0, 1], got {self.torso_fit_margin}")
        if not self.speck_near_m >= 0:
            raise ValueError(f"speck_near_m must be >= 0, got {self.speck_near_m}")
        for name in ("start_hand_radius_h", "start_check_radius_h"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if not self.start_check_s >= 0:
            raise ValueError(f"start_check_s must be >= 0 (0 = off), got {self.start_check_s}")
        if not self.start_check_margin >= 0:
            raise ValueError(f"start_check_margin must be >= 0, got {self.start_check_margin}")
        if not 0 < self.merged_radius_h < 0.1:
            raise ValueError(f"merged_radius_h must be in (0, 0.1), got {self.merged_radius_h}")
        if not self.edge_step > 0:
            raise ValueError(f"edge_step must be positive (grey levels), got {self.edge_step}")


@dataclass
class GradientOptions:
    """Gradient cue: max(|gx|,|gy|) Sobel, widened, scaled to [0,1] (IVT)."""

    dilate: int = 3  # px kernel (0 = off)
    blur: int = 5  # Gaussian kernel, px (0 = off)
    saturation: float = 60.0  # Sobel magnitude / 4 that maps to 1.0


@dataclass
class ContourOptions:
    """Sampling of the projected limb silhouettes (the M_g contour points)."""

    samples_per_edge: int = 5  # per silhouette line of one limb
    limbs: tuple[str, ...] = ()  # body.limbs names to use; empty = all


@dataclass
class LikelihoodOptions:
    """Sec. 4's likelihood; sigma_d in metres, sigma_g dimensionless."""

    sigma_d: float = 0.03
    sigma_g: float = 0.2
    #: weight of the depth component of d_i (1 = the paper's isotropic |f_i - c_i|^2)
    depth_weight: float = 0.3
    #: f_i of a hand = the point of the hand's axis (wrist .. fingertip sphere)
    #: nearest to c_i instead of the TCP: a foreshortened hand's skin blob
    #: centres at its near end, up to ~0.6 hand lengths from the TCP in depth
    hand_axis: bool = False
    #: c_i of a hand is moved this many hand radii away from the camera along
    #: its ray: the visible skin lies in front of the hand's axis (pi/4 is the
    #: mean depth of a cylinder's visible half; 0 = off)
    hand_surface_radii: float = 0.0
    #: f_i of a hand = wrist + this x (TCP - wrist): the skin blob centres at the
    #: middle of the whole hand (0.5 hand lengths), beyond the TCP (0.4); 1 = the TCP
    hand_blob_ratio: float = 1.25
    #: a hand pointing at the camera is measured at its fingertip end: the blob
    #: point moves there by exp(-(l / (end_on_scale r))^2), l the hand's axis
    #: length across the ray, r its radius (tracking.hand_point; 0 = off)
    end_on_scale: float = 0.35
    use_gradient: bool = True
    use_distance: bool = True
    #: skin-region cue (tracking.region): each hand's TCP and fingertip end
    #: should project onto skin in both images; px distance to the nearest
    #: skin pixel, capped (0 = off)
    region_sigma_px: float = 6.0
    region_cap_px: float = 18.0
    #: no skin-region term for an arm in a view where no skin lies within the
    #: cap of its predicted hand: the hand is hidden there (behind a bottle), and
    #: the particles that stray onto other skin (the neck) would win
    region_skip_hidden: bool = True
    #: sleeve-region cue: each upper arm's axis, at these fractions from the
    #: shoulder, should project onto its sleeve's colour (learnt below the
    #: shoulder by the yaw cue, ``filter.shoulder_yaw``; ``filter.sleeve_threshold``
    #: per BGR channel) in both images, where the shirt differs; px distance to the
    #: nearest such pixel, capped (0 = off).  A forearm toward the cameras leaves
    #: the swivel to the contour, which a textured box beside the arm can win
    sleeve_sigma_px: float = 10.0
    sleeve_cap_px: float = 18.0
    sleeve_fractions: tuple[float, ...] = (0.3, 0.5, 0.7)
    #: "none": the paper's formula; "range": each term scaled to [0,1] over the
    #: particles per frame, as IVT's demos do (adaptive sharpness)
    normalisation: str = "none"

    def __post_init__(self) -> None:
        if self.normalisation not in ("none", "range"):
            raise ValueError(f"normalisation must be 'none' or 'range', got {self.normalisation!r}")
        if not self.end_on_scale >= 0:
            raise ValueError(f"end_on_scale must be >= 0 (0 = off), got {self.end_on_scale}")
        if self.sigma_d <= 0 or self.sigma_g <= 0:
            raise ValueError("sigma_d and sigma_g must be positive")
        if not self.sleeve_sigma_px >= 0:
            raise ValueError(f"sleeve_sigma_px must be >= 0 (0 = off), got {self.sleeve_sigma_px}")
        if not self.sleeve_cap_px > 0:
            raise ValueError(f"sleeve_cap_px must be > 0, got {self.sleeve_cap_px}")
        f = tuple(float(x) for x in self.sleeve_fractions)
        if not f or not all(0.0 <= x <= 1.0 for x in f):
            raise ValueError(
                f"sleeve_fractions must be numbers in [0, 1], got {self.sleeve_fractions!r}"
            )
        self.sleeve_fractions = f


@dataclass
class FilterOptions:
    """Particle filter: prediction, prioritized fusion, annealing layers."""

    particles: int = 200
    layers: int = 3  # annealing layers per frame (1 = plain SIR)
    velocity_damping: float = 0.6  # fraction of the last estimated velocity kept
    #: diffusion std per frame: torso position (m), yaw (rad), arm joints (rad)
    diffusion_position_m: float = 0.01
    diffusion_yaw: float = 0.03
    #: extrapolate an arm with its velocity also in frames without its hand point
    coast_velocity: bool = False
    #: the tracked states are smoothed offline, zero-phase, with a Gaussian of
    #: this standard deviation (s) within each run of tracked frames (0 = off)
    smooth_s: float = 0.1
    diffusion_joint: float = 0.06
    adaptive_gain: float = 1.0  # diffusion grows with recent motion by this gain
    min_diffusion_scale: float = 0.5
    max_diffusion_scale: float = 3.0
    #: prioritized fusion: this fraction of each arm's particles is re-drawn
    #: from the triangulated hand by inverse kinematics
    fusion_fraction: float = 0.5
    fusion_hand_std_m: float = 0.015
    #: the fused particles' swivel: drawn around the estimate's elbow with this
    #: std (rad).  The contour tells the swivel apart by little, so a wide
    #: spread makes the elbow wander (0.4: 17 of 21 tuning recordings worse)
    fusion_swivel_std: float = 0.15
    #: an arm whose hand is missing and whose gradient score is below this is invalid
    lost_gradient: float = 0.25
    #: frames without the head (or without any blob) after which the filter re-initialises
    reinit_after: int = 45
    #: the head's absence alone restarts the filter only while no hand was seen
    #: either for ``reinit_after`` / 3 frames: arms raised in front of the face
    #: hide the head for seconds while the hands are tracked (False: it always does)
    reinit_needs_hands_lost: bool = True
    #: resample each arm by its own likelihood term (partitioned sampling)
    partitioned: bool = True
    #: the torso anchor: an exponential average of the estimated torso (position,
    #: yaw) with this time constant (s); a standing person's torso barely moves,
    #: so the anchor keeps the torso from absorbing arm errors (0 = no anchor)
    torso_anchor_s: float = 3.0
    #: Gaussian prior of the torso around the anchor: position std (m), yaw std (rad); 0 = off
    torso_prior_m: float = 0.03
    torso_prior_yaw: float = 0.15
    #: seconds of tracking before the prior applies (the anchor settles first)
    torso_prior_after_s: float = 1.0
    #: a head point further than this from where the anchored torso puts the head
    #: blob is a hand, the held object or a merged blob, not the head (0 = off)
    head_anchor_gate_m: float = 0.12
    #: extrapolate the torso with its last velocity like the arms (False: the torso
    #: only diffuses, without the motion-adaptive growth)
    torso_velocity: bool = False
    #: the torso's yaw measured from the shoulders' stereo depth (the sleeves'
    #: outer edges, ``tracking/shoulder_yaw.py``): once ``shoulder_yaw_first``
    #: frames measured it, the torso prior's yaw is the median of the last
    #: ``shoulder_yaw_window`` measurements, with std ``shoulder_yaw_prior`` (rad)
    #: from ``shoulder_yaw_min`` measurements on and sqrt(min / n) times it before
    shoulder_yaw: bool = True
    shoulder_yaw_prior: float = 0.08
    shoulder_yaw_first: int = 3
    shoulder_yaw_min: int = 10
    shoulder_yaw_window: int = 90
    #: Lab distance (OpenCV's 8-bit Lab) beyond which a pixel is no longer the sleeve
    sleeve_threshold: float = 25.0

    def __post_init__(self) -> None:
        if self.smooth_s < 0:
            raise ValueError(f"smooth_s must be >= 0 (0 = off), got {self.smooth_s!r}")
        if not self.shoulder_yaw_prior > 0:
            raise ValueError(f"shoulder_yaw_prior must be > 0, got {self.shoulder_yaw_prior!r}")
        if self.shoulder_yaw_min < 1 or self.shoulder_yaw_window < 1:
            raise ValueError(
                "shoulder_yaw_min and shoulder_yaw_window must be >= 1, got "
                f"{self.shoulder_yaw_min!r} and {self.shoulder_yaw_window!r}"
            )
        if not 1 <= self.shoulder_yaw_first <= self.shoulder_yaw_min:
            raise ValueError(
                "shoulder_yaw_first must be in [1, shoulder_yaw_min], got "
                f"{self.shoulder_yaw_first!r}"
            )
        if not self.sleeve_threshold > 0:
            raise ValueError(f"sleeve_threshold must be > 0, got {self.sleeve_threshold!r}")


#: the image width (px) that every pixel option is given for
PIXEL_OPTIONS_WIDTH = 640
#: pixel options by section: lengths scale with the image width, areas with its square
PIXEL_LENGTHS: dict[str, tuple[str, ...]] = {
    "skin": ("open_kernel", "close_kernel", "person_grow_px"),
    "stereo": ("max_epipolar_px", "refine_search_px", "refine_rows_px"),
    "gradient": ("dilate", "blur"),
    "likelihood": ("region_sigma_px", "region_cap_px", "sleeve_sigma_px", "sleeve_cap_px"),
}
PIXEL_AREAS: dict[str, tuple[str, ...]] = {
    "skin": ("min_area", "max_area"),
    "stereo": ("one_view_min_area_px",),
}


def _scaled(value: int | float, factor: float) -> int | float:
    """A pixel size times ``factor``; an int stays an int, at least 1 unless it was 0 (off)."""
    if isinstance(value, int):
        return 0 if value == 0 else max(1, int(value * factor + 0.5))
    return float(value) * factor


@dataclass
class TrackerOptions:
    """All tracker options."""

    skin: SkinOptions = field(default_factory=SkinOptions)
    stereo: StereoMatchOptions = field(default_factory=StereoMatchOptions)
    identity: IdentityOptions = field(default_factory=IdentityOptions)
    gradient: GradientOptions = field(default_factory=GradientOptions)
    contour: ContourOptions = field(default_factory=ContourOptions)
    likelihood: LikelihoodOptions = field(default_factory=LikelihoodOptions)
    filter: FilterOptions = field(default_factory=FilterOptions)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> TrackerOptions:
        """Build from nested tables, e.g. ``{"filter": {"particles": 500}}``."""
        kwargs = {}
        types = {f.name: f.default_factory for f in dataclasses.fields(cls)}  # type: ignore[misc]
        for key, table in values.items():
            if key not in types:
                raise ValueError(f"unknown tracking section {key!r}; known: {sorted(types)}")
            sub = types[key]()  # type: ignore[operator]
            known = {f.name for f in dataclasses.fields(sub)}
            unknown = sorted(set(table) - known)
            if unknown:
                raise ValueError(f"[tracking.{key}] unknown keys {unknown}; known: {sorted(known)}")
            for name, value in table.items():
                _check_type(key, name, getattr(sub, name), value)
            kwargs[key] = dataclasses.replace(sub, **table)
        return cls(**kwargs)

    def scaled_to_width(self, width: int) -> TrackerOptions:
        """These options with their pixel sizes (given at 640 px) scaled to ``width`` px images.

        A 320x240 rig sees everything at half the pixels: a 5 px opening
        would erase its hands' fingers and a 20 px epipolar band admit
        mismatches twice as far off.  Metric options are left alone.
        """
        factor = float(width) / PIXEL_OPTIONS_WIDTH
        if not factor > 0:
            raise ValueError(f"image width must be > 0, got {width!r}")
        if factor == 1.0:
            return self
        sections = {}
        for power, table in ((1, PIXEL_LENGTHS), (2, PIXEL_AREAS)):
            for section, names in table.items():
                sub = sections.get(section, getattr(self, section))
                changes = {n: _scaled(getattr(sub, n), factor**power) for n in names}
                sections[section] = dataclasses.replace(sub, **changes)
        return dataclasses.replace(self, **sections)


def _check_type(section: str, name: str, default: Any, value: Any) -> None:
    """A config value must have its default's type (an int is a float too)."""
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(default, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    elif isinstance(default, tuple):
        return  # its dataclass checks the shape and values, with a clearer message
    else:
        ok = isinstance(value, type(default))
    if not ok:
        raise ValueError(
            f"[tracking.{section}] {name} must be {type(default).__name__} "
            f"like its default {default!r}, got {value!r}"
        )
