"""Surface textures for the camera model, cut from real photographs.

The vision stage must not be tuned to flat synthetic images, so walls, posts
and the floor carry the sample photographs that scikit-image ships inside its
package (brick, gravel, grass, a cameraman, coins, text, a rocket, ...; no
download). Each is converted to grey, equalised to a common mean and contrast
(so no surface is a featureless blank or a saturated patch), and kept as a
mip-map pyramid: a surface seen from far is sampled from a pre-blurred level,
as a real lens integrates many texels into one pixel. Without it, distant
walls would shimmer with aliasing that no real camera shows.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

# Grey or colour photographs bundled with scikit-image (skimage/data/*.png|jpg): textures of real surfaces
# first, then general photographs for variety.
PHOTOS = ("brick.png", "gravel.png", "grass.png", "camera.png", "coins.png", "text.png", "rocket.jpg", "coffee.png",
          "chelsea.png", "astronaut.png", "motorcycle_left.png", "moon.png", "horse.png", "clock_motion.png",
          "hubble_deep_field.jpg", "retina.jpg")


def photo_dir() -> str:
    import os

    import skimage

    return os.path.join(os.path.dirname(skimage.__file__), "data")
SIZE = 256  # texels per side of level 0
LEVELS = 5  # 256, 128, 64, 32, 16


@functools.lru_cache(maxsize=1)
def bank() -> np.ndarray:
    """(n_photos, LEVELS, SIZE, SIZE) uint8: level ``l`` is a blurred, downsampled copy in its top-left
    ``SIZE >> l`` square."""
    import os

    out = np.zeros((len(PHOTOS), LEVELS, SIZE, SIZE), np.uint8)
    for k, name in enumerate(PHOTOS):
        path = os.path.join(photo_dir(), name)
        img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise FileNotFoundError(f"{path}: a texture photograph scikit-image should ship is missing")
        side = min(img.shape[:2])
        img = cv2.resize(img[:side, :side], (SIZE, SIZE), interpolation=cv2.INTER_AREA).astype(np.float32)
        img = (img - img.mean()) / max(1.0, img.std()) * 38.0 + 128.0  # a common mean and contrast
        level = np.clip(img, 0, 255)
        for lv in range(LEVELS):
            n = SIZE >> lv
            out[k, lv, :n, :n] = level.astype(np.uint8)
            level = cv2.pyrDown(level)
    return out


def level_for(footprint_texels: np.ndarray) -> np.ndarray:
    """Mip level for a pixel covering ``footprint_texels`` texels of level 0."""
    return np.clip(np.floor(np.log2(np.maximum(footprint_texels, 1.0))), 0, LEVELS - 1).astype(np.intp)


@functools.lru_cache(maxsize=1)
def _flat() -> np.ndarray:
    return bank().reshape(-1)


def sample(photo, level, u, v) -> np.ndarray:
    """Texels of ``photo`` at mip ``level`` and level-0 texel coordinates (u across, v down), tiled.

    All arguments broadcast together; nearest-texel sampling of the blurred level (integer shifts and
    masks: the sizes are powers of two)."""
    level = np.asarray(level, np.int32)
    n1 = (SIZE >> level) - 1
    ui = (np.floor(u).astype(np.int32) >> level) & n1
    vi = (np.floor(v).astype(np.int32) >> level) & n1
    idx = ((np.asarray(photo, np.int32) * LEVELS + level) * SIZE + vi) * SIZE + ui
    return _flat()[idx]
