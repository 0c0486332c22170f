"""The paper's experiments on the simulator: Table 1, goal reaching, figures.

Table 1 (section 4): animats explore each world at random for 50,000 cycles;
the place cells (Eq. 1, RT = 0.97) and transition cells they recruit are
counted. The paper's values are printed beside ours. Parameters the paper does
not give live in :mod:`robotd.model.params` (place cells) and here (the
exploration run); the world geometry is in ``sim_backend/worlds``.

Speed: the animats of a world run as one batch (one set of array operations per
cycle for all of them), and worlds run in parallel processes.
"""

from __future__ import annotations

import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace

import numpy as np

from .model.params import ModelParams, PlaceParams

PAPER_TABLE1 = {  # Table 1: nbp (std), nbt (std), ratio (std)
    "one-room": (133.8, 2.85, 735.8, 19.80, 5.49, 0.06),
    "two-rooms": (606.2, 6.89, 3389.2, 56.38, 5.59, 0.08),
    "four-rooms": (643.7, 9.88, 3281.2, 48.80, 5.09, 0.04),
}


@dataclass(frozen=True)
class ExplorationRun:
    """Choices of the exploration run (the paper: "random exploration", 10 animats, 50,000 cycles)."""

    speed_mps: float = 0.5  # chosen: 5 cm a cycle; slower leaves doorways under-explored in 50,000 cycles
    dt_s: float = 0.1
    azimuth_noise_deg: float = 0.0


def explore_world(world_name: str, animats: int, cycles: int, place: PlaceParams, seed: int,
                  run: ExplorationRun = ExplorationRun(), progress=None) -> dict:
    """Place and transition cells recruited by ``animats`` exploring ``world_name`` for ``cycles``."""
    from firmware_protocol.profiles import KOALA
    from sim_backend.body import Animats, BodyNoise
    from sim_backend.policies import RandomWalkAvoid
    from sim_backend.world import World

    from .model.places import PlaceCells
    from .model.transitions import TransitionCells

    world = World.load(world_name)
    rng = np.random.default_rng(seed)
    free = world.free_cells(0.2)
    starts = free[rng.choice(len(free), animats)]
    poses = np.column_stack([starts, rng.uniform(-np.pi, np.pi, animats)])
    sim = Animats(world, KOALA, animats, poses, BodyNoise(azimuth_noise_deg=run.azimuth_noise_deg), seed=seed)
    policy = RandomWalkAvoid(KOALA, animats, seed=seed, speed=run.speed_mps)
    places = PlaceCells(len(world.landmarks), place, batch=animats, capacity=256)
    trans = TransitionCells(animats)
    prev = np.full(animats, -1)
    t0 = time.perf_counter()
    for c in range(cycles):
        sim.set_wheels(policy(sim.proximity(), run.dt_s))
        sim.step(run.dt_s)
        seen, az = sim.landmark_sightings_rad()
        win, _, _ = places.recognise(seen, az)
        changed = np.nonzero((win >= 0) & (prev >= 0) & (win != prev))[0]
        for b in changed.tolist():  # a few animats a cycle at most
            trans.observe(int(prev[b]), int(win[b]), b)
        prev = np.where(win >= 0, win, prev)
        if progress is not None and (c + 1) % 5000 == 0:
            progress(world_name, c + 1)
    nbp, nbt = places.count.astype(float), trans.count.astype(float)
    return {"world": world_name, "nbp": nbp.tolist(), "nbt": nbt.tolist(), "ratio": (nbt / nbp).tolist(),
            "seconds": time.perf_counter() - t0}


def _job(args):
    return explore_world(*args)


_COST = {"four-rooms": 3, "two-rooms": 2, "one-room": 1}  # rough relative run times: longest first


