"""The cognitive map's links, reinforced by use and decaying without it (paper section 5): their effect on
the paths the robot takes to its goals, as an experiment.

Three settings of :class:`robotd.model.params.MapParams`, each a whole run: an exploration with the needs off
(no need drives the robot, so the links do not steer it: every setting walks the same path and learns the same
places and transitions, only the links' values differ), then goal trials with the soft competition from the
same starts:

- ``ours``: the defaults (a used link moves 10 % of the way to 1, an unused one relaxes to the floor over
  ~10^5 cycles);
- ``fixed``: no reinforcement and no decay: every link keeps its initial value, so the diffusion measures hops
  only (the control: links without a history);
- ``fast_decay``: the defaults with a hundred times the decay (links not used for ~10^3 cycles are at the floor).

Reported per setting: the links' values at the end of the exploration (mean, the fractions near 1 and at the
floor) and, per need, success with a 95 % interval and the median path over the geodesic distance.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace

import numpy as np

from .model.params import MapParams, ModelParams

SETTINGS: dict[str, dict[str, float]] = {
    "ours": {},
    "fixed": {"reinforce": 0.0, "decay": 0.0},
    "fast_decay": {"decay": 1e-3},
}


def link_effect(world: str = "one-room", cycles: int = 20_000, trials: int = 10, seed: int = 1,
                timeout: int = 3000, landmarks: str = "abstract", out=sys.stderr) -> dict:
    from .experiments import _explored, _goal_trials, summarise_trials

    t0 = time.perf_counter()
    vision = landmarks == "vision"
    res: dict = {"experiment": "links", "world": world, "landmarks": landmarks, "exploration_cycles": cycles,
                 "trials": trials, "seed": seed, "timeout_cycles": timeout, "settings": {}}
    for name, change in SETTINGS.items():
        mp = ModelParams(map=replace(MapParams(), **change))  # type: ignore[arg-type]  # (float fields only)
        print(f"  {name}: {change or 'the defaults'}", file=out, flush=True)
        learned, w = _explored(world, seed, cycles, mp, vision, out, needs=False)
        links = learned.map.weights(float(cycles)) if learned.map.n_links else np.zeros(0)
        row: dict = {"map": {**{k: getattr(mp.map, k) for k in ("link_init", "reinforce", "decay", "link_floor")}},
                     "links": int(len(links)),
                     "link_mean": float(links.mean()) if len(links) else None,
                     "links_above_init": float(np.mean(links > mp.map.link_init + 1e-9)) if len(links) else None,
                     "links_above_0.95": float(np.mean(links > 0.95)) if len(links) else None,
                     "links_at_floor": float(np.mean(links < mp.map.link_floor + 0.01)) if len(links) else None,
                     "needs": {}}
        by_need: dict = {}
        for kind, _, recs in _goal_trials(learned, w, world, seed, trials, timeout, vision, out, modes=("soft",)):
            by_need.setdefault(kind, []).extend(recs)
        row["needs"] = {k: summarise_trials(v) for k, v in by_need.items()}
        res["settings"][name] = row
    res["seconds"] = time.perf_counter() - t0
    return res


def format_link_effect(r: dict) -> str:
    lines = [f"links in {r['world']} ({r['landmarks']} landmarks): {r['exploration_cycles']} exploration cycles, "
             f"then {r['trials']} starts a need (soft competition), {r['timeout_cycles']} cycles at most; "
             f"{r['seconds']:.0f} s",
             "  setting      links   mean  >init  >0.95  at floor   need: reached [95 %] path/geodesic ..."]
    for name, row in r["settings"].items():
        needs = "   ".join(
            f"{k} {n['reached']}/{n['runs']} [{100 * n['success_ci95'][0]:.0f}-{100 * n['success_ci95'][1]:.0f}] "
            + ("-" if n["path_over_geodesic_median"] is None else f"{n['path_over_geodesic_median']:.2f}")
            for k, n in row["needs"].items())
        mean = "-" if row["link_mean"] is None else f"{row['link_mean']:.3f}"
        lines.append(f"  {name:11s} {row['links']:6d}  {mean} {100 * (row['links_above_init'] or 0):4.0f} %"
                     f" {100 * (row['links_above_0.95'] or 0):4.0f} %"
                     f"  {100 * (row['links_at_floor'] or 0):4.0f} %     {needs}")
    return "\n".join(lines)
