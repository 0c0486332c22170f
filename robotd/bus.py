"""The daemon on Eclipse Zenoh (1.x): keys under ``robot/<name>/``.

- ``state``: JSON (``application/json``), every cycle or every ``publish_every`` cycles;
- ``events``: faults and recoveries, new places, goals reached;
- ``cmd``: a queryable; a get whose payload is a command (:mod:`robotd.commands`) is
  answered ok or with an error reply naming the bad field. Valid commands are queued
  for the loop, which applies them at the start of its next cycle: the zenoh thread
  never touches the model;
- ``map``: a queryable answering the cognitive map as JSON;
- ``state`` and ``events`` are also queryables (latched): a get answers the last state, and the last
  ``LATCHED_EVENTS`` events as a JSON list, so a monitor that subscribes late still sees what happened at
  start-up;
- ``camera``: the camera's frame as JPEG (``image/jpeg``), at most ``CAMERA_HZ``, and ``model``: the place
  cells' activities, the winner and the neural field (JSON, :class:`robotd.messages.ModelView`), at most
  ``MODEL_HZ``; both only while something subscribes (zenoh's matching status: no encoding for nobody);
- a liveliness token ``robot/<name>``.

Defaults: peer mode, listening on ``tcp/127.0.0.1:7447``, multicast scouting off.
Remote access is opt-in: endpoints and ``[zenoh.extra]`` (user/password, TLS,
``access_control``) from the configuration are passed to zenoh as they are.
"""

from __future__ import annotations

import collections
import json
import logging
import os
import queue
import re
from collections.abc import Callable

import zenoh

from .commands import Command, CommandError, parse
from .config import ConfigError, ZenohConfig
from .errors import UsageError
from .logs import Throttle

log = logging.getLogger("robotd.bus")
LATCHED_EVENTS = 50
CAMERA_HZ = 2.0  # a live view's frames: the camera runs at the loop's rate, a viewer needs a glance
MODEL_HZ = 5.0  # place-cell activities (one float a cell) and the field's 360 values: a plot's refresh rate

JSON = zenoh.Encoding.APPLICATION_JSON


def zenoh_config(zc: ZenohConfig) -> zenoh.Config:
    if zc.config_file and not os.path.isfile(zc.config_file):
        raise ConfigError(f"--zenoh-config / [zenoh] config_file: {zc.config_file}: no such file")
    try:
        cfg = zenoh.Config.from_file(zc.config_file) if zc.config_file else zenoh.Config()
    except zenoh.ZError as e:
        raise ConfigError(f"--zenoh-config / [zenoh] config_file: {zc.config_file}: {_zenoh_reason(e)}") from None
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps(list(zc.listen)))
    if zc.connect:
        cfg.insert_json5("connect/endpoints", json.dumps(list(zc.connect)))
    for key, value in zc.extra.items():
        try:
            cfg.insert_json5(key, json.dumps(value))
        except zenoh.ZError as e:
            raise ConfigError(f"[zenoh.extra] {key} = {value!r}: zenoh refused it ({e})") from None
    return cfg


def _zenoh_reason(e: Exception) -> str:
    """zenoh's message without the Rust source locations it appends (" at /root/.cargo/...")."""
    return re.sub(r" at /\S+\.rs:\d+\.?", "", str(e)).strip()


def open_session(zc: ZenohConfig) -> zenoh.Session:
    """A zenoh session for the daemon; the likeliest mistakes (the port taken by another robotd, an endpoint
    zenoh cannot listen on) are one line naming the option and a way out."""
    cfg = zenoh_config(zc)
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as e:
        reason = _zenoh_reason(e)
        if "Address already in use" in reason:
            m = re.search(r"(\w+)/([^:\s]+):(\d+)", reason)
            hint = (f"use --zenoh-listen {m.group(1)}/{m.group(2)}:{int(m.group(3)) + 1}" if m else
                    "use another --zenoh-listen port")
            where = m.group(0) if m else ", ".join(zc.listen)
            raise UsageError(f"--zenoh-listen: {where} is in use (another robotd?); {hint}") from None
        raise UsageError(f"--zenoh-listen {' '.join(zc.listen)}: zenoh cannot open it ({reason}); an endpoint "
                         "looks like tcp/127.0.0.1:7447") from None


