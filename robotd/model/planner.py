"""Planning (paper section 7): goal activity diffused through the cognitive map, then a choice of transitions.

Diffusion: goal nodes (the transitions linked to the active motivation) hold
activity 1; every other node takes the maximum over its outgoing links of
``w(link) * activity(successor)`` (the robot uses a link u -> v by doing u then
v, so activity flows backwards along links). The fixed point is
``a(u) = max over paths u -> goal of prod w = exp(-shortest path on -log w)``:
the neural Bellman-Ford. :meth:`Planner.goal_activity` computes it exactly with
``scipy.sparse.csgraph.dijkstra`` on the reversed graph from all goals at once;
:func:`diffuse_literal` is the paper's iteration, kept to test against.

Selection: the transitions leaving the current place(s) are biased by their
goal activity, weighted by how well their origin place is recognised. Soft
competition keeps every candidate within ``soft_margin`` of the best (up to
``max_candidates``); strict competition keeps the best only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from .params import PlanParams


def activity_from_costs(reversed_costs: sparse.csr_matrix, goals) -> np.ndarray:
    """Exact fixed point of the diffusion from the reversed ``-log w`` graph: (n_nodes,)."""
    n = reversed_costs.shape[0]
    goals = np.unique(np.asarray([g for g in goals if 0 <= g < n], dtype=np.int64))
    if not len(goals):
        return np.zeros(n)
    dist = csgraph.dijkstra(reversed_costs, directed=True, indices=goals, min_only=True)
    act = np.exp(-dist)
    act[goals] = 1.0
    return act


def goal_activity(weights: sparse.csr_matrix, goals) -> np.ndarray:
    """Exact fixed point of the diffusion for a link-value matrix: (n_nodes,), 1 at goals, 0 where no path leads."""
    n = weights.shape[0]
    w = weights.tocoo()
    cost = sparse.csr_matrix((-np.log(w.data), (w.col, w.row)), shape=(n, n))  # reversed: from v back to u
    cost.data[cost.data <= 0] = 1e-12  # log(1) = 0 would read as "no edge": a hair instead
    return activity_from_costs(cost, goals)


def diffuse_literal(weights: sparse.csr_matrix, goals: np.ndarray, max_iter: int = 100_000) -> tuple[np.ndarray, int]:
    """The paper's diffusion, iterated to its fixed point: (activity, iterations)."""
    n = weights.shape[0]
    w = weights.tocoo()
    act = np.zeros(n)
    act[np.asarray(list(goals), dtype=np.int64)] = 1.0
    for it in range(1, max_iter + 1):
        new = act.copy()
        np.maximum.at(new, w.row, w.data * act[w.col])
        if np.array_equal(new, act):
            return act, it
        act = new
    return act, max_iter


@dataclass(frozen=True)
class Candidate:
    node: int  # transition id
    goal: float  # its goal activity
    origin: float  # recognition activity of its origin place
    weight: float  # what it brings to the neural field


class Planner:
    def __init__(self, params: PlanParams | None = None) -> None:
        self.p = params or PlanParams()
        if self.p.habituate_after < 0:
            raise ValueError(f"plan.habituate_after={self.p.habituate_after} must be 0 (off) or a count of failures")

    def select(self, nodes: np.ndarray, goal: np.ndarray, origin: np.ndarray,
               strict: bool | None = None) -> list[Candidate]:
        """Choose among transitions ``nodes`` (goal activity ``goal``, origin recognition ``origin``)."""
        strict = self.p.strict if strict is None else strict
        nodes, goal, origin = (np.asarray(x) for x in (nodes, goal, origin))
        score = goal * origin
        ok = score > 0
        if not ok.any():
            return []
        order = np.argsort(-score, kind="stable")
        best = score[order[0]]
        if strict:
            keep = order[:1].tolist()
        else:
            keep = [i for i in order if score[i] >= (1.0 - self.p.soft_margin) * best][: self.p.max_candidates]
        return [Candidate(int(nodes[i]), float(goal[i]), float(origin[i]), float(score[i] / best)) for i in keep]
