"""The daemon's MCAP log, replay of a log through the model, and recovery of a log cut short.

Channels (JSON schema encoding, so Foxglove opens the file):

- ``/serial/<port>``: raw TX/RX of the base link (hardware backends), for the ``replay://`` mock;
- ``/cycle``: what the model saw and did each cycle — encoders, IR, compass heading, landmarks
  (abstract ids and azimuths), the camera frame's sequence number, the source under the robot,
  the commands applied, and the decision (wheel speeds, mode, place). This is what ``robotd
  replay`` feeds back into a fresh model, checking the wheel commands cycle by cycle;
- ``/camera``: ``foxglove.CompressedImage`` (JPEG, base64 in JSON), decimated; frames the model
  used are in full on ``/camera/model`` so vision replays exactly;
- ``/state`` (decimated), ``/events``;
- with ``[ros2]`` on, the ROS 2 messages as published (``/robot1/odom``, ...: schema ``ros2msg``, CDR).

The configuration and seed are MCAP metadata; a model loaded at start is an attachment. Small
zstd chunks and a flush every second bound what a crash loses (see :mod:`drivers.recording`).
"""

from __future__ import annotations

import base64
import contextlib
import json
import math
import os
import struct
import time

import cv2
import numpy as np
from mcap.exceptions import InvalidMagic, McapError
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from drivers.recording import McapLog, read_messages, record_link

from . import messages as M
from .cycle import Cycle, Readings
from .errors import RecordingError
from .messages import Command

COMPRESSED_IMAGE = {
    "type": "object", "title": "foxglove.CompressedImage",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"},
    },
}
MODEL_FRAME = {
    "type": "object", "title": "robotd.Frame",
    "description": "A camera frame the vision stage used, lossless (PNG, base64), for an exact replay.",
    "properties": {"cycle": {"type": "integer"}, "png": {"type": "string", "contentEncoding": "base64"}},
    "required": ["cycle", "png"],
}


class Recorder:
    def __init__(self, path: str, *, config: dict, seed: int, camera_every: int = 10, state_every: int = 5) -> None:
        self.log = McapLog(path)
        self.path = path
        self.camera_every, self.state_every = camera_every, state_every
        # Every channel carries its message's real JSON Schema (robotd.messages), so Foxglove shows fields.
        self._cycle = self.log.channel("/cycle", "robotd.Cycle", M.json_schema(M.CycleRecord))
        self._state = self.log.channel("/state", "robotd.State", M.json_schema(M.State))
        self._events = self.log.channel("/events", "robotd.Event", M.json_schema(M.Event))
        self._camera = self.log.channel("/camera", "foxglove.CompressedImage", COMPRESSED_IMAGE)
        self._camera_model = self.log.channel("/camera/model", "robotd.Frame", MODEL_FRAME)
        self.log.add_metadata("robotd", {"config": config, "seed": seed, "format": 2,
                                         "schema_version": M.SCHEMA_VERSION,
                                         "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")})

    def run_started(self, landmarks: str, link_probe_cycles: int = 0, model_params: dict | None = None) -> None:
        """What the daemon runs (written at its start): replay builds the same model from it (``model_params``:
        every parameter, :func:`robotd.sweep.all_params`), and sends the same start-up requests
        (``link_probe_cycles`` timed cycles after the handshake)."""
        run: dict[str, object] = {"landmarks": landmarks, "link_probe_cycles": str(link_probe_cycles)}
        if model_params is not None:
            run["model_params"] = json.dumps(model_params)
        self.log.add_metadata("robotd.run", run)

    def tap(self, link) -> None:
        record_link(link, self.log)

    def attach_model(self, path: str) -> None:
        with open(path, "rb") as f:
            data = f.read()
        self.log.add_attachment("model.npz", "application/octet-stream", data)

    def cycle(self, record: M.CycleRecord) -> None:
        self.log.write(self._cycle, M.to_json(record))

    def frame(self, cycle: int, image: np.ndarray, for_model: bool) -> None:
        if for_model:  # lossless: vision must see exactly what it saw (in grey: all it looks at, a third the size)
            grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
            ok, png = cv2.imencode(".png", grey)
            self.log.write(self._camera_model, {"cycle": cycle, "png": base64.b64encode(png.tobytes()).decode()})
        if cycle % self.camera_every == 0:
            ok, jpg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 80])
            ns = time.time_ns()
            self.log.write(self._camera, {"timestamp": {"sec": ns // 10**9, "nsec": ns % 10**9},
                                          "frame_id": "camera", "format": "jpeg",
                                          "data": base64.b64encode(jpg.tobytes()).decode()})

    def ros2(self, topic: str, ros_type: str, msgdef: str, raw: bytes, stamp_ns: int) -> None:
        """A ROS 2 message as published (CDR; schema ``ros2msg``): ROS tools read these channels."""
        cid = self.log.channel(topic, ros_type, msgdef, schema_encoding="ros2msg", message_encoding="cdr")
        self.log.write(cid, raw, stamp_ns)

    def state(self, state: dict) -> None:
        if state["cycle"] % self.state_every == 0:
            self.log.write(self._state, M.to_json(state))

    def event(self, ev: dict) -> None:
        self.log.write(self._events, M.to_json(ev))

    @property
    def error(self) -> OSError | None:
        """Why the recording stopped (a failed write), or None while it records."""
        return self.log.error

    def close(self) -> None:
        self.log.close()


# -- replay ------------------------------------------------------------------------------------------------


# A replay gives the recorded wheel commands to within this (m/s). On the machine and libraries that recorded it
# the model replays bit for bit; another numpy, OpenCV or CPU may round a transcendental function or a sum's
# last bit otherwise (measured: robotd 0.1's recording, made with an earlier numpy, replays with numpy 2.4.6
# 4e-15 m/s off at cycle 1). A Koala is sent its wheel speeds in whole units of 4.5 mm/s (a pulse of 0.045 mm
# per 10 ms tick), so 1e-9 m/s is a difference no robot is sent, while another decision of the model (another
# place, another target in the field) moves the wheels by millimetres a second or more.
WHEEL_TOLERANCE_MPS = 1e-9


class Divergence(RecordingError):
    def __init__(self, cycle: int, expected, actual) -> None:
        self.cycle, self.expected, self.actual = cycle, expected, actual
        super().__init__(f"cycle {cycle}: recorded wheels {expected}, the model now gives {actual}")


def _metadata_and_attachment(path: str) -> tuple[dict, bytes | None]:
    meta, model = {}, None
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f).records:
                if isinstance(rec, Metadata) and rec.name == "robotd":
                    meta.update({k: json.loads(v) if k in ("config", "seed", "format", "schema_version") else v
                                 for k, v in rec.metadata.items()})
                elif isinstance(rec, Metadata) and rec.name == "robotd.run":
                    meta.update(rec.metadata)
                elif isinstance(rec, Attachment) and rec.name == "model.npz":
                    model = rec.data
        except (McapError, EOFError):
            pass
    return meta, model


