"""The cognitive map (paper section 5): a graph whose nodes are transitions.

Each time a transition is used right after another, the link previous -> current
is created with a fixed value below one (``link_init``), or reinforced
(``w <- w + reinforce (1 - w)``). Links that are not used decay towards
``link_floor``; the decay is applied lazily and exactly (a link remembers when
it was last used, and its value at time t is computed in closed form), so
nothing loops over all links every cycle.

Time is the map's own: it advances with the cycle numbers it is given, and a
cycle counter that starts again (a restarted daemon with its saved model, a
goal trial run on a copy of an explored agent) continues it instead of
turning it back. Read at a cycle before a link's last use, the closed form
would grow the link above its value, past one, to no cost at all: measured in
two rooms, a trial starting at cycle 0 after 30,000 exploration cycles found
26 % of the links free, and the goal activity no longer said which way was
shorter.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from .params import MapParams


class CognitiveMap:
    def __init__(self, params: MapParams | None = None) -> None:
        self.p = params or MapParams()
        if not 0.0 < self.p.link_init < 1.0:
            raise ValueError(f"map.link_init={self.p.link_init} must be in (0, 1) (section 5: below one)")
        if not 0.0 < self.p.link_floor <= self.p.link_init:
            raise ValueError(f"map.link_floor={self.p.link_floor} must be in (0, link_init]")
        self.n_nodes = 0
        self.src = np.zeros(0, np.int64)
        self.dst = np.zeros(0, np.int64)
        self._t0 = 0.0
        self.w_used = np.zeros(0)  # value right after the last use
        self.t_used = np.zeros(0)  # cycle of the last use
        self._index: dict[tuple[int, int], int] = {}
        self.last_node = -1
        self._clock: float | None = None  # the map's time; None: not started (it starts at the first cycle given)
        self._seen: float | None = None  # the last cycle number it was given

    def now(self, cycle: float) -> float:
        """The map's time at ``cycle``: it moves on by the cycles elapsed since the last call and never
        goes back (a counter that restarted below the last cycle seen continues from there)."""
        if self._clock is None:
            self._clock = float(cycle)
        elif self._seen is not None and cycle > self._seen:
            self._clock += cycle - self._seen
        self._seen = float(cycle)
        return self._clock

    def _peek(self, cycle: float) -> float:
        """The map's time at ``cycle`` without moving it on (an inspection, perhaps from another thread)."""
        if self._clock is None:
            return float(cycle)
        return self._clock + (max(cycle - self._seen, 0.0) if self._seen is not None else 0.0)

    @property
    def last_cycle(self) -> float | None:
        """The last cycle number the map was given (None: none yet): ``weights(last_cycle)`` reads the links'
        values as they are now."""
        return self._seen

    @property
    def n_links(self) -> int:
        return len(self.src)

    def add_node(self, node: int) -> None:
        self.n_nodes = max(self.n_nodes, node + 1)

    def weights(self, t: float) -> np.ndarray:
        """Every link's value at cycle ``t`` (a read: the map's time moves on only as the robot uses it)."""
        t = self._peek(t)
        f = self.p.link_floor
        return f + (self.w_used - f) * np.exp(-self.p.decay * np.maximum(t - self.t_used, 0.0))

    def use(self, node: int, t: float) -> int:
        """The robot just used transition ``node``: link it from the previous one. Returns the link or -1."""
        self.add_node(node)
        t = self.now(t)
        prev, self.last_node = self.last_node, node
        if prev < 0 or prev == node:
            return -1
        e = self._index.get((prev, node))
        if e is None:
            e = len(self.src)
            self._index[(prev, node)] = e
            self.src = np.append(self.src, prev)
            self.dst = np.append(self.dst, node)
            self.w_used = np.append(self.w_used, self.p.link_init)
            self.t_used = np.append(self.t_used, t)
            return e
        w = self._value(e, t)
        self.w_used[e] = w + self.p.reinforce * (1.0 - w)
        self.t_used[e] = t
        self._refresh_link(e)
        return e

    def _value(self, e: int, t: float) -> float:
        """Link ``e``'s value at map time ``t``."""
        f = self.p.link_floor
        return float(f + (self.w_used[e] - f) * np.exp(-self.p.decay * max(t - self.t_used[e], 0.0)))

    def forget_position(self) -> None:
        """After a jump (kidnapping, reset): the next transition has no predecessor."""
        self.last_node = -1

    def matrix(self, t: float) -> sparse.csr_matrix:
        """Link values as an n x n sparse matrix, row = from, column = to."""
        return sparse.csr_matrix((self.weights(t), (self.src, self.dst)), shape=(self.n_nodes, self.n_nodes))

    def reversed_costs(self, t: float) -> sparse.csr_matrix:
        """``-log w`` on the reversed links (v -> u for a link u -> v): the graph planning runs Dijkstra on.

        Links are only ever added, so the sparse structure is rebuilt only when their number changes.
        Values are refreshed with one multiply-add and one log per link: the decay
        ``floor + (w - floor) exp(-k (t - t_used))`` is ``floor + a exp(-k (t - t0))`` with
        ``a = (w - floor) exp(k (t_used - t0))`` kept per link (``t0`` moves on before it overflows)."""
        n, e, k = self.n_nodes, self.n_links, self.p.decay
        t = self.now(t)
        if getattr(self, "_rev_key", None) != (n, e) or k * (t - self._t0) > 500.0:
            order = sparse.csr_matrix((np.arange(1, e + 1, dtype=float), (self.dst, self.src)), shape=(n, n))
            self._rev = order
            self._rev_perm = order.data.astype(np.int64) - 1  # CSR slot -> link index
            self._t0 = float(t)
            self._rev_a = ((self.w_used - self.p.link_floor) * np.exp(k * (self.t_used - self._t0)))[self._rev_perm]
            self._rev_key = (n, e)
            self._slot = np.empty(e, np.int64)
            self._slot[self._rev_perm] = np.arange(e)
        w = self.p.link_floor + self._rev_a * np.exp(-k * (t - self._t0))
        cost = -np.log(w)
        cost[cost <= 0] = 1e-12  # a link of value 1: a zero would read as "no edge"
        self._rev.data = cost
        return self._rev

    def _refresh_link(self, e: int) -> None:
        if getattr(self, "_rev_key", None) == (self.n_nodes, self.n_links):
            a = (self.w_used[e] - self.p.link_floor) * np.exp(self.p.decay * (self.t_used[e] - self._t0))
            self._rev_a[self._slot[e]] = a

    def state(self) -> dict[str, np.ndarray]:
        return {"src": self.src, "dst": self.dst, "w_used": self.w_used, "t_used": self.t_used,
                "n_nodes": np.array([self.n_nodes]), "last_node": np.array([self.last_node]),
                "clock": np.array([self._clock or 0.0])}

    def load_state(self, st: dict[str, np.ndarray]) -> None:
        self.src, self.dst = st["src"].astype(np.int64), st["dst"].astype(np.int64)
        self.w_used, self.t_used = st["w_used"].astype(float), st["t_used"].astype(float)
        self.n_nodes, self.last_node = int(st["n_nodes"][0]), int(st["last_node"][0])
        # files from before the map kept its own time: it was the cycle of the latest use, at the least
        self._clock = float(st["clock"][0]) if "clock" in st else float(self.t_used.max(initial=0.0))
        self._seen = None  # the next cycle number given continues the map's time from here
        self._index = {(int(a), int(b)): i for i, (a, b) in enumerate(zip(self.src, self.dst, strict=True))}
