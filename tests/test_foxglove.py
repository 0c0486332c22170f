"""robotd foxglove: a live daemon on zenoh, the bridge, and a real WebSocket client speaking foxglove.sdk.v1
(advertise, subscribe, decode a SceneUpdate with Google's protobuf from the schema the server sent, call the
services)."""

import base64
import json
import struct
import threading
import time

import pytest
import zenoh

pytest.importorskip("foxglove")
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory  # noqa: E402
from websockets.sync.client import connect  # noqa: E402

from robotd import config as C  # noqa: E402
from robotd.backends import SimBackend  # noqa: E402
from robotd.bus import Bus, client_config  # noqa: E402
from robotd.foxglove_bridge import FoxgloveBridge  # noqa: E402
from robotd.loop import Daemon  # noqa: E402
from tests.conftest import wait_until  # noqa: E402
from tests.test_daemon import free_port  # noqa: E402


@pytest.fixture
def live():
    port = free_port()
    d = Daemon(SimBackend("one-room", vision=True), name="fx", rate_hz=40, joystick_timeout_s=60.0)
    d.bus = Bus("fx", C.ZenohConfig(listen=(f"tcp/127.0.0.1:{port}",)), map_provider=d.map_json)
    d.start()
    th = threading.Thread(target=d.run, kwargs={"duration_s": 60}, daemon=True)
    th.start()
    session = zenoh.open(client_config([f"tcp/127.0.0.1:{port}"]))
    bridge = FoxgloveBridge(session, port=0, map_period_s=0.2)
    yield d, bridge
    bridge.close()
    session.close()
    d.request_stop()
    th.join(5)
    d.bus.close()


def _decoder(channel: dict):
    """The protobuf class of an advertised channel, built from the FileDescriptorSet it carries."""
    assert channel["encoding"] == "protobuf" and channel["schemaEncoding"] == "protobuf"
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool, pending = descriptor_pool.DescriptorPool(), list(fds.file)
    while pending:  # dependencies first, whatever order the set lists them in
        f = pending.pop(0)
        if all(pool_has(pool, dep) for dep in f.dependency):
            pool.Add(f)
        else:
            pending.append(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


def pool_has(pool, name: str) -> bool:
    try:
        pool.FindFileByName(name)
        return True
    except KeyError:
        return False


class Client:
    def __init__(self, ws) -> None:
        self.ws = ws
        self.channels: dict[str, dict] = {}
        self.services: dict[str, dict] = {}
        self.info: dict = {}
        self.frames: dict[int, list[bytes]] = {}
        self.replies: dict[int, bytes] = {}

    def pump(self, until, timeout: float = 10.0) -> None:
        end = time.monotonic() + timeout
        while not until():
            left = end - time.monotonic()
            assert left > 0, f"timed out waiting for the server (frames of {sorted(self.frames)})"
            try:
                msg = self.ws.recv(timeout=left)
            except TimeoutError:
                continue
            if isinstance(msg, str):
                m = json.loads(msg)
                if m["op"] == "serverInfo":
                    self.info = m
                elif m["op"] == "advertise":
                    self.channels.update({c["topic"]: c for c in m["channels"]})
                elif m["op"] == "advertiseServices":
                    self.services.update({s["name"]: s for s in m["services"]})
            elif msg[0] == 0x01:  # message data: subscription id, log time, payload
                sub, _ = struct.unpack_from("<IQ", msg, 1)
                self.frames.setdefault(sub, []).append(msg[13:])
            elif msg[0] == 0x03:  # service call response: service id, call id, encoding, payload
                _, call, n = struct.unpack_from("<III", msg, 1)
                self.replies[call] = msg[13 + n:]

    def subscribe(self, subs: dict[int, str]) -> None:
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": i, "channelId": self.channels[t]["id"]} for i, t in subs.items()]}))

    def call(self, service: str, call_id: int, payload: bytes) -> bytes:
        sid = self.services[service]["id"]
        self.ws.send(struct.pack("<BIII", 0x02, sid, call_id, 4) + b"json" + payload)
        self.pump(lambda: call_id in self.replies)
        return self.replies[call_id]


def test_foxglove_client_sees_the_map_pose_field_camera_and_commands_the_robot(live):
    d, bridge = live
    # (a generous wait: on a loaded shared machine the loop ran at 5.5 Hz, 20 s were not always enough)
    assert wait_until(lambda: d.agent.places.count[0] >= 3, timeout=60)
    with connect(f"ws://127.0.0.1:{bridge.port}", subprotocols=["foxglove.sdk.v1"], open_timeout=5) as ws:
        see_and_command(d, bridge, Client(ws))


def see_and_command(d, bridge, c: Client) -> None:
    wanted = {"/map/scene", "/robot/pose", "/tf", "/field", "/place_cells", "/camera", "/state", "/log", "/ir"}
    c.pump(lambda: wanted <= set(c.channels) and {"/robot/cmd", "/robot/map"} <= set(c.services))
    assert c.info["name"] == "robotd"
    assert c.channels["/map/scene"]["schemaName"] == "foxglove.SceneUpdate"
    assert c.channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    c.subscribe({1: "/map/scene", 2: "/robot/pose", 3: "/field", 4: "/camera", 5: "/place_cells", 6: "/state"})
    c.pump(lambda: all(c.frames.get(i) for i in range(1, 7)), timeout=20)

    scene = _decoder(c.channels["/map/scene"]).FromString(c.frames[1][-1])
    (entity,) = scene.entities
    assert entity.frame_id == "map" and entity.id == "cognitive_map"
    m = d.map_json()  # the map now: at least as many places as the scene was built from
    known = sum(p is not None for p in m["place_xy"])
    assert 1 <= len(entity.spheres) <= known
    assert len(entity.lines) <= 1 and (not entity.lines or len(entity.lines[0].points) % 2 == 0)
    pose = _decoder(c.channels["/robot/pose"]).FromString(c.frames[2][-1])
    assert pose.frame_id == "map" and pose.timestamp.seconds > 1.6e9  # epoch, not the monotonic clock
    assert abs(pose.pose.orientation.z ** 2 + pose.pose.orientation.w ** 2 - 1.0) < 1e-6
    field = json.loads(c.frames[3][-1])
    assert len(field["u"]) == 360 and 0 <= field["peak_deg"] < 360
    image = _decoder(c.channels["/camera"]).FromString(c.frames[4][-1])
    assert image.format == "jpeg" and image.data[:2] == b"\xff\xd8"
    cells = json.loads(c.frames[5][-1])
    assert len(cells["activity"]) >= 1 and -1 <= cells["winner"] < len(cells["activity"])
    assert json.loads(c.frames[6][-1])["name"] == "fx"

    ok = json.loads(c.call("/robot/cmd", 7, b'{"mode": "stop"}'))
    assert ok == {"ok": True, "accepted": {"mode": "stop"}}
    assert wait_until(lambda: d.agent.mode == "stop")
    bad = json.loads(c.call("/robot/cmd", 8, b'{"mode": "fly"}'))
    assert bad["ok"] is False and bad["field"] == "mode"
    answered = json.loads(c.call("/robot/map", 9, b"{}"))
    assert answered["place_cells"] >= m["place_cells"]

    # the daemon publishes camera and model frames only while the bridge listens, and it listens only
    # while a client subscribes
    assert set(bridge._live) == {"camera", "model"}
    c.ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": [3, 4, 5]}))
    assert wait_until(lambda: not bridge._live)
    assert wait_until(lambda: not d.bus._camera.matching_status.matching)


def test_foxglove_bridge_without_the_sdk_says_how_to_get_it(monkeypatch):
    import builtins

    from robotd.errors import UsageError
    from robotd.foxglove_bridge import _sdk

    real = builtins.__import__

    def no_foxglove(name, *a, **k):
        if name == "foxglove" or name.startswith("foxglove."):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_foxglove)
    with pytest.raises(UsageError, match=r"robotd\[foxglove\]"):
        _sdk()


