"""The learned map's save: file size and time, and what it costs a running daemon's loop.

Maps of two sizes (synthetic: each cell holds 34 of the landmark neurons, as the vision stage's do; the
neurons' prototypes random unit views): the four rooms' after 50,000 cycles (283 cells, 973 neurons) and one of
5,000 cells with the cap's 4,096 neurons. For each: the model file's size and ``agent.save`` time, then a 20 Hz
vision daemon on the simulator holding that map and saving every 2 s: cycles late, the worst and 99th-percentile
lateness. Ours writes the file from a thread while the loop waits for its next deadline (``robotd.loop``); the
peer, measured in the same run, writes it in the loop at the end of the cycle (as robotd did before).

    python bench/save.py [--seconds 20] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the robotd command runs numpy (robotd/cli.py)

import numpy as np  # noqa: E402

from firmware_protocol.profiles import KOALA  # noqa: E402
from robotd.backends import SimBackend  # noqa: E402
from robotd.loop import Daemon  # noqa: E402
from robotd.model import persistence  # noqa: E402
from robotd.model.agent import Agent, BodyGeometry  # noqa: E402
from robotd.model.vision import LandmarkVision  # noqa: E402

SIZES = ((283, 973), (5000, 4096))


def learned_map(cells: int, neurons: int) -> Agent:
    agent = Agent(BodyGeometry.of(KOALA), vision=LandmarkVision())
    rng = np.random.default_rng(0)
    protos = rng.standard_normal((neurons, 1024)).astype(np.float32)
    protos /= np.linalg.norm(protos, axis=1, keepdims=True)
    agent.vision.load_state({**agent.vision.state(), "prototypes": protos, "uses": np.ones(neurons, np.int64)})
    pc = agent.places
    pc.grow_landmarks(neurons)
    L, th = np.zeros(pc.n_landmarks), np.zeros(pc.n_landmarks)
    for _ in range(cells):
        L[:] = 0.0
        idx = rng.choice(neurons, 34, replace=False)
        L[idx], th[idx] = 1.0, rng.uniform(0, 2 * np.pi, 34)
        pc.learn_cell(L, th)
    return agent


class InLoop(Daemon):
    """The peer: the periodic save written in the loop, at the end of the cycle (the result reported at the next
    one, as ours is)."""

    def _start_save(self) -> None:
        outcome: dict = {}
        try:
            os.makedirs(self.state_dir, exist_ok=True)
            persistence.save(self.agent, self.model_path)
        except OSError as e:
            outcome["error"] = e
        done = threading.Thread(target=lambda: None)
        done.start()
        self._writing = (done, outcome)


def in_daemon(kind: type[Daemon], learned: Agent, seconds: float, where: str) -> dict:
    d = kind(SimBackend("one-room", seed=3, vision=True), rate_hz=20, state_dir=tempfile.mkdtemp(dir=where),
             save_every_s=2.0)
    d.agent.vision.load_state(learned.vision.state())
    d.agent.places.load_state(learned.places.state())
    d.start()
    stats = d.run(duration_s=seconds)
    late = [1e3 * x for x in stats.lateness_hist]
    return {"cycles": stats.cycles, "overruns": stats.overruns,
            "saves": sum(e["event"] == "model_saved" for e in d.events),
            "lateness_max_ms": max(late), "lateness_p99_ms": float(np.percentile(late, 99))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    res: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="robotd-bench-save-", dir=os.getcwd()) as where:  # a disk, not tmpfs
        for cells, neurons in SIZES:
            learned = learned_map(cells, neurons)
            path = os.path.join(where, f"model-{cells}.npz")
            times = []
            for _ in range(3):
                t0 = time.perf_counter()
                learned.save(path)
                times.append(time.perf_counter() - t0)
            res.append({"cells": cells, "landmark_neurons": neurons, "file_mb": os.path.getsize(path) / 1e6,
                        "save_s_median": statistics.median(times),
                        "ours_thread": in_daemon(Daemon, learned, a.seconds, where),
                        "peer_in_loop": in_daemon(InLoop, learned, a.seconds, where)})
    if a.json:
        print(json.dumps({"sizes": res}))
        return 0
    print(f"map save, a 20 Hz vision daemon saving every 2 s for {a.seconds:g} s (medians; lateness of the cycles)")
    for r in res:
        print(f"  {r['cells']} cells, {r['landmark_neurons']} neurons: {r['file_mb']:.1f} MB, "
              f"agent.save {1e3 * r['save_s_median']:.0f} ms")
        for name in ("ours_thread", "peer_in_loop"):
            x = r[name]
            print(f"    {name:13s} {x['saves']:3d} saves, {x['overruns']:3d} cycles overran of {x['cycles']}; "
                  f"lateness max {x['lateness_max_ms']:6.1f} ms, p99 {x['lateness_p99_ms']:6.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