def table1(animats: int = 10, cycles: int = 50_000, rt: float = 0.97, seed: int = 1,
           worlds=("one-room", "two-rooms", "four-rooms"), workers: int | None = None,
           params: ModelParams | None = None, run: ExplorationRun = ExplorationRun(), out=sys.stderr) -> dict:
    place = replace((params or ModelParams()).place, rt=rt)
    workers = workers or min(len(worlds), os.cpu_count() or 1)
    t0 = time.perf_counter()
    results: dict[str, dict] = {}
    # Each world's animats in two halves when there are spare workers: six jobs balance two cores
    # better than three (the largest world alone would otherwise set the wall-clock time).
    split = 2 if workers > 1 and animats >= 4 else 1
    chunks = [animats // split + (1 if i < animats % split else 0) for i in range(split)]
    jobs = [(w, n, cycles, place, seed + 100 * i + j, run) for i, w in enumerate(worlds) for j, n in enumerate(chunks)]
    jobs.sort(key=lambda j: -_COST.get(j[0], 2) * j[1])
    parts: dict[str, list[dict]] = {w: [] for w in worlds}
    if workers == 1:
        for j in jobs:
            parts[j[0]].append(explore_world(*j, progress=lambda w, c: print(f"  {w}: {c}/{cycles}", file=out)))
    else:
        with ProcessPoolExecutor(workers) as pool:
            futures = [pool.submit(_job, j) for j in jobs]
            for fut in as_completed(futures):
                r = fut.result()
                parts[r["world"]].append(r)
                done = sum(len(v) for v in parts.values())
                print(f"  {r['world']}: {len(r['nbp'])} animats done in {r['seconds']:.1f} s ({done}/{len(jobs)})",
                      file=out, flush=True)
    for w in worlds:
        ps = parts[w]
        results[w] = {"nbp": sum((p["nbp"] for p in ps), []), "nbt": sum((p["nbt"] for p in ps), []),
                      "ratio": sum((p["ratio"] for p in ps), []), "seconds": sum(p["seconds"] for p in ps)}
    rows = {}
    for w in worlds:
        r = results[w]
        nbp, nbt, ratio = (np.array(r[k]) for k in ("nbp", "nbt", "ratio"))
        rows[w] = {"nbp": nbp.mean(), "nbp_std": nbp.std(), "nbt": nbt.mean(), "nbt_std": nbt.std(),
                   "ratio": ratio.mean(), "ratio_std": ratio.std(), "seconds": r["seconds"]}
        if w in PAPER_TABLE1:
            pr = PAPER_TABLE1[w]
            rows[w]["paper"] = {"nbp": pr[0], "nbt": pr[2], "ratio": pr[4]}
            rows[w]["ratio_vs_paper"] = rows[w]["ratio"] / pr[4] - 1.0
    ratios = [rows[w]["ratio"] for w in worlds]
    return {"animats": animats, "cycles": cycles, "rt": rt, "seed": seed, "workers": workers,
            "run": run.__dict__, "place": place.__dict__, "worlds": rows,
            "ratio_max_over_min": max(ratios) / min(ratios), "seconds": time.perf_counter() - t0}


def format_table1(res: dict) -> str:
    lines = [f"Table 1 — {res['animats']} animats x {res['cycles']} cycles, RT = {res['rt']}, "
             f"{res['seconds']:.1f} s on {res['workers']} process(es)",
             f"{'world':<11} {'nbp (std)':>16} {'paper':>8} {'nbt (std)':>18} {'paper':>8} "
             f"{'ratio (std)':>14} {'paper':>6} {'vs paper':>9}"]
    for w, r in res["worlds"].items():
        pp = r.get("paper", {})
        lines.append(
            f"{w:<11} {r['nbp']:>9.1f} ({r['nbp_std']:5.2f}) {pp.get('nbp', float('nan')):>8.1f} "
            f"{r['nbt']:>10.1f} ({r['nbt_std']:5.2f}) {pp.get('nbt', float('nan')):>8.1f} "
            f"{r['ratio']:>7.2f} ({r['ratio_std']:4.2f}) {pp.get('ratio', float('nan')):>6.2f} "
            f"{100 * r.get('ratio_vs_paper', float('nan')):>+8.1f}%")
    lines.append(f"ratio max/min across worlds: {res['ratio_max_over_min']:.3f} (paper: {5.59 / 5.09:.3f})")
    return "\n".join(lines)


def table1_json(res: dict) -> str:
    return json.dumps(res, default=float)


# -- one agent on the simulator ------------------------------------------------------------------------


def body_of(profile):
    from .model.agent import BodyGeometry

    return BodyGeometry(profile.wheel_base_m, profile.mm_per_pulse, tuple(profile.ir_angles_deg), profile.max_speed_mps)


class SimRun:
    """An Agent driving a simulated robot with abstract landmarks (the experiments' and tests' rig)."""

    def __init__(self, world="one-room", seed: int = 1, params: ModelParams | None = None, pose=None,
                 agent=None) -> None:
        from firmware_protocol.profiles import KOALA
        from sim_backend.backend import Simulation

        from .model.agent import Agent

        poses = None if pose is None else np.asarray([pose], float)
        self.sim = Simulation(world, KOALA, 1, poses=poses, seed=seed)
        self.base = self.sim.base(deadman_s=None)
        self.base.connect()
        self.agent = agent or Agent(body_of(KOALA), params, np.random.default_rng(seed))
        self.cycle = 0
        self.trajectory: list[tuple[float, float, float]] = []

    def observation(self):
        from .model.agent import Observation

        sim = self.sim
        ids, az = sim.landmarks()
        src = sim.world.source_at(sim.animats.pose[:, :2])[0]
        return Observation(self.cycle, float(sim.animats.compass_heading()[0]), self.base.read_encoders(),
                           sim.animats.proximity()[0], landmark_ids=(ids, az), on_source=src)

    def step(self):
        obs = self.observation()
        d = self.agent.step(obs)
        self.base.set_speed(*d.wheels)
        self.sim.step(self.agent.params.dt_s)
        self.cycle += 1
        self.trajectory.append(tuple(self.sim.animats.pose[0]))
        return obs, d

    def run(self, cycles: int, until=None):
        for _ in range(cycles):
            obs, d = self.step()
            if until is not None and until(obs, d):
                return True
        return False
