"""Every message robotd puts on the wire or in a recording, declared once.

The dataclasses below are the contract: the daemon builds them, :func:`to_json`
turns them into the JSON objects that go out on zenoh (``robot/<name>/state``,
``events``, ``map``, the ``cmd`` queryable) and into the MCAP channels, and
:func:`json_schema` derives each one's JSON Schema from the same type hints, so
the schema registered on an MCAP channel (what Foxglove shows as fields) cannot
drift from what is sent. ``robotd messages`` prints them; the README's message
section is generated from here (a test keeps it in step).

``schema_version`` is in every message. It changes when a field changes meaning
or disappears (adding an optional field does not change it); a monitor or a
replay of an older recording can tell which layout it has.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Literal, Union

SCHEMA_VERSION = 2  # 1: the untyped JSON of robotd 0.1 (no schema_version field)

LandmarkMode = Literal["vision", "abstract"]


@dataclass
class Pose:
    """Dead reckoning from the encoders along the compass heading (odometry frame, metres)."""

    x: float
    y: float
    theta: float  # radians, counter-clockwise from east


@dataclass
class PlaceView:
    id: int  # the winning place cell (-1: none)
    activity: float  # its Eq. 1 activity


@dataclass
class LoopHealth:
    period: float  # seconds
    lateness: float  # of this cycle's start, seconds
    max_lateness: float
    overruns: int
    stage_ms: dict[str, float]  # sense / model / act / publish
    rate_hz: float = 0.0  # cycles per second over the last RATE_WINDOW cycles (0 until there are any)
    rate_held: bool = True  # False while most recent cycles overran (see the rate_not_held event)


@dataclass
class BaseHealth:
    ok: bool
    reason: str
    firmware: str
    counters: dict[str, int]
    true_pose: list[float] | None = None  # simulator only: [x, y, theta], kept apart from odometry


@dataclass
class Diagnostic:
    """One component's health (the levels of ROS's diagnostic_msgs)."""

    level: Literal["OK", "WARN", "ERROR", "STALE"]
    message: str


@dataclass
class State:
    """``robot/<name>/state``: published every ``publish_every`` cycles; ``/state`` in a recording."""

    name: str
    cycle: int
    t: float  # the daemon's monotonic clock, seconds
    mode: str
    landmarks: LandmarkMode  # what produced the place cells: camera images or the simulator's abstract ids
    pose: Pose
    wheels: list[float]  # commanded m/s, [left, right]
    encoders: list[int] | None  # None: base lost
    ir: list[int] | None
    heading_deg: float | None  # None: compass lost
    place: PlaceView
    place_cells: int
    transitions: int
    links: int
    goal: str | None
    motivations: dict[str, float]
    target_deg: float | None  # the neural field's peak (section 8)
    base: BaseHealth
    faults: dict[str, str]  # what is lost, and why
    loop: LoopHealth
    # per component (base, compass, camera, loop, recording, storage): robotd/diagnostics.py says the rules
    diagnostics: dict[str, Diagnostic] | None = None
    schema_version: int = SCHEMA_VERSION


@dataclass
class Event:
    """``robot/<name>/events`` and ``/events``: a fault, a recovery, a mode change, a model event.

    ``detail`` holds the event's own fields; on the wire they sit beside ``t``, ``cycle`` and
    ``event`` in one flat object (the layout of version 1, kept for zenoh clients)."""

    t: float
    cycle: int
    event: str
    detail: dict[str, Any] = field(default_factory=dict)
    schema_version: int = SCHEMA_VERSION


@dataclass(frozen=True)
class Command:
    """A validated ``robot/<name>/cmd`` request (see :mod:`robotd.commands` for the rules)."""

    mode: str | None = None
    heading_deg: float | None = None
    goal: str | None = None
    save: bool = False
    learning: bool | None = None
    linear_mps: float | None = None  # mode velocity: forward speed
    angular_rps: float | None = None  # mode velocity: turn rate, counter-clockwise


@dataclass
class DecisionView:
    wheels: list[float]
    mode: str
    place: int


@dataclass
class CycleRecord:
    """``/cycle``: what the model was given and what it decided, each cycle. ``robotd replay`` rebuilds
    the kernel's input from exactly these fields (:meth:`robotd.cycle.Readings.from_record`)."""

    cycle: int
    heading_deg: float | None
    encoders: list[int] | None
    ir: list[int] | None
    landmarks: list[list[float]] | None  # abstract mode: [ids, azimuths deg]; None otherwise
    on_source: str | None
    faults: dict[str, str]
    frame: bool  # a camera frame went to the vision stage (it is on /camera/model)
    commands: list[Command]
    decision: DecisionView
    schema_version: int = SCHEMA_VERSION


@dataclass
class MapMessage:
    """The ``robot/<name>/map`` queryable's answer: the cognitive map (section 5)."""

    nodes: int
    place_cells: int
    transitions: list[list[int]]  # node -> [source place, target place]
    links: list[list[float]]  # [from node, to node, weight]
    goals: dict[str, list[int]]  # motivation -> goal nodes
    # where the places are (for pictures; the model plans without them): per place, [east, north] metres
    place_xy: list[list[float] | None] | None = None  # the robot's dead reckoning at its recruitment; null: unknown
    place_true_xy: list[list[float] | None] | None = None  # simulator only: the true position at its recruitment
    motor: list[list[float]] | None = None  # per node: the transition's averaged movement [east, north] m (section 6)
    robot_xy: list[float] | None = None  # the dead reckoning now (the frame of place_xy)
    place: int | None = None  # the place the robot is recognised in now (-1: none)
    schema_version: int = SCHEMA_VERSION


