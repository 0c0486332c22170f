"""Place cells (paper section 3, Eq. 1), vectorised over cells and over independent agents.

    P_k = (1 / l_k) * sum_i  w_ik * f_s(L_i) * g_d(theta^L_ik - theta_i)

with ``w_ik`` in {0, 1} (landmark i was used to learn cell k), ``l_k = sum_i w_ik``,
``f_s(x) = [x - s]^+ / (1 - s)`` and ``g_d(x) = [1 - |x| / (d pi)]^+``. A new
cell is recruited when every cell is below the recognition threshold RT; it
learns the landmarks seen now and their azimuths. Among cells at or above RT
the most active wins.

Speed: only cells that can reach RT can win or prevent a recruitment, so Eq. 1
is evaluated in full only for cells whose upper bound reaches RT — usually a
handful of thousands. Two bounds, each a matrix-vector product:

- ``f_s <= 1``, ``g_d <= 1``: ``P_k <= B_k = (1/l_k) sum_i w_ik f_i``;
- for ``d >= 1`` (so that ``g_d(x) = 1 - |x|/(d pi)`` on the whole circle) and
  ``|x| >= 1 - cos x``:  ``P_k <= B_k - (B_k l_k - C_k . (f cos theta) - S_k . (f sin theta)) / (d pi l_k)``
  with ``C = w cos theta^L`` and ``S = w sin theta^L`` stored with the cells.

:meth:`PlaceCells.activity` evaluates Eq. 1 for every cell.

The ``batch`` axis holds independent agents (each its own cells), so an
experiment with ten animats is one set of array operations per cycle.
"""

from __future__ import annotations

import math

import numpy as np

from .params import PlaceParams


def f_s(x: np.ndarray, s: float) -> np.ndarray:
    return np.maximum(np.asarray(x, dtype=float) - s, 0.0) / (1.0 - s)


def g_d(x: np.ndarray, d: float) -> np.ndarray:
    return np.maximum(1.0 - np.abs(x) / (d * math.pi), 0.0)


def angle_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.mod(a - b + math.pi, 2 * math.pi) - math.pi


