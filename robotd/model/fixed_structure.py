"""What the camera sees of the robot itself: structure fixed in the panorama while the world turns round it.

An omnidirectional camera sees its own mirror's supports (struts, a mast), cables and the robot's top at the
same panorama columns in every frame. Their edges are as strong as any landmark's, so the DoG picks focal points
on them (section 2), and a landmark neuron learns them with the azimuth heading + bearing: an azimuth that turns
with the robot. A place learned with them finds them again only at the heading it was learned at, so they are
noise in Eq. 1 at any other heading, and evidence for the wrong place at the same heading (measured with three
supports: README, "A camera that sees its own supports").

The world moves across the panorama as the robot turns; the robot's own structure does not. So a pixel whose
gradient is strong in nearly every frame, over frames taken at headings all round the circle, is the robot's:
focal points are not taken there. Only frames taken after a turn count (a robot standing still sees the same
world in every frame too), and only once the frames' headings spread round the circle (a robot that keeps one
heading, in a corridor, sees the corridor's walls at the same columns).

A plain class with arrays in and out (no clock, no I/O), as every stage of the model.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .params import VisionParams

REMAKE_EVERY = 8


class FixedStructure:
    def __init__(self, params: VisionParams | None = None) -> None:
        self.p = p = params or VisionParams()
        if not 0 < p.fixed_memory_frames <= 255 or not 0 < p.fixed_min_frames <= p.fixed_memory_frames // 2:
            raise ValueError(f"vision.fixed_memory_frames = {p.fixed_memory_frames} and fixed_min_frames = "
                             f"{p.fixed_min_frames}: expected 0 < min_frames <= memory_frames / 2, memory <= 255 "
                             f"(the counts are 8-bit)")
        for name, ok, want in (("fixed_gradient", 0 <= p.fixed_gradient < 255, "in [0, 255) (8-bit gradient)"),
                               ("fixed_share", 0 < p.fixed_share <= 1, "in (0, 1]"),
                               ("fixed_min_turn_deg", 0 <= p.fixed_min_turn_deg <= 180, "in [0, 180] degrees"),
                               ("fixed_max_resultant", 0 <= p.fixed_max_resultant <= 1, "in [0, 1]")):
            if not ok:
                raise ValueError(f"vision.{name} = {getattr(p, name)!r}: must be {want}")
        self._counts: np.ndarray | None = None  # (rows, cols) uint8: frames in which the pixel's gradient was strong
        self._n = 0  # frames counted
        self._heading_sum = np.zeros(2)  # sum of (cos, sin) of the counted frames' headings
        self._last: float | None = None  # heading of the last frame counted, degrees
        self._mask: np.ndarray | None = None  # the robot's own structure (None: not made yet, or none found)

    @property
    def frames(self) -> int:
        return self._n

    def update(self, grad: np.ndarray, heading_deg: float) -> bool:
        """Count one frame's gradient image (unpadded panorama, uint8) seen at ``heading_deg``. Returns
        whether it was counted: only after a turn of ``fixed_min_turn_deg`` since the last frame counted."""
        p = self.p
        if not math.isfinite(heading_deg):  # no compass reading: no turn can be told
            return False
        if self._counts is None or self._counts.shape != grad.shape:  # a first frame, or another camera
            self.reset(grad.shape)
        if self._last is not None and abs((heading_deg - self._last + 180.0) % 360.0 - 180.0) < p.fixed_min_turn_deg:
            return False
        assert self._counts is not None
        if self._n >= p.fixed_memory_frames:  # forget the older half: a camera that is moved or re-mounted
            self._counts >>= 1
            self._n //= 2
            self._heading_sum /= 2.0
        strong = np.greater(grad, p.fixed_gradient).view(np.uint8)  # 1 where strong
        cv2.add(self._counts, 1, dst=self._counts, mask=strong)
        self._n += 1
        h = math.radians(heading_deg)
        self._heading_sum += (math.cos(h), math.sin(h))
        self._last = float(heading_deg)
        # made again every REMAKE_EVERY frames counted once there is one (it changes slowly; making it costs ~0.5 ms),
        # and at every frame counted while there is none (a frame is counted only after a turn: a few a second)
        if self.ready() and (self._n % REMAKE_EVERY == 0 or self._mask is None):
            self._mask = self._make()
        return True

    def reset(self, shape: tuple[int, ...]) -> None:
        self._counts = np.zeros(shape[:2], np.uint8)
        self._n, self._heading_sum, self._last, self._mask = 0, np.zeros(2), None, None

    def ready(self) -> bool:
        """Enough frames, at headings spread round the circle (their mean resultant length under
        ``fixed_max_resultant``), for a pixel strong in nearly all of them to be the robot's own."""
        p = self.p
        return (self._n >= p.fixed_min_frames
                and float(np.hypot(*self._heading_sum)) / max(1, self._n) <= p.fixed_max_resultant)

    def mask(self) -> np.ndarray | None:
        """(rows, cols) bool: the robot's own structure, widened by the focal points' separation (a focal point
        that close sits on its edge); None until the frames counted are ``ready``, or if there is none."""
        return self._mask

    def _make(self) -> np.ndarray | None:
        assert self._counts is not None
        fixed: np.ndarray = (self._counts >= math.ceil(self.p.fixed_share * self._n)).astype(np.uint8)
        # a row fixed nearly all round (the mirror's rim) is the same at every heading: it moves across no part
        # of the world as the robot turns, so it is left as it is (only what stands at some bearings is); and so
        # are the rim's ragged fringes, a row or two tall (the circle drawn on the camera's pixel grid): the
        # robot's own things at some bearings stand several rows tall
        fixed[fixed.mean(axis=1) > 0.5] = 0
        fixed = cv2.morphologyEx(fixed, cv2.MORPH_OPEN, np.ones((5, 1), np.uint8))
        if not fixed.any():
            return None
        pad = self.p.min_separation_px  # the panorama wraps round: widen across column 0 too
        k = 2 * pad + 1
        wide = cv2.dilate(cv2.copyMakeBorder(fixed, 0, 0, pad, pad, cv2.BORDER_WRAP), np.ones((k, k), np.uint8))
        return wide[:, pad:-pad].astype(bool)

    def state(self) -> dict[str, np.ndarray]:
        counts = self._counts if self._counts is not None else np.zeros((0, 0), np.uint8)
        last = np.nan if self._last is None else self._last
        mask = np.packbits(self._mask) if self._mask is not None else np.zeros(0, np.uint8)
        return {"counts": counts.copy(), "meta": np.array([self._n, *self._heading_sum, last], float), "mask": mask}

    def load_state(self, st: dict[str, np.ndarray]) -> None:
        counts, meta = np.asarray(st["counts"]), np.asarray(st["meta"], float)
        packed = np.asarray(st.get("mask", np.zeros(0, np.uint8)), np.uint8)
        if counts.ndim != 2 or meta.shape != (4,) or not np.isfinite(meta[:3]).all() or meta[0] < 0:
            raise ValueError(f"vision fixed structure: counts of shape {counts.shape} and meta {meta.tolist()} "
                             f"(expected 2-D counts and [frames, cos sum, sin sum, last heading])")
        if counts.size and int(counts.max()) > meta[0]:
            raise ValueError(f"vision fixed structure: a pixel counted {int(counts.max())} times in "
                             f"{int(meta[0])} frames")
        if packed.size not in (0, (counts.size + 7) // 8):
            raise ValueError(f"vision fixed structure: a mask of {packed.size} bytes for {counts.shape} counts")
        self._counts = counts.astype(np.uint8) if counts.size else None
        self._n, self._heading_sum = int(meta[0]), meta[1:3].copy()
        self._last = None if math.isnan(meta[3]) else float(meta[3])
        self._mask = (np.unpackbits(packed, count=counts.size).reshape(counts.shape).astype(bool)
                      if packed.size else None)
