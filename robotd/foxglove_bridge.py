"""robotd in Foxglove (or Lichtblick): zenoh in, the Foxglove WebSocket protocol out (``robotd foxglove``).

A process of its own, not a part of the daemon: the SDK is a 54 MB Rust runtime with its threads, and
building a scene of a thousand places takes milliseconds; none of that belongs in the 20 Hz loop. One
bridge can run off the robot, on the laptop that runs Foxglove. It subscribes to the robot's keys (``bus.py``)
and serves, on ``127.0.0.1:8765`` by default (``foxglove.sdk.v1``):

- ``/map/scene`` (``foxglove.SceneUpdate``): the cognitive map where its places were recruited (dead
  reckoning, frame ``map``): a sphere per place, grey, in its goal's colour where a goal transition leads,
  red where the robot is; a line per transition, its alpha the strength of the links into it (section 5).
  Asked of ``robot/<name>/map`` at most once a ``map_period_s``, only while a client subscribes, and sent
  when it changed (or to a new subscriber);
- ``/robot/pose`` (``foxglove.PoseInFrame``) and ``/tf`` (``foxglove.FrameTransforms``, map -> base_link),
  stamped with the wall clock (epoch ns) when the state arrived; ``/ir`` (the readings, for a Plot);
- ``/state`` and ``/events`` (robotd's JSON, with their JSON Schemas), events also on ``/log``
  (``foxglove.Log``, the daemon's own levels);
- ``/camera`` (``foxglove.CompressedImage``, JPEG), ``/place_cells`` (every cell's P and the winner) and
  ``/field`` (the neural field's 360 values: the paper's Fig. 8, live): from ``robot/<name>/camera`` and
  ``robot/<name>/model``, which the daemon only publishes while someone listens; the bridge listens only
  while a Foxglove client subscribes to one of these channels;
- services ``/robot/cmd`` (a command, as ``robotd send``: the daemon's own validation answers) and
  ``/robot/map``.

Which robot: ``name``; without one, the first robot whose state arrives (a fleet needs one bridge a robot,
or ``--name``).
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections.abc import Callable

import numpy as np
import zenoh

from . import messages as M
from .errors import UsageError
from .logs import event_level
from .mapview import GOAL_COLOURS, parse_map, place_positions, transition_strength

log = logging.getLogger("robotd.foxglove")

DEFAULT_PORT = 8765
LIVE = {"/camera": "camera", "/place_cells": "model", "/field": "model"}  # channel -> the robot key it needs


def _sdk():
    try:
        import foxglove
    except ImportError:
        raise UsageError("robotd foxglove needs the Foxglove SDK: pip install 'robotd[foxglove]'") from None
    return foxglove


def _ir_schema() -> dict:
    return {"type": "object", "title": "robotd.IR",
            "properties": {"cycle": {"type": "integer"}, "values": {"type": "array", "items": {"type": "number"}}}}


def _place_cells_schema() -> dict:
    return {"type": "object", "title": "robotd.PlaceCells",
            "properties": {"cycle": {"type": "integer"}, "winner": {"type": "integer"},
                           "activity": {"type": "array", "items": {"type": "number"}}}}


def _field_schema() -> dict:
    return {"type": "object", "title": "robotd.Field",
            "properties": {"cycle": {"type": "integer"}, "peak_deg": {"type": "number"},
                           "heading_deg": {"type": ["number", "null"]},
                           "u": {"type": "array", "items": {"type": "number"}}}}


def _bgr_to_colour(fg, bgr: tuple[int, int, int], a: float = 1.0):
    return fg.messages.Color(r=bgr[2] / 255, g=bgr[1] / 255, b=bgr[0] / 255, a=a)


def scene_update(fg, m: dict, stamp_ns: int):
    """The ``foxglove.SceneUpdate`` of a map message (JSON, ``mapview.parse_map``)."""
    msgs = fg.messages
    xy = place_positions(m)
    known = np.isfinite(xy).all(axis=1)
    goal_of: dict[int, str] = {}
    for kind, nodes in m["goals"].items():
        for t in nodes:
            goal_of[int(m["transitions"][t][1])] = kind
    here = m.get("place")
    ident = msgs.Quaternion(x=0, y=0, z=0, w=1)
    spheres = []
    for i in np.nonzero(known)[0].tolist():
        if i == here:
            colour, size = msgs.Color(r=0.86, g=0.12, b=0.12, a=1.0), 0.12
        elif i in goal_of:
            colour, size = _bgr_to_colour(fg, GOAL_COLOURS.get(goal_of[i], (0, 0, 0))), 0.1
        else:
            colour, size = msgs.Color(r=0.35, g=0.35, b=0.35, a=1.0), 0.06
        spheres.append(msgs.SpherePrimitive(
            pose=msgs.Pose(position=msgs.Vector3(x=float(xy[i, 0]), y=float(xy[i, 1]), z=0.0), orientation=ident),
            size=msgs.Vector3(x=size, y=size, z=size), color=colour))
    strength = transition_strength(m)
    points, colours = [], []
    for t, (s, g) in enumerate(m["transitions"]):
        if s < len(known) and g < len(known) and known[s] and known[g]:
            c = msgs.Color(r=0.1, g=0.1, b=0.1, a=0.15 + 0.85 * float(strength[t]))
            points += [msgs.Point3(x=float(xy[s, 0]), y=float(xy[s, 1]), z=0.0),
                       msgs.Point3(x=float(xy[g, 0]), y=float(xy[g, 1]), z=0.0)]
            colours += [c, c]
    lines = [msgs.LinePrimitive(type=msgs.LinePrimitiveLineType.LineList, thickness=0.01, points=points,
                                colors=colours, pose=msgs.Pose(position=msgs.Vector3(x=0, y=0, z=0),
                                                               orientation=ident))] if points else []
    ts = msgs.Timestamp(sec=stamp_ns // 10**9, nsec=stamp_ns % 10**9)
    return msgs.SceneUpdate(entities=[msgs.SceneEntity(timestamp=ts, frame_id="map", id="cognitive_map",
                                                       spheres=spheres, lines=lines)])


def _now(fg):
    """(epoch ns, its foxglove Timestamp): Foxglove's clocks are wall clocks."""
    ns = time.time_ns()
    return ns, fg.messages.Timestamp(sec=ns // 10**9, nsec=ns % 10**9)


def _quaternion(fg, yaw: float):
    return fg.messages.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


class FoxgloveBridge:
    def __init__(self, session: zenoh.Session, *, name: str | None = None, host: str = "127.0.0.1",
                 port: int = DEFAULT_PORT, tls_cert: bytes | None = None, tls_key: bytes | None = None,
                 map_period_s: float = 1.0, query_timeout_s: float = 2.0) -> None:
        fg = self.fg = _sdk()
        from foxglove.channels import (
            CompressedImageChannel,
            FrameTransformsChannel,
            LogChannel,
            PoseInFrameChannel,
            SceneUpdateChannel,
        )
        from foxglove.websocket import Capability, MessageSchema, Service, ServiceSchema

        self.session, self.name = session, name
        self.map_period_s, self.query_timeout_s = map_period_s, query_timeout_s
        self.ctx = ctx = fg.Context()  # its own: a process-wide default context would also feed any open MCAP
        self.scene = SceneUpdateChannel("/map/scene", context=ctx)
        self.pose = PoseInFrameChannel("/robot/pose", context=ctx)
        self.tf = FrameTransformsChannel("/tf", context=ctx)
        self.camera = CompressedImageChannel("/camera", context=ctx)
        self.log_channel = LogChannel("/log", context=ctx)
        self.ir = fg.Channel("/ir", schema=_ir_schema(), context=ctx)
        self.state = fg.Channel("/state", schema=M.json_schema(M.State), context=ctx)
        self.events = fg.Channel("/events", schema=M.json_schema(M.Event), context=ctx)
        self.place_cells = fg.Channel("/place_cells", schema=_place_cells_schema(), context=ctx)
        self.field = fg.Channel("/field", schema=_field_schema(), context=ctx)
        self.counts = {"state": 0, "events": 0, "camera": 0, "model": 0, "scenes": 0, "service_calls": 0}
        self._lock = threading.Lock()
        self._subscribed: dict[str, int] = {}  # Foxglove channel topic -> clients subscribed
        self._live: dict[str, zenoh.Subscriber] = {}  # robot key kind -> its zenoh subscriber while needed
        self._scene_sig: object = None
        self._stop = threading.Event()

        def json_schema(title: str) -> MessageSchema:
            return MessageSchema(encoding="json", schema=fg.Schema(
                name=title, encoding="jsonschema", data=json.dumps({"type": "object"}).encode()))

        services = [
            Service("/robot/cmd", schema=ServiceSchema("robotd.Command", request=MessageSchema(
                encoding="json", schema=fg.Schema(name="robotd.Command", encoding="jsonschema",
                                                  data=json.dumps(M.json_schema(M.Command)).encode())),
                response=json_schema("robotd.CommandReply")), handler=self._call("cmd")),
            Service("/robot/map", schema=ServiceSchema("robotd.Map", request=json_schema("robotd.MapRequest"),
                                                       response=json_schema("robotd.Map")), handler=self._call("map")),
        ]
        self.server = fg.start_server(name="robotd", host=host, port=port, context=ctx,
                                      capabilities=[Capability.Services], supported_encodings=["json"],
                                      services=services, server_listener=self, tls_cert=tls_cert, tls_key=tls_key)
        self._subs = [session.declare_subscriber("robot/*/state", self._on_state),
                      session.declare_subscriber("robot/*/events", self._on_event)]
        self._mapper = threading.Thread(target=self._map_loop, name="foxglove-map", daemon=True)
        self._mapper.start()

    @property
    def port(self) -> int:
        return self.server.port

    # -- which robot ------------------------------------------------------------------------------
    def _mine(self, sample) -> bool:
        robot = str(sample.key_expr).split("/")[1]
        with self._lock:
            if self.name is None:
                self.name = robot
                log.info("bridging robot %s", robot)
        return robot == self.name

    # -- zenoh -> Foxglove ------------------------------------------------------------------------
    def _on_state(self, sample) -> None:
        if not self._mine(sample):
            return
        raw = sample.payload.to_bytes()
        self.counts["state"] += 1
        self.state.log(raw)
        if not (self.pose.has_sinks() or self.tf.has_sinks() or self.ir.has_sinks()):
            return
        st = json.loads(raw)
        msgs = self.fg.messages
        now, ts = _now(self.fg)
        p = st["pose"]
        position, rotation = msgs.Vector3(x=p["x"], y=p["y"], z=0.0), _quaternion(self.fg, p["theta"])
        self.pose.log(msgs.PoseInFrame(timestamp=ts, frame_id="map",
                                       pose=msgs.Pose(position=position, orientation=rotation)), log_time=now)
        self.tf.log(msgs.FrameTransforms(transforms=[msgs.FrameTransform(
            timestamp=ts, parent_frame_id="map", child_frame_id="base_link", translation=position,
            rotation=rotation)]), log_time=now)
        if st.get("ir") is not None:
            self.ir.log({"cycle": st["cycle"], "values": st["ir"]}, log_time=now)

    def _on_event(self, sample) -> None:
        if not self._mine(sample):
            return
        raw = sample.payload.to_bytes()
        self.counts["events"] += 1
        self.events.log(raw)
        ev = json.loads(raw)
        level = event_level(ev["event"])
        lv = self.fg.messages.LogLevel
        fl = lv.Error if level >= logging.ERROR else lv.Warning if level >= logging.WARNING else \
            lv.Info if level >= logging.INFO else lv.Debug
        now, ts = _now(self.fg)
        detail = " ".join(f"{k}={v}" for k, v in ev.items() if k not in ("t", "cycle", "event", "schema_version"))
        self.log_channel.log(self.fg.messages.Log(
            timestamp=ts, level=fl,
            message=f"{ev['event']} {detail}".strip(), name=f"robotd/{self.name}"), log_time=now)

    def _on_camera(self, sample) -> None:
        if not self._mine(sample):
            return
        self.counts["camera"] += 1
        now, ts = _now(self.fg)
        self.camera.log(self.fg.messages.CompressedImage(
            timestamp=ts, frame_id="camera",
            format="jpeg", data=sample.payload.to_bytes()), log_time=now)

    def _on_model(self, sample) -> None:
        if not self._mine(sample):
            return
        self.counts["model"] += 1
        v = json.loads(sample.payload.to_bytes())
        self.place_cells.log({"cycle": v["cycle"], "winner": v["place"], "activity": v["place_activity"]})
        self.field.log({"cycle": v["cycle"], "peak_deg": v["field_peak_deg"], "heading_deg": v["heading_deg"],
                        "u": v["field"]})

    # -- the map, while someone looks at it -------------------------------------------------------------
    def _query(self, kind: str, payload: bytes | None = None) -> tuple[bool, bytes]:
        if self.name is None:
            raise RuntimeError("no robot seen yet (no state on robot/*/state)")
        key = f"robot/{self.name}/{kind}"
        for r in self.session.get(key, payload=payload, timeout=self.query_timeout_s):
            if r.ok is not None:
                return True, r.ok.payload.to_bytes()
            if r.err is not None:
                return False, r.err.payload.to_bytes()
        raise RuntimeError(f"no answer from {key}")

    def _map_loop(self) -> None:
        while not self._stop.wait(self.map_period_s):
            if self.name is None or not self.scene.has_sinks():
                continue
            try:
                self.send_scene()
            except Exception as e:  # a robot gone, a map that does not parse: said, and tried again later
                log.warning("map: %s", e)

    def send_scene(self, force: bool = False) -> bool:
        ok, body = self._query("map")
        if not ok:
            raise RuntimeError(f"robot/{self.name}/map answered an error: {body[:200]!r}")
        m = parse_map(body.decode())
        sig = (m["place_cells"], len(m["transitions"]), m.get("place"), tuple(map(tuple, m["links"])),
               json.dumps(m["goals"], sort_keys=True))
        if sig == self._scene_sig and not force:
            return False
        self._scene_sig = sig
        now = time.time_ns()
        self.scene.log(scene_update(self.fg, m, now), log_time=now)
        self.counts["scenes"] += 1
        return True

    # -- services ------------------------------------------------------------------------------
    def _call(self, kind: str) -> Callable:
        def handler(request) -> bytes:
            self.counts["service_calls"] += 1
            _, body = self._query(kind, bytes(request.payload) if kind == "cmd" else None)
            return body  # the daemon's answer, ok or its error naming the bad field
        return handler

    # -- ServerListener: zenoh subscriptions follow the Foxglove ones -------------------------------
    def on_subscribe(self, client, channel) -> None:
        with self._lock:
            self._subscribed[channel.topic] = self._subscribed.get(channel.topic, 0) + 1
            if channel.topic == "/map/scene":
                self._scene_sig = None  # the new subscriber gets the map at the next round
            self._follow()

    def on_unsubscribe(self, client, channel) -> None:
        with self._lock:
            self._subscribed[channel.topic] = max(0, self._subscribed.get(channel.topic, 0) - 1)
            self._follow()

    def _follow(self) -> None:
        needed = {kind for topic, kind in LIVE.items() if self._subscribed.get(topic, 0) > 0}
        for kind in set(self._live) - needed:
            self._live.pop(kind).undeclare()
        for kind in needed - set(self._live):
            handler = self._on_camera if kind == "camera" else self._on_model
            self._live[kind] = self.session.declare_subscriber(f"robot/*/{kind}", handler)

    def close(self) -> None:
        self._stop.set()
        for s in self._subs + list(self._live.values()):
            try:
                s.undeclare()
            except Exception:
                pass
        self._live.clear()
        self.server.stop()


def layout() -> str:
    """The Foxglove layout of ``foxglove/robotd-layout.json`` (the SDK's layout types; the file is generated by
    ``robotd foxglove --write-layout`` and a test keeps the two equal): the map in 3D following the robot, the
    camera, the field (Fig. 8 live), the place cells' activities, the IR, the log, the state and a stop button."""
    _sdk()  # (a clear error without the extra)
    import foxglove.layouts as fl

    three_d = fl.ThreeDeePanel(title="cognitive map", config=fl.ThreeDeeConfig(
        follow_tf="base_link", fixed_frame="map", follow_mode="follow-position",
        topics={"/map/scene": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                "/robot/pose": fl.BaseRendererPoseTopicSettings(visible=True, type="arrow")}))

    def plot(title: str, value: str, label: str) -> fl.PlotPanel:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=value, label=label)], x_axis_val="index", show_legend=True))

    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(proportion=3, content=three_d),
            fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="row", items=[
                fl.SplitItem(content=fl.LogPanel(title="events", config=fl.LogConfig(topic_to_render="/log"))),
                fl.SplitItem(content=fl.ServiceCallPanel(title="stop", config=fl.ServiceCallConfig(
                    service_name="/robot/cmd", request_payload='{"mode": "stop"}', button_text="stop"))),
            ])),
        ])),
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(content=fl.ImagePanel(title="camera", config=fl.ImageConfig(
                image_mode=fl.ImageModeConfig(image_topic="/camera")))),
            fl.SplitItem(content=plot("neural field (Eq. 2), by azimuth", "/field.u[:]", "u")),
            fl.SplitItem(content=plot("place cells (Eq. 1), by cell", "/place_cells.activity[:]", "P")),
            fl.SplitItem(content=plot("infra-red", "/ir.values[:]", "IR")),
            fl.SplitItem(content=fl.RawMessagesPanel(title="state", config=fl.RawMessagesConfig(topic_path="/state"))),
        ])),
    ])).to_json()
