"""Transition cells (paper section 4): one cell per observed succession A -> B of winning places.

Only feasible transitions exist, those actually observed; they are kept in an
M x N neighbour table (M places, at most N successors each; N grows if a place
ever needs more), never in an M x M matrix. Ids are dense: transition ``t``
goes from ``source[t]`` to ``target[t]``. The batch axis holds independent agents.
"""

from __future__ import annotations

import numpy as np


class TransitionCells:
    def __init__(self, batch: int = 1, max_neighbours: int = 16, places: int = 64) -> None:
        self.batch = batch
        self.count = np.zeros(batch, dtype=np.int64)
        self.succ = np.full((batch, places, max_neighbours), -1, np.int64)  # successor place
        self.tid = np.full((batch, places, max_neighbours), -1, np.int64)  # transition id
        self.n_succ = np.zeros((batch, places), np.int64)
        self.source = np.full((batch, 64), -1, np.int64)
        self.target = np.full((batch, 64), -1, np.int64)

    def _ensure(self, place: int, tcount: int) -> None:
        b, m, n = self.succ.shape
        if place >= m:
            grow = max(place + 1, 2 * m)
            self.succ = np.concatenate([self.succ, np.full((b, grow - m, n), -1, np.int64)], axis=1)
            self.tid = np.concatenate([self.tid, np.full((b, grow - m, n), -1, np.int64)], axis=1)
            self.n_succ = np.concatenate([self.n_succ, np.zeros((b, grow - m), np.int64)], axis=1)
        if tcount >= self.source.shape[1]:
            t = self.source.shape[1]
            self.source = np.concatenate([self.source, np.full((b, t), -1, np.int64)], axis=1)
            self.target = np.concatenate([self.target, np.full((b, t), -1, np.int64)], axis=1)

    def lookup(self, a: int, c: int, b: int = 0) -> int:
        if a >= self.succ.shape[1]:
            return -1
        n = self.n_succ[b, a]
        hit = np.nonzero(self.succ[b, a, :n] == c)[0]
        return int(self.tid[b, a, hit[0]]) if len(hit) else -1

    def observe(self, a: int, c: int, b: int = 0) -> tuple[int, bool]:
        """The transition a -> c of agent ``b`` (created if new): (id, created)."""
        if a < 0 or c < 0 or a == c:
            raise ValueError(f"a transition needs two different places, got {a} -> {c}")
        t = self.lookup(a, c, b)
        if t >= 0:
            return t, False
        self._ensure(max(a, c), int(self.count[b]))
        n = self.n_succ[b, a]
        if n >= self.succ.shape[2]:  # a place with more successors than N: widen the table
            self.succ = np.concatenate([self.succ, np.full_like(self.succ, -1)], axis=2)
            self.tid = np.concatenate([self.tid, np.full_like(self.tid, -1)], axis=2)
        t = int(self.count[b])
        self.succ[b, a, n], self.tid[b, a, n] = c, t
        self.n_succ[b, a] += 1
        self.source[b, t], self.target[b, t] = a, c
        self.count[b] += 1
        return t, True

    def outgoing(self, a: int, b: int = 0) -> np.ndarray:
        """Ids of the transitions starting at place ``a``."""
        if a < 0 or a >= self.succ.shape[1]:
            return np.zeros(0, np.int64)
        return self.tid[b, a, : self.n_succ[b, a]].copy()

    def state(self, b: int = 0) -> dict[str, np.ndarray]:
        t = int(self.count[b])
        return {"source": self.source[b, :t].copy(), "target": self.target[b, :t].copy()}

    def load_state(self, st: dict[str, np.ndarray], b: int = 0) -> None:
        for a, c in zip(st["source"].tolist(), st["target"].tolist(), strict=True):
            self.observe(a, c, b)
