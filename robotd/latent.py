"""Latent learning (paper section 5), as an experiment: a robot that explored with no needs at all still
learns where the sources are (the transitions that led onto them), and uses that map when a need appears.

- ``latent``: the robot explores for ``cycles`` with its needs off (satisfaction never falls, so no
  motivation ever drives it; it only passes over the sources), then, learning off, each need in turn is set
  and the robot starts from random places: does it reach the source, and by how long a path?
- ``naive``, the control: a robot that never explored (no map, no goal transitions) set down at the same
  starts with the same need: it can only explore until it happens on the source (and learns as it goes).

Per need: how many goal transitions the needs-off exploration learned, and for both conditions success
with a 95 % (Wilson) interval and the median path over the geodesic distance (reached runs).
"""

from __future__ import annotations

import copy
import sys
import time

import numpy as np

from .model.params import ModelParams


def latent_learning(world: str = "one-room", cycles: int = 20_000, trials: int = 10, seed: int = 1,
                    timeout: int = 3000, landmarks: str = "abstract", params: ModelParams | None = None,
                    out=sys.stderr) -> dict:
    from .experiments import SimRun, _explored, goal_starts, goal_trial, summarise_trials

    t0 = time.perf_counter()
    vision = landmarks == "vision"
    mp = params or ModelParams()
    learned, w = _explored(world, seed, cycles, mp, vision, out, needs=False)
    rng = np.random.default_rng(seed + 1)
    res: dict = {"experiment": "latent", "world": world, "landmarks": landmarks, "exploration_cycles": cycles,
                 "trials": trials, "seed": seed, "timeout_cycles": timeout,
                 "place_cells": int(learned.places.count[0]), "needs": {}}
    for kind in learned.motivation.kinds:
        grid, cell, starts, headings = goal_starts(w, kind, trials, rng)
        row: dict = {"goal_transitions_learned": len(learned.motivation.goal_nodes[kind])}
        for cond in ("latent", "naive"):
            recs = []
            for k, ((x, y), th) in enumerate(zip(starts, headings, strict=True)):
                if cond == "latent":
                    agent = copy.deepcopy(learned)
                    agent.relocated()
                    agent.learning = False
                else:
                    agent = SimRun(world, seed=seed + 100 + k, params=mp, vision=vision).agent  # never explored
                recs.append(goal_trial(agent, kind, world, seed, k, (x, y, th), grid, cell, timeout, vision))
            row[cond] = summarise_trials(recs)
            print(f"  {kind} {cond}: {row[cond]['reached']}/{len(recs)} reached", file=out, flush=True)
        res["needs"][kind] = row
    res["seconds"] = time.perf_counter() - t0
    return res


def format_latent(r: dict) -> str:
    lines = [f"latent learning in {r['world']} ({r['landmarks']} landmarks): {r['exploration_cycles']} cycles "
             f"of exploration with needs off ({r['place_cells']} places), then {r['trials']} starts a need, "
             f"{r['timeout_cycles']} cycles at most; {r['seconds']:.0f} s",
             "  need    goal transitions   after exploring: reached [95 %]   path/geodesic   "
             "never explored: reached [95 %]   path/geodesic"]

    def cell(c: dict) -> str:
        lo, hi = c["success_ci95"] or (0.0, 0.0)
        p = c["path_over_geodesic_median"]
        path = "-" if p is None else f"{p:5.2f}"
        return f"{c['reached']:3d}/{c['runs']:<3d} [{100 * lo:3.0f}-{100 * hi:3.0f} %]   {path:>7}"

    for kind, row in r["needs"].items():
        lines.append(f"  {kind:6s}  {row['goal_transitions_learned']:10d}          {cell(row['latent'])}"
                     f"                {cell(row['naive'])}")
    return "\n".join(lines)
