"""Clothes in the skin range split off by colour (tracking.clothes)."""

from __future__ import annotations

import cv2
import numpy as np

from bimimic.tracking.clothes import colour_split, in_large_blob
from bimimic.tracking.skin import components, find_blobs, skin_mask


def _person(shirt_bgr: tuple[int, int, int], shift: int) -> np.ndarray:
    """A face and two hands in skin colour on a shirt and sleeves of another colour, all
    inside IVT's skin range and touching, lit from the top (shading along y)."""
    img = np.full((240, 320, 3), (60, 140, 60), np.uint8)  # a green wall, not skin
    skin = (95, 115, 150)
    cv2.rectangle(img, (110 + shift, 90), (210 + shift, 230), shirt_bgr, -1)  # torso
    cv2.rectangle(img, (80 + shift, 95), (108 + shift, 200), shirt_bgr, -1)  # sleeves
    cv2.rectangle(img, (212 + shift, 95), (240 + shift, 200), shirt_bgr, -1)
    cv2.circle(img, (160 + shift, 60), 32, skin, -1)  # face, touching the collar
    cv2.rectangle(img, (150 + shift, 85), (170 + shift, 95), skin, -1)  # neck
    cv2.circle(img, (94 + shift, 205), 14, skin, -1)  # hands at the sleeves' ends
    cv2.circle(img, (226 + shift, 205), 14, skin, -1)
    shade = np.linspace(1.1, 0.8, img.shape[0])[:, None, None]
    return np.clip(img * shade, 0, 255).astype(np.uint8)


def test_a_taupe_shirt_and_the_skin_come_apart_in_both_views() -> None:
    for shirt in ((125, 138, 158), (39, 36, 45)):  # taupe (saturation 53), charcoal (hue 170)
        images = (_person(shirt, 0), _person(shirt, -12))
        masks = tuple(skin_mask(img) for img in images)
        whole = [find_blobs(m) for m in masks]
        assert all(len(b) == 1 for b in whole), "the test person is one skin blob"
        split = colour_split(images, masks, 6000.0)
        assert split is not None and len(split) == 2
        # one colour is the skin: face and hands as three blobs, the same in both views
        skin = int(np.argmax([cut[0][60, 160] for cut in split]))
        for view, (cut, shift) in enumerate(zip(split[skin], (0, -12), strict=True)):
            b = find_blobs(cut)
            assert len(b) == 3
            centres = sorted(map(tuple, np.round(b.centroids)))
            expect = sorted([(94 + shift, 205), (160 + shift, 62), (226 + shift, 205)])
            np.testing.assert_allclose(centres, expect, atol=6)
            # the shirt is not in the skin's mask
            assert not split[skin][view][150:220, 130 + shift : 190 + shift].any()


def test_no_large_blob_no_split() -> None:
    img = np.full((120, 160, 3), (60, 140, 60), np.uint8)
    cv2.circle(img, (80, 60), 20, (95, 115, 150), -1)
    mask = skin_mask(img)
    assert colour_split((img, img), (mask, mask), 6000.0) is None


def test_a_face_of_its_own_is_not_in_a_large_blob() -> None:
    """The colour split's head must have been part of a large blob (a person in skin-coloured
    clothes), not a face of its own next to a large skin-coloured table."""
    person = skin_mask(_person((125, 138, 158), 0))
    _, labels, stats, _ = components(person)
    assert in_large_blob(labels, stats, np.array([160.0, 60.0]), 6000.0)  # the face
    alone = np.zeros_like(person)
    cv2.circle(alone, (160, 60), 30, 255, -1)  # a face on its own ...
    cv2.rectangle(alone, (20, 150), (300, 230), 255, -1)  # ... above a table
    _, labels, stats, _ = components(alone)
    assert not in_large_blob(labels, stats, np.array([160.0, 60.0]), 6000.0)
    assert in_large_blob(labels, stats, np.array([160.0, 190.0]), 6000.0)
    assert not in_large_blob(labels, stats, np.array([5.0, 5.0]), 6000.0)  # the background
    assert not in_large_blob(labels, stats, np.array([-3.0, 500.0]), 6000.0)  # off the image


def test_one_colour_is_not_split() -> None:
    """A large blob of one colour (a wooden table, shaded) is left alone: no second colour."""
    img = np.full((240, 320, 3), (60, 140, 60), np.uint8)
    cv2.rectangle(img, (20, 60), (300, 220), (95, 115, 150), -1)
    shade = np.linspace(1.1, 0.8, img.shape[0])[:, None, None]
    img = np.clip(img * shade, 0, 255).astype(np.uint8)
    mask = skin_mask(img)
    assert find_blobs(mask).areas[0] > 6000
    assert colour_split((img, img), (mask, mask), 6000.0) is None
