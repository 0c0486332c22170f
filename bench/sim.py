"""Simulator speed: steps per second (abstract-landmark mode) and ms per rendered panoramic frame.

One step = policy (random walk with IR avoidance) + kinematics with collisions +
IR + compass + landmark sightings, for every animat. Figures are medians of
--repeats runs. The peer, measured in the same run: the same 10 animats
stepped as 10 separate one-animat simulations (what vectorising over animats
buys). Rendering: the 640x480 circular image, and the panorama stage alone;
target <= 3 ms per frame. With --coverage, the issue's exploration run too
(50,000 steps per preset, fraction of the free area visited).

    python bench/sim.py [--steps 2000] [--repeats 5] [--coverage] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the robotd command runs numpy (robotd/cli.py)

import numpy as np  # noqa: E402

from firmware_protocol.profiles import KOALA  # noqa: E402
from sim_backend.body import Animats  # noqa: E402
from sim_backend.camera import PanoramicCamera  # noqa: E402
from sim_backend.explore import explore  # noqa: E402
from sim_backend.policies import RandomWalkAvoid  # noqa: E402
from sim_backend.world import PRESETS, World  # noqa: E402


def steps_per_s(world: World, n: int, steps: int) -> float:
    a = Animats(world, KOALA, n, seed=1)
    pol = RandomWalkAvoid(KOALA, n, seed=1)
    t0 = time.perf_counter()
    for _ in range(steps):
        a.set_wheels(pol(a.proximity(), 0.1))
        a.step(0.1)
        a.compass_heading()
        a.landmark_sightings()
    return steps / (time.perf_counter() - t0)


def separate_steps_per_s(world: World, n: int, steps: int) -> float:
    sims = [(Animats(world, KOALA, 1, seed=i), RandomWalkAvoid(KOALA, 1, seed=i)) for i in range(n)]
    t0 = time.perf_counter()
    for _ in range(steps):
        for a, pol in sims:
            a.set_wheels(pol(a.proximity(), 0.1))
            a.step(0.1)
            a.compass_heading()
            a.landmark_sightings()
    return steps / (time.perf_counter() - t0)


def render_ms(world: World, frames: int) -> tuple[float, float]:
    cam = PanoramicCamera(world)
    rng = np.random.default_rng(0)
    poses = [(*xy, th) for xy, th in zip(rng.choice(world.free_cells(0.2), frames), rng.uniform(-3, 3, frames),
                                         strict=True)]
    full, pano = [], []
    for i, p in enumerate(poses):
        t0 = time.perf_counter()
        cam.render(*p, frame=i)
        full.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        cam.panorama(*p, frame=i)
        pano.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(full), 1e3 * statistics.median(pano)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--coverage", action="store_true", help="also run 50,000 exploration steps per preset")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    med = statistics.median
    out: dict = {"machine": f"{platform.machine()} {os.cpu_count()} cpu, Python {platform.python_version()}",
                 "numpy": np.__version__, "steps": a.steps, "repeats": a.repeats, "worlds": {}}
    for name in PRESETS:
        w = World.load(name)
        one = med(steps_per_s(w, 1, a.steps) for _ in range(a.repeats))
        ten = med(steps_per_s(w, 10, a.steps) for _ in range(a.repeats))
        sep = med(separate_steps_per_s(w, 10, a.steps // 5) for _ in range(a.repeats))
        full, pano = render_ms(w, a.frames)
        row = {"steps_per_s_1_animat": round(one), "steps_per_s_10_animats": round(ten),
               "animat_steps_per_s_10_vectorised": round(10 * ten),
               "peer_animat_steps_per_s_10_separate": round(10 * sep),
               "vectorised_over_separate": round(ten / sep, 2),
               "render_ms_640x480": round(full, 3), "panorama_ms_1500x240": round(pano, 3),
               "segments": len(w.segments), "landmarks": len(w.landmarks)}
        if a.coverage:
            row["coverage_50k_steps"] = round(explore(w, 50_000, seed=1).coverage(), 3)
        out["worlds"][name] = row
    if a.json:
        print(json.dumps(out))
        return 0
    print(f"simulator, {out['machine']}, numpy {out['numpy']}; medians of {a.repeats} runs of {a.steps} steps")
    cols = [("steps/s 1 animat", "steps_per_s_1_animat"), ("steps/s 10 animats", "steps_per_s_10_animats"),
            ("animat-steps/s vectorised", "animat_steps_per_s_10_vectorised"),
            ("peer: 10 separate", "peer_animat_steps_per_s_10_separate"), ("ratio", "vectorised_over_separate"),
            ("render ms (<=3)", "render_ms_640x480"), ("panorama ms", "panorama_ms_1500x240")]
    if a.coverage:
        cols.append(("coverage 50k", "coverage_50k_steps"))
    widths = [max(len(c[0]), 8) + 2 for c in cols]
    print(f"{'world':<11}" + "".join(f"{c[0]:>{wd}}" for c, wd in zip(cols, widths, strict=True)))
    for name, row in out["worlds"].items():
        print(f"{name:<11}" + "".join(f"{row[c[1]]:>{wd}}" for c, wd in zip(cols, widths, strict=True)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
