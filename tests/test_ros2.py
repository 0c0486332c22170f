"""ROS 2 over zenoh as rmw_zenoh writes it: key and token strings against design.md's own examples, type
hashes against the published ones, CDR decoded by rosbags and by a second implementation (mcap-ros2-support),
and two zenoh sessions on loopback: the daemon's, and one doing what ``ros2 topic list/echo/pub`` does."""

import math
import struct
import threading

import pytest
import zenoh

pytest.importorskip("rosbags")
import zenoh.ext as zext  # noqa: E402
from mcap_ros2._dynamic import generate_dynamic  # noqa: E402

from robotd import config as C  # noqa: E402
from robotd import ros2 as R  # noqa: E402
from robotd.backends import SimBackend  # noqa: E402
from robotd.bus import Bus, client_config  # noqa: E402
from robotd.loop import Daemon  # noqa: E402
from tests.conftest import wait_until  # noqa: E402
from tests.test_daemon import free_port  # noqa: E402

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"


def test_keys_and_tokens_are_design_md_examples_byte_for_byte():
    assert R.data_key(0, "/chatter", "std_msgs/msg/String", STRING_HASH) == \
        "0/chatter/std_msgs::msg::dds_::String_/" + STRING_HASH
    assert R.data_key(0, R.qualified("/robot1", "chatter"), "std_msgs/msg/String", STRING_HASH) == \
        "0/robot1/chatter/std_msgs::msg::dds_::String_/" + STRING_HASH
    assert R.node_token(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "", "listener") == \
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    assert R.entity_token(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, 10, "MS", "", "listener", "/chatter",
                          "std_msgs/msg/String", STRING_HASH, R.qos(R.RELIABLE, 10)) == \
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/" \
        + STRING_HASH + "/::,10:,:,:,,"
    assert R.entity_token(2, "8b20917502ee955ac4476e0266340d5c", 0, 10, "MP", "", "talker", "/chatter",
                          "std_msgs/msg/String", STRING_HASH, R.qos(R.RELIABLE, 7)) == \
        "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/" \
        + STRING_HASH + "/::,7:,:,:,,"
    assert R.qos(R.BEST_EFFORT, 5) == "2::,5:,:,:,," and R.qos() == "::,:,:,:,,"
    with pytest.raises(ValueError):
        R.entity_token(0, "z", 0, 1, "XX", "", "n", "/t", "std_msgs/msg/String", STRING_HASH, R.qos())


def test_type_hashes_are_the_published_ones_and_humble_has_none():
    ts = R.typestore("jazzy")
    assert ts.hash_rihs01("std_msgs/msg/String") == STRING_HASH
    assert ts.hash_rihs01(R.TWIST) == "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
    assert ts.hash_rihs01(R.ODOMETRY) == "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
    assert ts.hash_rihs01(R.RANGE) == "RIHS01_b42b62562e93cbfe9d42b82fe5994dfa3d63d7d5c90a317981703f7388adff3a"


def test_attachment_is_zenoh_ext_serialization_of_seq_stamp_gid():
    gid = bytes(range(16))
    a = R.attachment(7, 1_700_000_000_123_456_789, gid)
    assert len(a) == 33
    assert a == zext.z_serialize((zext.Int64(7), zext.Int64(1_700_000_000_123_456_789), gid)).to_bytes()
    with pytest.raises(ValueError):
        R.attachment(1, 0, b"short")


def test_ir_range_inverts_the_reflectance_curve():
    r = R.IrRange(1023, 0.03)
    assert r(1023) == 0.0 and r(1023 / 2) == pytest.approx(0.03) and r(1023 / 5) == pytest.approx(0.06)
    assert r(0) == math.inf and r(4) == math.inf  # nothing in range (REP 117)
    assert 0.3 < r.limits[1] < 0.5


def test_ros2_config_joins_the_router_instead_of_listening_on_its_port(tmp_path):
    cfg = C.from_dict({"ros2": {"enabled": True, "namespace": "/robot1", "distro": "humble"}})
    eff = C.ros2_network(cfg)
    assert eff.zenoh.connect == ("tcp/127.0.0.1:7447",) and eff.zenoh.listen == ("tcp/127.0.0.1:0",)
    assert C.ros2_network(C.from_dict({})).zenoh == C.ZenohConfig()  # off: unchanged
    mine = C.from_dict({"ros2": {"enabled": True}, "zenoh": {"listen": ["tcp/127.0.0.1:7500"]}})
    assert C.ros2_network(mine).zenoh.listen == ("tcp/127.0.0.1:7500",)  # an explicit listen is kept
    import json
    import subprocess
    import sys

    toml = tmp_path / "ros.toml"
    toml.write_text('[ros2]\nenabled = true\nnamespace = "/robot1"\n')
    out = subprocess.run([sys.executable, "-m", "robotd", "config", "check", str(toml)], capture_output=True,
                         text=True, timeout=30)
    shown = json.loads(out.stdout)["zenoh"]
    assert shown["connect"] == ["tcp/127.0.0.1:7447"] and shown["listen"] == ["tcp/127.0.0.1:0"]
    for bad, key in (({"distro": "iron"}, "distro"), ({"namespace": "robot1"}, "namespace"),
                     ({"domain_id": 300}, "domain_id"), ({"node": "my-node"}, "node")):
        with pytest.raises(C.ConfigError, match=rf"\[ros2\] {key}"):
            C.from_dict({"ros2": bad})


