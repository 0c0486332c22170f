"""Landmarks from the panoramic camera (paper section 2).

frame (640 x 480, circular, from the omnidirectional mirror)
  -> unwrap to the 1500 x 240 panorama (``cv2.remap`` with maps built once)
  -> gradient image (L1 Sobel magnitude of the slightly smoothed panorama: luminance offsets cancel out)
  -> difference of Gaussians: its local maxima are the curvature (focal) points
  -> the 32 of most contrast against their surroundings (so uneven light does not decide),
     at least ``min_separation_px`` apart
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

import cv2
import numpy as np
from scipy.ndimage import map_coordinates

from .fixed_structure import FixedStructure
from .params import MirrorParams, VisionParams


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
        self.dropped = 0  # new views not learned because max_landmarks neurons exist already
        self.fixed = FixedStructure(p)  # what the camera sees of the robot itself: no focal points there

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
        m = self.mirror
        if frame.shape[:2] != (m.height, m.width):  # the maps would sample the wrong pixels, silently
            raise ValueError(f"vision: a {frame.shape[1]}x{frame.shape[0]} frame, but the mirror is placed in a "
                             f"{m.width}x{m.height} one ([camera] mirror_width, mirror_height, mirror_cx, ...)")
        gray = as_grey(frame)
        # bilinear: nearest-pixel sampling makes the snapshots of a rotated view differ (measured)
        return cv2.remap(gray, self._maps[0], self._maps[1], cv2.INTER_LINEAR)

    def gradient(self, pano: np.ndarray) -> np.ndarray:
        padded = cv2.copyMakeBorder(pano, 0, 0, self._pad, self._pad, cv2.BORDER_WRAP)
        if self.p.pre_blur_px > 0:
            padded = _blur(padded, self.p.pre_blur_px, np.uint8)
        # |gx| + |gy| in 8 bits: the L1 gradient magnitude, luminance offsets cancel out
        gx = cv2.convertScaleAbs(cv2.Sobel(padded, cv2.CV_16S, 1, 0, ksize=3), alpha=0.5)
        gy = cv2.convertScaleAbs(cv2.Sobel(padded, cv2.CV_16S, 0, 1, ksize=3), alpha=0.5)
        return cv2.add(gx, gy)

    def focal_points(self, grad: np.ndarray, exclude: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(columns in the unpadded panorama, rows, DoG responses) of the curvature points of most
        contrast against their surroundings (``contrast_norm_px``), at sub-pixel positions; none where
        ``exclude`` (unpadded panorama's shape, bool) is set: the robot's own structure.

        The DoG runs at full resolution and each peak is refined by a parabola through its neighbours:
        a robot that turns by a fraction of a column sees the same points moved by that fraction, so
        the snapshots around them stay the same views (at half resolution on a 2-pixel grid, any real
        turn moved every snapshot centre by up to a pixel and changed every landmark's identity)."""
        p = self.p
        s1, s2 = p.dog_sigma
        g = grad.astype(np.float32)
        # The narrow Gaussian at full resolution; the wide one is smooth enough to be computed at half
        # resolution (after the pyramid's own anti-alias blur) and interpolated back: a third of the cost.
        # (The narrow one reads the 8-bit gradient directly into floats: the same filter, a quarter faster
        # than on the float copy; the sums differ from it by float rounding, below 1e-5.)
        if not hasattr(self, "_fine_kernel"):
            self._fine_kernel = cv2.getGaussianKernel(2 * math.ceil(3.0 * s1) + 1, s1, cv2.CV_32F)
        fine = cv2.sepFilter2D(grad, cv2.CV_32F, self._fine_kernel, self._fine_kernel)
        small = cv2.pyrDown(g)  # its 5-tap kernel is a Gaussian of sigma ~1.1 (full-resolution pixels)
        wide = _blur(small, math.sqrt(max(s2 * s2 - 1.1 ** 2, 0.25)) / 2)
        dog = fine - cv2.resize(wide, (g.shape[1], g.shape[0]), interpolation=cv2.INTER_LINEAR)
        k = 2 * p.min_separation_px - 1  # a peak is the maximum of its k x k square: peaks are min_separation apart
        peaks = (dog >= cv2.dilate(dog, np.ones((k, k), np.uint8))) & (dog > 0)
        half = p.snapshot // 2
        peaks[:half], peaks[-half:] = False, False  # a snapshot needs room above and below
        w = grad.shape[1] - 2 * self._pad
        peaks[:, : self._pad], peaks[:, self._pad + w:] = False, False  # the padding repeats the other end
        if exclude is not None and exclude.shape == (grad.shape[0], w):
            peaks[:, self._pad: self._pad + w] &= ~exclude
        rows, cols = np.divmod(np.flatnonzero(peaks), peaks.shape[1])  # (flat indices: ten times np.nonzero's speed)
        resp = dog[rows, cols]
        rank: np.ndarray = resp
        if p.contrast_norm_px > 0 and len(resp):
            # ranked by contrast against their surroundings: the mean gradient around each point (a wide
            # Gaussian, computed at 1/8 resolution down the pyramid, sampled bilinearly at the peak)
            eighth = cv2.pyrDown(cv2.pyrDown(small))
            local = _blur(eighth, p.contrast_norm_px / 8)
            around = map_coordinates(local, [rows / 8.0, cols / 8.0], order=1, mode="nearest")
            rank = resp / (around + p.contrast_floor)
        if len(resp) > p.n_focal:
            top = np.argpartition(-rank, p.n_focal)[: p.n_focal]
            rows, cols, resp = rows[top], cols[top], resp[top]
        # sub-pixel: the vertex of the parabola through the peak and its two neighbours, per axis
        m = dog[rows, cols]
        x = cols + _vertex(dog[rows, cols - 1], m, dog[rows, cols + 1])
        y = rows + _vertex(dog[rows - 1, cols], m, dog[rows + 1, cols])
        return np.mod(x - self._pad, w), y, resp  # a refined peak may cross column 0: the panorama wraps

    def snapshots(self, grad: np.ndarray, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(n, snapshot^2) binarised log-polar views around each focal point, unit-normalised.

        Rows are angles, columns log-radii from ``snapshot_r0_px`` out to half the snapshot size, sampled
        bilinearly at the sub-pixel centres. The gradient is smoothed first (``snapshot_blur_px``): the
        innermost radii would otherwise sample single, noisy pixels, whose binarised values flip from one
        frame to the next. Only the views are smoothed, not the whole panorama: the squares around the
        points (with a 3-sigma margin) are stacked into one strip, blurred and sampled by one ``cv2.remap``
        (the margin keeps each square's blur free of its neighbours in the strip)."""
        p = self.p
        s = p.snapshot
        if not hasattr(self, "_lp"):
            rho = np.exp(np.linspace(math.log(p.snapshot_r0_px), math.log(s / 2), s))
            phi = 2 * math.pi * np.arange(s) / s
            self._lp = ((np.cos(phi)[:, None] * rho[None, :]).astype(np.float32),
                        (np.sin(phi)[:, None] * rho[None, :]).astype(np.float32))
        n = len(cols)
        if n == 0:
            return np.zeros((0, s * s), np.float32)
        margin = math.ceil(3.0 * p.snapshot_blur_px) if p.snapshot_blur_px > 0 else 0
        r = s // 2 + 1 + margin  # the square's half-size: the outer radius, a pixel for bilinear, the margin
        size = 2 * r + 1
        x = (cols + self._pad).astype(np.float32)
        y = rows.astype(np.float32)
        ix, iy = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
        # the squares, copied out of the panorama padded by r on every side (replicated border)
        padded = cv2.copyMakeBorder(grad, r, r, r, r, cv2.BORDER_REPLICATE)
        squares = np.lib.stride_tricks.sliding_window_view(padded, (size, size))[iy, ix]
        strip = squares.astype(np.float32).reshape(n * size, size)
        if margin:
            strip = _blur(strip, p.snapshot_blur_px)
        mx = self._lp[0][None] + (x - ix + r)[:, None, None]
        my = self._lp[1][None] + (y - iy + r)[:, None, None] + (size * np.arange(n, dtype=np.float32))[:, None, None]
        lp = cv2.remap(strip, mx.reshape(n * s, s).astype(np.float32), my.reshape(n * s, s).astype(np.float32),
                       cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_REPLICATE).reshape(n, s * s)
        out = (lp > _row_median(lp)).astype(np.float32) * 2.0 - 1.0
        return out / math.sqrt(s * s)

    # -- landmark neurons ---------------------------------------------------------------------------
    def recognise(self, views: np.ndarray, learn: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each snapshot: the landmark neurons responding and their activities (a soft competition).

        Every neuron within ``soft_margin`` of the best match responds (several interpretations of one
        snapshot, section 2), each with activity 1: the competition decides *which* landmarks are
        present; how well this frame matched them is a property of the frame (noise, exposure, blur),
        not of the place, and letting it into Eq. 1 made P a measure of image quality (measured: the
        learned cell's P at its own spot was capped at ~0.975 by runner-up activities of ~0.96, and
        fell below RT 5 cm away). Below ``vigilance`` the snapshot is no known landmark, and a new
        neuron learns it. A winner's prototype is the running mean of the snapshots it has won, so
        it settles instead of drifting away from what the place cells learned.

        Returns (view index, neuron index) pairs ``(m, 2)``, their activities ``(m,)`` and how well each
        pair matched (cosine similarity, ``(m,)``)."""
        p = self.p
        nv = len(views)
        if nv == 0:
            return np.zeros((0, 2), np.int64), np.zeros(0), np.zeros(0)
        sims = views @ self.prototypes.T if self.n else np.zeros((nv, 0), np.float32)
        best = sims.max(axis=1) if sims.shape[1] else np.full(nv, -1.0, np.float32)
        known = best >= p.vigilance
        v_idx, j_idx = np.nonzero(known[:, None] & (sims >= best[:, None] - p.soft_margin))
        acts = np.ones(len(v_idx))
        pairs = [np.column_stack([v_idx, j_idx])]
        act_list = [acts]
        match_list = [sims[v_idx, j_idx].astype(float)]
        if learn:
            if known.any():  # each winner: the running mean of every snapshot it has won (then renormalised)
                kv = np.nonzero(known)[0]
                w, inv, cnt = np.unique(sims[kv].argmax(axis=1), return_inverse=True, return_counts=True)
                total = _sum_by_group(views[kv], inv, cnt)
                uses = self._uses[w].astype(np.float32)[:, None]
                proto = (self._protos[w] * uses + total) / (uses + cnt[:, None])
                self._protos[w] = proto / np.maximum(1e-9, np.linalg.norm(proto, axis=1, keepdims=True))
                self._uses[w] += cnt
            # new landmarks (few, once the world is known): one neuron for each unknown snapshot, even where two
            # of one frame look alike (VisionParams.vigilance: they are two landmarks at two azimuths)
            for v in np.nonzero(~known)[0].tolist():
                if self.n >= p.max_landmarks:  # full: this view and the frame's other new ones are not learned
                    self.dropped += int(np.count_nonzero(~known[v:]))
                    break
                pairs.append(np.array([[v, self._add(views[v])]]))
                act_list.append(np.array([1.0]))
                match_list.append(np.array([1.0]))
        return (np.concatenate(pairs).astype(np.int64).reshape(-1, 2), np.concatenate(act_list),
                np.concatenate(match_list))

    def process(self, frame: np.ndarray, heading_deg: float, learn: bool = True,
                is_panorama: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """A camera frame (or a panorama) and the compass heading -> (L, theta) per landmark neuron."""
        frame = as_8bit(frame)
        pano = as_grey(frame if is_panorama else self.unwrap(frame))
        given = pano.shape
        small = given[0] < self.p.snapshot + 3 or given[1] < 2 * self.p.snapshot
        if is_panorama and not small and given[1] > self.p.pano_width:
            pano = to_width(pano, self.p.pano_width)
        if small or pano.shape[0] < self.p.snapshot + 3:
            also = f" ({pano.shape[1]}x{pano.shape[0]} at the stage's {self.p.pano_width} columns)" \
                if pano.shape != given else ""
            raise ValueError(f"vision: a panorama of {given[1]}x{given[0]}{also} is too small for "
                             f"{self.p.snapshot}-pixel snapshots")
        grad = self.gradient(pano)
        exclude = None
        if self.p.fixed_structure:
            if learn:  # (learning off changes nothing: a replay or a probe asks the model as it is)
                self.fixed.update(grad[:, self._pad: grad.shape[1] - self._pad], heading_deg)
            exclude = self.fixed.mask()
            if exclude is not None and exclude.shape == (grad.shape[0], grad.shape[1] - 2 * self._pad):
                grad = self._neutralise(grad, exclude)
            else:
                exclude = None
        cols, rows, _ = self.focal_points(grad, exclude)
        views = self.snapshots(grad, cols, rows)
        pairs, acts, match = self.recognise(views, learn)
        L, theta = np.zeros(self.n), np.zeros(self.n)
        if len(pairs):
            width = pano.shape[1]
            bearing = 2 * math.pi * cols[pairs[:, 0]] / width
            az = np.mod(math.radians(heading_deg) + bearing, 2 * math.pi)
            order = np.argsort(match, kind="stable")  # where a neuron answers several snapshots, the best wins
            L[pairs[order, 1]] = np.clip(acts[order], 0.0, 1.0)
            theta[pairs[order, 1]] = az[order]
        return L, theta

    def _neutralise(self, grad: np.ndarray, exclude: np.ndarray) -> np.ndarray:
        """The padded gradient image with the robot's own structure replaced by each row's mean gradient
        elsewhere: no edge of it is left to rank the world's points against (``contrast_norm_px``) or to fall
        into their snapshots, where it would move across them as the robot turns."""
        if getattr(self, "_excluded", None) is not exclude:  # the mask changes only when a frame is counted
            padded = cv2.copyMakeBorder(exclude.view(np.uint8), 0, 0, self._pad, self._pad, cv2.BORDER_WRAP) * 255
            self._excluded, self._masked, self._kept = exclude, padded, cv2.bitwise_not(padded)
            self._n_kept = np.maximum(1, np.count_nonzero(self._kept, axis=1))
        kept = cv2.bitwise_and(grad, self._kept)
        total = cv2.reduce(kept, 1, cv2.REDUCE_SUM, dtype=cv2.CV_32S)[:, 0]
        fill = np.ascontiguousarray(np.broadcast_to((total // self._n_kept).astype(np.uint8)[:, None], grad.shape))
        return cv2.bitwise_or(kept, cv2.bitwise_and(fill, self._masked))

    def state(self) -> dict[str, np.ndarray]:
        fixed = {f"fixed_{k}": v for k, v in self.fixed.state().items()}
        return {"prototypes": self.prototypes.copy(), "uses": self.uses.copy(), **fixed}

    def load_state(self, st: dict[str, np.ndarray]) -> None:
        protos = st["prototypes"].astype(np.float32)
        if protos.ndim != 2 or protos.shape[1] != self._protos.shape[1]:
            raise ValueError(f"vision prototypes have shape {protos.shape}, expected (n, {self._protos.shape[1]})")
        self._protos = np.vstack([protos, np.zeros((max(64, len(protos)), protos.shape[1]), np.float32)])
        self._uses = np.concatenate([st["uses"].astype(np.int64), np.zeros(max(64, len(protos)), np.int64)])
        self._n = len(protos)
        if "fixed_counts" in st:  # (a model saved before the robot's own structure was counted has none)
            self.fixed.load_state({k[len("fixed_"):]: v for k, v in st.items() if k.startswith("fixed_")})
        else:
            self.fixed = FixedStructure(self.p)


def as_8bit(img) -> np.ndarray:
    """An image as the 8-bit array the stage works on, or a ValueError saying what is wrong with it.

    uint8 as it is. A photograph read or resized by another library often arrives otherwise: floats in
    [0, 1] (scikit-image, PIL's ``F`` mode divided by 255) are scaled to [0, 255], floats with a larger maximum
    are taken as [0, 255]; integer arrays whose values fit [0, 255] are taken as they are (an 8-bit picture
    cast to a wider type), a 16-bit unsigned image with larger values (a machine-vision camera) keeps its top 8
    bits; booleans are 0 or 255. The gradient, the focal points' contrast ranking and the binarised snapshots
    depend little on the absolute scale; refused: NaN or infinite pixels, negative values, and values no 8-bit
    reading covers."""
    a = np.asarray(img)
    if a.ndim not in (2, 3):
        raise ValueError(f"vision: an image is a 2-D grey or 3-D BGR array, not one of shape {a.shape}")
    if a.dtype == np.uint8:
        return a
    what = f"a {a.dtype} image of shape {a.shape}"
    if a.size == 0:
        raise ValueError(f"vision: {what} is empty")
    if a.dtype == np.bool_:
        return a.astype(np.uint8) * np.uint8(255)
    if np.issubdtype(a.dtype, np.floating):
        if not np.isfinite(a).all():
            raise ValueError(f"vision: {what} has NaN or infinite pixels")
        lo, hi = float(a.min()), float(a.max())
        if lo < 0 or hi > 255:
            raise ValueError(f"vision: {what} has values in [{lo:g}, {hi:g}]; floats in [0, 1] or [0, 255] expected")
        scale = 255.0 if hi <= 1.0 else 1.0
        return np.clip(np.rint(a * scale), 0, 255).astype(np.uint8)
    if np.issubdtype(a.dtype, np.integer):
        lo, hi = int(a.min()), int(a.max())
        if lo >= 0 and hi <= 255:
            return a.astype(np.uint8)
        if a.dtype == np.uint16:
            return (a >> 8).astype(np.uint8)
        raise ValueError(f"vision: {what} has values in [{lo}, {hi}]; 8-bit ([0, 255]) or uint16 values expected")
    raise ValueError(f"vision: {what}: grey or BGR pixels as uint8 (or floats, uint16) expected")


def to_width(pano: np.ndarray, width: int) -> np.ndarray:
    """A full panorama wider than the stage's resampled to ``width`` columns, its rows by the same factor (square
    pixels kept), area-averaged.

    The stage's sizes (the DoG's sigmas, the snapshots' 32 pixels, the focal points' separation) are pixels of
    the paper's 1500-column panorama: angles, 0.24 degrees a column. A wider panorama is a finer angular
    resolution, where the same 32-pixel snapshot covers less of the scene: the photograph check (bench/compass.py
    with the panoramas scaled, one room, 20-40 cm from the references) fell from 68.75 % to 56.25 % at twice the
    paper's (3000 x 480), and is 68.75 % again resampled. A narrower one is left as it is: enlarging adds no
    detail (at two thirds, 1000 x 160: 71.25 % as it is, 63.75 % enlarged to 1500; 80 queries, ~5 points of
    standard error)."""
    h, w = pano.shape[:2]
    return cv2.resize(pano, (width, max(1, round(h * width / w))), interpolation=cv2.INTER_AREA)


def as_grey(img: np.ndarray) -> np.ndarray:
    """A grey, BGR or BGRA image as one grey channel (a ValueError naming any other channel count)."""
    if img.ndim == 2:
        return img
    code = {1: None, 3: cv2.COLOR_BGR2GRAY, 4: cv2.COLOR_BGRA2GRAY}.get(img.shape[2], -1)
    if code == -1:
        raise ValueError(f"vision: an image with {img.shape[2]} channels (grey, BGR or BGRA expected)")
    return img[..., 0] if code is None else cv2.cvtColor(img, code)


def _blur(img: np.ndarray, sigma: float, dtype=np.float32) -> np.ndarray:
    """A Gaussian blur truncated at 3 sigma (OpenCV's default for float images is 4 sigma: a third more
    taps for weights below 0.3 %)."""
    k = 2 * math.ceil(3.0 * sigma) + 1
    return np.asarray(cv2.GaussianBlur(img, (k, k), sigma), dtype)


def _sum_by_group(values: np.ndarray, group: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``np.add.at(zeros, group, values)`` bit for bit (each group's rows added in their order), in a sixth
    of its time (32 x 1024 float32: 0.56 -> 0.10 ms): the k-th row of every group is added in one
    vectorised step, where no group repeats, for k up to the largest group (one or two steps a frame)."""
    total = np.zeros((len(counts), values.shape[1]), values.dtype)
    order = np.argsort(group, kind="stable")
    rank = np.empty(len(group), np.intp)
    rank[order] = np.arange(len(group)) - np.repeat(np.cumsum(counts) - counts, counts)
    for k in range(int(counts.max(initial=0))):
        sel = rank == k
        total[group[sel]] += values[sel]
    return total


def _row_median(a: np.ndarray) -> np.ndarray:
    """``np.median(a, axis=1, keepdims=True)``, bit for bit, in a seventh of its time: one partition at the
    middle and the largest value below it (numpy partitions at two indices, as its median does, much more
    slowly than at one; measured on 32 x 1024 float32: 0.35 -> 0.05 ms)."""
    h = a.shape[1] // 2
    part = np.partition(a, h, axis=1)
    upper = part[:, h:h + 1]
    if a.shape[1] % 2:
        return upper
    return (part[:, :h].max(axis=1, keepdims=True) + upper) / a.dtype.type(2)


def _vertex(left: np.ndarray, mid: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Offset (-0.5 .. 0.5) of the vertex of the parabola through (-1, left), (0, mid), (1, right)."""
    den = left - 2.0 * mid + right
    safe = np.where(den < 0, den, -1.0)
    return np.where(den < 0, np.clip(0.5 * (left - right) / safe, -0.5, 0.5), 0.0)
