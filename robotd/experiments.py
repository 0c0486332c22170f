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

import contextlib
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace

import numpy as np

from .model.params import ModelParams, PlaceParams
from .sweep import changed_line

PAPER_TABLE1 = {  # Table 1: nbp (std), nbt (std), ratio (std)
    "one-room": (133.8, 2.85, 735.8, 19.80, 5.49, 0.06),
    "two-rooms": (606.2, 6.89, 3389.2, 56.38, 5.59, 0.08),
    "four-rooms": (643.7, 9.88, 3281.2, 48.80, 5.09, 0.04),
}


@dataclass(frozen=True)
class ExplorationRun:
    """Choices of the exploration run (the paper: "random exploration", 10 animats, 50,000 cycles).

    The animats are the daemon's own: the cycle kernel, the agent's exploration drive at its own speed
    (``FieldParams.speed``), the field and the obstacle reflex. Their needs are switched off (Table 1 is
    about latent learning during exploration, section 4; a triggered need would send them to a source)."""

    dt_s: float = 0.1
    azimuth_noise_deg: float = 0.0
    landmarks: str = "vision"  # "vision": rendered camera frames through the vision stage; "abstract": exact ids


def exploring(params: ModelParams) -> ModelParams:
    """Pure exploration: no motivation ever triggers (satisfaction does not fall)."""
    return replace(params, motivation=replace(params.motivation, fall=0.0))


def local_pool(workers: int) -> ProcessPoolExecutor:
    """Worker processes for experiment jobs that end with the process that started them: a killed sweep or
    table must not leave its workers running (measured: a sweep killed by SIGKILL left its forked worker
    blocked on its own copy of the executor's pipes 44 minutes later)."""
    return ProcessPoolExecutor(workers, initializer=_die_with_parent, initargs=(os.getpid(),))


def _die_with_parent(parent: int) -> None:
    """Linux: SIGKILL this worker when the process that forked it (``parent``) dies (prctl PR_SET_PDEATHSIG)."""
    import ctypes
    import signal
    import sys

    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # 1 = PR_SET_PDEATHSIG
    # the parent died before the call took effect (its pid is compared, not 1: in a container it may be process 1)
    if os.getppid() != parent:
        os._exit(1)


class SimRig:
    """``n`` simulated robots in one world, each a :class:`robotd.backends.SimBackend` read and commanded
    through its own cycle kernel (:mod:`robotd.cycle`) exactly as the daemon does; the simulation (ray casts,
    rendering) is shared and advanced once per cycle for all of them."""

    def __init__(self, world="one-room", n: int = 1, seed: int = 1, params: ModelParams | None = None,
                 poses=None, vision: bool = False, kernels=None, noise=None, dt_s: float | None = None,
                 camera: dict | None = None) -> None:
        from firmware_protocol.profiles import KOALA
        from sim_backend.backend import Simulation

        from .backends import SimBackend
        from .cycle import Cycle
        from .model.agent import BodyGeometry

        self.sim = Simulation(world, KOALA, n, poses=None if poses is None else np.asarray(poses, float),
                              noise=noise, seed=seed, camera=camera)
        self.noise = noise  # the bodies' sensing noise (BodyNoise or None): a probe of the learned model reads it too
        self.backends = [SimBackend(sim=self.sim, index=i, vision=vision, deadman_s=0) for i in range(n)]
        for b in self.backends:
            b.connect()
        body = BodyGeometry.of(KOALA)
        self.kernels = kernels or [Cycle.create(body, seed=seed + i, vision=vision, params=params) for i in range(n)]
        self.dt_s = dt_s if dt_s is not None else self.kernels[0].agent.params.dt_s
        self.cycle = 0

    def step(self, commands=()) -> list:
        """One cycle of every robot: sense, the kernel, act (as :meth:`robotd.loop.Daemon.cycle`), then time."""
        outs = []
        for backend, kernel in zip(self.backends, self.kernels, strict=True):
            out = kernel.step(self.cycle, backend.sense(), commands)
            if out.wheels is not None:
                backend.act(out.wheels)
            outs.append(out)
        self.sim.step(self.dt_s)
        self.cycle += 1
        return outs


def explore_world(world_name: str, animats: int, cycles: int, place: PlaceParams, seed: int,
                  run: ExplorationRun = ExplorationRun(), progress=None, params: ModelParams | None = None,
                  curve_every: int = 0) -> dict:
    """Place and transition cells recruited by ``animats`` exploring ``world_name`` for ``cycles``; with
    ``curve_every``, also the counts every that many cycles (``curve``: cycles, nbp, nbt per animat)."""
    from sim_backend.body import BodyNoise
    from sim_backend.world import World

    world = World.load(world_name)
    rng = np.random.default_rng(seed)
    free = world.free_cells(0.2)
    starts = free[rng.choice(len(free), animats)]
    poses = np.column_stack([starts, rng.uniform(-np.pi, np.pi, animats)])
    mp = exploring(replace(params or ModelParams(), place=place))
    rig = SimRig(world, animats, seed=seed, params=mp, poses=poses, dt_s=run.dt_s, vision=run.landmarks == "vision",
                 noise=BodyNoise(azimuth_noise_deg=run.azimuth_noise_deg))
    t0 = time.perf_counter()
    curve = []
    for c in range(cycles):
        rig.step()
        if progress is not None and (c + 1) % 5000 == 0:
            progress(world_name, c + 1)
        if curve_every and (c + 1) % curve_every == 0:
            curve.append({"cycles": c + 1, "nbp": [float(k.agent.places.count[0]) for k in rig.kernels],
                          "nbt": [float(k.agent.transitions.count[0]) for k in rig.kernels]})
    nbp = np.array([k.agent.places.count[0] for k in rig.kernels], float)
    nbt = np.array([k.agent.transitions.count[0] for k in rig.kernels], float)
    return {"world": world_name, "nbp": nbp.tolist(), "nbt": nbt.tolist(), "ratio": (nbt / nbp).tolist(),
            "seconds": time.perf_counter() - t0, "curve": curve}


def _job(args):
    def progress(world: str, cycle: int) -> None:
        if cycle % 10_000 == 0:
            print(f"  {world} ({args[1]} animats): {cycle}/{args[2]} cycles", file=sys.stderr, flush=True)

    return explore_world(*args[:6], progress=progress, curve_every=args[6], params=args[7])


_COST = {"four-rooms": 3, "two-rooms": 2, "one-room": 1}  # rough relative run times: longest first


