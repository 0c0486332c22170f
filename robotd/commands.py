"""Commands the daemon accepts (over zenoh ``robot/<name>/cmd``), validated before anything changes.

A command is a JSON object, one of::

    {"mode": "explore"} | {"mode": "stop"} | {"mode": "joystick", "heading_deg": 90}
    {"mode": "goal", "goal": "drink"} | {"save": true} | {"learning": false}

:func:`parse` returns a :class:`Command` or raises :class:`CommandError` whose
``field`` names what was wrong; the loop applies only parsed commands.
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
KEYS = {"mode", "heading_deg", "goal", "save", "learning"}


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
        try:
            d = json.loads(payload)
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise CommandError("payload", f"not JSON ({e})") from None
    if not isinstance(d, dict):
        raise CommandError("payload", "must be a JSON object")
    if not d:
        raise CommandError("payload", f"empty command; keys: {sorted(KEYS)}")
    unknown = set(d) - KEYS
    if unknown:
        raise CommandError(sorted(unknown)[0], f"unknown key; known: {sorted(KEYS)}")
    mode = d.get("mode")
    if mode is not None and mode not in MODES:
        raise CommandError("mode", f"{mode!r} is not one of {MODES}")
    heading = d.get("heading_deg")
    if heading is not None:
        if isinstance(heading, bool) or not isinstance(heading, int | float) or not math.isfinite(heading):
            raise CommandError("heading_deg", f"{heading!r} is not a finite number")
        if mode != "joystick":
            raise CommandError("heading_deg", "only with mode joystick")
    if mode == "joystick" and heading is None:
        raise CommandError("heading_deg", "joystick mode needs a heading_deg")
    goal = d.get("goal")
    if goal is not None:
        if goal not in GOALS:
            raise CommandError("goal", f"{goal!r} is not one of {GOALS}")
        if mode != "goal":
            raise CommandError("goal", "only with mode goal")
    save = d.get("save", False)
    if not isinstance(save, bool):
        raise CommandError("save", f"{save!r} is not true/false")
    learning = d.get("learning")
    if learning is not None and not isinstance(learning, bool):
        raise CommandError("learning", f"{learning!r} is not true/false")
    return Command(mode, None if heading is None else float(heading) % 360.0, goal, save, learning)
