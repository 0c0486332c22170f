"""Goal trials as records: what `robotd experiment goals --records FILE` writes (one JSON line a trial) and
`robotd experiment goals-pool` pools, so #11's protocol from images (30 starts x 3 seeds, an hour or so a seed) can
be gathered over several sessions and read as one table; and the fingerprint of the code each record carries.

Nothing here decides a trial: the fingerprint covers the files that do (not this one), so a change here leaves the
kept records (``bench/results/goals-vision``) poolable with new runs as one version."""

from __future__ import annotations

import gzip
import json
import math

FINGERPRINTED = ("robotd/model/*.py", "robotd/cycle.py", "robotd/experiments.py", "sim_backend/*.py",
                 "sim_backend/worlds/*.toml")  # what a trial's outcome depends on, relative to the source root


def fingerprinted_files(root) -> list:
    """The files :func:`code_version` reads under ``root`` (a ``pathlib.Path``), sorted."""
    return sorted(f for pattern in FINGERPRINTED for f in root.glob(pattern))


def code_version(root=None) -> str:
    """A fingerprint of the code a trial's outcome depends on (the model, the per-cycle code, the experiments,
    the simulator and its worlds): records carry it, so a pool of runs made apart says whether one code made them.
    Python files count by their syntax tree without docstrings (comments never reach it): a corrected comment or
    docstring leaves it as it was, any change to what runs does not."""
    import ast
    import hashlib
    from pathlib import Path

    root = Path(root) if root is not None else Path(__file__).resolve().parent.parent  # (root: the tests' copy)
    files = fingerprinted_files(root)
    h = hashlib.sha256()
    for f in files:
        text = f.read_bytes()
        if f.suffix == ".py":
            tree = ast.parse(text)
            for node in ast.walk(tree):
                body = getattr(node, "body", None)
                if (isinstance(body, list) and body and isinstance(body[0], ast.Expr)
                        and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str)):
                    node.body = body[1:] or [ast.Pass()]  # type: ignore[attr-defined]
            text = ast.dump(tree).encode()
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + text + b"\0")
    return h.hexdigest()[:12]


RECORD_KEYS = ("world", "landmarks", "exploration_cycles", "timeout_cycles", "params")  # what pooled records share
OPTIONAL: dict[str, dict] = {"params": {}}  # (records made before the model's options were recorded: the defaults')
TRIAL_FIELDS = ("seed", "place_cells", "motivation", "mode", "start", "reached", "path_over_geodesic",
                "heading_errors", "collisions")


def _model_then(rec: dict):
    """The model of a record without ``model`` (kept before 2026-12-25): its ``params`` over the defaults of its
    day (:func:`robotd.sweep.params_then`); None when it names a parameter this robotd does not have."""
    from .sweep import params_then

    try:
        return params_then(rec.get("params", {}))
    except (AttributeError, TypeError, ValueError):
        return None


def record_model(rec: dict) -> str:
    """The fingerprint of the model a record's run used (:func:`robotd.sweep.model_fingerprint`; kept in records
    since 2026-12-25): a kept run of the three options then and a run of today's defaults are one model."""
    from .sweep import model_fingerprint

    if "model" in rec:
        return str(rec["model"])
    mp = _model_then(rec)
    if mp is None:  # (a model of its own)
        return "params " + json.dumps(rec.get("params", {}), sort_keys=True, default=str)
    return model_fingerprint(mp)


def record_params(rec: dict) -> dict:
    """A record's model parameters changed from today's defaults (a record kept before 2026-12-25 names those
    changed from the defaults of its day)."""
    from .sweep import changed_params

    mp = None if "model" in rec else _model_then(rec)
    return rec.get("params", {}) if mp is None else changed_params(mp)


def _check_trial(rec: dict) -> None:
    """A TypeError naming the field of a record whose value the table's statistics could not read."""
    def number(v) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    if not isinstance(rec["reached"], bool):
        raise TypeError(f"reached = {rec['reached']!r}, not true or false")
    ratio = rec["path_over_geodesic"]
    if rec["reached"] != (ratio is not None) or (ratio is not None and not (number(ratio) and ratio > 0)):
        raise TypeError(f"path_over_geodesic = {ratio!r} for reached = {rec['reached']} (a ratio > 0 when reached, "
                        "null when not)")
    for key in ("approach_over_geodesic", "last_metre_m"):  # (records made before the last metre was split: none)
        v = rec.get(key)
        if v is not None and not (number(v) and v >= 0 and rec["reached"]):
            raise TypeError(f"{key} = {v!r} for reached = {rec['reached']} (a number >= 0 when reached, or null)")
    errors = rec["heading_errors"]
    if not isinstance(errors, list) or not all(number(e) for e in errors):
        raise TypeError("heading_errors is not a list of degrees")
    if not (isinstance(rec["collisions"], int) and not isinstance(rec["collisions"], bool) and rec["collisions"] >= 0):
        raise TypeError(f"collisions = {rec['collisions']!r}, not a count")