@pytest.fixture(params=["jazzy", "humble"])
def ros_daemon(request):
    port = free_port()
    d = Daemon(SimBackend("one-room"), name="r2", rate_hz=40, joystick_timeout_s=0.5)
    bus = Bus("r2", C.ZenohConfig(listen=(f"tcp/127.0.0.1:{port}",)), map_provider=d.map_json)
    d.bus = bus
    cfg = C.Ros2Config(enabled=True, namespace="/robot1", distro=request.param)
    prof = d.backend.profile
    from firmware_protocol.profiles import ir_angles_rad

    d.ros2 = R.Ros2Node(bus.session, cfg, ir_angles_deg=[math.degrees(a) for a in ir_angles_rad(prof)],
                        ir_range_m=R.IrRange(prof.ir_max, cfg.ir_half_range_m),
                        wheel_base_m=d.agent.body.wheel_base_m,
                        on_command=lambda cmd: bus.commands.put((cmd, {"ok": True})))
    d.start()
    th = threading.Thread(target=d.run, kwargs={"duration_s": 30}, daemon=True)
    th.start()
    ros = zenoh.open(client_config([f"tcp/127.0.0.1:{port}"]))
    yield d, ros, cfg
    ros.close()
    d.request_stop()
    th.join(5)
    d.ros2.close()
    bus.close()


def _graph(ros: zenoh.Session, domain: int) -> dict[str, dict]:
    """What ``ros2 topic list -t`` shows, from the liveliness tokens (as rmw_zenoh's graph cache reads them)."""
    topics: dict[str, dict] = {}
    for reply in ros.liveliness().get(f"@ros2_lv/{domain}/**", timeout=2.0):
        parts = str(reply.ok.key_expr).split("/")
        if parts[5] in ("MP", "MS"):
            name, dds, h = parts[9].replace("%", "/"), parts[10], parts[11]
            pkg, kind, _, typ = dds.split("::")
            topics.setdefault(name, {"type": f"{pkg}/{kind}/{typ[:-1]}", "hash": h, "kinds": set()})
            topics[name]["kinds"].add(parts[5])
            topics[name]["qos"] = parts[12]
    return topics


