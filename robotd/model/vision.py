"""Landmarks from the panoramic camera (paper section 2).

frame (640 x 480, circular, from the omnidirectional mirror)
  -> unwrap to the 1500 x 240 panorama (``cv2.remap`` with maps built once)
  -> gradient image (L1 Sobel magnitude: luminance changes cancel out)
  -> difference of Gaussians: its local maxima are the curvature (focal) points
  -> the 32 strongest, at least ``min_separation_px`` apart
  -> around each, a 32 x 32 log-polar snapshot (one ``cv2.remap`` for all), binarised
  -> landmark neurons: each snapshot activates every prototype within
     ``soft_margin`` of the best match (a soft competition: several
     interpretations); no prototype above ``vigilance`` recruits a new neuron;
     the winner's prototype learns
  -> each active neuron with the azimuth of its focal point: the panorama
     column gives the bearing from the robot's front (clockwise), the compass
     gives the robot's azimuth.

The panorama wraps around, so it is padded with its own other end before
filtering. The result has the form the place cells take: ``L`` (activity per
landmark neuron) and ``theta`` (azimuth per neuron, radians from north).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .params import VisionParams


@dataclass(frozen=True)
class MirrorParams:
    """Where the mirror's image sits in the camera frame (calibrate on the robot)."""

    width: int = 640
    height: int = 480
    cx: float = 320.0
    cy: float = 240.0
    r_inner: float = 40.0
    r_outer: float = 236.0


def unwrap_maps(m: MirrorParams, pano_w: int, pano_h: int) -> tuple[np.ndarray, np.ndarray]:
    """Panorama pixel (row, col) -> frame (x, y): column = bearing clockwise from the robot's front
    (up in the frame), row 0 = the outer radius."""
    rows, cols = np.mgrid[0:pano_h, 0:pano_w].astype(np.float32)
    bearing = cols / pano_w * 2 * np.pi
    r = m.r_outer - rows / (pano_h - 1) * (m.r_outer - m.r_inner)
    return (m.cx + r * np.sin(bearing)).astype(np.float32), (m.cy - r * np.cos(bearing)).astype(np.float32)


