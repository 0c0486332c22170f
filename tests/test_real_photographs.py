"""The vision stage and the place cells on real photographs, as a check on a robot's own photographs runs them
(``LandmarkVision().process(pano, heading, learn=..., is_panorama=True)``, one cell per reference photograph,
``PlaceCells.activity``), not on the simulator's renderings.

scikit-image ships a real stereo pair, Middlebury's "Motorcycle" (a workshop photographed from two viewpoints
side by side): the left view is learned as a place among places photographed elsewhere (other photographs
scikit-image ships), and the right view, a real second position with its real parallax, must be recognised
(P >= RT, the most active cell) at any real-valued heading, in other light, as a JPEG, out of focus, with sensor
noise and with the compass a few degrees off; the places photographed elsewhere must not.
"""

from __future__ import annotations

import os
import zlib

import cv2
import numpy as np
import pytest
import skimage.data as skimage_data  # (a dependency: the simulator's textures are its photographs)
import skimage.io as skimage_io

from robotd.model.places import PlaceCells
from robotd.model.vision import LandmarkVision

WIDTH, HEIGHT = 1500, 240  # the unwrapped panorama a photograph check passes
ELSEWHERE = ("coffee.png", "chelsea.png", "astronaut.png", "rocket.jpg")


def photograph(name: str) -> np.ndarray:
    """A bundled photograph as one sector of a 1500 x 240 panorama (its rows scaled to the panorama's), the rest
    of the circle a dim, featureless background with a camera's noise."""
    img = skimage_io.imread(os.path.join(os.path.dirname(skimage_data.__file__), name))
    grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
    w = round(grey.shape[1] * HEIGHT / grey.shape[0])
    pano = np.clip(128 + np.random.default_rng(1).normal(0, 2, (HEIGHT, WIDTH)), 0, 255).astype(np.uint8)
    pano[:, :w] = cv2.resize(grey, (w, HEIGHT), interpolation=cv2.INTER_AREA)
    return pano


def turned(pano: np.ndarray, columns: float) -> np.ndarray:
    """The panorama a camera turned by a real number of columns takes (clockwise: what was at column c is at
    c - columns), interpolated bilinearly round the circle."""
    h, w = pano.shape
    mx = np.tile(((np.arange(w) + columns) % w).astype(np.float32), (h, 1))
    my = np.repeat(np.arange(h, dtype=np.float32)[:, None], w, axis=1)
    return cv2.remap(np.concatenate([pano, pano[:, :1]], axis=1), mx, my, cv2.INTER_LINEAR)


def jpeg(pano: np.ndarray, quality: int) -> np.ndarray:
    ok, buf = cv2.imencode(".jpg", pano, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)


@pytest.fixture(scope="module")
def references():
    """One cell per reference photograph: the left view of the pair first, then the places elsewhere."""
    vision = LandmarkVision()
    cells = None
    for name in ("motorcycle_left.png", *ELSEWHERE):
        L, theta = vision.process(photograph(name), 0.0, learn=True, is_panorama=True)
        cells = cells or PlaceCells(vision.n)
        cells.grow_landmarks(vision.n)
        cells.learn_cell(L, theta)
    return vision, cells


CHANGES = {
    "as taken": lambda p, rng: p,
    "JPEG 50": lambda p, rng: jpeg(p, 50),
    "darker (gain 0.6)": lambda p, rng: (0.6 * p).astype(np.uint8),
    "another gamma (1.4)": lambda p, rng: (255 * (p / 255.0) ** 1.4).astype(np.uint8),
    "out of focus (1 px)": lambda p, rng: cv2.GaussianBlur(p, (0, 0), 1.0),
    "sensor noise (sd 6)": lambda p, rng: np.clip(p + rng.normal(0, 6, p.shape), 0, 255).astype(np.uint8),
}


@pytest.mark.parametrize("change", sorted(CHANGES))
@pytest.mark.parametrize("compass_error_deg", [0.0, 5.0])
def test_the_second_viewpoint_of_a_real_stereo_pair_is_the_place_learned_from_the_first(references, change,
                                                                                        compass_error_deg):
    vision, cells = references
    rt = cells.p.rt
    rng = np.random.default_rng(zlib.crc32(f"{change} {compass_error_deg}".encode()))
    right = CHANGES[change](photograph("motorcycle_right.png"), rng)
    for columns in rng.uniform(0, WIDTH, 3):  # any real-valued heading; the compass reads the turn
        heading = columns / WIDTH * 360.0 + compass_error_deg  # turned clockwise: the compass reads more
        L, theta = vision.process(turned(right, columns), heading, learn=False, is_panorama=True)
        act = cells.activity(L, theta)
        assert int(np.argmax(act)) == 0, (change, columns, act)
        assert act[0] >= rt, (change, columns, act)
        assert (act[1:] < rt).all(), (change, columns, act)


def test_a_place_photographed_elsewhere_is_not_taken_for_the_stereo_pair(references):
    """The control: a photograph none of the references shows (scikit-image's "horse" silhouette and its
    "page" of text) reaches RT on no cell, so the pair's recognition above is the pair's, not any photograph's."""
    vision, cells = references
    for name in ("horse.png", "page.png"):
        L, theta = vision.process(photograph(name), 0.0, learn=False, is_panorama=True)
        assert (cells.activity(L, theta) < cells.p.rt).all(), name
