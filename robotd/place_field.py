"""A place cell's response against the distance to where it was learned (paper section 3, Fig. 2), measured.

The robot explores first (its landmark neurons are learned as they would be on a robot), then, with learning
off, a fresh cell is learned at each of ``spots`` random places at a random heading, and its Eq. 1 activity is
read at rings of 0-100 cm around the spot, in ``directions`` directions, each view at a new random heading
(the compass gives the azimuths; in vision mode each view is a new camera frame). Fig. 2 draws the idealised
shape: maximal at the learned place, falling with distance. Reported per distance: the median and the
quartiles over spots and directions; ``within_rt_cm``: the largest distance whose median is still at or above
RT (the field's radius); the control ``far_p_median``: the same cells read from views more than 1.5 m away.
"""

from __future__ import annotations

import copy
import math
import time

import numpy as np

from .model.params import ModelParams
from .recognition import Probe, explore


def place_field(world: str = "one-room", landmarks: str = "vision", cycles: int = 5000, seed: int = 1,
                spots: int = 10, directions: int = 8, max_cm: int = 100, step_cm: int = 5,
                params: ModelParams | None = None) -> dict:
    t0 = time.perf_counter()
    rig, _, _ = explore(world, landmarks == "vision", cycles, seed, params=params)
    probe = Probe(rig)
    w, rt = probe.world, probe.agent.params.place.rt
    rng = np.random.default_rng(seed + 3)
    free = w.free_cells(0.02)
    free = free[w.clearance(free) >= 0.25]
    dists = list(range(0, max_cm + 1, step_cm))
    by_d: dict[int, list[float]] = {d: [] for d in dists}
    far: list[float] = []
    for _ in range(spots):
        x, y = free[rng.integers(len(free))]
        places = copy.deepcopy(probe.agent.places)
        k = places.learn_cell(*probe.view(x, y, rng.uniform(-math.pi, math.pi)))
        for d in dists:
            for a in rng.uniform(0, 2 * math.pi) + 2 * math.pi * np.arange(directions) / directions:
                xx, yy = x + d / 100 * math.cos(a), y + d / 100 * math.sin(a)
                pt = np.array([[xx, yy]])
                if d and (w.clearance(pt)[0] < 0.2 or w.inside_obstacle(pt)[0]):
                    continue  # the robot could not be there
                by_d[d].append(float(places.scores(*probe.view(xx, yy, rng.uniform(-math.pi, math.pi)))[0][k]))
        away = free[np.hypot(free[:, 0] - x, free[:, 1] - y) > 1.5]
        for xx, yy in away[rng.choice(len(away), min(directions, len(away)), replace=False)] if len(away) else []:
            far.append(float(places.scores(*probe.view(xx, yy, rng.uniform(-math.pi, math.pi)))[0][k]))
    med = {d: float(np.median(v)) if v else None for d, v in by_d.items()}
    below = [d for d in dists if med[d] is not None and med[d] < rt]
    inside = [d for d in dists if med[d] is not None and (not below or d < below[0])]  # up to the first fall
    return {
        "experiment": "placefield", "world": world, "landmarks": landmarks, "cycles": cycles, "seed": seed,
        "spots": spots, "rt": rt, "distances_cm": dists,
        "p_median": [med[d] for d in dists],
        "p_q25": [float(np.percentile(by_d[d], 25)) if by_d[d] else None for d in dists],
        "p_q75": [float(np.percentile(by_d[d], 75)) if by_d[d] else None for d in dists],
        "views": [len(by_d[d]) for d in dists],
        "within_rt_cm": max(inside) if inside else None,
        "far_p_median": float(np.median(far)) if far else None,
        "seconds": time.perf_counter() - t0,
    }


def format_place_field(r: dict) -> str:
    lines = [f"place field in {r['world']} ({r['landmarks']} landmarks) after {r['cycles']} exploration cycles, "
             f"seed {r['seed']}, {r['spots']} cells, {r['seconds']:.0f} s",
             "  distance (cm)   P median   [25th - 75th]   views"]
    for d, m, lo, hi, n in zip(r["distances_cm"], r["p_median"], r["p_q25"], r["p_q75"], r["views"], strict=True):
        if m is not None:
            lines.append(f"  {d:8d}        {m:.3f}     [{lo:.3f} - {hi:.3f}]   {n}")
    lines.append(f"  median P >= RT ({r['rt']}) out to {r['within_rt_cm']} cm; control, the same cells from more "
                 f"than 1.5 m away: P median {r['far_p_median']:.3f}" if r["far_p_median"] is not None else "")
    return "\n".join(lines)


def draw_place_field(r: dict, path: str) -> str:
    from .plot import Plot

    keep = [i for i, m in enumerate(r["p_median"]) if m is not None]
    d = [r["distances_cm"][i] for i in keep]
    lo = min([r["p_q25"][i] for i in keep] + [r["far_p_median"] or 1.0, r["rt"]])
    ylo = max(0.0, math.floor(lo * 20) / 20 - 0.05)
    caption = (f"{r['world']}, {r['landmarks']} landmarks, {r['spots']} cells: median P >= RT out to "
               f"{r['within_rt_cm']} cm; from > 1.5 m away P {r['far_p_median']:.2f}")
    plot = Plot((0.0, float(max(d))), (ylo, 1.0), "Fig. 2 (measured): a place cell's activity against the "
                "distance to where it was learned", caption, "distance (cm)", "P (Eq. 1)")
    step = 0.05 if 1.0 - ylo <= 0.3 else 0.1
    plot.ticks(range(0, max(d) + 1, 10), list(np.round(np.arange(1.0, ylo - 1e-9, -step), 2)), "g")
    plot.band(d, [r["p_q25"][i] for i in keep], [r["p_q75"][i] for i in keep], (235, 190, 150),
              "25th - 75th percentile")
    plot.line(d, [r["p_median"][i] for i in keep], (200, 80, 0), "median", thickness=2, marker=3)
    plot.line([0, max(d)], [r["rt"], r["rt"]], (0, 0, 210), f"recognition threshold RT = {r['rt']}")
    if r["far_p_median"] is not None:
        plot.line([0, max(d)], [r["far_p_median"]] * 2, (120, 120, 120), "control: the cells from > 1.5 m away")
    return plot.save(path, legend="lower left")
