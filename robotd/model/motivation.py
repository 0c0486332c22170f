"""Motivations (paper section 5): eat, drink, rest.

Each has a satisfaction level that falls every cycle and rises while the robot
is on a matching source. When a level falls below the threshold the motivation
triggers and its source becomes the goal, until it is sated again. Latent
learning: when a transition leads onto a source, the link motivation -> that
transition (the most active node of the map) is set to one.
"""

from __future__ import annotations

import numpy as np

from .params import MotivationParams


class Motivation:
    def __init__(self, params: MotivationParams | None = None) -> None:
        self.p = params or MotivationParams()
        self.kinds = tuple(self.p.kinds)
        self.level = np.ones(len(self.kinds))
        self.goal_nodes: dict[str, set[int]] = {k: set() for k in self.kinds}
        self.active: str | None = None

    def index(self, kind: str) -> int:
        try:
            return self.kinds.index(kind)
        except ValueError:
            raise ValueError(f"unknown motivation {kind!r}; known: {', '.join(self.kinds)}") from None

    def step(self, on_source: str | None) -> str | None:
        """One cycle of needs; returns the motivation driving behaviour now (or None)."""
        self.level -= self.p.fall
        if on_source in self.kinds:
            self.level[self.index(on_source)] += self.p.rise
        np.clip(self.level, 0.0, 1.0, out=self.level)
        if self.active is not None and self.level[self.index(self.active)] >= self.p.sated:
            self.active = None
        if self.active is None:
            low = np.nonzero(self.level < self.p.threshold)[0]
            if len(low):
                self.active = self.kinds[int(low[np.argmin(self.level[low])])]
        return self.active

    def learn(self, node: int, on_source: str | None) -> bool:
        """Latent learning: the transition ``node`` just led onto ``on_source``."""
        if node >= 0 and on_source in self.goal_nodes and node not in self.goal_nodes[on_source]:
            self.goal_nodes[on_source].add(node)
            return True
        return False

    def force(self, kind: str | None) -> None:
        """An operator's goal (the daemon's {"mode": "goal", "goal": ...})."""
        if kind is not None:
            self.index(kind)
        self.active = kind

    def state(self) -> dict[str, np.ndarray]:
        st = {"level": self.level.copy()}
        for k in self.kinds:
            st[f"goal_{k}"] = np.array(sorted(self.goal_nodes[k]), np.int64)
        return st

    def load_state(self, st: dict[str, np.ndarray]) -> None:
        self.level = st["level"].astype(float).copy()
        for k in self.kinds:
            self.goal_nodes[k] = set(st.get(f"goal_{k}", np.zeros(0, np.int64)).tolist())
