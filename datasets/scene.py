"""The look of one synthetic demonstrator and room: skin, clothing, hair, objects, distractors.

:class:`SceneBuilder` turns a demonstration's frame into the renderer's
:class:`~bimimic.datasets.render.Scene`: the body model's limb volumes in skin
and shirt colours, and the task objects as shaded solids.

Skin tones are drawn inside IVT's skin range (``colors.txt``: ``skin 1 16 20 128
25 255``, hue 1 +- 16 on OpenCV's 0-179 scale, saturation 20-128, value 25-255)
with a margin, so that shading, noise and MJPG chroma loss keep the hands and
the face segmentable; clothing and object colours stay outside it.  The hard
conditions paste skin-hued "wood" and "cardboard" rectangles into the
background, stereo-consistently (each is a 3D rectangle behind the person).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from bimimic.calibration.rig import StereoRig, project
from bimimic.datasets.render import Capsule, Scene, Solid
from bimimic.datasets.tasks import ObjectTrack

if TYPE_CHECKING:
    from bimimic.datasets.synth import SynthDemo

DATA_DIR = Path(__file__).parent / "data" / "armar3"

#: IVT's skin segmentation range (hue centre, tolerance, s_min, s_max, v_min, v_max)
SKIN_HSV = (1, 16, 20, 128, 25, 255)

SHIRTS_BGR: tuple[tuple[int, int, int], ...] = (
    (110, 45, 20),  # navy
    (45, 95, 35),  # dark green
    (40, 40, 40),  # charcoal
    (40, 40, 175),  # red
    (125, 120, 35),  # teal
    (130, 130, 130),  # grey
    (120, 50, 95),  # purple
    (150, 100, 60),  # denim
)
HAIR_BGR: tuple[tuple[int, int, int], ...] = ((25, 25, 30), (25, 40, 70), (105, 105, 110))


def skin_mask(img_bgr: np.ndarray, hsv: tuple[int, ...] = SKIN_HSV) -> np.ndarray:
    """IVT-style skin segmentation: hue within centre +- tolerance (wrapping), s and v ranges."""
    h_c, h_tol, s_lo, s_hi, v_lo, v_hi = hsv
    im = cv2.cvtColor(img_bgr, cv2.COLOR_BGR2HSV)
    h = im[..., 0].astype(np.int16)
    dh = np.abs((h - h_c + 90) % 180 - 90)
    return (
        (dh <= h_tol)
        & (im[..., 1] >= s_lo)
        & (im[..., 1] <= s_hi)
        & (im[..., 2] >= v_lo)
        & (im[..., 2] <= v_hi)
    )


def hsv_to_bgr(h: float, s: float, v: float) -> tuple[int, int, int]:
    px = np.array([[[round(h) % 180, round(s), round(v)]]], np.uint8)
    b, g, r = cv2.cvtColor(px, cv2.COLOR_HSV2BGR)[0, 0]
    return int(b), int(g), int(r)


#: the synthetic people's skin saturation (OpenCV's 0-255), well inside IVT's 20-128
SKIN_SATURATION: tuple[float, float] = (50.0, 105.0)


def random_skin(
    rng: np.random.Generator, saturation: tuple[float, float] = SKIN_SATURATION
) -> tuple[int, int, int]:
    """A skin tone: hue 4-12, ``saturation`` (default well inside IVT's range), value 110-225."""
    return hsv_to_bgr(rng.uniform(4.0, 12.0), rng.uniform(*saturation), rng.uniform(110.0, 225.0))


@dataclass(frozen=True)
class Appearance:
    """How one demonstrator looks: skin, shirt (torso), sleeves (both arm segments), hair."""

    skin: tuple[int, int, int]
    shirt: tuple[int, int, int]
    hair: tuple[int, int, int]
    sleeves: tuple[int, int, int] | None = None  # None: the shirt's own sleeves

    @property
    def arms(self) -> tuple[int, int, int]:
        return self.shirt if self.sleeves is None else self.sleeves

    @classmethod
    def sample(
        cls, rng: np.random.Generator, skin_saturation: tuple[float, float] = SKIN_SATURATION
    ) -> Appearance:
        def garment() -> tuple[int, int, int]:
            c = SHIRTS_BGR[int(rng.integers(len(SHIRTS_BGR)))]
            # a slightly different shade of the same colour per demonstrator
            return tuple(int(np.clip(v * rng.uniform(0.85, 1.15), 0, 255)) for v in c)  # type: ignore[return-value]

        shirt = garment()
        hair = HAIR_BGR[int(rng.integers(len(HAIR_BGR)))]
        skin = random_skin(rng, skin_saturation)
        # now and then a vest or a jacket: the arms in another colour than the torso
        sleeves = garment() if rng.random() < 0.3 else None
        return cls(skin, shirt, hair, sleeves)


def load_backgrounds(kind: str = "scene") -> tuple[np.ndarray, np.ndarray]:
    """The real ARMAR-III stereo frame (``scene`` or the 4 mm lens ``distorted``), BGR."""
    out = []
    for side in ("left", "right"):
        path = DATA_DIR / f"{kind}_{side}.png"
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None:
            raise FileNotFoundError(f"{path}: cannot read the background image")
        out.append(img)
    return out[0], out[1]


def _texture(rng: np.random.Generator, size: tuple[int, int], kind: str) -> np.ndarray:
    """A skin-hued texture: wood grain (stripes) or cardboard (flat, speckled)."""
    w, h = size
    hue = rng.uniform(5.0, 14.0)
    sat = rng.uniform(60.0, 115.0)
    val = rng.uniform(120.0, 210.0)
    y = np.arange(h, dtype=np.float64)[:, None]
    x = np.arange(w, dtype=np.float64)[None, :]
    if kind == "wood":
        phase = rng.uniform(0, 2 * np.pi)
        grain = np.sin(2 * np.pi * (y / rng.uniform(6.0, 14.0) + 0.15 * np.sin(x / 23.0)) + phase)
        v = val * (1.0 + 0.12 * grain)
    else:
        v = val * (1.0 + 0.04 * rng.normal(size=(h, w)))
    hsv = np.zeros((h, w, 3), np.uint8)
    hsv[..., 0] = int(round(hue))
    hsv[..., 1] = int(round(sat))
    hsv[..., 2] = np.clip(v * np.ones((h, w)), 0, 255).astype(np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)


def paste_skin_distractors(
    backgrounds: tuple[np.ndarray, np.ndarray],
    rig: StereoRig,
    rng: np.random.Generator,
    count: int,
    depth_range_m: tuple[float, float],
) -> tuple[tuple[np.ndarray, np.ndarray], list[dict[str, object]]]:
    """Paste ``count`` skin-hued rectangles into both backgrounds at consistent disparity.

    Each is a fronto-parallel 3D rectangle (0.15-0.45 m wide) in the left
    camera's frame at a depth in ``depth_range_m``, so the stereo matching of
    skin blobs sees it as a real object behind the person.
    """
    w, h = rig.left.size
    fx = rig.left.K[0, 0]
    info = []
    for _ in range(count):
        z = rng.uniform(*depth_range_m)
        sw, sh = rng.uniform(0.15, 0.45), rng.uniform(0.12, 0.35)
        # anywhere in the left image, away from its border
        u = rng.uniform(0.1, 0.9) * w
        v = rng.uniform(0.1, 0.9) * h
        cx = (u - rig.left.K[0, 2]) / fx * z
        cy = (v - rig.left.K[1, 2]) / rig.left.K[1, 1] * z
        kind = "wood" if rng.random() < 0.5 else "cardboard"
        backgrounds = paste_skin_rectangle(
            backgrounds, rig, np.array([cx, cy, z]), (sw, sh), kind, rng
        )
        info.append({"kind": kind, "depth_m": round(float(z), 3), "width_m": round(float(sw), 3)})
    return backgrounds, info


def paste_skin_rectangle(
    backgrounds: tuple[np.ndarray, np.ndarray],
    rig: StereoRig,
    centre: np.ndarray,
    size_m: tuple[float, float],
    kind: str,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Both backgrounds with a fronto-parallel skin-hued rectangle (``kind`` "wood" or
    "cardboard", ``size_m`` (width, height)) centred at ``centre`` in the left camera's frame."""
    left, right = (bg.copy() for bg in backgrounds)
    to_world_R, to_world_t = rig.left.R.T, -rig.left.R.T @ rig.left.t
    (cx, cy, z), (sw, sh) = centre, size_m
    corners_cam = np.array(
        [
            [cx - sw / 2, cy - sh / 2, z],
            [cx + sw / 2, cy - sh / 2, z],
            [cx + sw / 2, cy + sh / 2, z],
            [cx - sw / 2, cy + sh / 2, z],
        ]
    )
    world = corners_cam @ to_world_R.T + to_world_t
    tex = _texture(rng, (128, 96), kind)
    src = np.array([[0, 0], [127, 0], [127, 95], [0, 95]], np.float32)
    for img, cam in zip((left, right), (rig.left, rig.right), strict=True):
        dst = project(cam, world).astype(np.float32)
        H = cv2.getPerspectiveTransform(src, dst)
        warped = cv2.warpPerspective(tex, H, cam.size, flags=cv2.INTER_LINEAR)
        mask = cv2.warpPerspective(np.full((96, 128), 255, np.uint8), H, cam.size)
        np.copyto(img, warped, where=(mask > 127)[..., None])
    return left, right


def table_faces(
    top_z: float, x_range: tuple[float, float] = (0.22, 0.65), half_width: float = 0.8
) -> np.ndarray:
    """(6, 4, 3) faces of a table block in the body frame: top at ``top_z``, reaching below view."""
    x0, x1 = x_range
    z0, z1 = top_z - 1.2, top_z
    c = np.array([[x, y, z] for x in (x0, x1) for y in (-half_width, half_width) for z in (z0, z1)])
    quads = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return np.stack([c[list(q)] for q in quads])


def paste_table(
    backgrounds: tuple[np.ndarray, np.ndarray],
    rig: StereoRig,
    body_to_world: tuple[np.ndarray, np.ndarray],
    top_z: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Draw a grey laminate table in front of the person into both backgrounds.

    The objects of the task stand on it.  It is part of the background: the
    person and the objects are always drawn over it (only the hips, which lie
    below the table top, would really be hidden by it).
    """
    R, t = body_to_world
    faces = table_faces(top_z) @ R.T + t
    grey = rng.uniform(165.0, 215.0)
    # table_faces order: bottom, top, the two sides, the far edge, the front toward the cameras
    shade = np.array([0.5, 1.0, 0.6, 0.6, 0.55, 0.75])
    colors = np.clip(np.outer(shade, [grey, grey, grey * 0.98]), 0, 255).astype(np.uint8)
    centre = faces.reshape(-1, 3).mean(axis=0)
    # dense edges, so that the lens distortion bends the table's long straight edges
    s_ = np.linspace(0.0, 1.0, 24, endpoint=False)[:, None]
    out = []
    for bg, cam in zip(backgrounds, (rig.left, rig.right), strict=True):
        img = bg.copy()
        cam_centre = cam.center
        order = np.argsort([-np.linalg.norm(f.mean(0) - cam_centre) for f in faces])
        for k in order:
            f = faces[k]
            n = np.cross(f[1] - f[0], f[2] - f[0])
            n *= np.sign(n @ (f.mean(0) - centre))
            if n @ (cam_centre - f.mean(0)) <= 0:
                continue  # faces away from this camera
            edge = np.concatenate([f[i] + s_ * (f[(i + 1) % 4] - f[i]) for i in range(4)])
            if (edge @ cam.R.T + cam.t)[:, 2].min() <= 0.05:
                continue
            uv = project(cam, edge)
            pts = np.round(uv * 16).astype(np.int32)
            color = tuple(int(v) for v in colors[k])
            cv2.fillPoly(img, [pts], color, cv2.LINE_AA, 4)
        out.append(img)
    return out[0], out[1]


# ----------------------------------------------------------------------- per frame


_LIGHT_BODY = np.array([0.6, 0.3, 0.75]) / np.linalg.norm([0.6, 0.3, 0.75])


def _ring(radius: float, z: float, n: int = 16) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full(n, z)])


def _object_faces(track: ObjectTrack) -> list[tuple[np.ndarray, np.ndarray, tuple | None]]:
    """Local faces (F, k, 3), per-face base colours and hull colour of each solid of an object."""
    s = track.spec
    col = np.asarray(s.color_bgr, float)
    if s.shape == "box":
        dx, dy, dz = (v / 2 for v in s.size)
        c = np.array([[x, y, z] for x in (-dx, dx) for y in (-dy, dy) for z in (-dz, dz)])
        quads = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
        faces = np.stack([c[list(f)] for f in quads])
        return [(faces, np.tile(col, (6, 1)), None)]
    if s.shape == "cylinder":
        r, hgt = s.size
        r0 = r1 = r
    else:  # cone
        r0, r1, hgt = s.size
    out = [(np.stack([_ring(r0, -hgt / 2), _ring(r1, hgt / 2)]), np.tile(col * 1.1, (2, 1)), col)]
    if s.name == "bottle":  # the neck
        out.append(
            (
                np.stack(
                    [_ring(r1 * 0.4, hgt / 2, 10), _ring(r1 * 0.35, hgt / 2 + 0.35 * hgt, 10)]
                ),
                np.tile(col * 1.1, (2, 1)),
                col * 0.9,
            )
        )
    return out


def _shade_faces(faces_body: np.ndarray, base: np.ndarray) -> np.ndarray:
    centre = faces_body.reshape(-1, 3).mean(0)
    n = np.cross(faces_body[:, 1] - faces_body[:, 0], faces_body[:, 2] - faces_body[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    n *= np.sign(np.einsum("ij,ij->i", n, faces_body.mean(1) - centre))[:, None]
    k = 0.55 + 0.45 * np.clip(n @ _LIGHT_BODY, 0.0, 1.0)
    return np.clip(base * k[:, None], 0, 255).astype(np.uint8)


class SceneBuilder:
    """Turns one frame of a :class:`~bimimic.datasets.synth.SynthDemo` into a world-frame :class:`Scene`."""

    def __init__(self, demo: SynthDemo) -> None:
        self.demo = demo
        body, look = demo.body, demo.appearance
        R, t = demo.body_to_world
        self.points = {k: v @ R.T + t for k, v in demo.poses.points.items()}
        neck = tuple(int(c * 0.9) for c in look.skin)
        self.limb_style = []
        for limb in body.limbs:
            if limb.name == "head":
                self.limb_style.append((look.skin, "head"))
            elif limb.name == "neck":
                self.limb_style.append((neck, "plain"))
            elif limb.name.endswith("_hand"):
                self.limb_style.append((look.skin, "plain"))
            elif limb.name == "torso":
                self.limb_style.append((look.shirt, "plain"))
            else:
                self.limb_style.append((look.arms, "plain"))
        self.objects = [(trk, _object_faces(trk)) for trk in demo.objects]

    def scene(self, i: int, offset: float = 0.0) -> Scene:
        """Frame ``i``, or the pose ``offset`` frames later (fractional, linearly interpolated)."""
        demo, body = self.demo, self.demo.body
        n = demo.n_frames
        f = float(np.clip(i + offset, 0, n - 1))
        i0 = int(np.floor(f))
        i1 = min(i0 + 1, n - 1)
        w = f - i0

        def at(track: np.ndarray) -> np.ndarray:
            return track[i0] if w == 0.0 else (1.0 - w) * track[i0] + w * track[i1]

        caps = [
            Capsule(
                at(self.points[limb.start]),
                at(self.points[limb.end]),
                limb.r_start,
                limb.r_end,
                color,
                style,
                self.demo.appearance.hair,
            )
            for limb, (color, style) in zip(body.limbs, self.limb_style, strict=True)
        ]
        solids = []
        R, t = demo.body_to_world
        k = i0 if w < 0.5 else i1
        for trk, parts in self.objects:
            Rb, pb = trk.rotation[k], at(trk.position)
            for faces, base, hull in parts:
                fb = faces @ Rb.T + pb
                solids.append(
                    Solid(
                        fb @ R.T + t,
                        _shade_faces(fb, base),
                        None
                        if hull is None
                        else tuple(int(v) for v in np.clip(hull * 0.85, 0, 255)),
                    )
                )
        return Scene(caps, solids)

    def exposure(self, i: int, shutter: float, samples: int = 3) -> list[Scene]:
        """The scenes a frame integrates: its pose alone, or ``samples`` poses while the shutter is open.

        ``shutter`` is the exposure time as a fraction of the frame interval;
        the frame time (the ground truth) is the middle of the exposure.
        """
        if shutter <= 0.0:
            return [self.scene(i)]
        offsets = np.linspace(-0.5 * shutter, 0.5 * shutter, max(samples, 2))
        return [self.scene(i, float(o)) for o in offsets]