def test_ros_side_lists_echoes_and_drives_the_robot(ros_daemon):
    d, ros, cfg = ros_daemon
    ts = R.typestore(cfg.distro)
    assert wait_until(lambda: "/robot1/odom" in _graph(ros, 0), timeout=20)
    g = _graph(ros, 0)
    assert g["/robot1/odom"]["type"] == R.ODOMETRY and g["/robot1/odom"]["kinds"] == {"MP"}
    assert g["/robot1/tf"]["type"] == R.TF
    assert g["/robot1/ir/range_0"]["type"] == R.RANGE and g["/robot1/ir/range_0"]["qos"].startswith("2::,5:")
    assert g["/robot1/cmd_vel"]["kinds"] == {"MS"}
    assert g["/robot1/cmd_vel"]["type"] in (R.TWIST, R.TWIST_STAMPED)
    expected_hash = R.NO_HASH if cfg.distro == "humble" else ts.hash_rihs01(R.ODOMETRY)
    assert g["/robot1/odom"]["hash"] == expected_hash

    # echo: subscribe by the key the token gives, as rmw_zenoh's subscriptions do
    got: dict[str, list] = {"odom": [], "range": []}
    odom_key = R.data_key(0, "/robot1/odom", R.ODOMETRY, g["/robot1/odom"]["hash"])
    range_key = R.data_key(0, "/robot1/ir/range_0", R.RANGE, g["/robot1/ir/range_0"]["hash"])
    subs = [ros.declare_subscriber(odom_key, lambda s: got["odom"].append(s)),
            ros.declare_subscriber(range_key, lambda s: got["range"].append(s))]
    assert wait_until(lambda: len(got["odom"]) >= 3 and got["range"], timeout=20)
    s = got["odom"][-1]
    att = s.attachment.to_bytes()
    seq, stamp, n = struct.unpack_from("<qqB", att)
    assert len(att) == 33 and n == 16 and seq >= 3 and stamp > 1.6e18
    raw = s.payload.to_bytes()
    assert raw[:4] == b"\x00\x01\x00\x00"  # CDR, little endian, with its encapsulation header
    odom = ts.deserialize_cdr(raw, R.ODOMETRY)
    assert odom.header.frame_id == "odom" and odom.child_frame_id == "base_link"
    assert abs(odom.pose.pose.orientation.z ** 2 + odom.pose.pose.orientation.w ** 2 - 1) < 1e-9
    msgdef = ts.generate_msgdef(R.ODOMETRY, ros_version=2)[0]
    other = generate_dynamic(R.ODOMETRY, msgdef)[R.ODOMETRY](raw)  # a second, independent CDR reader
    assert other.pose.pose.position.x == odom.pose.pose.position.x
    assert other.child_frame_id == "base_link" and list(other.pose.covariance) == list(odom.pose.covariance)
    rng = ts.deserialize_cdr(got["range"][-1].payload.to_bytes(), R.RANGE)
    assert rng.header.frame_id == "ir_0" and (rng.range >= 0)
    rdef = ts.generate_msgdef(R.RANGE, ros_version=2)[0]
    assert generate_dynamic(R.RANGE, rdef)[R.RANGE](got["range"][-1].payload.to_bytes()).radiation_type == 1

    # pub: a Twist as rmw_zenoh sends it; the robot drives, then stops when cmd_vel stops (0.5 s)
    T = ts.types
    twist = T[R.TWIST](linear=T["geometry_msgs/msg/Vector3"](x=0.1, y=0.0, z=0.0),
                       angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.5))
    twist_hash = R.NO_HASH if cfg.distro == "humble" else ts.hash_rihs01(R.TWIST)
    pub = ros.declare_publisher(R.data_key(0, "/robot1/cmd_vel", R.TWIST, twist_hash))
    pub.put(bytes(ts.serialize_cdr(twist, R.TWIST)), attachment=R.attachment(1, 0, bytes(16)))
    # (the decision of a cycle that ran after the command arrived: the agent's mode changes first)
    assert wait_until(lambda: d.agent.mode == "velocity" and d.agent.velocity == (0.1, 0.5)
                      and d.last_decision is not None and d.last_decision.mode == "velocity")
    left, right = d.last_decision.wheels
    assert right > left and (left + right) / 2 == pytest.approx(0.1)
    assert wait_until(lambda: d.agent.mode == "stop", timeout=10)  # cmd_vel_timeout
    assert any(e["event"] == "joystick_timeout" for e in d.events)
    pub.put(b"\x00\x01\x00\x00garbage", attachment=R.attachment(2, 0, bytes(16)))
    assert wait_until(lambda: d.ros2.rejected == 1) and d.agent.mode == "stop"
    for x in subs:
        x.undeclare()


def test_a_recording_holds_the_ros2_messages_beside_the_json_channels(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from firmware_protocol.profiles import ir_angles_rad
    from robotd.recorder import Recorder

    path = tmp_path / "run.mcap"
    rec = Recorder(str(path), config={}, seed=0)
    d = Daemon(SimBackend("one-room"), name="rr", rate_hz=50, recorder=rec)
    bus = Bus("rr", C.ZenohConfig(listen=(f"tcp/127.0.0.1:{free_port()}",)), map_provider=d.map_json)
    d.bus = bus
    prof = d.backend.profile
    d.ros2 = R.Ros2Node(bus.session, C.Ros2Config(enabled=True), ir_angles_deg=[0.0, 90.0],
                        ir_range_m=R.IrRange(prof.ir_max, 0.03), wheel_base_m=d.agent.body.wheel_base_m,
                        on_command=lambda cmd: None)
    d.ros2.tap = rec.ros2
    assert len(ir_angles_rad(prof)) >= 2
    d.start()
    d.run(max_cycles=20)
    d.ros2.close()
    bus.close()
    rec.close()
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        odom = [m for _, _, _, m in reader.iter_decoded_messages(topics=["/odom"])]
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    schemas = {s.name: s.encoding for s in summary.schemas.values()}
    encodings = {c.topic: c.message_encoding for c in summary.channels.values()}
    assert schemas[R.ODOMETRY] == "ros2msg" and encodings["/odom"] == "cdr" and encodings["/ir/range_1"] == "cdr"
    assert encodings["/state"] == "json"  # beside robotd's own channels
    assert len(odom) >= 19 and odom[-1].child_frame_id == "base_link"