def client_config(connect: list[str] | tuple[str, ...]) -> zenoh.Config:
    """A peer that only connects (for ``robotd watch`` / ``send``)."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", "[]")
    cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return cfg


class Bus:
    def __init__(self, name: str, zc: ZenohConfig, map_provider: Callable[[], dict] | None = None) -> None:
        self.name = name
        self.prefix = f"robot/{name}"
        self.session = open_session(zc)
        self.commands: queue.Queue[tuple[Command, dict]] = queue.Queue()
        self.map_provider = map_provider
        self._state = self.session.declare_publisher(f"{self.prefix}/state", encoding=JSON)
        self._events = self.session.declare_publisher(f"{self.prefix}/events", encoding=JSON)
        self._cmd = self.session.declare_queryable(f"{self.prefix}/cmd", self._on_cmd)
        self._map = self.session.declare_queryable(f"{self.prefix}/map", self._on_map)
        self._last_state: str | None = None
        self._last_events: collections.deque[str] = collections.deque(maxlen=LATCHED_EVENTS)
        self._state_q = self.session.declare_queryable(f"{self.prefix}/state", self._on_latched_state)
        self._events_q = self.session.declare_queryable(f"{self.prefix}/events", self._on_latched_events)
        self._camera = self.session.declare_publisher(f"{self.prefix}/camera", encoding=zenoh.Encoding.IMAGE_JPEG)
        self._model = self.session.declare_publisher(f"{self.prefix}/model", encoding=JSON)
        self._sent_at = {"camera": -1e9, "model": -1e9}
        self._token = self.session.liveliness().declare_token(self.prefix)
        self.rejected = 0
        self.accepted = 0
        self._bad = Throttle(log)  # a bad command is logged once per field a minute, not once per payload

    def _on_cmd(self, query) -> None:
        with query:
            raw = query.payload.to_bytes() if query.payload is not None else b""
            try:
                cmd = parse(raw)
            except CommandError as e:
                self.rejected += 1
                self._bad.warning(e.field, "command rejected: %s", e)
                query.reply_err(json.dumps(e.as_reply()), encoding=JSON)
                return
            except Exception as e:  # a payload parse() did not foresee: still an answer, never a traceback
                self.rejected += 1
                self._bad.warning("internal", "command rejected (%s): %.200s", type(e).__name__, e)
                query.reply_err(json.dumps({"ok": False, "field": "payload",
                                            "error": f"payload: could not be read ({type(e).__name__})"}),
                                encoding=JSON)
                return
            self.accepted += 1
            reply = {"ok": True, "accepted": {k: v for k, v in cmd.__dict__.items() if v not in (None, False)}}
            self.commands.put((cmd, reply))
            # answered under its own key, not the query's: a fleet's query names robot/*/cmd
            query.reply(f"{self.prefix}/cmd", json.dumps(reply), encoding=JSON)

    def _on_map(self, query) -> None:
        with query:
            try:
                body = self.map_provider() if self.map_provider else {}
            except Exception as e:  # the daemon must survive a bad map query
                query.reply_err(json.dumps({"ok": False, "error": str(e)}), encoding=JSON)
                return
            query.reply(f"{self.prefix}/map", json.dumps(body), encoding=JSON)

    def _on_latched_state(self, query) -> None:
        with query:
            if self._last_state is not None:
                query.reply(f"{self.prefix}/state", self._last_state, encoding=JSON)

    def _on_latched_events(self, query) -> None:
        with query:
            query.reply(f"{self.prefix}/events", "[" + ",".join(list(self._last_events)) + "]", encoding=JSON)

    def publish_state(self, state: dict) -> None:
        self._last_state = json.dumps(state)
        self._state.put(self._last_state)

    def publish_event(self, event: dict) -> None:
        text = json.dumps(event)
        self._last_events.append(text)
        self._events.put(text)

    def _due(self, kind: str, publisher, hz: float, now: float) -> bool:
        if now - self._sent_at[kind] < 1.0 / hz or not publisher.matching_status.matching:
            return False
        self._sent_at[kind] = now
        return True

    def offer_camera(self, image, now: float) -> bool:
        """Publish ``image`` (grey or BGR uint8) as JPEG if a subscriber listens and ``CAMERA_HZ`` allows."""
        if image is None or not self._due("camera", self._camera, CAMERA_HZ, now):
            return False
        import cv2

        ok, jpg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 80])
        if ok:
            self._camera.put(jpg.tobytes())
        return bool(ok)

    def offer_model(self, view: Callable[[], dict], now: float) -> bool:
        """Publish ``view()`` on ``model`` if a subscriber listens and ``MODEL_HZ`` allows (built only then)."""
        if not self._due("model", self._model, MODEL_HZ, now):
            return False
        self._model.put(json.dumps(view()))
        return True

    def close(self) -> None:
        try:
            self._token.undeclare()
        except Exception:
            pass
        self.session.close()