def recorded_vision(meta: dict) -> bool:
    """Whether the recorded robot ran the vision stage. Format 2 says so; a format-1 recording (robotd 0.1)
    is read by the rule that version applied (sim: ``[camera] vision``; hardware: a camera configured)."""
    if "landmarks" in meta:
        return meta["landmarks"] == "vision"
    cfg = meta["config"]
    backend, camera = cfg["robot"]["backend"], cfg["camera"]
    if "landmarks" in camera:  # format 2 without the run's metadata (a recorder used without the daemon)
        return camera["landmarks"] == "vision" and (backend == "sim" or bool(camera["source"]))
    return bool(camera["vision"] or (backend != "sim" and camera["source"]))


def _recorded_model(path: str, cfg: dict, meta: dict | None = None):
    """The model parameters the recorded daemon ran with: every one of them where the recording keeps them
    (``model_params``), else its [model] table (none before it existed) over the defaults of its time
    (sweep.FORMER_DEFAULTS); a RecordingError naming one this robotd does not have (a recording of another version:
    it cannot be replayed as it ran)."""
    from .errors import UsageError
    from .sweep import param_default, params_then, with_params

    meta = meta or {}
    if "model_params" in meta:
        try:
            model, what = json.loads(meta["model_params"]), "model parameters"
        except ValueError as e:
            raise RecordingError(f"{path}: the recorded model parameters are not JSON ({e})") from None
    else:
        model, what = cfg.get("model", {}), "[model]"
    if not isinstance(model, dict):
        raise RecordingError(f"{path}: the recorded {what} is {model!r}, not a table of parameters")
    for key in model:
        try:
            param_default(key, f"{path}: the recorded {what} {key}")
        except UsageError as e:
            raise RecordingError(f"{e}: recorded by another robotd version, it cannot be replayed as it ran") from None
    return with_params(model) if "model_params" in meta else params_then(model)


