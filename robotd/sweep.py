"""Experiment sweeps: worlds x parameter values x seeds, one job each (``robotd experiment sweep``).

A job is one (experiment, world, parameter values, seed); its result is a JSON file of its own in the output
directory, written when it is finished (to a temporary name, then renamed), so a sweep killed halfway resumes
where it stopped: a job whose file exists is not run again. The jobs run on any ``concurrent.futures``
executor: local processes by default, or a Dask cluster (``--executor tcp://scheduler:8786``, the optional
extra ``robotd[cluster]``) through ``distributed.Client.get_executor()``: the same code path. A job's seed
is its own (not drawn from the executor), so a job gives the same result on either.

Parameters are the model's (``ModelParams``): ``place.rt=0.95,0.97`` sets ``PlaceParams.rt``, each value read
as the field's type (``plan.strict=true,false``).

Workers must run numpy single-threaded (``OPENBLAS_NUM_THREADS=1``: a sweep already fills every core with
jobs, and each job's BLAS spawning threads only makes them fight). Local workers inherit the CLI's
environment; a Dask worker needs it in its own (the job sets it too, which is enough only if numpy was not
loaded there yet).
"""

from __future__ import annotations

import itertools
import json
import math
import os
from dataclasses import dataclass, fields, replace

import numpy as np

from .errors import UsageError
from .model.params import ModelParams

EXPERIMENTS = ("table1", "recognition", "goals")


def param_default(key: str, where: str) -> object:
    """The default of the model parameter ``section.field`` (``field`` is :class:`FieldParams`); a
    UsageError beginning with ``where`` (the option or config key it came from) if there is none."""
    section, _, name = key.partition(".")
    attr = "field_" if section == "field" else section
    mp = ModelParams()
    sub = getattr(mp, attr, None)
    if sub is None or not hasattr(sub, "__dataclass_fields__"):
        known = sorted(f.name.rstrip("_") for f in fields(mp) if hasattr(getattr(mp, f.name), "__dataclass_fields__"))
        raise UsageError(f"{where}: no parameter section {section!r}; sections: {known}")
    if name not in sub.__dataclass_fields__:
        raise UsageError(f"{where}: {section} has no {name!r}; fields: {sorted(sub.__dataclass_fields__)}")
    return getattr(sub, name)


def parse_param(text: str) -> tuple[str, list]:
    """``section.field=v1,v2`` -> (``section.field``, [values of the field's type]); UsageError naming it."""
    key, sep, values = text.partition("=")
    if not sep or "." not in key or not values:
        raise UsageError(f"--param {text!r}: expected section.field=value[,value...], e.g. place.rt=0.95,0.97")
    default = param_default(key.strip(), f"--param {key}")
    out: list = []
    for v in values.split(","):
        v = v.strip()
        try:
            if isinstance(default, bool):
                if v.lower() not in ("true", "false"):
                    raise ValueError
                out.append(v.lower() == "true")
            elif isinstance(default, int):
                out.append(int(v))
            elif isinstance(default, float) or default is None:
                x = float(v)
                if not math.isfinite(x):
                    raise ValueError
                out.append(x)
            else:
                raise UsageError(f"--param {key}: {type(default).__name__} parameters cannot be swept")
        except ValueError:
            raise UsageError(f"--param {key}={v!r}: not a {type(default).__name__}") from None
    return key.strip(), out


def with_params(values: dict) -> ModelParams:
    mp = ModelParams()
    for key, v in values.items():
        section, name = key.split(".")
        attr = "field_" if section == "field" else section
        if isinstance(getattr(getattr(mp, attr), name), tuple) and isinstance(v, list):
            v = tuple(v)  # (a tuple field read back from JSON)
        mp = replace(mp, **{attr: replace(getattr(mp, attr), **{name: v})})
    return mp


def _flat(mp: ModelParams) -> dict:
    out: dict = {}
    for f in fields(mp):
        sub = getattr(mp, f.name)
        if hasattr(sub, "__dataclass_fields__"):
            out.update({f"{f.name.rstrip('_')}.{g.name}": getattr(sub, g.name) for g in fields(sub)})
    return out


def changed_params(mp: ModelParams) -> dict:
    """``{section.field: value}`` of ``mp``'s parameters that differ from the defaults (what :func:`with_params`
    was given): the record of which model a run used."""
    default = _flat(ModelParams())
    return dict(sorted((k, v) for k, v in _flat(mp).items() if v != default[k]))


# The defaults of before 2026-12-25 where they have changed since: the three options #11's goals met with, off until
# then (robotd/model/params.py). A recording or goal record that does not keep its whole model was made with these.
FORMER_DEFAULTS = {"map.max_jump_m": 0.0, "motivation.source_cells": False, "motivation.source_homing": False}


