"""Saving and loading what the model has learned: one versioned file, written atomically.

The file is a NumPy ``.npz`` archive: arrays of every stage (landmark
prototypes, place cells, transitions, map links, motor transitions, motivation
links) plus ``header``, a JSON document with the format name, its version, the
parameters and counts. Writing goes to a temporary file in the same directory,
is fsync'ed, then renamed over the target (and the directory fsync'ed), so a
crash leaves either the old file or the new one, never a mix. Loading checks
everything before touching the agent: a file of a newer version, a corrupt
archive or a missing array raises :class:`ModelFileError` and the agent is left
as it was.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile

import numpy as np

from ..errors import RobotdError

FORMAT = "robotd-model"
VERSION = 2  # 2: the place cells as their learned (cell, landmark, azimuth) pairs; 1 (still read): dense matrices


class ModelFileError(RobotdError, ValueError):
    """A model file that cannot be loaded; the message says why."""


def _arrays(agent) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for prefix, stage in (("places", agent.places), ("transitions", agent.transitions), ("map", agent.map),
                          ("motor", agent.motor), ("motivation", agent.motivation), ("abstract", agent.abstract),
                          ("compass", agent.compass)):
        for k, v in stage.state().items():
            out[f"{prefix}/{k}"] = np.asarray(v)
    if getattr(agent, "vision", None) is not None:
        for k, v in agent.vision.state().items():
            out[f"vision/{k}"] = np.asarray(v)
    for k, v in agent.poses.state(int(agent.places.count[0])).items():
        out[f"poses/{k}"] = v
    for k, v in agent.gate.state(int(agent.places.count[0])).items():
        out[f"gate/{k}"] = v
    return out


def snapshot(agent, extra: dict | None = None) -> tuple[dict, dict[str, np.ndarray]]:
    """The header and arrays :func:`write` writes, copied out of ``agent``: the agent may go on learning while
    they are written (the daemon writes them between two cycles, ``robotd.loop``)."""
    arrays = {k: np.array(v, copy=True) for k, v in _arrays(agent).items()}
    header = {
        "format": FORMAT, "version": VERSION, "params": agent.params.as_dict(),
        "summary": agent.summary(), "arrays": sorted(arrays), "extra": extra or {},
    }
    return header, arrays


def save(agent, path: str | os.PathLike, extra: dict | None = None) -> None:
    write(path, *snapshot(agent, extra))


def write(path: str | os.PathLike, header: dict, arrays: dict[str, np.ndarray]) -> None:
    """A :func:`snapshot` to ``path``, atomically (a temporary file, fsync'ed, renamed over it)."""
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".model-", suffix=".npz.tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8), **arrays)  # type: ignore[arg-type]
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    dfd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


def read(path: str | os.PathLike) -> tuple[dict, dict[str, np.ndarray]]:
    """Header and arrays of a model file, fully checked; raises ModelFileError."""
    path = os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            files = set(z.files)
            if "header" not in files:
                raise ModelFileError(f"{path}: not a robotd model file (no header)")
            header = json.loads(bytes(z["header"]).decode())
            if header.get("format") != FORMAT:
                raise ModelFileError(f"{path}: format {header.get('format')!r} is not {FORMAT!r}")
            version = header.get("version")
            if not isinstance(version, int) or version > VERSION:
                raise ModelFileError(f"{path}: version {version!r} is newer than this robotd reads ({VERSION})")
            missing = set(header.get("arrays", [])) - files
            if missing:
                raise ModelFileError(f"{path}: arrays missing: {sorted(missing)}")
            arrays = {k: z[k] for k in header["arrays"]}
    except ModelFileError:
        raise
    except FileNotFoundError:
        raise ModelFileError(f"{path}: no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError, UnicodeDecodeError) as e:
        raise ModelFileError(f"{path}: corrupt model file ({type(e).__name__}: {e})") from None
    return header, arrays


def load_into(agent, path: str | os.PathLike) -> dict:
    """Replace ``agent``'s learned state with the file's. Nothing changes if the file is bad."""
    header, arrays = read(path)
    groups: dict[str, dict[str, np.ndarray]] = {}
    for k, v in arrays.items():
        prefix, _, name = k.partition("/")
        groups.setdefault(prefix, {})[name] = v
    # Build every stage on fresh objects first; swap them in only when all loaded.
    vision = None
    if getattr(agent, "vision", None) is not None:
        vision = type(agent.vision)(agent.vision.p, agent.vision.mirror)
    fresh = type(agent)(agent.body, agent.params, agent.rng, vision=vision)
    try:
        fresh.places.load_state(groups["places"])
        fresh.transitions.load_state(groups["transitions"])
        fresh.map.load_state(groups["map"])
        fresh.motor.load_state(groups["motor"])
        fresh.motivation.load_state(groups["motivation"])
        fresh.motivation.check(int(fresh.places.count[0]), int(fresh.transitions.count[0]))
        fresh.abstract.load_state(groups["abstract"])
        if "compass" in groups:  # (a model saved before the compass's curve was learned has none: unknown)
            fresh.compass.load_state(groups["compass"])
        if "vision" in groups and getattr(fresh, "vision", None) is not None:
            fresh.vision.load_state(groups["vision"])
        fresh.poses.load_state(groups.get("poses", {}), int(fresh.places.count[0]))  # older files: unknown
        fresh.gate.load_state(groups.get("gate", {}), int(fresh.places.count[0]))  # older files: none known
    except (KeyError, ValueError, IndexError) as e:
        raise ModelFileError(f"{os.fspath(path)}: inconsistent model file ({type(e).__name__}: {e})") from None
    for attr in ("places", "transitions", "map", "motor", "motivation", "abstract", "poses", "compass", "gate"):
        setattr(agent, attr, getattr(fresh, attr))
    if getattr(fresh, "vision", None) is not None:
        agent.vision = fresh.vision
    agent.place = -1
    agent.map.forget_position()
    return header
