"""Motivations (paper section 5): eat, drink, rest.

Each has a satisfaction level that falls every cycle and rises while the robot
is on a matching source. When a level falls below the threshold the motivation
triggers and its source becomes the goal, until it is sated again. Latent
learning: "when a transition leads to a place cell where a source can be
found", the link motivation -> that transition (the most active node of the
map) is set to one. By default that is a transition completed while the robot
stands on the source. With ``MotivationParams.source_places`` (off: measured,
see there) a place is one where the source can be found once the robot has been
on the source while in it (``found``), and every transition into it is linked.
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
        self.source_places: dict[str, set[int]] = {k: set() for k in self.kinds}  # places a source was found in
        self.source_cells: dict[str, set[int]] = {k: set() for k in self.kinds}  # cells learned on a source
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

    def found(self, place: int, on_source: str | None, entered_by: int) -> bool:
        """The robot is on ``on_source`` while in ``place``, entered by the transition ``entered_by`` (-1: none
        known): the place becomes one where that source can be found, and the transition that led to it is
        linked. True if a link was made."""
        if place < 0 or on_source not in self.source_places or place in self.source_places[on_source]:
            return False
        self.source_places[on_source].add(place)
        return self.learn(entered_by, on_source)

    def source_cell_needed(self, on_source: str | None, activity: np.ndarray, rt: float) -> bool:
        """The robot is on ``on_source`` and no cell learned on that source is at ``rt`` for this view
        (``activity``: every cell's P): a cell of its own is learned here (MotivationParams.source_cells)."""
        if on_source not in self.source_cells:
            return False
        cells = np.fromiter(self.source_cells[on_source], np.int64)
        cells = cells[cells < len(activity)]
        return not (activity[cells] >= rt).any()

    def check(self, n_places: int, n_transitions: int) -> None:
        """A ValueError naming the set whose index is no place cell (``n_places`` learned) or no transition
        (``n_transitions``): a damaged model file's links would otherwise be silently kept and never match."""
        for k in self.kinds:
            for name, nodes, n in ((f"goal_{k}", self.goal_nodes[k], n_transitions),
                                   (f"places_{k}", self.source_places[k], n_places),
                                   (f"cells_{k}", self.source_cells[k], n_places)):
                bad = sorted(i for i in nodes if not 0 <= i < n)
                if bad:
                    raise ValueError(f"motivation/{name} holds {bad[:5]}, not in 0..{n - 1}")

    def sources_at(self, place: int) -> list[str]:
        """The motivations whose source can be found in ``place``."""
        return [k for k in self.kinds if place in self.source_places[k]]

    def force(self, kind: str | None) -> None:
        """An operator's goal (the daemon's {"mode": "goal", "goal": ...})."""
        if kind is not None:
            self.index(kind)
        self.active = kind

    def state(self) -> dict[str, np.ndarray]:
        st = {"level": self.level.copy()}
        for k in self.kinds:
            st[f"goal_{k}"] = np.array(sorted(self.goal_nodes[k]), np.int64)
            st[f"places_{k}"] = np.array(sorted(self.source_places[k]), np.int64)
            st[f"cells_{k}"] = np.array(sorted(self.source_cells[k]), np.int64)
        return st

    def load_state(self, st: dict[str, np.ndarray]) -> None:
        self.level = st["level"].astype(float).copy()
        for k in self.kinds:
            self.goal_nodes[k] = set(st.get(f"goal_{k}", np.zeros(0, np.int64)).tolist())
            # (older files: no source places; their goal links still hold, new ones come as sources are found)
            self.source_places[k] = set(st.get(f"places_{k}", np.zeros(0, np.int64)).tolist())
            # (older files: no cells learned on a source; the first visit to one learns it)
            self.source_cells[k] = set(st.get(f"cells_{k}", np.zeros(0, np.int64)).tolist())
