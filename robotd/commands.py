"""Commands the daemon accepts (over zenoh ``robot/<name>/cmd``), validated before anything changes.

A command is a JSON object, one of::

    {"mode": "explore"} | {"mode": "stop"} | {"mode": "joystick", "heading_deg": 90}
    {"mode": "goal", "goal": "drink"} | {"save": true} | {"learning": false}
    {"mode": "velocity", "linear_mps": 0.1, "angular_rps": 0.5}   (ROS 2 cmd_vel arrives as this)

``{"learning": false}`` freezes what the model knows: no new place cell, transition, landmark neuron or goal is
learned, prototypes and the compass curve stay as they are. What the robot does with the map goes on as it moves:
a transition it completes still refreshes the link from the one before (section 5's reinforcement and decay, which
plan its way) and averages its learned movement, as in the goal trials of ``robotd experiment goals``.

:func:`parse` returns a :class:`Command` or raises :class:`CommandError` whose
``field`` names what was wrong; the loop applies only parsed commands.

Anyone who can reach the port can send anything, so every payload gets an answer and none costs
much: a payload is at most ``MAX_PAYLOAD`` bytes (a command is a few dozen), nesting, numbers too big
for a float and integers too long for Python are errors naming the field, and an error quotes at most
``SHOW`` characters of what it was sent.
"""

from __future__ import annotations

import json
import math

from .errors import UsageError
from .messages import Command
from .model.agent import MODES as _MODES
from .model.params import ModelParams

__all__ = ["GOALS", "KEYS", "MODES", "Command", "CommandError", "parse"]

MODES = _MODES  # the agent's registry (robotd.model.agent)
GOALS = ModelParams().motivation.kinds  # section 5's motivations
KEYS = {"mode", "heading_deg", "goal", "save", "learning", "linear_mps", "angular_rps"}
MAX_VELOCITY = {"linear_mps": 5.0, "angular_rps": 20.0}  # beyond any small robot: a typo, not a command
MAX_PAYLOAD = 4096  # bytes
SHOW = 40  # characters of a bad value quoted in an error


def _show(value) -> str:
    """``repr(value)``, cut to ``SHOW`` characters (the reply never echoes a long payload back)."""
    n = len(value) if isinstance(value, str | bytes) else None
    text = repr(value[: 2 * SHOW] if n is not None else value)
    if len(text) <= SHOW and (n is None or n <= 2 * SHOW):
        return text
    return f"{text[:SHOW]}... ({n if n is not None else len(text)} characters)"


class CommandError(UsageError):
    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")

    def as_reply(self) -> dict:
        return {"ok": False, "field": self.field, "error": str(self)}


def parse(payload: bytes | str | dict) -> Command:
    if isinstance(payload, dict):
        d = payload
    else:
        if len(payload) > MAX_PAYLOAD:
            raise CommandError("payload", f"{len(payload)} bytes; a command is at most {MAX_PAYLOAD}")
        try:
            d = json.loads(payload)
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise CommandError("payload", f"not JSON ({_show(str(e))})") from None
        except RecursionError:
            raise CommandError("payload", "nested too deeply (a command is one flat JSON object)") from None
        except ValueError as e:  # e.g. an integer longer than Python converts (4,300 digits)
            raise CommandError("payload", f"unreadable number ({_show(str(e))})") from None
    if not isinstance(d, dict):
        raise CommandError("payload", "must be a JSON object")
    if not d:
        raise CommandError("payload", f"empty command; keys: {sorted(KEYS)}")
    unknown = set(d) - KEYS
    if unknown:
        key = str(sorted(map(str, unknown))[0])
        raise CommandError(key if len(key) <= SHOW else key[:SHOW] + "...", f"unknown key; known: {sorted(KEYS)}")
    mode = d.get("mode")
    if mode is not None and (not isinstance(mode, str) or mode not in MODES):
        raise CommandError("mode", f"{_show(mode)} is not one of {MODES}")
    heading = d.get("heading_deg")
    if heading is not None:
        if isinstance(heading, bool) or not isinstance(heading, int | float):
            raise CommandError("heading_deg", f"{_show(heading)} is not a number")
        try:
            heading = float(heading)  # an integer of 309+ digits does not fit
        except OverflowError:
            raise CommandError("heading_deg", f"{_show(heading)} is too large for a heading") from None
        if not math.isfinite(heading):
            raise CommandError("heading_deg", f"{_show(heading)} is not a finite number")
        if mode != "joystick":
            raise CommandError("heading_deg", "only with mode joystick")
    if mode == "joystick" and heading is None:
        raise CommandError("heading_deg", "joystick mode needs a heading_deg")
    goal = d.get("goal")
    if goal is not None:
        if not isinstance(goal, str) or goal not in GOALS:
            raise CommandError("goal", f"{_show(goal)} is not one of {GOALS}")
        if mode != "goal":
            raise CommandError("goal", "only with mode goal")
    velocity = []
    for key in ("linear_mps", "angular_rps"):
        x = d.get(key)
        if x is not None:
            x = _number(key, x)
            if abs(x) > MAX_VELOCITY[key]:
                raise CommandError(key, f"{_show(x)} is beyond +-{MAX_VELOCITY[key]:g}")
            if mode != "velocity":
                raise CommandError(key, "only with mode velocity")
        velocity.append(x)
    if mode == "velocity" and velocity == [None, None]:
        raise CommandError("linear_mps", "velocity mode needs linear_mps and/or angular_rps")
    save = d.get("save", False)
    if not isinstance(save, bool):
        raise CommandError("save", f"{_show(save)} is not true/false")
    learning = d.get("learning")
    if learning is not None and not isinstance(learning, bool):
        raise CommandError("learning", f"{_show(learning)} is not true/false")
    lin, ang = velocity
    if mode == "velocity":
        lin, ang = lin or 0.0, ang or 0.0
    return Command(mode, None if heading is None else float(heading) % 360.0, goal, save, learning, lin, ang)


def _number(key: str, x) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float):
        raise CommandError(key, f"{_show(x)} is not a number")
    try:
        x = float(x)
    except OverflowError:
        raise CommandError(key, f"{_show(x)} is too large") from None
    if not math.isfinite(x):
        raise CommandError(key, f"{_show(x)} is not a finite number")
    return x