class PlaceCells:
    omega: np.ndarray  # (batch, capacity, n_landmarks) w_ik
    theta: np.ndarray  # learned azimuths theta^L_ik
    length: np.ndarray  # l_k
    _cos: np.ndarray
    _sin: np.ndarray
    def __init__(self, n_landmarks: int, params: PlaceParams | None = None, batch: int = 1,
                 capacity: int = 64) -> None:
        self.p = params or PlaceParams()
        if not 0.0 <= self.p.s < 1.0:
            raise ValueError(f"place.s={self.p.s} must be in [0, 1)")
        if not 0.0 < self.p.d <= 4.0:
            raise ValueError(f"place.d={self.p.d} must be in (0, 4]")
        self.batch = batch
        self.n_landmarks = n_landmarks
        self.count = np.zeros(batch, dtype=np.int64)
        self._alloc(capacity, n_landmarks)

    def _alloc(self, cap: int, nl: int) -> None:
        old = getattr(self, "omega", None)
        omega = np.zeros((self.batch, cap, nl), np.float32)
        theta = np.zeros((self.batch, cap, nl))  # float64: Eq. 1 itself is evaluated exactly
        cos_t = np.zeros((self.batch, cap, nl), np.float32)
        sin_t = np.zeros((self.batch, cap, nl), np.float32)
        length = np.full((self.batch, cap), np.inf, np.float32)  # unused rows: bounds of 0, never candidates
        if old is not None:
            c, n = old.shape[1], old.shape[2]
            omega[:, :c, :n], theta[:, :c, :n], length[:, :c] = self.omega, self.theta, self.length
            cos_t[:, :c, :n], sin_t[:, :c, :n] = self._cos, self._sin
        self.omega, self.theta, self.length, self._cos, self._sin = omega, theta, length, cos_t, sin_t
        self.capacity, self.n_landmarks = cap, nl

    def grow_landmarks(self, n: int) -> None:
        """More landmark neurons (vision mode learns them as it goes)."""
        if n > self.n_landmarks:
            self._alloc(self.capacity, max(n, 2 * self.n_landmarks))

    # -- Eq. 1 ------------------------------------------------------------------------------
    def activity(self, L: np.ndarray, theta: np.ndarray, b: int = 0) -> np.ndarray:
        """Eq. 1 for every cell of agent ``b``: (count,). ``L``, ``theta``: (n_landmarks,)."""
        k = int(self.count[b])
        fl = f_s(np.nan_to_num(L[: self.n_landmarks]), self.p.s)
        th = np.nan_to_num(theta[: self.n_landmarks])
        w = self.omega[b, :k].astype(float)
        g = g_d(angle_diff(self.theta[b, :k].astype(float), th[None, :]), self.p.d)
        return (w * fl[None, :] * g).sum(axis=1) / self.length[b, :k]

    def _exact(self, bs: np.ndarray, ks: np.ndarray, fl: np.ndarray, th: np.ndarray) -> np.ndarray:
        # azimuths are in [0, 2 pi): the wrapped |difference| is min(|a - b|, 2 pi - |a - b|)
        x = np.abs(self.theta[bs, ks] - th[bs])
        x = np.minimum(x, 2 * math.pi - x)
        g = np.maximum(1.0 - x / (self.p.d * math.pi), 0.0)
        return (self.omega[bs, ks] * fl[bs] * g).sum(axis=1) / self.length[bs, ks]

    def recognise(self, L: np.ndarray, theta: np.ndarray, learn: bool = True, clean: bool = False):
        """One cycle for every agent. ``L``, ``theta``: (batch, n_landmarks); NaN/0 where unseen.

        Returns ``winner`` (batch,) cell index (-1: too few landmarks to be a place),
        ``activity`` (batch,) the winner's P, and ``recruited`` (batch,) bool. ``clean=True`` promises
        arrays of the right shape with azimuths already in [0, 2 pi) (the experiments' fast path).
        """
        n = self.n_landmarks
        if clean:
            th = theta
        else:
            L = np.asarray(L).reshape(self.batch, -1)[:, :n]
            th = np.asarray(theta, dtype=float).reshape(self.batch, -1)[:, :n]
            if np.isnan(th).any():
                th = np.nan_to_num(th)
            th = np.mod(th, 2 * math.pi)
        fl = f_s(L, self.p.s) if (self.p.s > 0 or L.dtype != bool) else L.astype(float)
        seen = fl > 0
        enough = np.count_nonzero(seen, axis=1) >= self.p.min_landmarks
        kmax = int(self.count.max())
        f32 = fl.astype(np.float32)
        length = self.length[:, :kmax]
        wf = np.matmul(self.omega[:, :kmax], f32[:, :, None])[..., 0]  # sum_i w_ik f_i
        if self.p.d >= 1.0:
            fc = (fl * np.cos(th)).astype(np.float32)[:, :, None]
            fsn = (fl * np.sin(th)).astype(np.float32)[:, :, None]
            dot = np.matmul(self._cos[:, :kmax], fc)[..., 0] + np.matmul(self._sin[:, :kmax], fsn)[..., 0]
            bound = (wf - (wf - dot) / (self.p.d * math.pi)) / length
        else:
            bound = wf / length
        used = enough[:, None]
        cand_b, cand_k = np.nonzero((bound >= self.p.rt - 1e-4) & used)
        winner = np.full(self.batch, -1, dtype=np.int64)
        best = np.zeros(self.batch)
        if len(cand_b):
            p = self._exact(cand_b, cand_k, fl, th)
            ok = p >= self.p.rt
            if ok.any():
                cb, ck, cp = cand_b[ok], cand_k[ok], p[ok]
                order = np.lexsort((-cp, cb))  # per agent, the most active first
                sb = cb[order]
                first = order[np.concatenate(([True], sb[1:] != sb[:-1]))]
                winner[cb[first]], best[cb[first]] = ck[first], cp[first]
        recruit = enough & (winner < 0) & learn
        if recruit.any():
            self._recruit(np.nonzero(recruit)[0], seen, th)
            winner[recruit] = self.count[recruit] - 1
            best[recruit] = 1.0
        return winner, best, recruit

    def _recruit(self, bs: np.ndarray, seen: np.ndarray, th: np.ndarray) -> None:
        if (self.count[bs] >= self.capacity).any():
            self._alloc(2 * self.capacity, self.n_landmarks)
        ks = self.count[bs]
        self.omega[bs, ks] = seen[bs]
        self.theta[bs, ks] = np.where(seen[bs], th[bs], 0.0)
        self._cos[bs, ks] = np.where(seen[bs], np.cos(th[bs]), 0.0)
        self._sin[bs, ks] = np.where(seen[bs], np.sin(th[bs]), 0.0)
        self.length[bs, ks] = seen[bs].sum(axis=1)
        self.count[bs] += 1

    def learn_cell(self, L: np.ndarray, theta: np.ndarray, b: int = 0) -> int:
        """Recruit a cell for this view unconditionally (tests, and map editing)."""
        fl = f_s(np.nan_to_num(np.asarray(L, float)), self.p.s)
        seen = (fl > 0)[None, : self.n_landmarks]
        self._recruit(np.array([b]), np.repeat(seen, self.batch, axis=0),
                      np.repeat(np.nan_to_num(np.asarray(theta, float))[None, : self.n_landmarks], self.batch, 0))
        return int(self.count[b] - 1)

    # -- persistence ------------------------------------------------------------------------------
    def state(self, b: int = 0) -> dict[str, np.ndarray]:
        k = int(self.count[b])
        return {"omega": self.omega[b, :k].copy(), "theta": self.theta[b, :k].copy(),
                "length": self.length[b, :k].copy()}

    def load_state(self, st: dict[str, np.ndarray], b: int = 0) -> None:
        k, nl = st["omega"].shape
        cap = max(self.capacity, 1 << max(k, 1).bit_length())
        self._alloc(cap, max(nl, self.n_landmarks))
        self.omega[b, :k, :nl], self.theta[b, :k, :nl], self.length[b, :k] = st["omega"], st["theta"], st["length"]
        self._cos[b, :k, :nl] = st["omega"] * np.cos(st["theta"])
        self._sin[b, :k, :nl] = st["omega"] * np.sin(st["theta"])
        self.count[b] = k