def pool_goal_records(paths: list[str]) -> dict:
    """The :func:`robotd.experiments.goals` table of the trials in record files (``goals --records``) of runs made
    apart: the same world, landmarks, model parameters, exploration and timeout, any seeds, no trial twice.
    Success, the path medians and IQRs and the heading error are those of the pooled trials (not averages of each
    run's)."""
    rows: list[tuple[tuple[int, str, str, int], tuple, dict]] = []
    where: dict[tuple[int, str, str, int], str] = {}
    for path in paths:
        try:
            # the kept records are gzipped (bench/results/goals-vision/*.jsonl.gz): read as they are kept
            opener = gzip.open if str(path).endswith(".gz") else open
            with opener(path, "rt", encoding="utf-8") as fh:
                lines = [(n, line) for n, line in enumerate(fh, 1) if line.strip()]
        except (OSError, EOFError) as e:
            raise ValueError(f"{path}: {getattr(e, 'strerror', None) or e}") from None
        if not lines:
            raise ValueError(f"{path}: no trial records in it (a run stopped before its first need and mode ended?)")
        for n, line in lines:
            try:
                rec = json.loads(line)
                rec = {**OPTIONAL, **rec}
                missing = [f for f in (*RECORD_KEYS, *TRIAL_FIELDS) if f not in rec]
                if missing:
                    raise KeyError(", ".join(missing))
                key = (int(rec["seed"]), str(rec["motivation"]), str(rec["mode"]), int(rec["start"]))
                shared = (*(rec[k] for k in RECORD_KEYS if k != "params"), record_model(rec))
                _check_trial(rec)
            except (ValueError, KeyError, TypeError) as e:
                raise ValueError(f"{path}:{n}: not a goal trial record ({type(e).__name__}: {e})") from None
            if rows and shared != rows[0][1]:
                what = ", ".join(f"{k} {a!r} vs {b!r}" for k, a, b in zip(
                    RECORD_KEYS, (*shared[:-1], record_params(rec)), (*rows[0][1][:-1], record_params(rows[0][2])),
                    strict=True)
                    if a != b) or f"model {shared[-1]} vs {rows[0][1][-1]}"
                raise ValueError(f"{path}:{n}: a trial of another experiment than {where[rows[0][0]]}'s ({what}): "
                                 "only runs of one world, landmarks, model parameters, exploration and timeout "
                                 "pool")
            if key in where:
                raise ValueError(f"{path}:{n}: seed {key[0]}, {key[1]} {key[2]}, start {key[3]} is already in "
                                 f"{where[key]}: the same run twice?")
            where[key] = f"{path}:{n}"
            rows.append((key, shared, rec))
    runs: dict = {}
    cells: dict[int, int] = {}
    for (s, kind, mode, _), _, rec in rows:  # (in the files' order: the runs' own order of needs and modes)
        runs.setdefault(kind, {}).setdefault(mode, []).append(rec)
        if cells.setdefault(s, int(rec["place_cells"])) != int(rec["place_cells"]):
            raise ValueError(f"seed {s}: explored to {cells[s]} place cells in one record and {rec['place_cells']} "
                             f"in {where[(s, kind, mode, rec['start'])]}: not one run (another version of the model?)")
    starts = {(k[0], k[1], k[2]) for k in where}
    per = [sum(1 for k in where if k[:3] == sk) for sk in starts]
    res: dict = {k: rows[0][2][k] for k in RECORD_KEYS}
    res["params"], res["model"] = record_params(rows[0][2]), rows[0][1][-1]  # (changed from today's defaults)
    res.update({"trials": max(per), "seeds": sorted(cells), "motivations": {}, "pooled_from": list(paths)})
    from .experiments import _soft_vs_strict, summarise_trials

    for kind, by_mode in runs.items():
        res["motivations"][kind] = {mode: summarise_trials(recs) for mode, recs in by_mode.items()}
    res["soft_vs_strict"] = _soft_vs_strict(res["motivations"])
    res["seconds"] = None
    res["place_cells"] = [cells[s] for s in res["seeds"]]
    res["code_versions"] = sorted({str(rec.get("code") or "unrecorded") for _, _, rec in rows})
    return res