def params_then(values: dict) -> ModelParams:
    """The model of a record or recording made before 2026-12-25, which keeps only the parameters changed from the
    defaults of its day (``values``): those over FORMER_DEFAULTS."""
    return with_params({**FORMER_DEFAULTS, **values})


def changed_line(params: dict, indent: str = "") -> list[str]:
    """The table header's line naming the parameters a run changed from the defaults (none: no line)."""
    if not params:
        return []
    return [f"{indent}model parameters changed from the defaults: {', '.join(f'{k} = {v}' for k, v in params.items())}"]


def model_fingerprint(mp: ModelParams) -> str:
    """Twelve hex digits naming every parameter of ``mp`` (:func:`all_params`): two runs of one model share it
    whatever the defaults were on the day each was made."""
    import hashlib

    return hashlib.sha256(json.dumps(all_params(mp), sort_keys=True).encode()).hexdigest()[:12]


def all_params(mp: ModelParams) -> dict:
    """Every parameter of ``mp`` as ``{section.field: value}`` (tuples as lists, for JSON; :func:`with_params`
    takes it back): what a recording keeps, so a replay runs the model it ran even after a default changes."""
    return dict(sorted((k, list(v) if isinstance(v, tuple) else v) for k, v in _flat(mp).items()))


@dataclass(frozen=True)
class Job:
    experiment: str
    world: str
    params: tuple[tuple[str, object], ...]  # (key, value), sorted by key
    seed: int
    landmarks: str = "abstract"
    cycles: int = 50_000
    animats: int = 10
    trials: int = 10
    noise: str = ""  # recognition: degraded sensing (``recognition.Perturbation.parse``); "" clean

    @property
    def name(self) -> str:
        p = "_".join(f"{k}={v}" for k, v in self.params) or "defaults"
        noise = f"_noise={self.noise}" if self.noise else ""  # (a clean job's name as before: sweeps resume)
        return f"{self.experiment}_{self.world}_{p}{noise}_seed{self.seed}"


def jobs(experiment: str, worlds: list[str], params: list[tuple[str, list]], seeds: int, first_seed: int = 1,
         **common) -> list[Job]:
    keys = [k for k, _ in params]
    grid = list(itertools.product(*[vs for _, vs in params])) if params else [()]
    return [Job(experiment, w, tuple(sorted(zip(keys, combo, strict=True))), first_seed + s, **common)
            for w in worlds for combo in grid for s in range(seeds)]


def check_params(params: list[tuple[str, list]], landmarks: str, where: str = "--param") -> None:
    """Every combination of the values builds the model (each stage checks its own parameters): a bad value is
    refused by name before any job starts, not by a worker's traceback halfway through the sweep."""
    from firmware_protocol.profiles import KOALA

    from .cycle import Cycle
    from .model.agent import BodyGeometry

    keys = [k for k, _ in params]
    for combo in itertools.product(*[vs for _, vs in params]):
        values = dict(zip(keys, combo, strict=True))
        try:
            Cycle.create(BodyGeometry.of(KOALA), seed=0, vision=landmarks == "vision", params=with_params(values))
        except ValueError as e:
            given = ", ".join(f"{k}={v}" for k, v in values.items())
            raise UsageError(f"{where} {given}: {e}") from None


def run_job(job: Job) -> dict:
    """One job, anywhere (a local process or a Dask worker): its figures, without timings (the result is the
    same whichever executor ran it)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    mp = with_params(dict(job.params))
    if job.experiment == "table1":
        from .experiments import ExplorationRun, explore_world

        r = explore_world(job.world, job.animats, job.cycles, mp.place, job.seed,
                          run=ExplorationRun(landmarks=job.landmarks), params=mp)
        figures = {"nbp": float(np.mean(r["nbp"])), "nbt": float(np.mean(r["nbt"])),
                   "ratio": float(np.mean(r["ratio"]))}
    elif job.experiment == "recognition":
        from .recognition import Perturbation, recognition

        r = recognition(job.world, job.landmarks, job.cycles, job.seed, noise=Perturbation.parse(job.noise),
                        params=mp)
        figures = {k: r[k] for k in ("place_cells", "transitions", "second_half_recruited",
                                     "second_half_on_covered_ground", "coverage_first_half", "recognised",
                                     "same_winner", "rotation_p_median", "rotation_p_p5", "clean_place_cells",
                                     "growth_over_clean")
                   if r.get(k) is not None}
        if r.get("winner_learned_within_50cm") is not None:  # None when no pose was recognised
            figures["winner_within_50cm"] = r["winner_learned_within_50cm"]
        figures.update({f"p_{d}cm": v for d, v in r["p_by_distance_cm"].items() if v is not None})
    elif job.experiment == "goals":
        import io

        from .experiments import goals

        figures = goal_figures(goals(job.cycles, job.trials, job.seed, job.world, out=io.StringIO(), params=mp,
                                     landmarks=job.landmarks, seeds=1, workers=1))  # a sweep's job is one process
    else:
        raise UsageError(f"--experiment {job.experiment!r}: one of {EXPERIMENTS}")
    return {"job": job.name, "experiment": job.experiment, "world": job.world, "params": dict(job.params),
            "seed": job.seed, "landmarks": job.landmarks, "cycles": job.cycles, "noise": job.noise, "figures": figures}


def goal_figures(r: dict) -> dict:
    """A goals result's figures per need and mode: success rate and median path over the geodesic."""
    figures = {}
    for kind, by_mode in sorted(r["motivations"].items()):
        for mode, m in sorted(by_mode.items()):
            figures[f"{kind}_{mode}_success"] = m["success_rate"]
            figures[f"{kind}_{mode}_path_over_geodesic"] = m["path_over_geodesic_median"]
    return figures