def table1(animats: int = 10, cycles: int = 50_000, rt: float = 0.97, seed: int = 1,
           worlds=("one-room", "two-rooms", "four-rooms"), workers: int | None = None,
           params: ModelParams | None = None, run: ExplorationRun = ExplorationRun(), out=sys.stderr,
           curve_every: int = 0, records: str | None = None, shard: tuple[int, int] | None = None) -> dict:
    """Table 1: ``animats`` robots a world explore for ``cycles`` (the agent's own random exploration, through
    the daemon's cycle kernel); nbp, nbt and their ratio per world (mean and std over the animats) beside the
    paper's. With ``curve_every``, the same every that many cycles (``curve``: the convergence of the ratio).

    ``records``: a JSON-lines file that gets one line per animat as it ends, each animat a run of its own (its
    seed ``seed + 100 * world index + animat``); run again with the same file and settings, the animats it holds
    are not run again: from images the paper's 10 animats take hours (:class:`Table1Records`), and a run
    stopped part way, or gathered over several sessions, keeps what was done. The table is read from the file.

    ``shard`` (k, n), with ``records``: only the animats k of every n (1 <= k <= n; the animats of all worlds
    counted in one order, so the n shards have every animat once): n machines each run one shard into a file of
    its own, and :func:`pool_table1_records` reads the n files as one table. The table returned is the shard's."""
    mp = params or ModelParams()  # (every parameter reaches the animats, not only the place cells')
    place = replace(mp.place, rt=rt)
    workers = workers or min(len(worlds), os.cpu_count() or 1)
    t0 = time.perf_counter()
    # Each world's animats in two halves when there are spare workers: six jobs balance two cores
    # better than three (the largest world alone would otherwise set the wall-clock time). With records, an
    # animat a job: each line one animat, whatever was done before.
    split = animats if records else 2 if workers > 1 and animats >= 4 else 1
    chunks = [animats // split + (1 if i < animats % split else 0) for i in range(split)]
    jobs = [(w, n, cycles, place, seed + 100 * i + j, run, curve_every, mp)
            for i, w in enumerate(worlds) for j, n in enumerate(chunks)]
    if shard is not None:
        k_of, n_of = shard
        if records is None or not 1 <= k_of <= n_of or n_of > len(jobs):
            raise ValueError(f"table1: shard {k_of}/{n_of}: a shard is k/n with 1 <= k <= n <= the {len(jobs)} "
                             "animats, and takes records")
        jobs = jobs[k_of - 1::n_of]
    jobs.sort(key=lambda j: -_COST.get(j[0], 2) * j[1])
    parts: dict[str, list[dict]] = {w: [] for w in worlds}
    book = Table1Records(records, cycles, rt, run, curve_every, mp) if records else None
    if book is not None:
        for j in jobs:
            kept = book.done.get((j[0], j[4]))
            if kept is not None:
                parts[j[0]].append(kept)
        jobs = [j for j in jobs if (j[0], j[4]) not in book.done]
        cut = f" (a last line cut short, {book.cut} bytes, dropped: its animat is run again)" if book.cut else ""
        print(f"  {records}: {sum(len(v) for v in parts.values())} animats done before, {len(jobs)} to run{cut}",
              file=out, flush=True)
    total = len(jobs) + sum(len(v) for v in parts.values())  # (jobs and those the records hold)

    def keep(r: dict, seed_of: int) -> None:
        parts[r["world"]].append(r)
        if book is not None:
            book.write(r, seed_of)

    if workers == 1:
        for j in jobs:
            keep(explore_world(*j[:6], progress=lambda w, c: print(f"  {w}: {c}/{cycles}", file=out),
                               curve_every=curve_every, params=mp), j[4])
    elif jobs:
        with local_pool(workers) as pool:
            futures = {pool.submit(_job, j): j for j in jobs}
            for fut in as_completed(futures):
                r = fut.result()
                keep(r, futures[fut][4])
                done = sum(len(v) for v in parts.values())
                print(f"  {r['world']}: {len(r['nbp'])} animats done in {r['seconds']:.1f} s ({done}/{total})",
                      file=out, flush=True)
    rows = _table1_rows(parts, curve_every)
    ratios = [r["ratio"] for r in rows.values()]
    from .sweep import changed_params

    given = changed_params(replace(mp, place=replace(mp.place, rt=ModelParams().place.rt)))  # (rt: its own key)
    return {"animats": animats, "cycles": cycles, "rt": rt, "seed": seed, "workers": workers,
            **({"shard": f"{shard[0]}/{shard[1]}"} if shard is not None else {}),
            "run": run.__dict__, "params": given,
            # the place-cell rule the animats ran (abstract landmarks: their window and the paper's frame rule)
            "place": (place.for_abstract_landmarks() if run.landmarks == "abstract" else place).__dict__,
            "worlds": rows,
            "ratio_max_over_min": max(ratios) / min(ratios), "seconds": time.perf_counter() - t0}


def _table1_rows(parts: dict[str, list[dict]], curve_every: int) -> dict[str, dict]:
    """Table 1's row per world (in ``parts``' order; a world without animats has none) from its animats' parts
    (each an :func:`explore_world` result of one or more animats): nbp, nbt, the ratio, their std over the animats,
    the paper's, and with ``curve_every`` the curve point by point."""
    rows = {}
    for w, ps in parts.items():
        if not ps:
            continue
        nbp, nbt, ratio = (np.array(sum((p[k] for p in ps), []), float) for k in ("nbp", "nbt", "ratio"))
        rows[w] = {"nbp": nbp.mean(), "nbp_std": nbp.std(), "nbt": nbt.mean(), "nbt_std": nbt.std(),
                   "ratio": ratio.mean(), "ratio_std": ratio.std(), "seconds": sum(p["seconds"] for p in ps),
                   "animats": len(nbp)}
        if w in PAPER_TABLE1:
            pr = PAPER_TABLE1[w]
            rows[w]["paper"] = {"nbp": pr[0], "nbt": pr[2], "ratio": pr[4]}
            rows[w]["ratio_vs_paper"] = rows[w]["ratio"] / pr[4] - 1.0
        if curve_every:  # the animats of every part, point by point
            points = []
            for i, first in enumerate(ps[0]["curve"]):
                nbp = np.concatenate([p["curve"][i]["nbp"] for p in ps])
                nbt = np.concatenate([p["curve"][i]["nbt"] for p in ps])
                points.append({"cycles": first["cycles"], "nbp": float(nbp.mean()), "nbp_std": float(nbp.std()),
                               "nbt": float(nbt.mean()), "ratio": float((nbt / nbp).mean()),
                               "ratio_std": float((nbt / nbp).std())})
            rows[w]["curve"] = points
    return rows


class Table1Records:
    """:func:`table1`'s ``records`` file: one JSON line an animat (its world, seed, nbp, nbt, curve, seconds),
    each with the settings it ran under and the code's fingerprint (:func:`robotd.goal_records.code_version`).
    Lines of other settings or code are refused by name: a table mixing them would be no table of one model."""

    def __init__(self, path: str, cycles: int, rt: float, run: ExplorationRun, curve_every: int,
                 params: ModelParams) -> None:
        from .goal_records import code_version
        from .sweep import changed_params

        self.path = path
        self.settings = {"cycles": cycles, "rt": rt, "landmarks": run.landmarks, "dt_s": run.dt_s,
                         "azimuth_noise_deg": run.azimuth_noise_deg, "curve_every": curve_every,
                         "params": changed_params(replace(params, place=replace(params.place,
                                                                                rt=ModelParams().place.rt)))}
        self.code = code_version()
        self.done: dict[tuple[str, int], dict] = {}
        self.cut = 0  # bytes of a last line cut short (a run killed while writing it), dropped
        if not os.path.exists(path):
            return
        with open(path, "rb") as fb:
            data = fb.read()
        if data and not data.endswith(b"\n"):  # that animat is run again; its line would run into the next one
            whole = data.rfind(b"\n") + 1
            self.cut = len(data) - whole
            with open(path, "r+b") as fb:
                fb.truncate(whole)
            data = data[:whole]
        for n, rec, key, got in _table1_lines(path, data, self.settings):
            if got != json.loads(json.dumps(self.settings)):
                diff = {k: (got[k], self.settings[k]) for k in self.settings if got[k] != self.settings[k]}
                raise ValueError(f"{path}:{n}: an animat run with other settings (recorded, asked): {diff}; "
                                 "use another file")
            if rec.get("code") != self.code:
                raise ValueError(f"{path}:{n}: an animat run by other code (fingerprint {rec.get('code')}, this "
                                 f"code {self.code}); use another file")
            self.done[key] = _table1_part(rec)

    def write(self, r: dict, seed: int) -> None:
        line = json.dumps({"world": r["world"], "seed": seed, "settings": self.settings, "code": self.code,
                           "nbp": r["nbp"], "nbt": r["nbt"], "ratio": r["ratio"], "seconds": r["seconds"],
                           "curve": r["curve"]}, default=float)
        with open(self.path, "a", encoding="utf-8") as f:  # a line at a time: a run killed keeps what it wrote
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())


