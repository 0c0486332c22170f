"""Where the mirror's image sits in a camera's frames: the ``[camera] mirror_*`` keys measured, not guessed.

An omnidirectional camera's frame shows the mirror as a bright disc (the scene) on the dark housing, with a dark
disc at its centre (the camera seen in its own mirror). Averaged over frames taken while the robot moves, the scene
smooths out and the two circles stay sharp. The mean image is split in two by Otsu's threshold; the outer circle
is a least-squares fit to the largest bright region's outline (points on the frame's border left out: a mirror
larger than the frame is cut there), the inner one to the largest hole in it. On the simulator's frames (tested):
the centre within 0.1 px and the outer radius within 1 px from one frame; the inner radius needs ~20 frames (in a
single frame a dark floor next to the centre joins the hole) and comes out ~2 px wide of it (the lens's blur).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from .model.params import MirrorParams


class MirrorFitError(ValueError):
    """No mirror found in the frames; the message says what is missing."""


@dataclass(frozen=True)
class MirrorFit:
    params: MirrorParams
    outer_rms_px: float  # the outline's distance from the fitted circle (root mean square)
    inner_rms_px: float
    frames: int


def _circle(points: np.ndarray) -> tuple[float, float, float, float]:
    """Least-squares circle through (n, 2) points (x^2 + y^2 = 2 a x + 2 b y + c): centre, radius, rms residual."""
    x, y = points[:, 0].astype(float), points[:, 1].astype(float)
    sol = np.linalg.lstsq(np.column_stack([x, y, np.ones_like(x)]), x * x + y * y, rcond=None)[0]
    cx, cy = sol[0] / 2.0, sol[1] / 2.0
    r = math.sqrt(max(sol[2] + cx * cx + cy * cy, 0.0))
    return cx, cy, r, float(np.sqrt(np.mean((np.hypot(x - cx, y - cy) - r) ** 2)))


def fit_mirror(frames: Sequence[np.ndarray]) -> MirrorFit:
    """The mirror's place in ``frames`` (grey or BGR uint8, one size, taken while the robot moves)."""
    if not len(frames):
        raise MirrorFitError("no frames to fit the mirror to")
    shapes = {f.shape[:2] for f in frames}
    if len(shapes) != 1:
        raise MirrorFitError(f"frames of several sizes: {sorted(shapes)}")
    grey = [f if f.ndim == 2 else cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in frames]
    average: np.ndarray = np.asarray(np.mean(np.stack(grey), axis=0, dtype=np.float32))
    mean = cv2.GaussianBlur(average, (0, 0), 1.0)
    _, bright = cv2.threshold(np.clip(mean, 0, 255).astype(np.uint8), 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    contours, hierarchy = cv2.findContours(bright, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise MirrorFitError("no bright region in the mean frame (is the camera covered, or the frames black?)")
    areas = [cv2.contourArea(c) for c in contours]
    k = int(np.argmax(areas))
    h, w = mean.shape
    outline = contours[k][:, 0]
    on_border = (outline[:, 0] <= 1) | (outline[:, 1] <= 1) | (outline[:, 0] >= w - 2) | (outline[:, 1] >= h - 2)
    if np.count_nonzero(~on_border) < 20:
        raise MirrorFitError("the bright region's outline lies on the frame's border: no mirror rim in view")
    cx, cy, r_outer, outer_rms = _circle(outline[~on_border])
    holes = [contours[i] for i in range(len(contours)) if hierarchy[0][i][3] == k]
    hole = max(holes, key=cv2.contourArea)[:, 0] if holes else None
    if hole is None or len(hole) < 20:
        raise MirrorFitError("no dark disc at the mirror's centre (the camera seen in its mirror)")
    hx, hy, r_inner, inner_rms = _circle(hole)
    if math.hypot(hx - cx, hy - cy) > 0.25 * r_outer or not 0 < r_inner < r_outer:
        raise MirrorFitError(f"the dark centre (at {hx:.0f}, {hy:.0f}, radius {r_inner:.0f}) is not inside the mirror "
                             f"(centre {cx:.0f}, {cy:.0f}, radius {r_outer:.0f}): take frames while the robot moves")
    return MirrorFit(MirrorParams(w, h, float(cx), float(cy), float(r_inner), float(r_outer)), outer_rms, inner_rms,
                     len(frames))


def as_toml(fit: MirrorFit) -> str:
    """The ``[camera]`` keys for the daemon's config."""
    m = fit.params
    return (f"[camera]\nmirror_width = {m.width}\nmirror_height = {m.height}\nmirror_cx = {m.cx:.1f}\n"
            f"mirror_cy = {m.cy:.1f}\nmirror_r_inner = {m.r_inner:.1f}\nmirror_r_outer = {m.r_outer:.1f}\n")