class LandmarkVision:
    def __init__(self, params: VisionParams | None = None, mirror: MirrorParams | None = None) -> None:
        self.p = p = params or VisionParams()
        self.mirror = mirror or MirrorParams()
        self._maps = unwrap_maps(self.mirror, p.pano_width, p.pano_height)
        self._pad = p.snapshot  # columns borrowed from the other end of the panorama
        self._protos = np.zeros((64, p.snapshot * p.snapshot), np.float32)  # grows by doubling
        self._uses = np.zeros(64, np.int64)
        self._n = 0

    @property
    def n(self) -> int:
        return self._n

    @property
    def prototypes(self) -> np.ndarray:
        return self._protos[: self._n]

    @property
    def uses(self) -> np.ndarray:
        return self._uses[: self._n]

    def _add(self, view: np.ndarray) -> int:
        if self._n == len(self._protos):
            self._protos = np.vstack([self._protos, np.zeros_like(self._protos)])
            self._uses = np.concatenate([self._uses, np.zeros_like(self._uses)])
        self._protos[self._n], self._uses[self._n] = view, 1
        self._n += 1
        return self._n - 1

    # -- image stages -------------------------------------------------------------------------------
    def unwrap(self, frame: np.ndarray) -> np.ndarray:
        gray = frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        # bilinear: nearest-pixel sampling makes the snapshots of a rotated view differ (measured)
        return cv2.remap(gray, self._maps[0], self._maps[1], cv2.INTER_LINEAR)

    def gradient(self, pano: np.ndarray) -> np.ndarray:
        padded = cv2.copyMakeBorder(pano, 0, 0, self._pad, self._pad, cv2.BORDER_WRAP)
        # |gx| + |gy| in 8 bits: the L1 gradient magnitude, luminance offsets cancel out
        gx = cv2.convertScaleAbs(cv2.Sobel(padded, cv2.CV_16S, 1, 0, ksize=3), alpha=0.5)
        gy = cv2.convertScaleAbs(cv2.Sobel(padded, cv2.CV_16S, 0, 1, ksize=3), alpha=0.5)
        return cv2.add(gx, gy)

    def focal_points(self, grad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(columns in the unpadded panorama, rows, DoG responses) of the strongest curvature points."""
        p = self.p
        s1, s2 = p.dog_sigma
        # The DoG at half resolution: focal points are a low-resolution notion (section 2), and the
        # blurs cost a quarter as much.
        small = cv2.resize(grad, (grad.shape[1] // 2, grad.shape[0] // 2),
                           interpolation=cv2.INTER_AREA).astype(np.float32)
        dog = cv2.GaussianBlur(small, (0, 0), s1 / 2) - cv2.GaussianBlur(small, (0, 0), s2 / 2)
        k = 2 * ((p.min_separation_px + 1) // 2) + 1  # +-min_separation/2 at half resolution
        peaks = (dog >= cv2.dilate(dog, np.ones((k, k), np.uint8))) & (dog > 0)
        half = p.snapshot // 4
        peaks[:half], peaks[-half:] = False, False  # a snapshot needs room above and below
        peaks[:, : self._pad // 2], peaks[:, -(self._pad // 2):] = False, False  # padding: the other end
        rows, cols = np.nonzero(peaks)
        resp = dog[rows, cols]
        rows, cols = 2 * rows + 1, 2 * cols + 1
        if len(resp) > p.n_focal:
            top = np.argpartition(-resp, p.n_focal)[: p.n_focal]
            rows, cols, resp = rows[top], cols[top], resp[top]
        return cols - self._pad, rows, resp

    def snapshots(self, grad: np.ndarray, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(n, snapshot^2) binarised log-polar views around each focal point, unit-normalised.

        One ``cv2.remap`` samples every view at once: rows are angles, columns log-radii
        (the layout of ``cv2.warpPolar(..., WARP_POLAR_LOG)``), out to half the snapshot size."""
        s = self.p.snapshot
        if not hasattr(self, "_lp"):
            half = s / 2
            rho = np.exp(np.arange(s) * math.log(half) / s)  # 1 .. half pixels, log-spaced
            phi = 2 * math.pi * np.arange(s) / s
            self._lp = ((np.cos(phi)[:, None] * rho[None, :]).astype(np.float32),
                        (np.sin(phi)[:, None] * rho[None, :]).astype(np.float32))
        n = len(cols)
        if n == 0:
            return np.zeros((0, s * s), np.float32)
        mx = (self._lp[0][None] + (cols + self._pad).astype(np.float32)[:, None, None]).reshape(n * s, s)
        my = (self._lp[1][None] + rows.astype(np.float32)[:, None, None]).reshape(n * s, s)
        lp = cv2.remap(grad, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).reshape(n, s * s)
        out = (lp > np.median(lp, axis=1, keepdims=True)).astype(np.float32) * 2.0 - 1.0
        return out / math.sqrt(s * s)

    # -- landmark neurons ---------------------------------------------------------------------------
    def recognise(self, views: np.ndarray, learn: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """For each snapshot: neuron indices responding and their activities (a soft competition).

        Returns (view index, neuron index, activity) triples as two arrays ``pairs`` (m, 2) and ``act`` (m,).
        """
        p = self.p
        pairs, acts = [], []
        sims = views @ self.prototypes.T if self.n else np.zeros((len(views), 0), np.float32)
        for v in range(len(views)):
            best = float(sims[v].max()) if sims.shape[1] else -1.0
            if best < p.vigilance:
                if not learn or self.n >= p.max_landmarks:
                    continue
                pairs.append((v, self._add(views[v])))
                acts.append(1.0)
                continue
            near = np.nonzero(sims[v] >= best - p.soft_margin)[0]
            pairs.extend((v, int(j)) for j in near)
            acts.extend(float(sims[v, j]) for j in near)
            if learn:
                w = int(np.argmax(sims[v]))
                proto = (1 - p.learning_rate) * self._protos[w] + p.learning_rate * views[v]
                self._protos[w] = proto / max(1e-9, float(np.linalg.norm(proto)))
                self._uses[w] += 1
        return np.array(pairs, dtype=np.int64).reshape(-1, 2), np.array(acts)

    def process(self, frame: np.ndarray, heading_deg: float, learn: bool = True,
                is_panorama: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """A camera frame (or a panorama) and the compass heading -> (L, theta) per landmark neuron."""
        pano = frame if is_panorama else self.unwrap(frame)
        grad = self.gradient(pano)
        cols, rows, _ = self.focal_points(grad)
        views = self.snapshots(grad, cols, rows)
        pairs, acts = self.recognise(views, learn)
        L, theta = np.zeros(self.n), np.zeros(self.n)
        if len(pairs):
            bearing = 2 * math.pi * cols[pairs[:, 0]] / self.p.pano_width
            az = np.mod(math.radians(heading_deg) + bearing, 2 * math.pi)
            order = np.argsort(acts)  # where a neuron answers several snapshots, the best match wins
            L[pairs[order, 1]] = np.clip(acts[order], 0.0, 1.0)
            theta[pairs[order, 1]] = az[order]
        return L, theta

    def state(self) -> dict[str, np.ndarray]:
        return {"prototypes": self.prototypes.copy(), "uses": self.uses.copy()}

    def load_state(self, st: dict[str, np.ndarray]) -> None:
        protos = st["prototypes"].astype(np.float32)
        if protos.ndim != 2 or protos.shape[1] != self._protos.shape[1]:
            raise ValueError(f"vision prototypes have shape {protos.shape}, expected (n, {self._protos.shape[1]})")
        self._protos = np.vstack([protos, np.zeros((max(64, len(protos)), protos.shape[1]), np.float32)])
        self._uses = np.concatenate([st["uses"].astype(np.int64), np.zeros(max(64, len(protos)), np.int64)])
        self._n = len(protos)