def replay(path: str, progress=None) -> dict:
    """Run a fresh kernel (:mod:`robotd.cycle`) on the recorded inputs; raise Divergence at the first
    different wheel command."""
    import tempfile

    from firmware_protocol.profiles import get_profile

    from .config import CameraConfig, CompassConfig
    from .model.agent import BodyGeometry

    if not os.path.isfile(path):
        raise RecordingError(f"{path}: no such recording")
    meta, model = _metadata_and_attachment(path)
    if "config" not in meta:
        raise RecordingError(f"{path}: no robotd metadata: not a robotd recording (or cut before it)")
    fmt = int(meta.get("format", 1))
    if fmt > 2:
        raise RecordingError(f"{path}: recorded by a newer robotd (format {fmt}); this one reads formats 1-2")
    cfg = meta["config"]
    backend = cfg["robot"]["backend"]
    prof = get_profile("koala" if backend == "sim" else backend)
    # the joystick timeout as the recorded daemon counted it (absent before robotd had one: none)
    jt, rate = cfg["robot"].get("joystick_timeout_s", 0.0), cfg["robot"]["rate_hz"]
    # the compass tolerance the recorded daemon ran with (a recording from before it had one: the default)
    # and whether it learned the compass's deviation or looked for a view's rotation beyond the tolerance (a
    # recording from before it could: it did not)
    rc = cfg.get("compass", {})
    compass = CompassConfig(tolerance_deg=float(rc.get("tolerance_deg", CompassConfig.tolerance_deg)),
                            search_deg=float(rc.get("search_deg", 0.0)),
                            calibrate=bool(rc.get("calibrate", False)))
    # the mirror's place in the frame as recorded (a recording from before it was configurable: the default)
    # and the camera's exposure time (before it was known: 0, every frame taken as a still one)
    cam = cfg.get("camera", {})
    camera = CameraConfig(**{k: cam[k] for k in CameraConfig.__dataclass_fields__
                             if (k.startswith("mirror_") or k == "exposure_ms") and k in cam})
    kernel = Cycle.create(BodyGeometry.of(prof), seed=meta["seed"], vision=recorded_vision(meta),
                          params=camera.model_params(compass.model_params(_recorded_model(path, cfg, meta))),
                          joystick_timeout=Cycle.cycles_for(jt, rate), mirror=camera.mirror())
    if model is not None:
        with tempfile.NamedTemporaryFile(suffix=".npz") as tmp:
            tmp.write(model)
            tmp.flush()
            kernel.agent.load(tmp.name)
    base = None
    serial_topics = sorted({m.topic for m in read_messages(path) if m.topic.startswith("/serial/")})
    if serial_topics and backend != "sim":
        # The real driver against the recorded serial traffic (the replay:// mock): it must read back
        # the recorded encoders and IR, and the wheel commands it is given must produce the recorded bytes.
        import sim_backend  # noqa: F401  (registers the replay:// handler with pyserial)
        from drivers import open_base

        base = open_base(backend, f"replay://{os.path.abspath(path)}?topic={serial_topics[0]}", deadman_s=None,
                         timeout=cfg["base"]["timeout_s"], retries=cfg["base"]["retries"])
        base.connect()
        probe = int(meta.get("link_probe_cycles", 0))  # (0 in recordings made before the start-up probe)
        if probe:
            base.time_cycle_requests(probe)
    cycles = 0
    stats = {"max_wheel_difference": 0.0}
    try:
        cycles = _replay_cycles(path, kernel, base, progress, stats)
    finally:
        if base is not None:
            base.close()
    return {"cycles": cycles, "summary": kernel.agent.summary(), "backend": backend, "driver": base is not None,
            "format": fmt, "max_wheel_difference": stats["max_wheel_difference"]}


def _recorded_commands(r: dict) -> list[Command]:
    fields = ("mode", "heading_deg", "goal", "save", "learning")
    return [Command(**{k: c[k] for k in fields if k in c and c[k] is not None}) for c in r.get("commands", [])]


