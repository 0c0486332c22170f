"""Planned routes from the map alone: how long is the route the cognitive map offers, and how much of that is
the sparsity of its links? Measured as exploration goes on (e.g. after 30,000 and 50,000 cycles).

A goal trial's path is long when the plan's route is (README, "Goal reaching from images": the robot is where
it thinks it is, the route is the long part). This bench measures that route without running trials: from each
of the goals experiment's starts (the same draws, ``robotd.experiments._trial_specs``), the cheapest chain of
links (``-log w``, the planner's diffusion, section 7) from a transition leaving a place near the start to a
transition that led to the need's source, walked through the true spots where its places were learned; its
length (start -> first place, place to place, last place -> source by the geodesic) over the start's geodesic
distance to the source. The peer, computed on the same map in the same run: the same transitions chained
freely (any transition into a place followed by any one out of it, every chaining at a new link's cost), i.e.
what the places alone would allow. Their gap is what links the robot never made cost.

A start's places: the learned spots within 0.5 m that the start sees (no wall between), or the nearest it
sees; among their transitions, the one with the cheapest chain (the planner's choice, up to recognition).

    python bench/routes.py [--world W ...] [--seeds 1] [--cycles 30000,50000] [--landmarks vision]
        [--param SECTION.FIELD=VALUE ...] [--json]
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the robotd command runs numpy (robotd/cli.py)

import numpy as np  # noqa: E402
from scipy import sparse  # noqa: E402
from scipy.sparse import csgraph  # noqa: E402

from robotd.errors import UsageError  # noqa: E402
from robotd.experiments import SimRun, _lookup, _trial_specs  # noqa: E402
from robotd.sweep import changed_params, parse_param, with_params  # noqa: E402

NEAR_M = 0.5  # a start's places: learned within this of it (the places it would recognise: Fig. 2's field)


def _free_chaining(source: np.ndarray, target: np.ndarray, n_places: int, cost: float) -> sparse.csr_matrix:
    """Every transition u -> every transition v leaving the place u enters (v != u), at ``cost``."""
    n = len(source)
    into = sparse.csr_matrix((np.ones(n), (np.arange(n), target)), shape=(n, n_places))
    out = sparse.csr_matrix((np.ones(n), (source, np.arange(n))), shape=(n_places, n))
    g = (into @ out).tocoo()
    keep = g.row != g.col
    return sparse.csr_matrix((np.full(keep.sum(), cost), (g.row[keep], g.col[keep])), shape=(n, n))


def _to_goals(forward: sparse.csr_matrix, goals: np.ndarray):
    """(cost, next node) of every node's cheapest chain to a goal: Dijkstra from the goals on the reversed links,
    whose predecessor of a node is the node after it on the forward chain."""
    dist, pred, _ = csgraph.dijkstra(forward.T.tocsr(), directed=True, indices=goals, min_only=True,
                                     return_predecessors=True)
    return dist, pred


def _route_ratio(dist, pred, goals: np.ndarray, source, target, spots, world, start, grid,
                 cell: float) -> float | None:
    """The cheapest chain's length through the spots over the start's geodesic (None: no chain from here)."""
    start = np.asarray(start, float)
    sees = ~world.crosses_wall(np.repeat(start[None], len(spots), 0), spots)
    d = np.hypot(*(spots - start).T)
    d[~sees | ~np.isfinite(d)] = np.inf
    near = np.nonzero(d <= NEAR_M)[0]
    if not len(near):
        near = np.argsort(d)[:1]
    cands = np.nonzero(np.isin(source, near) & np.isfinite(dist))[0]
    if not len(cands) or not np.isfinite(d[near]).any():
        return None
    t = int(cands[np.argmin(dist[cands])])
    length, here = 0.0, start
    for _ in range(len(source) + 1):  # a chain visits a node once
        there = spots[target[t]]
        length += float(np.hypot(*(there - here)))
        here = there
        if t in goals:
            break
        t = int(pred[t])
    end = _lookup(grid, cell, *here)
    best = _lookup(grid, cell, *start)
    if not np.isfinite(end):  # the last spot off the free grid (learned against a wall): not counted (see 'routes')
        return None
    return (length + float(end)) / float(best)


def probe(agent, world, seed: int, trials: int) -> dict:
    """Route ratios of the learned map, linked (the map) and chained freely (the peer), per need."""
    tr, m = agent.transitions, agent.map
    n = int(tr.count[0])
    source, target = tr.source[0, :n], tr.target[0, :n]
    spots = agent.poses.truth
    w = m.weights(m.last_cycle if m.last_cycle is not None else 0.0)  # the links' values now (a read)
    linked = sparse.csr_matrix((np.maximum(-np.log(w), 1e-12), (m.src, m.dst)), shape=(n, n))
    free = _free_chaining(source, target, len(spots), -np.log(agent.params.map.link_init))
    out: dict = {"place_cells": len(spots), "transitions": n, "links": int(m.n_links),
                 "free_chainings": int(free.nnz), "needs": {}}
    for kind, _mode, starts, _headings, grid, cell in _trial_specs(agent, world, seed, trials, modes=("soft",)):
        goals = np.array(sorted(g for g in agent.motivation.goal_nodes[kind] if g < n), dtype=np.int64)
        row = {}
        for name, graph in (("linked", linked), ("free", free)):
            if len(goals):
                dist, pred = _to_goals(graph, goals)
                r = [_route_ratio(dist, pred, goals, source, target, spots, world, s, grid, cell) for s in starts]
            else:  # the need's source never found while exploring: no route
                r = [None] * len(starts)
            ok = [x for x in r if x is not None]
            row[name] = {"routes": len(ok), "of": len(r), "median": statistics.median(ok) if ok else None,
                         "iqr": [float(q) for q in np.percentile(ok, [25, 75])] if ok else None}
        out["needs"][kind] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", nargs="+", default=["one-room", "two-rooms", "four-rooms"])
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--cycles", default="30000,50000", help="exploration cycles at which to probe, ascending")
    ap.add_argument("--trials", type=int, default=30, help="starts per need (the goals experiment's)")
    ap.add_argument("--landmarks", choices=("vision", "abstract"), default="vision")
    ap.add_argument("--param", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="a model parameter other than its default, as the goals experiment's --param (repeatable)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    params = {}
    for text in args.param:
        try:
            key, values = parse_param(text)
        except UsageError as e:
            ap.error(str(e))
        if len(values) != 1:
            ap.error(f"--param {text!r}: one value (a sweep is robotd experiment sweep's)")
        params[key] = values[0]
    mp = with_params(params)
    marks = sorted(int(c) for c in args.cycles.split(","))
    res: dict = {"landmarks": args.landmarks, "trials": args.trials, "near_m": NEAR_M,
                 "params": changed_params(mp), "runs": []}
    t0 = time.perf_counter()
    for world in args.world:
        for seed in range(args.seed, args.seed + args.seeds):
            # as the goals experiment explores (robotd.experiments._explored): the same rig, seed, 5,000-cycle steps
            run = SimRun(world, seed=seed, params=mp, vision=args.landmarks == "vision")
            done = 0
            for mark in marks:
                while done < mark:
                    step = min(5000, mark - done)
                    run.run(step)
                    done += step
                agent = copy.deepcopy(run.agent)
                row = {"world": world, "seed": seed, "cycles": mark, **probe(agent, run.sim.world, seed, args.trials)}
                res["runs"].append(row)
                print(_line(row), file=sys.stderr, flush=True)
    res["seconds"] = time.perf_counter() - t0
    if args.json:
        print(json.dumps(res))
    else:
        for row in res["runs"]:
            print(_line(row))
        print(f"({res['seconds']:.0f} s)")


def _line(row: dict) -> str:
    def f(v):
        return "-" if v is None else f"{v:.2f}"

    needs = "  ".join(f"{k} {f(v['linked']['median'])} ({v['linked']['routes']}/{v['linked']['of']}) "
                      f"vs free {f(v['free']['median'])}" for k, v in row["needs"].items())
    return (f"{row['world']:10s} seed {row['seed']} {row['cycles']:6d} cycles: {row['place_cells']} places, "
            f"{row['transitions']} transitions, {row['links']} links ({row['free_chainings']} free)  "
            f"route/geodesic {needs}")


if __name__ == "__main__":
    main()