@dataclass
class ModelView:
    """``robot/<name>/model``: the model's inside, for live plots (at most ``bus.MODEL_HZ``)."""

    cycle: int
    place: int  # the winning place cell (-1: none)
    place_activity: list[float]  # P of every place cell at this cycle (Eq. 1; empty: no place seen)
    field: list[float]  # the neural field's activity u, one value per degree of azimuth from north (Eq. 2)
    field_peak_deg: float  # where u is highest: the direction the field chose (section 8)
    heading_deg: float | None  # the robot's azimuth now (the field's frame)
    schema_version: int = SCHEMA_VERSION


MESSAGES: dict[str, type] = {  # schema name -> dataclass (the names on MCAP channels)
    "robotd.State": State,
    "robotd.Event": Event,
    "robotd.Cycle": CycleRecord,
    "robotd.Command": Command,
    "robotd.Map": MapMessage,
    "robotd.Model": ModelView,
}


# -- JSON -------------------------------------------------------------------------------------------------


def to_json(msg: Any) -> Any:
    """A message (or any nesting of dataclasses, lists and dicts) as plain JSON values."""
    if isinstance(msg, Event):
        return {"t": msg.t, "cycle": msg.cycle, "event": msg.event, **to_json(msg.detail),
                "schema_version": msg.schema_version}
    if dataclasses.is_dataclass(msg) and not isinstance(msg, type):
        return {f.name: to_json(getattr(msg, f.name)) for f in dataclasses.fields(msg)}
    if isinstance(msg, dict):
        return {str(k): to_json(v) for k, v in msg.items()}
    if isinstance(msg, list | tuple):
        return [to_json(v) for v in msg]
    if hasattr(msg, "item") and hasattr(msg, "dtype"):  # a numpy scalar
        return msg.item()
    if hasattr(msg, "tolist"):  # a numpy array
        return msg.tolist()
    return msg


# -- JSON Schema from the type hints ---------------------------------------------------------------------

_SCALARS = {int: "integer", float: "number", str: "string", bool: "boolean", type(None): "null"}


def _schema_of(tp: Any) -> dict:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp in _SCALARS:
        return {"type": _SCALARS[tp]}
    if tp is Any:
        return {}
    if origin is Literal:
        return {"type": "string", "enum": list(args)}
    if origin in (Union, types.UnionType):
        parts = [_schema_of(a) for a in args]
        if all(set(p) == {"type"} for p in parts):
            return {"type": [p["type"] for p in parts]}
        return {"anyOf": parts}
    if origin in (list, tuple):
        item = args[0] if args else Any
        return {"type": "array", "items": _schema_of(item)}
    if origin is dict:
        return {"type": "object", "additionalProperties": _schema_of(args[1] if args else Any)}
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return _object_schema(tp)
    raise TypeError(f"no JSON Schema for type {tp!r}")


def _object_schema(cls: type) -> dict:
    hints = typing.get_type_hints(cls)
    props, required = {}, []
    for f in dataclasses.fields(cls):
        props[f.name] = _schema_of(hints[f.name])
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            required.append(f.name)
    return {"type": "object", "title": cls.__name__, "properties": props, "required": required,
            "additionalProperties": False}


def json_schema(cls: type, name: str | None = None) -> dict:
    """The JSON Schema (draft 2020-12, everything inlined: no ``$ref``) of a message dataclass."""
    s = _object_schema(cls)
    if cls is Event:  # the detail fields sit beside the fixed ones
        detail = s["properties"].pop("detail")
        s["additionalProperties"] = detail["additionalProperties"]
    s["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    s["title"] = name or next((n for n, c in MESSAGES.items() if c is cls), cls.__name__)
    s["description"] = " ".join((cls.__doc__ or "").split())
    return s


def markdown() -> str:
    """The README's message section: each message's fields and types."""
    out = [f"All messages carry `schema_version` (now {SCHEMA_VERSION}). `robotd messages --schema NAME` prints a "
           "message's JSON Schema.", ""]
    for name, cls in MESSAGES.items():
        s = json_schema(cls, name)
        out.append(f"- **`{name}`** — {s['description']}")
        for prop, sub in s["properties"].items():
            if prop == "schema_version":
                continue
            out.append(f"  - `{prop}`: {_describe(sub)}")
    return "\n".join(out)


def _describe(s: dict) -> str:
    if "anyOf" in s:
        return " or ".join(_describe(p) for p in s["anyOf"])
    t = s.get("type")
    if isinstance(t, list):
        return " or ".join(t)
    if "enum" in s:
        return " | ".join(f'"{v}"' for v in s["enum"])
    if t == "array":
        return f"array of {_describe(s['items'])}"
    if t == "object" and "properties" in s:
        return s.get("title", "object") + " {" + ", ".join(s["properties"]) + "}"
    if t == "object":
        return f"object of {_describe(s.get('additionalProperties') or {}) or 'any'}"
    return t or "any"