def _replay_cycles(path, kernel: Cycle, base, progress, stats: dict) -> int:
    """The recorded cycles through ``kernel`` (and the real driver against the recorded bytes when ``base``);
    ``stats["max_wheel_difference"]``: the largest difference from a recorded wheel command (m/s)."""
    from drivers.errors import LinkLost, RequestFailed
    from sim_backend.replay import ReplayDivergence

    frames: dict[int, np.ndarray] = {}
    cycles = 0
    for m in read_messages(path, topics=["/camera/model", "/cycle"]):
        if m.topic == "/camera/model":
            buf = np.frombuffer(base64.b64decode(m.data["png"]), np.uint8)
            frames[m.data["cycle"]] = np.asarray(cv2.imdecode(buf, cv2.IMREAD_UNCHANGED))
            continue
        r = m.data
        readings = Readings.from_record(r, frames.pop(r["cycle"], None))
        if base is not None:
            try:
                got = base.read_encoders(), base.read_ir()
            except (LinkLost, RequestFailed):
                got = (None, None)
            except ReplayDivergence as e:
                raise Divergence(r["cycle"], "the recorded serial exchange", str(e)) from None
            if (None if got[0] is None else tuple(got[0])) != readings.encoders or got[1] != readings.ir:
                raise Divergence(r["cycle"], [readings.encoders, readings.ir], list(got))
        out = kernel.step(r["cycle"], readings, _recorded_commands(r))
        expected = r["decision"]["wheels"]
        wheels = [float(w) for w in out.decision.wheels]
        same_shape = len(wheels) == len(expected)
        diff = [abs(a - b) for a, b in zip(wheels, expected, strict=True)] if same_shape else [math.inf]
        if max(diff, default=0.0) > WHEEL_TOLERANCE_MPS:
            raise Divergence(r["cycle"], expected, wheels)
        stats["max_wheel_difference"] = max([stats["max_wheel_difference"], *diff])
        if base is not None and out.wheels is not None:
            try:
                base.set_speed(*out.wheels)
            except ReplayDivergence as e:
                raise Divergence(r["cycle"], "the recorded D command", str(e)) from None
            except (LinkLost, RequestFailed):
                pass
        cycles += 1
        if progress and cycles % 1000 == 0:
            progress(cycles)
    return cycles


# -- recovery ----------------------------------------------------------------------------------------------


def recover(src: str, dst: str) -> dict:
    """Rebuild a readable, indexed file from a recording cut short (kill -9, power loss): every record of
    the completed chunks is copied into a new file, which gets a proper summary and footer."""
    counts = {"schemas": 0, "channels": 0, "messages": 0, "metadata": 0, "attachments": 0}
    if not os.path.isfile(src):
        raise RecordingError(f"{src}: no such recording")
    with open(src, "rb") as f:
        if f.read(8) != b"\x89MCAP0\r\n":
            raise RecordingError(f"{src}: not an MCAP file (its first bytes are not the MCAP magic)")
    tmp = dst + ".tmp"
    try:
        truncated = _copy_records(src, tmp, counts)
    except BaseException:
        with contextlib.suppress(OSError):  # nothing half-written is left behind, whatever happened
            os.remove(tmp)
        raise
    os.replace(tmp, dst)
    counts["truncated"] = truncated
    return counts


def _copy_records(src: str, tmp: str, counts: dict) -> bool:
    """Every complete record of ``src`` into a new file ``tmp``; True if ``src`` ended in a cut record."""
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    pending_channels: list[Channel] = []
    truncated = False
    with open(src, "rb") as f, open(tmp, "wb") as out:
        w = Writer(out, chunk_size=64 * 1024, compression=CompressionType.ZSTD)
        w.start(profile="robotd", library="robotd log recover")
        try:
            for rec in StreamReader(f).records:
                if isinstance(rec, Schema) and rec.id not in schema_ids:
                    schema_ids[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                    counts["schemas"] += 1
                elif isinstance(rec, Channel) and rec.id not in channel_ids:
                    if rec.schema_id and rec.schema_id not in schema_ids:
                        pending_channels.append(rec)
                        continue
                    channel_ids[rec.id] = w.register_channel(rec.topic, rec.message_encoding,
                                                             schema_ids.get(rec.schema_id, 0), dict(rec.metadata))
                    counts["channels"] += 1
                elif isinstance(rec, Message) and rec.channel_id in channel_ids:
                    w.add_message(channel_ids[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence)
                    counts["messages"] += 1
                elif isinstance(rec, Metadata):
                    w.add_metadata(rec.name, dict(rec.metadata))
                    counts["metadata"] += 1
                elif isinstance(rec, Attachment):
                    w.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
                    counts["attachments"] += 1
        except InvalidMagic:
            truncated = True  # a footer magic cut in half
        except (McapError, EOFError, ValueError, AssertionError, struct.error):
            # the unfinished record at the end (a chunk, an index, the summary; struct.error: a record cut
            # inside its fixed-size fields): everything before it is kept
            truncated = True
        w.finish()
        out.flush()
        os.fsync(out.fileno())
    return truncated

