"""Model speed: perception, place cells, planning, neural field — each beside a peer measured in the same run.

- perception per frame (OpenCV on 1 thread) vs cv2.SIFT_create(nfeatures=32).detectAndCompute on the same
  panorama (goal: <= 4 ms and >= 15x faster than SIFT);
- place-cell recognition for 2,000 and 5,000 cells: ours (the index of learned (landmark, azimuth) pairs) vs the
  same rule evaluated densely, every cell x every landmark seen now, in numpy;
- planning on maps of 3,389 and 33,890 transitions: our exact diffusion vs scipy dijkstra alone on the same
  graph (goal <= 1.2x) vs the literal iterative diffusion;
- the neural field: one control cycle (settle_steps updates) of 360 neurons;
- the whole model step in vision mode (perception + place cells + transitions + field) with 5,000 place cells
  (goal: <= 5 ms median), with the ~180 landmark neurons of 500 frames and with the 4,096 of the cap (a map of
  5,000 cells learns that many: each snapshot is matched against every neuron);
- place recognition on textured panoramas (the simulator's photo style): one place cell learned per reference
  panorama, queries from other positions and headings; peer: an ORB matcher (500 features, Hamming ratio test,
  the reference with most good matches) on the same images (goal: at least as accurate, >= 10x faster).

    python bench/model.py [--repeats 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
import warnings
from dataclasses import replace

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the robotd command runs numpy (robotd/cli.py)

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from common import OrbPeer, best_cell  # noqa: E402
from scipy.sparse import csgraph  # noqa: E402

from robotd.model.field import NeuralField  # noqa: E402
from robotd.model.params import PlaceParams, VisionParams  # noqa: E402
from robotd.model.places import PlaceCells  # noqa: E402
from robotd.model.planner import diffuse_literal, goal_activity  # noqa: E402
from robotd.model.vision import LandmarkVision  # noqa: E402
from sim_backend.body import Animats, heading_from_theta  # noqa: E402
from sim_backend.camera import PanoramicCamera  # noqa: E402
from sim_backend.world import World  # noqa: E402


def timed(fn, repeats: int, number: int = 1) -> float:
    """Median seconds per call."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        out.append((time.perf_counter() - t0) / number)
    return statistics.median(out)


def bench_perception(repeats: int) -> dict:
    cv2.setNumThreads(1)
    world = World.load("one-room")
    cam = PanoramicCamera(world)
    vision = LandmarkVision()
    frames = [cam.render(0.6 + 0.02 * i, 1.0 + 0.01 * i, 0.3 + 0.01 * i, frame=i) for i in range(120)]
    for f in frames[:60]:  # learn the landmarks first, as a robot that has been here
        vision.process(f, 10.0)
    per_frame = [timed(lambda f=f: vision.process(f, 10.0), 1) for f in frames[60:]]
    pano = vision.unwrap(frames[60])
    sift = cv2.SIFT_create(nfeatures=32)
    sift_t = statistics.median(timed(lambda: sift.detectAndCompute(pano, None), 1) for _ in range(max(10, repeats)))
    ours = statistics.median(per_frame)
    return {"perception_ms": 1e3 * ours, "peer_sift32_ms": 1e3 * sift_t, "sift_over_ours": sift_t / ours,
            "landmark_neurons": vision.n}


def dense_rule(pc: PlaceCells, L: np.ndarray, th: np.ndarray) -> np.ndarray:
    """The peer: the place-cell rule of places.py on the dense (landmark x cell) matrices, every cell."""
    k, p = int(pc.count[0]), pc.p
    act = np.nonzero(L > 0)[0]
    w, t = pc.omega[0, :k][:, act], pc.theta[0, :k][:, act]
    x = t - th[act].astype(np.float32)
    x = np.mod(x + np.float32(np.pi), np.float32(2 * np.pi)) - np.float32(np.pi)  # signed, learned - seen
    window, tol = np.float32(np.radians(p.window_deg)), np.float32(np.radians(p.compass_tolerance_deg))
    shift = np.zeros((k, 1), np.float32)
    found = w & (np.abs(x) <= window)
    if tol > 0:  # the compass's error: each cell's median difference near the window, then over those found
        near = (w & (np.abs(x) <= window + tol)).sum(axis=1) * float(L[act].max())
        hopeful = near >= p.rt * np.maximum(p.quorum * pc.length[0, :k], 1.0)  # (others cannot reach RT)
        for band in (window + tol, window):
            found = w & (np.abs(x - shift) <= band)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # (a cell with no pair: its median is NaN)
                med = np.nanmedian(np.where(found & hopeful[:, None], x, np.nan), axis=1, keepdims=True)
            shift = np.clip(np.nan_to_num(med), -tol, tol).astype(np.float32)
    x = np.abs(x - shift)
    num = np.where(found, np.maximum(1.0 - x / (p.d * np.pi), 0.0), 0.0) @ L[act]
    return num / np.maximum(np.maximum(found.sum(axis=1), p.quorum * pc.length[0, :k]), 1.0)