def _table1_lines(path: str, data: bytes, keys=None):
    """(line number, record, (world, seed), its settings' ``keys``, or all its settings) for each line of a
    records file; a ValueError naming the line that is none."""
    for n, line in enumerate(data.decode("utf-8", errors="replace").splitlines(), 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            key = (str(rec["world"]), int(rec["seed"]))
            got = {k: rec["settings"][k] for k in (rec["settings"] if keys is None else keys)}
            _table1_part(rec)
        except (ValueError, KeyError, TypeError, AttributeError) as e:
            raise ValueError(f"{path}:{n}: not a table1 record ({e!r})") from None
        yield n, rec, key, got


def _table1_part(rec: dict) -> dict:
    """A record as :func:`explore_world`'s result for its one animat (a KeyError, TypeError or ValueError naming
    what is not: one animat's counts, its curve's points)."""
    def one(v, what: str) -> list[float]:
        if not isinstance(v, list) or len(v) != 1:
            raise TypeError(f"{what} = {v!r} is not one animat's")
        return [float(v[0])]

    curve = rec["curve"]
    if not isinstance(curve, list):
        raise TypeError(f"curve = {curve!r} is not a list")
    for point in curve:
        int(point["cycles"]), one(point["nbp"], "a curve point's nbp"), one(point["nbt"], "a curve point's nbt")
    return {"world": str(rec["world"]), "nbp": one(rec["nbp"], "nbp"), "nbt": one(rec["nbt"], "nbt"),
            "ratio": one(rec["ratio"], "ratio"), "seconds": float(rec["seconds"]), "curve": curve}


def pool_table1_records(paths: list[str]) -> dict:
    """The Table 1 of the animats in ``table1 --records`` files, read as they are kept: any code version (each
    record's fingerprint is listed in ``code_versions``, a table of more than one says so), one set of settings
    (cycles, RT, landmarks, the run's and the model's parameters: other settings are refused by name), no animat
    (world, seed) twice. The form of :func:`table1`'s result, each world's row with its own count of animats
    (``animats``: the most of any world); ``seconds`` is the animats' own time added up, not the wall time.

    A records file holds the code's fingerprint, so :func:`table1` goes on with it only on that code; this reads
    it whatever the code is now: a table gathered over sessions stays readable after the model changes."""
    from .goal_records import code_version

    parts: dict[str, list[dict]] = {}
    where: dict[tuple[str, int], str] = {}
    first: tuple[str, dict] | None = None
    codes: dict[str, int] = {}
    for path in paths:
        try:
            with open(path, "rb") as fb:
                data = fb.read()
        except OSError as e:
            raise ValueError(f"{path}: {e.strerror or e}") from None
        for n, rec, key, got in _table1_lines(path, data):  # (every setting the records hold, as table1 wrote them)
            if first is None:
                missing = [k for k in ("cycles", "rt", "landmarks", "dt_s", "azimuth_noise_deg", "curve_every",
                                       "params") if k not in got]  # (what the table's header reads)
                if missing:
                    raise ValueError(f"{path}:{n}: not a table1 record (its settings lack {', '.join(missing)})")
                first = (f"{path}:{n}", got)
            elif got != first[1]:
                diff = {k: (got.get(k), first[1].get(k)) for k in sorted({*got, *first[1]})
                        if got.get(k) != first[1].get(k)}
                raise ValueError(f"{path}:{n}: an animat run with other settings than {first[0]}'s (this, that): "
                                 f"{diff}; only one table's animats pool")
            if key in where:
                raise ValueError(f"{path}:{n}: {key[0]} seed {key[1]} is already in {where[key]}: the same animat "
                                 "twice?")
            where[key] = f"{path}:{n}"
            parts.setdefault(key[0], []).append(_table1_part(rec))
            code = str(rec.get("code") or "unrecorded")
            codes[code] = codes.get(code, 0) + 1
    if first is None:
        raise ValueError(f"{', '.join(paths)}: no table1 records in it (a run stopped before its first animat ended?)")
    settings = first[1]
    if len({len(p["curve"]) for ps in parts.values() for p in ps}) > 1:  # (one curve_every and cycles: one length)
        raise ValueError(f"{', '.join(paths)}: the animats' curves have different numbers of points")
    paper = ("one-room", "two-rooms", "four-rooms")  # the paper's order, then any other world
    order = [w for w in paper if w in parts] + sorted(w for w in parts if w not in paper)
    rows = _table1_rows({w: parts[w] for w in order}, settings["curve_every"])
    ratios = [r["ratio"] for r in rows.values()]
    return {"animats": max(r["animats"] for r in rows.values()), "cycles": settings["cycles"], "rt": settings["rt"],
            "seed": None, "workers": None,
            "run": {"landmarks": settings["landmarks"], "dt_s": settings["dt_s"],
                    "azimuth_noise_deg": settings["azimuth_noise_deg"]},
            "params": settings["params"], "worlds": rows, "ratio_max_over_min": max(ratios) / min(ratios),
            "seconds": sum(r["seconds"] for r in rows.values()), "pooled_from": list(paths),
            "code_versions": codes, "code_now": code_version()}


def format_table1(res: dict) -> str:
    if "pooled_from" in res:  # (pool_table1_records: each world its own count, the animats' own time)
        counts = ", ".join(f"{w} {r['animats']}" for w, r in res["worlds"].items())
        codes = ", ".join(f"{c} ({k})" for c, k in res["code_versions"].items())
        head = [f"Table 1 ({res['run']['landmarks']} landmarks) — pooled from {len(res['pooled_from'])} records "
                f"file(s): animats {counts}, x {res['cycles']} cycles, RT = {res['rt']}, {res['seconds']:.0f} s of "
                "animat time",
                f"code version{'s' if len(res['code_versions']) > 1 else ''} (records): {codes}"
                + ("  -- A TABLE OF MORE THAN ONE CODE" if len(res["code_versions"]) > 1 else "")
                + f"; this code: {res['code_now']}"]
    else:
        head = [f"Table 1 ({res['run']['landmarks']} landmarks) — {res['animats']} animats x {res['cycles']} cycles, "
                f"RT = {res['rt']}, {res['seconds']:.1f} s on {res['workers']} process(es)"
                + (f"; shard {res['shard']}: its animats alone (table1-pool reads the shards' files as one table)"
                   if "shard" in res else "")]
    lines = [*head,
             *changed_line(res.get("params", {})),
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
    for w, r in res["worlds"].items():
        if r.get("curve"):
            lines.append(f"convergence, {w}: " + "  ".join(
                f"{p['cycles'] // 1000}k {p['nbp']:.0f}/{p['ratio']:.2f}" for p in r["curve"]) + "  (nbp/ratio)")
    return "\n".join(lines)


def draw_table1_curve(res: dict, path: str) -> str:
    """The convergence of Table 1: nbp and nbt/nbp against the exploration's cycles, per world, beside the
    paper's values (dashed: the paper's 50,000-cycle figures)."""
    from .plot import Plot, write_png

    colours = {"one-room": (200, 80, 0), "two-rooms": (0, 150, 0), "four-rooms": (0, 0, 210)}
    worlds = {w: r for w, r in res["worlds"].items() if r.get("curve")}
    if not worlds:
        raise ValueError("table1: no curve to draw (run with --curve)")
    xmax = max(p["cycles"] for r in worlds.values() for p in r["curve"]) / 1000
    panels = []
    for key, label, paper_i in (("nbp", "place cells (nbp)", 0), ("ratio", "transitions / places (nbt/nbp)", 4)):
        top = max([p[key] for r in worlds.values() for p in r["curve"]]
                  + [PAPER_TABLE1[w][paper_i] for w in worlds if w in PAPER_TABLE1]) * 1.1
        step = 10 ** max(0, len(str(int(top))) - 1) if top > 20 else 2
        plot = Plot((0.0, xmax), (0.0, top), f"Table 1's convergence: {label}",
                    f"{res['run']['landmarks']} landmarks, {res['animats']} animats, RT {res['rt']}; dashed: the "
                    "paper's", "exploration cycles (thousands)", label, size=(620, 440))
        plot.ticks([x for x in range(0, int(xmax) + 1, max(10, int(xmax) // 10))],
                   list(range(0, int(top) + 1, step)))
        for w, r in worlds.items():
            xs = [p["cycles"] / 1000 for p in r["curve"]]
            plot.line(xs, [p[key] for p in r["curve"]], colours.get(w, (90, 90, 90)), w, thickness=2, marker=2)
            if w in PAPER_TABLE1:
                v = PAPER_TABLE1[w][paper_i]
                for x0 in np.arange(0, xmax, xmax / 40)[::2]:  # dashes
                    plot.line([x0, min(xmax, x0 + xmax / 40)], [v, v], colours.get(w, (90, 90, 90)))
        panels.append(plot.finish())
    return write_png(path, np.hstack(panels))


def table1_json(res: dict) -> str:
    return json.dumps(res, default=float)


# -- one agent on the simulator ------------------------------------------------------------------------


def body_of(profile):
    from .model.agent import BodyGeometry

    return BodyGeometry.of(profile)


class SimRun(SimRig):
    """One robot of :class:`SimRig` (the goal and figure experiments' and the tests' rig)."""

    def __init__(self, world="one-room", seed: int = 1, params: ModelParams | None = None, pose=None,
                 agent=None, vision: bool = False) -> None:
        from firmware_protocol.profiles import KOALA

        from .cycle import Cycle

        kernels = None if agent is None else [Cycle(agent, KOALA.mm_per_pulse)]
        super().__init__(world, 1, seed=seed, params=params, poses=None if pose is None else [pose],
                         vision=vision, kernels=kernels)
        self.agent = self.kernels[0].agent
        self.base = self.backends[0].base
        self.trajectory: list[tuple[float, float, float]] = []

    def observation(self):
        """What the kernel would give the agent now (no step taken)."""
        k = self.kernels[0]
        return k.observation(self.cycle, self.backends[0].sense())

    def step(self, commands=()):
        out = super().step(commands)[0]
        self.trajectory.append(tuple(self.sim.animats.pose[0]))
        return out.observation, out.decision

    def run(self, cycles: int, until=None):
        for _ in range(cycles):
            obs, d = self.step()
            if until is not None and until(obs, d):
                return True
        return False


# -- goal reaching ------------------------------------------------------------------------------------


def geodesic(world, target_xy, radius: float, cell: float = 0.05):
    """Shortest free-space distance (m) from every grid cell to the target disc, for a robot of ``radius``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    nx, ny = int(np.ceil(world.size[0] / cell)), int(np.ceil(world.size[1] / cell))
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * cell, (np.arange(ny) + 0.5) * cell, indexing="ij")
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    free = (world.clearance(pts) >= radius) & ~world.inside_obstacle(pts)
    idx = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, w = [], [], []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        a = idx[max(0, -dx): nx - max(0, dx), max(0, -dy): ny - max(0, dy)].ravel()
        b = a + dx * ny + dy  # the neighbour (i + dx, j + dy)
        ok = free[a] & free[b]
        step = cell * np.hypot(dx, dy)
        rows += [a[ok], b[ok]]
        cols += [b[ok], a[ok]]
        w += [np.full(ok.sum(), step)] * 2
    g = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(nx * ny,) * 2).tocsr()
    tx, ty, tr = target_xy
    goal = np.nonzero(free & (np.hypot(pts[:, 0] - tx, pts[:, 1] - ty) <= tr))[0]
    dist = dijkstra(g, indices=goal, min_only=True)
    return dist.reshape(nx, ny), cell


def _lookup(grid, cell, x, y):
    i = min(grid.shape[0] - 1, max(0, int(x / cell)))
    j = min(grid.shape[1] - 1, max(0, int(y / cell)))
    return grid[i, j]


def _best_direction(grid, cell, x, y) -> float | None:
    """Azimuth (radians from north) of the steepest descent of the geodesic distance."""
    i, j = int(x / cell), int(y / cell)
    here, best, arg = _lookup(grid, cell, x, y), 0.0, None
    if not np.isfinite(here):  # off the free space of the grid: no descent to compare with
        return None
    for di in (-2, -1, 0, 1, 2):
        for dj in (-2, -1, 0, 1, 2):
            if (di or dj) and 0 <= i + di < grid.shape[0] and 0 <= j + dj < grid.shape[1]:
                there = grid[i + di, j + dj]
                if not np.isfinite(there):  # a wall or an obstacle: no way through
                    continue
                slope = (there - here) / np.hypot(di, dj)  # most negative: steepest descent
                if slope < best:
                    best, arg = slope, (di, dj)
    if arg is None:
        return None
    return float(np.mod(np.arctan2(arg[0], arg[1]), 2 * np.pi))


MODES = ("soft", "strict", "random")  # the paper's two competitions, and the control with planning removed


def goals(cycles: int = 50_000, trials: int = 30, seed: int = 1, world: str = "one-room",
          timeout: int = 3000, out=sys.stderr, params: ModelParams | None = None, landmarks: str = "vision",
          seeds: int = 3, workers: int | None = None, records: str | None = None) -> dict:
    """Explore, then for each motivation reach its source from random starts: soft competition, strict
    competition, and a random-walk control (the same learned agent, planning removed: it explores until it
    happens on the source, where it stops like the others). ``seeds`` repeats the whole (exploration and
    trials) with seeds ``seed .. seed + seeds - 1``; the trials of every seed are pooled.

    Per motivation and mode: success with a 95 % (Wilson) interval, the median and interquartile range of
    path length over the geodesic distance (reached runs), the median heading error (the field's target
    against the steepest descent of the geodesic distance, every goal-mode cycle) and collisions per run.

    ``workers`` (default: one per core) > 1: the seeds' explorations, then every (seed, motivation, mode)'s
    trials, in that many processes. Each trial has its own seed and a copy of the learned agent, so the
    results are those of one process, in the same order.

    ``records``: a file that gets one JSON line per trial as each need and mode's trials finish (a run
    stopped part way keeps the trials done); :func:`robotd.goal_records.pool_goal_records` pools such files of
    runs made apart (other seeds, another day) into this same table."""
    from .goal_records import code_version
    from .sweep import changed_params, model_fingerprint

    vision = landmarks == "vision"
    t0 = time.perf_counter()
    runs: dict = {}
    place_cells: list[int] = []
    seed_list = list(range(seed, seed + seeds))
    workers = workers or os.cpu_count() or 1
    changed = changed_params(params or ModelParams())  # (the model's options: only runs of one model pool)
    header = {"world": world, "landmarks": landmarks, "exploration_cycles": cycles, "timeout_cycles": timeout,
              "params": changed, "model": model_fingerprint(params or ModelParams()), "code": code_version()}
    sink = open(records, "w", encoding="utf-8") if records else None  # noqa: SIM115 (closed below)

    def keep(s: int, cells: int, kind: str, mode: str, recs: list[dict]) -> None:
        runs.setdefault(kind, {}).setdefault(mode, []).extend(recs)
        if sink is not None:
            for k, rec in enumerate(recs):
                sink.write(json.dumps({**header, "seed": s, "place_cells": cells, "motivation": kind, "mode": mode,
                                       "start": k, **rec}, default=float) + "\n")
            sink.flush()

    try:
        _run_goal_trials(world, seed_list, cycles, params, vision, trials, timeout, workers, out, place_cells, keep)
    finally:
        if sink is not None:
            sink.close()
    results: dict = {"world": world, "landmarks": landmarks, "exploration_cycles": cycles, "trials": trials,
                     "seeds": list(range(seed, seed + seeds)), "timeout_cycles": timeout, "params": changed,
                     "motivations": {}}
    for kind, by_mode in runs.items():
        results["motivations"][kind] = {mode: summarise_trials(recs) for mode, recs in by_mode.items()}
    results["soft_vs_strict"] = _soft_vs_strict(results["motivations"])
    results["seconds"] = time.perf_counter() - t0
    results["place_cells"] = place_cells  # one count per seed
    results["code"] = header["code"]
    return results


def _run_goal_trials(world: str, seed_list: list[int], cycles: int, params, vision: bool, trials: int, timeout: int,
                     workers: int, out, place_cells: list, keep) -> None:
    """:func:`goals`' explorations and trials; ``keep(seed, place cells, motivation, mode, records)`` takes each
    need and mode's records of a seed, in one order whatever the number of processes."""
    seeds = len(seed_list)
    if workers <= 1:
        for s in seed_list:
            learned, w = _explored(world, s, cycles, params, vision, out)
            place_cells.append(learned.summary()["place_cells"])
            for kind, mode, recs in _goal_trials(learned, w, world, s, trials, timeout, vision, out):
                keep(s, place_cells[-1], kind, mode, recs)
    else:
        with local_pool(workers) as pool:
            # (the workers print their progress to their own stderr: ``out`` may not cross a process boundary)
            explored = list(pool.map(_explored, [world] * seeds, seed_list, [cycles] * seeds, [params] * seeds,
                                     [vision] * seeds))
            jobs = []
            for s, (learned, w) in zip(seed_list, explored, strict=True):
                place_cells.append(learned.summary()["place_cells"])
                jobs += [(learned, world, s, *spec, timeout, vision) for spec in _trial_specs(learned, w, s, trials)]
            futures = [pool.submit(_trials_of, *job) for job in jobs]
            for job, fut in zip(jobs, futures, strict=True):
                recs = fut.result()
                kind, mode = job[3], job[4]
                print(f"  seed {job[2]}, {kind} {mode}: {sum(r['reached'] for r in recs)}/{len(recs)} reached",
                      file=out, flush=True)
                keep(job[2], place_cells[seed_list.index(job[2])], kind, mode, recs)


def summarise_trials(recs: list[dict]) -> dict:
    """Goal trials of one need and mode: success with a 95 % (Wilson) interval, path over the geodesic distance
    (median and IQR of the reached runs), the median heading error and collisions per run."""
    from scipy.stats import binomtest

    n, ok = len(recs), sum(r["reached"] for r in recs)
    ratios = [r["path_over_geodesic"] for r in recs if r["reached"]]
    errors = [e for r in recs for e in r["heading_errors"]]
    ci = binomtest(ok, n).proportion_ci(method="wilson") if n else None
    return {
        "runs": n, "reached": ok, "success_rate": ok / max(1, n),
        "success_ci95": [float(ci.low), float(ci.high)] if ci is not None else None,
        "path_over_geodesic_median": float(np.median(ratios)) if ratios else None,
        "path_over_geodesic_iqr": [float(q) for q in np.percentile(ratios, [25, 75])] if ratios else None,
        "heading_error_deg_median": float(np.median(errors)) if errors else None,
        # the path split at the last metre (LAST_METRE_M; reached runs; records made before it have none)
        "approach_over_geodesic_median": _median_of(recs, "approach_over_geodesic"),
        "last_metre_m_median": _median_of(recs, "last_metre_m"),
        "collisions_median": float(np.median([r["collisions"] for r in recs])) if recs else None,
    }


def _median_of(recs: list[dict], key: str) -> float | None:
    values = [r[key] for r in recs if r.get(key) is not None]
    return float(np.median(values)) if values else None


def _explored(world: str, seed: int, cycles: int, params: ModelParams | None, vision: bool, out=sys.stderr,
              needs: bool = True):
    """A copy of the agent after ``cycles`` of exploration, and the world. ``needs=False``: its satisfaction
    never falls while it explores (no need drives it: the path does not depend on the map's links), and the
    copy gets the ordinary needs back for what follows."""
    import copy

    mp = params or ModelParams()
    run = SimRun(world, seed=seed, params=mp if needs else exploring(mp), vision=vision)
    for c in range(0, cycles, 5000):
        run.run(min(5000, cycles - c))
        print(f"  seed {seed}, exploring{'' if needs else ' with needs off'}: {min(c + 5000, cycles)}/{cycles} "
              f"cycles, {run.agent.summary()['place_cells']} places", file=out, flush=True)
    learned = copy.deepcopy(run.agent)
    learned.params, learned.motivation.p = mp, mp.motivation
    return learned, run.sim.world


def goal_starts(w, kind: str, trials: int, rng: np.random.Generator):
    """The geodesic distance grid to ``kind``'s source (grid, cell) and ``trials`` random starts in free space
    that can reach it, more than 1 m away, with random headings."""
    from firmware_protocol.profiles import KOALA

    src = next(s for s in w.sources if s.kind == kind)
    grid, cell = geodesic(w, (src.x, src.y, src.radius), KOALA.body_radius_m)
    free = w.free_cells(0.2)
    starts = [s for s in free[rng.permutation(len(free))] if np.isfinite(_lookup(grid, cell, *s))
              and _lookup(grid, cell, *s) > 1.0][:trials]
    return grid, cell, starts, rng.uniform(-np.pi, np.pi, len(starts))


def _trial_specs(learned, w, seed: int, trials: int, modes: tuple[str, ...] = MODES):
    """(motivation, mode, starts, headings, grid, cell) for each motivation and mode: the same starts for every
    mode, drawn in the motivations' order from the seed's generator."""
    rng = np.random.default_rng(seed + 1)
    for kind in learned.motivation.kinds:
        grid, cell, starts, headings = goal_starts(w, kind, trials, rng)
        for mode in modes:
            yield kind, mode, starts, headings, grid, cell


def _trials_of(learned, world: str, seed: int, kind: str, mode: str, starts, headings, grid, cell: float,
               timeout: int, vision: bool) -> list[dict]:
    """The records of one motivation's trials in one mode, each from a copy of the learned agent."""
    import copy

    recs = []
    for k, ((x, y), th) in enumerate(zip(starts, headings, strict=True)):
        agent = copy.deepcopy(learned)
        agent.relocated()  # put down at the start: no transition from where the exploration ended
        agent.strict = mode == "strict"
        agent.planning = mode != "random"
        agent.learning = False
        recs.append(goal_trial(agent, kind, world, seed, k, (x, y, th), grid, cell, timeout, vision))
    return recs


def _goal_trials(learned, w, world: str, seed: int, trials: int, timeout: int, vision: bool, out,
                 modes: tuple[str, ...] = MODES):
    """(motivation, mode, records) for every motivation and mode: the same starts for every mode."""
    for kind, mode, starts, headings, grid, cell in _trial_specs(learned, w, seed, trials, modes):
        recs = _trials_of(learned, world, seed, kind, mode, starts, headings, grid, cell, timeout, vision)
        yield kind, mode, recs
        print(f"  seed {seed}, {kind} {mode}: {sum(r['reached'] for r in recs)}/{len(recs)} reached", file=out,
              flush=True)


def goal_trial(agent, kind: str, world: str, seed: int, k: int, pose, grid, cell: float, timeout: int,
               vision: bool, camera: bool | None = None) -> dict:
    """Trial ``k`` of a run of ``seed``: ``agent`` put down at ``pose`` with only ``kind``'s need pressing (the
    others sated), run until it is on the source or ``timeout`` cycles have passed.

    ``camera`` (default: in vision mode, unless the agent neither plans nor learns): frames rendered for it. The
    random-walk control (planning removed, learning off) moves by its own draws, the obstacle reflex and the
    field, none of which reads what it sees: without frames (the simulator's landmark ids stand in, and move
    nothing) its path is the same to the last bit (a test), 9-25 times faster; its failed 3,000-cycle walks were
    most of a vision run's time."""
    if camera is None:
        camera = vision and (agent.planning or agent.learning)
    agent.motivation.level[:] = 1.0
    agent.motivation.level[agent.motivation.index(kind)] = 0.05
    # the trial's own draws (exploration directions and holds, detours): every trial is a copy of one explored
    # agent, and with its generator copied too, all of a need's starts drew the same sequence of turns (the
    # random-walk control's walks were one walk from 30 places). Seeded by the run, the trial and the need: the
    # same start's soft, strict and random trials draw alike (paired), runs stay deterministic for a seed.
    agent.rng = np.random.default_rng([seed, k, agent.motivation.index(kind)])
    trial = SimRun(world, seed=seed + 10 + k, pose=pose, agent=agent, vision=camera)
    return {"start_pose": [float(v) for v in pose], "camera": bool(camera),
            **_one_trial(trial, kind, grid, cell, timeout)}


# "The last metre": within this free-space distance of a source's disc (0.25 m radius) the robot is within a metre of
# its centre, about two place fields from images (a transition's two places were learned 0.47-0.53 m apart, median, in
# two and one rooms). A trial's path is split there: the approach (the map's route, measured against the geodesic
# distance less this) and what it took from there onto the disc (traced, 2026-12-24: most of two rooms' and one room's
# long drink paths were spent circling within a metre of the source; README, "The last metre").
LAST_METRE_M = 0.75


def _one_trial(trial, kind: str, grid, cell: float, timeout: int) -> dict:
    x, y, _ = trial.sim.animats.pose[0]
    length, prev, best = 0.0, (x, y), float(_lookup(grid, cell, x, y))
    approach = None  # the path length when the robot first came within LAST_METRE_M of the source's disc
    errors: list[float] = []
    reached = False
    for _ in range(timeout):
        obs, d = trial.step()
        px, py, _ = trial.sim.animats.pose[0]
        length += float(np.hypot(px - prev[0], py - prev[1]))
        prev = (px, py)
        if approach is None and float(_lookup(grid, cell, px, py)) <= LAST_METRE_M:
            approach = length
        if d.mode == "goal" and d.target_deg is not None:
            opt = _best_direction(grid, cell, px, py)
            if opt is not None:
                errors.append(abs((d.target_deg - np.degrees(opt) + 180) % 360 - 180))
        if obs.on_source == kind:
            reached = True
            break
    split = None  # (approach / the geodesic distance less the last metre, the path from there onto the disc)
    if reached and approach is not None and best > LAST_METRE_M:
        split = (approach / (best - LAST_METRE_M), length - approach)
    return {"reached": reached, "path_m": length, "path_over_geodesic": length / best if reached else None,
            "approach_over_geodesic": None if split is None else split[0],
            "last_metre_m": None if split is None else split[1],
            "heading_errors": errors, "collisions": int(trial.sim.animats.collisions[0])}


def _soft_vs_strict(motivations: dict) -> dict:
    """The paper's claim (section 7: soft competition gives a more accurate direction than strict), as
    measured: per motivation, which succeeded more often and which took the shorter paths."""
    out = {}
    for kind, row in motivations.items():
        soft, strict = row.get("soft"), row.get("strict")
        if soft is None or strict is None:
            continue
        ps, pt = soft["path_over_geodesic_median"], strict["path_over_geodesic_median"]
        out[kind] = {"success": "soft" if soft["success_rate"] > strict["success_rate"] else
                     "strict" if strict["success_rate"] > soft["success_rate"] else "equal",
                     "shorter_path": None if ps is None or pt is None else "soft" if ps < pt else
                     "strict" if pt < ps else "equal"}
    return out


def format_goals(res: dict) -> str:
    seeds = res.get("seeds", [1])
    lines = [f"goal reaching in {res['world']} ({res.get('landmarks', 'abstract')} landmarks) after "
             f"{res['exploration_cycles']} exploration cycles "
             f"({', '.join(map(str, res['place_cells']))} place cells), "
             f"{res['trials']} random starts per motivation x {len(seeds)} seed(s), timeout "
             f"{res.get('timeout_cycles', 3000)} cycles, "
             + (f"{res['seconds']:.0f} s" if res.get("seconds") is not None else
                f"pooled from {len(res.get('pooled_from', []))} record file(s), seeds {', '.join(map(str, seeds))}"
                + ("" if len(res.get("code_versions", [])) < 2 else
                   f" (made by {len(res['code_versions'])} versions of the code: {', '.join(res['code_versions'])})")),
             *changed_line(res.get("params", {})),
             "random = the same learned agent with planning removed (a random walk that stops on the source"
             + ("; its path does not depend on what it sees: no frames are rendered for it)"
                if res.get("landmarks") == "vision" else ")"),
             f"{'motivation':<10} {'mode':<7} {'success':>8} {'95% interval':>14} {'path/geodesic':>14} "
             f"{'(IQR)':>13} {'heading err':>12} {'collisions':>11} {'to 1 m':>7} {'last m':>7}"]
    for kind, row in res["motivations"].items():
        for mode, r in row.items():
            pg, iqr, he, ci = (r["path_over_geodesic_median"], r.get("path_over_geodesic_iqr"),
                               r["heading_error_deg_median"], r.get("success_ci95"))
            lines.append(
                f"{kind:<10} {mode:<7} {100 * r['success_rate']:>7.0f}% "
                f"{'' if ci is None else f'{100 * ci[0]:.0f}-{100 * ci[1]:.0f}%':>14} "
                f"{'-' if pg is None else f'{pg:.2f}':>14} "
                f"{'' if iqr is None else f'{iqr[0]:.2f}-{iqr[1]:.2f}':>13} "
                f"{'-' if he is None else f'{he:.0f} deg':>12} {r.get('collisions_median', 0):>11.0f} "
                f"{_fmt(r.get('approach_over_geodesic_median'), '.2f'):>7} "
                f"{_fmt(r.get('last_metre_m_median'), '.1f'):>7}")
    for kind, v in res.get("soft_vs_strict", {}).items():
        lines.append(f"soft vs strict, {kind}: more successes: {v['success']}, shorter paths: {v['shorter_path']}")
    lines.append(f"to 1 m: path/geodesic until the robot came within {LAST_METRE_M:g} m of the source's disc (about a "
                 "metre from its centre); last m: the median path (m) from there onto it (reached runs)")
    return "\n".join(lines)


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


# -- figures ---------------------------------------------------------------------------------------------


def _place_regions(run, cell: float):
    """Winner of Eq. 1 at every grid point (-1 outside the free space), learning off: Fig. 3's tiling."""
    from .recognition import Probe

    probe = Probe(run)
    world = probe.world
    nx, ny = int(world.size[0] / cell), int(world.size[1] / cell)
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * cell, (np.arange(ny) + 0.5) * cell, indexing="ij")
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    free = (world.clearance(pts) >= 0.05) & ~world.inside_obstacle(pts)
    win = np.full(len(pts), -1)
    for i in np.nonzero(free)[0]:
        win[i] = probe.winner(pts[i, 0], pts[i, 1], 0.0)[0]
    return win.reshape(nx, ny), cell


def figures(out_dir: str, world: str = "one-room", cycles: int = 20_000, seed: int = 1,
            landmarks: str = "vision", out=sys.stderr) -> list[str]:
    import cv2

    from sim_backend.render import Canvas

    from .model.planner import goal_activity
    from .plot import titled, write_png

    os.makedirs(out_dir, exist_ok=True)
    run = SimRun(world, seed=seed, vision=landmarks == "vision")
    node_xy: dict[int, list] = {}
    for c in range(cycles):
        _, d = run.step()
        if d.transition >= 0:
            node_xy.setdefault(d.transition, []).append(run.sim.animats.pose[0, :2].copy())
        if (c + 1) % 5000 == 0 or c + 1 == cycles:
            print(f"  exploring {world}: {c + 1}/{cycles} cycles, {run.agent.summary()['place_cells']} places",
                  file=out, flush=True)
    agent, w = run.agent, run.sim.world
    written = []
    where = f"{world}, {landmarks} landmarks, after {cycles} exploration cycles (seed {seed})"

    # Fig. 3: the place cells' winning regions tile the world
    regions, cell = _place_regions(run, 0.04 if landmarks == "abstract" else 0.1)
    canvas = Canvas(w)
    n_cells = int(agent.places.count[0])
    colours = np.random.default_rng(0).integers(60, 255, (max(1, n_cells), 3))
    for (i, j), k in np.ndenumerate(regions):
        if k >= 0:
            a = canvas.px([i * cell, (j + 1) * cell])
            b = canvas.px([(i + 1) * cell, j * cell])
            canvas.image[a[1]:b[1], a[0]:b[0]] = colours[k]
    canvas.draw_world().draw_scale_bar()
    unknown = float(np.mean(regions < 0)) if regions.size else 1.0
    written.append(write_png(os.path.join(out_dir, "fig3_place_regions.png"), titled(
        canvas.image, "Fig. 3: where each place cell wins (one colour a cell)",
        f"{where}: {n_cells} cells; white: no cell reaches RT ({100 * unknown:.0f} % of the grid)",
        [("walls, obstacles", (0, 0, 0)), ("landmark posts", (200, 40, 0))])))
    print(f"  wrote fig3 ({n_cells} place cells)", file=out, flush=True)

    # Fig. 5: the cognitive map over the world, with a trajectory to a goal
    pos = {n: np.mean(v, axis=0) for n, v in node_xy.items()}
    canvas = Canvas(w).draw_world()
    for a, b in zip(agent.map.src.tolist(), agent.map.dst.tolist(), strict=True):
        if a in pos and b in pos:
            cv2.line(canvas.image, tuple(map(int, canvas.px(pos[a]))), tuple(map(int, canvas.px(pos[b]))),
                     (80, 80, 230), 1, cv2.LINE_AA)
    kind = next((k for k in agent.motivation.kinds if agent.motivation.goal_nodes[k]), None)
    outcome = "no source learned yet: no goal run"
    if kind is not None:
        agent.motivation.level[:] = 1.0
        agent.motivation.level[agent.motivation.index(kind)] = 0.05
        start = len(run.trajectory)
        reached = run.run(3000, until=lambda obs, d: obs.on_source == kind)
        traj = np.array(run.trajectory[start:])
        metres = float(np.hypot(*np.diff(traj[:, :2], axis=0).T).sum()) if len(traj) > 1 else 0.0
        canvas.draw_trajectory(traj, colour=(0, 140, 0), thickness=2)
        outcome = (f"goal run to {kind}: " + ("reached" if reached else "FAILED (not reached)")
                   + f" in {len(traj)} cycles, {metres:.1f} m")
    canvas.draw_scale_bar()
    written.append(write_png(os.path.join(out_dir, "fig5_cognitive_map.png"), titled(
        canvas.image, "Fig. 5: the cognitive map (links between transitions, at where they were used)",
        f"{where}: {agent.map.n_nodes} transitions, {agent.map.n_links} links; {outcome}",
        [("links", (80, 80, 230)), ("goal run", (0, 140, 0))])))
    print(f"  wrote fig5 ({outcome})", file=out, flush=True)

    # Fig. 6: goal activity diffused through the map
    canvas = Canvas(w).draw_world()
    if kind is not None:
        act = goal_activity(agent.map.matrix(run.cycle), np.array(sorted(agent.motivation.goal_nodes[kind])))
        lo = act[act > 0].min() if (act > 0).any() else 0.0
        level = np.clip((act - lo) / max(1e-9, 1.0 - lo), 0, 1)
        cmap = cv2.applyColorMap((level * 255).astype(np.uint8).reshape(-1, 1), cv2.COLORMAP_JET).reshape(-1, 3)
        for n, xy in pos.items():
            if n < len(act):
                cv2.circle(canvas.image, tuple(map(int, canvas.px(xy))), 4, tuple(int(c) for c in cmap[n]), -1)
    canvas.draw_scale_bar()
    jet = cv2.applyColorMap(np.array([[0], [128], [255]], np.uint8), cv2.COLORMAP_JET).reshape(-1, 3)
    written.append(write_png(os.path.join(out_dir, "fig6_diffusion.png"), titled(
        canvas.image, f"Fig. 6: the goal's activity diffused through the map ({kind or 'no goal'})",
        f"{where}: each transition at where it was used, coloured by its goal activity",
        [("lowest", tuple(int(c) for c in jet[0])), ("middle", tuple(int(c) for c in jet[1])),
         ("the goal's own transitions", tuple(int(c) for c in jet[2]))])))
    print("  wrote fig6", file=out, flush=True)

    # Fig. 7: the field's merge and bifurcation for two inputs; Fig. 8: the joystick run beside the field
    from .field_sweep import draw_field_sweep, field_sweep
    from .joystick_run import draw_joystick_run, joystick_run

    written.append(draw_field_sweep(field_sweep(agent.params.field_), os.path.join(out_dir, "fig7_field_sweep.png")))
    if world == "one-room":  # (its start and heading are chosen for this room's obstacle)
        written.append(draw_joystick_run(joystick_run(world, seed=seed), os.path.join(out_dir, "fig8_joystick.png")))
    else:
        print("  fig8: the joystick run is set for one-room's obstacle (robotd experiment joystick --world W "
              "--start X,Y --heading DEG for another)", file=out, flush=True)
    return written