def executor(where: str | None, workers: int | None = None):
    """Local processes, or (``tcp://scheduler:8786``) a Dask cluster's executor."""
    if not where:
        from .experiments import local_pool

        return local_pool(workers or os.cpu_count() or 1)
    try:
        from distributed import Client
    except ImportError:
        raise UsageError("--executor needs Dask: pip install 'robotd[cluster]'") from None
    try:
        client = Client(where, timeout=10)
    except OSError as e:
        raise UsageError(f"--executor {where}: no Dask scheduler there ({e})") from None
    ex = client.get_executor()
    ex.client_to_close = client  # closed with the sweep
    return ex


def sweep(job_list: list[Job], out_dir: str, ex, log=print) -> dict[str, dict]:
    """Run the jobs not done yet on ``ex``; every job's result (done earlier or now) by job name."""
    from concurrent.futures import as_completed

    os.makedirs(out_dir, exist_ok=True)
    results: dict[str, dict] = {}
    todo = []
    for j in job_list:
        path = os.path.join(out_dir, j.name + ".json")
        if os.path.exists(path):
            with open(path) as f:
                results[j.name] = json.load(f)
        else:
            todo.append(j)
    log(f"sweep: {len(job_list)} jobs, {len(results)} done already, {len(todo)} to run")
    try:
        futures = {ex.submit(run_job, j): j for j in todo}
        for fut in as_completed(futures):
            j = futures[fut]
            r = fut.result()
            path = os.path.join(out_dir, j.name + ".json")
            with open(path + ".tmp", "w") as f:
                json.dump(r, f, indent=1, sort_keys=True)
            os.replace(path + ".tmp", path)  # a job is done when its file is whole
            results[j.name] = r
            log(f"  {j.name} done ({len(results)}/{len(job_list)})")
    finally:
        ex.shutdown(wait=True)
        client = getattr(ex, "client_to_close", None)
        if client is not None:
            client.close()
    return results


def summarise(results: dict[str, dict]) -> list[dict]:
    """Mean and std over seeds of every figure, per (world, parameter values)."""
    cells: dict[tuple, list[dict]] = {}
    for r in results.values():
        key = (r["experiment"], r["world"], tuple(sorted(r["params"].items())), r.get("noise", ""))
        cells.setdefault(key, []).append(r["figures"])
    rows = []
    for (experiment, world, params, noise), figs in sorted(cells.items(), key=lambda kv: str(kv[0])):
        row = {"experiment": experiment, "world": world, "params": dict(params), "seeds": len(figs)}
        if noise:
            row["noise"] = noise
        for k in dict.fromkeys(k for f in figs for k in f):  # every figure any seed has (in first-seen order)
            xs = np.array([f[k] for f in figs if f.get(k) is not None], float)
            row[k] = {"mean": float(xs.mean()), "std": float(xs.std())} if len(xs) else None
        rows.append(row)
    return rows


def format_summary(rows: list[dict]) -> str:
    lines = []
    for r in rows:
        p = ", ".join(f"{k}={v}" for k, v in r["params"].items()) or "defaults"
        p += f"; noise {r['noise']}" if r.get("noise") else ""
        figs = "  ".join(f"{k} {v['mean']:.4g} ± {v['std']:.2g}" for k, v in r.items()
                         if isinstance(v, dict) and "mean" in v)
        lines.append(f"{r['experiment']} {r['world']} [{p}] ({r['seeds']} seeds): {figs}")
    return "\n".join(lines)