def bench_places(repeats: int, n_cells: int = 2000) -> dict:
    world = World.load("four-rooms")
    a = Animats(world, __import__("firmware_protocol.profiles", fromlist=["KOALA"]).KOALA, 1)
    free = world.free_cells(0.05)
    rng = np.random.default_rng(0)
    pc = PlaceCells(len(world.landmarks), PlaceParams(), capacity=4096)
    while pc.count[0] < n_cells:
        a.pose[0, :2] = free[rng.integers(len(free))]
        seen, az = a.landmark_sightings_rad()
        pc.learn_cell(seen[0].astype(float), az[0])
    a.pose[0, :2] = free[rng.integers(len(free))]
    seen, az = a.landmark_sightings_rad()
    L, th = seen.astype(float), az
    assert np.allclose(pc.scores(L[0], th[0])[0], dense_rule(pc, L[0], th[0]))
    ours = timed(lambda: pc.recognise(L, th, learn=False), repeats, 50)
    full = timed(lambda: dense_rule(pc, L[0], th[0]), repeats, 50)
    return {"cells": int(pc.count[0]), "recognise_us": 1e6 * ours, "peer_dense_us": 1e6 * full,
            "dense_over_ours": full / ours}


def random_map(n_transitions: int, seed: int = 0):
    """A cognitive map shaped like the robot's: places tiling the plane (Delaunay neighbours, about six
    each, as in Fig. 3), a transition per ordered pair of neighbours, and a link from each transition
    A->B to every B->C that can follow it."""
    from scipy.spatial import Delaunay

    from robotd.model.cognitive_map import CognitiveMap

    rng = np.random.default_rng(seed)
    n_places = max(8, n_transitions // 6)
    tri = Delaunay(rng.uniform(0, 1, (n_places, 2)))
    indptr, indices = tri.vertex_neighbor_vertices
    src = np.repeat(np.arange(n_places), np.diff(indptr))
    dst = indices
    tid = {(a, b): i for i, (a, b) in enumerate(zip(src.tolist(), dst.tolist(), strict=True))}
    ls, ld = [], []
    for (a, b), t in tid.items():
        for c in indices[indptr[b]: indptr[b + 1]].tolist():
            if c != a:
                ls.append(t)
                ld.append(tid[(b, c)])
    m = CognitiveMap()
    m.n_nodes = len(tid)
    m.src, m.dst = np.array(ls), np.array(ld)
    m.w_used = rng.uniform(0.6, 0.95, len(ls))
    m.t_used = np.zeros(len(ls))
    return m, rng.choice(len(tid), 3, replace=False)


def bench_planning(repeats: int) -> dict:
    from robotd.model.planner import activity_from_costs

    out = {}
    for n in (3389, 33890):
        m, goals = random_map(n)
        m.reversed_costs(0.0)  # the structure is built once, when links are added
        clock = iter(range(1, 10**9))

        def ours(m=m, g=goals, clock=clock):  # refresh every link's (decayed) value, then the fixed point
            return activity_from_costs(m.reversed_costs(float(next(clock))), g)

        cost = m.reversed_costs(0.0).copy()
        peer = timed(lambda c=cost, g=goals: csgraph.dijkstra(c, directed=True, indices=g, min_only=True), repeats)
        ours_t = timed(ours, repeats)
        w = m.matrix(0.0)
        lit_t0 = time.perf_counter()
        lit, iters = diffuse_literal(w, goals)
        lit_t = time.perf_counter() - lit_t0
        assert np.allclose(goal_activity(w, goals), lit)
        out[str(n)] = {"transitions": m.n_nodes, "links": m.n_links, "reached_nodes": int((lit > 0).sum()),
                       "ours_ms": 1e3 * ours_t,
                       "peer_scipy_dijkstra_ms": 1e3 * peer, "ours_over_dijkstra": ours_t / peer,
                       "literal_diffusion_ms": 1e3 * lit_t, "literal_iterations": iters}
    return out


def bench_field(repeats: int) -> dict:
    f = NeuralField()
    inp = f.target_input([0.5, 1.0], [1.0, 0.7]) + f.obstacle_input(0.0, [300, 0, 0], [30.0, 0.0, -30.0])
    cycle = timed(lambda: (f.step(inp), f.turn_rate(0.3)), repeats, 200)
    return {"neurons": f.p.n, "updates_per_cycle": f.p.settle_steps, "cycle_us": 1e6 * cycle}


def bench_model_step(repeats: int, n_cells: int = 5000, vocabulary: int = 0) -> dict:
    """Agent.step on camera frames, learning off, with ``n_cells`` place cells: 500 learned from frames at
    random spots and headings of one room (the compass reading the frame's heading, as the simulator's), the rest
    places elsewhere, copies of those with their landmark identities shuffled (the same sparsity and azimuths,
    other landmarks), as a map of 5,000 cells has a few hundred near the robot and the rest far away. (Until
    2026-12-23 the 500 frames' compass readings were drawn apart from their views and the copies had their
    azimuths turned: a compass erring at random, which the search beyond the compass tolerance,
    PlaceParams.compass_search_deg, turned back for most frames: 3.6 ms for the place cells against 1.35 with
    the search off. 5,000 cells all learned from frames of the one room, 7 cm apart, every view near hundreds of
    them: 6.4 / 5.3 ms.) The place cells' time is also given with that search off.

    ``vocabulary``: landmark neurons beyond those the 500 frames teach (~180), up to this many: the prototypes
    of the places elsewhere, each a learned prototype with its 1,024 components shuffled (a binarised view's
    statistics, no view of this room), and the places elsewhere drawing their landmarks from all of them. A map
    of 5,000 cells has that many: the four rooms learn 973 neurons with their 283 cells in 50,000 cycles, and a
    space of 5,000 cells would reach the cap, ``VisionParams.max_landmarks``. Every snapshot is matched against
    every neuron (section 2's competition), so perception grows with the vocabulary, not with the cells."""
    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry, Observation

    cv2.setNumThreads(1)
    world = World.load("one-room")
    cam = PanoramicCamera(world, seed=3)
    agent = Agent(BodyGeometry.of(KOALA), vision=LandmarkVision())
    rng = np.random.default_rng(4)
    free = world.free_cells(0.25)
    for i in range(500):
        x, y = free[rng.integers(len(free))]
        th = float(rng.uniform(-np.pi, np.pi))
        obs = Observation(i, float(heading_from_theta(th)), (0, 0), [0] * 16, frame=cam.render(x, y, th, frame=i))
        view = agent.perceive(obs)
        agent.places.grow_landmarks(agent.vision.n)
        agent.places.learn_cell(*view)
    pc = agent.places
    n = agent.vision.n
    vocab = max(n, vocabulary)
    if vocab > n:
        st = agent.vision.state()
        src = st["prototypes"][rng.integers(n, size=vocab - n)]
        extra = np.take_along_axis(src, rng.random(src.shape).argsort(axis=1), axis=1)  # shuffled components
        agent.vision.load_state({**st, "prototypes": np.vstack([st["prototypes"], extra]),
                                 "uses": np.concatenate([st["uses"], np.ones(vocab - n, np.int64)])})
        pc.grow_landmarks(vocab)
    while pc.count[0] < n_cells:
        k = int(rng.integers(500))
        ids = rng.permutation(n) if vocab == n else rng.choice(vocab, n, replace=False)
        L, th = np.zeros(pc.n_landmarks), np.zeros(pc.n_landmarks)
        L[ids], th[ids] = pc.omega[0, k, :n].astype(float), pc.theta[0, k, :n]
        pc.learn_cell(L, th)
    agent.learning = False
    thetas = rng.uniform(-np.pi, np.pi, 40)
    frames = [cam.render(*free[rng.integers(len(free))], th, frame=n_cells + i) for i, th in enumerate(thetas)]
    heads = [float(heading_from_theta(th)) for th in thetas]
    steps = []
    for i, (f, h) in enumerate(zip(frames, heads, strict=True)):
        t0 = time.perf_counter()
        agent.step(Observation(1000 + i, float(h), (10 * i, 10 * i), [0] * 16, frame=f))
        steps.append(time.perf_counter() - t0)
    L, th = agent.perceive(Observation(0, heads[0], (0, 0), None, frame=frames[0]))
    perc = timed(lambda: agent.perceive(Observation(0, heads[0], (0, 0), None, frame=frames[0])), repeats, 5)
    places = timed(lambda: pc.recognise(L[None], th[None], learn=False), repeats, 5)
    dense = timed(lambda: dense_rule(pc, L, th), repeats, 5)
    searching = pc.p
    views = [agent.perceive(Observation(0, float(h), (0, 0), None, frame=f))
             for f, h in zip(frames, heads, strict=True)]

    def all_views():
        for v in views:
            pc.recognise(v[0][None], v[1][None], learn=False)

    per_view = timed(all_views, repeats) / len(views)
    turned = 0
    for v in views:
        pc.recognise(v[0][None], v[1][None], learn=False)
        turned += bool(pc.last_rotation[0])
    pc.p = replace(searching, compass_search_deg=0.0)
    per_view_off = timed(all_views, repeats) / len(views)
    pc.p = searching
    return {"cells": int(pc.count[0]), "landmark_neurons": agent.vision.n, "place_cells_dense_ms": 1e3 * dense,
            "step_ms_median": 1e3 * statistics.median(steps), "perception_ms": 1e3 * perc,
            "place_cells_ms": 1e3 * places, "place_cells_all_views_ms": 1e3 * per_view,
            "place_cells_all_views_no_search_ms": 1e3 * per_view_off, "views_turned": turned,
            "views": len(views)}


COMPASS_OFF_DEG = 6.0


def bench_recognition(repeats: int, n_refs: int = 30, n_queries: int = 400) -> dict:
    """Which reference place is this? Ours (vision + one place cell per reference) vs ORB matching. (400
    queries: with 120, an accuracy had a standard error of 2.5 points, as large as the difference measured.)"""
    cv2.setNumThreads(1)
    world = World.load("two-rooms")
    cam = PanoramicCamera(world, seed=5)
    rng = np.random.default_rng(6)
    free = world.free_cells(0.3)
    refs = free[rng.choice(len(free), n_refs, replace=False)]
    vision = LandmarkVision()
    heading = lambda th: float(heading_from_theta(th))  # noqa: E731
    for k in range(200):  # a vocabulary of landmark neurons from a walk through the world (as after exploring)
        x, y = free[rng.integers(len(free))]
        vision.process(cam.panorama(x, y, rng.uniform(-3, 3), frame=k), 0.0, is_panorama=True)
    pc = PlaceCells(vision.n)
    literal = PlaceCells(vision.n, replace(pc.p, compass_tolerance_deg=0.0))  # the control: no compass tolerance
    panos = []
    for k, (x, y) in enumerate(refs):
        th = rng.uniform(-np.pi, np.pi)
        panos.append(cam.panorama(x, y, th, frame=k))
        L, t = vision.process(panos[-1], heading(th), learn=False, is_panorama=True)
        for cells in (pc, literal):
            cells.grow_landmarks(len(L))
            cells.learn_cell(L, t)
    peer = OrbPeer(panos)
    ours_ok, orb_ok, ours_t, orb_t, off_ok, off_literal_ok = [], [], [], [], [], []
    signs = np.random.default_rng(7)  # (its own generator: the queries are those of the runs before)
    for q in range(n_queries):
        i = int(rng.integers(n_refs))
        for _ in range(50):  # 5 to 25 cm from a reference, in free space
            r, a = rng.uniform(0.05, 0.25), rng.uniform(0, 2 * np.pi)
            x, y = refs[i, 0] + r * np.cos(a), refs[i, 1] + r * np.sin(a)
            if world.clearance(np.array([[x, y]]))[0] >= 0.2:
                break
        truth = int(np.argmin(np.hypot(refs[:, 0] - x, refs[:, 1] - y)))
        th = rng.uniform(-np.pi, np.pi)
        pano = cam.panorama(x, y, th, frame=1000 + q)
        t0 = time.perf_counter()
        L, t = vision.process(pano, heading(th), learn=False, is_panorama=True)
        ours = best_cell(pc, L, t)
        ours_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        orb_best = peer.best(pano)
        orb_t.append(time.perf_counter() - t0)
        ours_ok.append(ours == truth)
        orb_ok.append(orb_best == truth)
        # the same query with the compass 6 degrees off (two readings of a compass of 3-4 degrees' accuracy)
        L, t = vision.process(pano, heading(th) + COMPASS_OFF_DEG * signs.choice([-1, 1]), learn=False,
                              is_panorama=True)
        off_ok.append(best_cell(pc, L, t) == truth)
        off_literal_ok.append(best_cell(literal, L, t) == truth)
    return {"references": n_refs, "queries": n_queries, "ours_accuracy": float(np.mean(ours_ok)),
            "peer_orb_accuracy": float(np.mean(orb_ok)), "ours_compass_off_accuracy": float(np.mean(off_ok)),
            "ours_compass_off_no_tolerance_accuracy": float(np.mean(off_literal_ok)),
            "ours_ms": 1e3 * statistics.median(ours_t), "peer_orb_ms": 1e3 * statistics.median(orb_t),
            "orb_over_ours": statistics.median(orb_t) / statistics.median(ours_t)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    res = {"machine": f"{platform.machine()} {os.cpu_count()} cpu, Python {platform.python_version()}, "
                      f"OpenCV {cv2.__version__}, numpy {np.__version__}",
           "perception": bench_perception(a.repeats), "place_cells": bench_places(a.repeats),
           "planning": bench_planning(a.repeats), "field": bench_field(a.repeats),
           "model_step": bench_model_step(a.repeats),
           "model_step_full_vocabulary": bench_model_step(a.repeats, vocabulary=VisionParams().max_landmarks),
           "recognition": bench_recognition(a.repeats)}
    if a.json:
        print(json.dumps(res))
        return 0
    p, pc, fl = res["perception"], res["place_cells"], res["field"]
    print(f"model, {res['machine']} (medians)")
    print(f"  perception per frame (1 thread)     {p['perception_ms']:8.2f} ms   goal <= 4 ms")
    print(f"    peer: SIFT, 32 features           {p['peer_sift32_ms']:8.2f} ms   SIFT/ours {p['sift_over_ours']:.1f}x "
          f"(goal >= 15x); {p['landmark_neurons']} landmark neurons")
    print(f"  place cells, {pc['cells']} cells: recognise {pc['recognise_us']:8.1f} us")
    print(f"    peer: the rule on dense matrices  {pc['peer_dense_us']:8.1f} us   "
          f"dense/ours {pc['dense_over_ours']:.1f}x")
    for r in res["planning"].values():
        print(f"  planning, {r['transitions']:>5} transitions, {r['links']} links: ours {r['ours_ms']:8.2f} ms")
        print(f"    peer: scipy dijkstra alone        {r['peer_scipy_dijkstra_ms']:8.2f} ms   ours/dijkstra "
              f"{r['ours_over_dijkstra']:.2f} (goal <= 1.2)")
        print(f"    literal diffusion                 {r['literal_diffusion_ms']:8.2f} ms   "
              f"({r['literal_iterations']} iterations)")
    print(f"  neural field, {fl['neurons']} neurons, {fl['updates_per_cycle']} updates: "
          f"{fl['cycle_us']:8.1f} us a cycle")
    ms, rc = res["model_step"], res["recognition"]
    print(f"  model step, vision, {ms['cells']} place cells, {ms['landmark_neurons']} landmark neurons: "
          f"{ms['step_ms_median']:6.2f} ms median (goal <= 5 ms); perception {ms['perception_ms']:.2f} ms, "
          f"place cells {ms['place_cells_ms']:.2f} ms (peer: the rule on dense matrices "
          f"{ms['place_cells_dense_ms']:.2f} ms)")
    print(f"    place cells over its {ms['views']} frames: {ms['place_cells_all_views_ms']:.2f} ms a frame, "
          f"{ms['views_turned']} read turned; the search beyond the compass "
          f"tolerance off: {ms['place_cells_all_views_no_search_ms']:.2f} ms")
    mv = res["model_step_full_vocabulary"]
    print(f"    with {mv['landmark_neurons']} landmark neurons (the cap; a map of 5,000 cells learns that many): "
          f"{mv['step_ms_median']:6.2f} ms median; perception {mv['perception_ms']:.2f} ms, place cells "
          f"{mv['place_cells_all_views_ms']:.2f} ms a frame")
    print(f"  place recognition, {rc['references']} reference panoramas, {rc['queries']} queries 5-25 cm away, "
          f"random headings:")
    print(f"    ours: {100 * rc['ours_accuracy']:5.1f}% right, {rc['ours_ms']:6.2f} ms a query")
    print(f"    peer: ORB 500 + ratio test {100 * rc['peer_orb_accuracy']:5.1f}% right, {rc['peer_orb_ms']:6.2f} ms "
          f"a query   ORB/ours {rc['orb_over_ours']:.1f}x (goal: as accurate, >= 10x)")
    print(f"    the compass {COMPASS_OFF_DEG:g} degrees off: ours {100 * rc['ours_compass_off_accuracy']:5.1f}% right; "
          f"without the compass tolerance {100 * rc['ours_compass_off_no_tolerance_accuracy']:5.1f}%; "
          f"ORB reads no compass")
    return 0


if __name__ == "__main__":
    sys.exit(main())
