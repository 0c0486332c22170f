"""Surface textures for the camera model, cut from real photographs.

The vision stage must not be tuned to flat synthetic images, so walls, posts
and the floor carry the sample photographs that scikit-image ships inside its
package (brick, gravel, grass, a cameraman, coins, text, a rocket, ...; no
download). Each is converted to grey, equalised to a common mean and contrast
(so no surface is a featureless blank or a saturated patch), and kept as a
mip-map pyramid: a surface seen from far is sampled from a pre-blurred level,
as a real lens integrates many texels into one pixel. Without it, distant
walls would shimmer with aliasing that no real camera shows. Texels are
interpolated bilinearly (one ``cv2.remap`` over an atlas of every level, each
tile padded with its own first row and column so that tiling wraps): a surface
moved by a fraction of a pixel changes the image by a fraction, as a real
sensor's pixels, which integrate the light, do. Nearest-texel sampling made a
sub-pixel turn jump texels (measured: focal points of a turned view found
again within 1.5 px 88.6 % -> 91.5 %).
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


TILE = SIZE + 1  # an atlas tile: a level, its first column and row repeated after its last (tiling wraps)


@functools.lru_cache(maxsize=1)
def atlas() -> np.ndarray:
    """(n_photos * LEVELS * TILE, TILE) uint8: the tile of (photo, level) starts at row
    ``(photo * LEVELS + level) * TILE``; a level of ``n`` texels fills its top-left ``(n + 1)`` square."""
    b = bank()
    out = np.zeros((len(PHOTOS) * LEVELS * TILE, TILE), np.uint8)
    for k in range(len(PHOTOS)):
        for lv in range(LEVELS):
            n = SIZE >> lv
            tile = b[k, lv, :n, :n]
            r0 = (k * LEVELS + lv) * TILE
            out[r0 : r0 + n + 1, : n + 1] = np.pad(tile, ((0, 1), (0, 1)), mode="wrap")
    return out


_SCALE = (1.0 / (1 << np.arange(LEVELS))).astype(np.float32)  # level-0 texels -> texels of each level
_N = (SIZE >> np.arange(LEVELS)).astype(np.float32)  # texels a side of each level


def _wrapped(u, scale: np.ndarray, n: np.ndarray) -> np.ndarray:
    """``u * scale - 0.5`` wrapped into [0, n) as ``x - n * floor(x / n)`` (float32, a new array)."""
    x = np.asarray(u, np.float32) * scale
    x -= np.float32(0.5)
    q = x / n
    np.floor(q, out=q)
    q *= n
    if q.shape == x.shape:
        x -= q
        return x
    return x - q


def sample(photo, level, u, v) -> np.ndarray:
    """Texels of ``photo`` at mip ``level`` and level-0 texel coordinates (u across, v down), tiled,
    interpolated bilinearly (uint8). All arguments broadcast together."""
    level, photo = np.asarray(level, np.intp), np.asarray(photo, np.intp)
    scale, n = _SCALE[level], _N[level]
    # texel centres at the integers of the level; a coordinate wrapped into [0, n) (its neighbour at n is
    # the tile's padded copy of texel 0). (Computed in place: the maps are whole panoramas.)
    x = _wrapped(u, scale, n)
    y = _wrapped(v, scale, n)
    offset = ((photo * LEVELS + level) * TILE).astype(np.float32)
    if np.broadcast_shapes(y.shape, offset.shape) == y.shape:
        y += offset
    else:
        y = y + offset
    x, y = np.broadcast_arrays(x, y)
    if x.ndim == 2 and max(x.shape) < 32767:  # a grid of samples: its own maps (the same values per sample)
        return cv2.remap(atlas(), np.ascontiguousarray(x), np.ascontiguousarray(y), cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
    shape, size = x.shape, x.size
    width = 1024  # cv2.remap takes 2-D maps under 32767 a side: the samples as rows of this width
    rows = max(1, -(-size // width))
    mx, my = np.zeros(rows * width, np.float32), np.zeros(rows * width, np.float32)
    mx[:size], my[:size] = x.reshape(-1), y.reshape(-1)
    out = cv2.remap(atlas(), mx.reshape(rows, width), my.reshape(rows, width), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1)[:size].reshape(shape)