def test_the_shipped_layout_is_the_one_the_bridge_describes():
    from pathlib import Path

    from robotd.foxglove_bridge import layout

    shipped = json.loads((Path(__file__).parent.parent / "foxglove" / "robotd-layout.json").read_text())
    assert shipped == json.loads(layout())  # regenerate: robotd foxglove --write-layout foxglove/robotd-layout.json
    panels = json.dumps(shipped)
    for topic in ("/map/scene", "/camera", "/field.u", "/place_cells.activity", "/log", "/robot/cmd"):
        assert topic in panels


def test_robotd_foxglove_serves_until_sigterm_and_refuses_half_a_tls_pair(tmp_path):
    import signal
    import subprocess
    import sys

    port = free_port()
    zc = C.ZenohConfig(listen=(f"tcp/127.0.0.1:{port}",))
    d = Daemon(SimBackend("one-room"), name="cli", rate_hz=40)
    d.bus = Bus("cli", zc, map_provider=d.map_json)
    d.start()
    th = threading.Thread(target=d.run, kwargs={"duration_s": 30}, daemon=True)
    th.start()
    ws_port = free_port()
    p = subprocess.Popen([sys.executable, "-m", "robotd", "foxglove", "--connect", f"tcp/127.0.0.1:{port}",
                          "--port", str(ws_port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "serving" in p.stdout.readline()
        with connect(f"ws://127.0.0.1:{ws_port}", subprotocols=["foxglove.sdk.v1"], open_timeout=5) as ws:
            c = Client(ws)
            c.pump(lambda: "/state" in c.channels)
            c.subscribe({1: "/state"})
            c.pump(lambda: c.frames.get(1))
            assert json.loads(c.frames[1][-1])["name"] == "cli"
        p.send_signal(signal.SIGTERM)
        assert p.wait(10) == 0
    finally:
        p.kill()
        d.request_stop()
        th.join(5)
        d.bus.close()
    cert = tmp_path / "cert.pem"
    cert.write_text("x")
    half = subprocess.run([sys.executable, "-m", "robotd", "foxglove", "--tls-cert", str(cert)],
                          capture_output=True, text=True, timeout=30)
    assert half.returncode == 2 and "--tls-cert and --tls-key go together" in half.stderr
