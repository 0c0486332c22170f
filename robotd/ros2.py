"""ROS 2 topics over zenoh, on the wire as rmw_zenoh writes them: no ROS install (``[ros2]``, ``robotd[ros2]``).

rmw_zenoh (ros2/rmw_zenoh, ``docs/design.md``) maps a ROS 2 topic onto one zenoh key, and the ROS graph
(``ros2 topic list``, ``ros2 node list``) onto liveliness tokens:

- data key: ``<domain>/<fully qualified name, no leading '/'>/<DDS type>/<type hash>``, e.g.
  ``0/robot1/odom/nav_msgs::msg::dds_::Odometry_/RIHS01_3cc9...``; Humble has no type hashes
  (``TypeHashNotSupported``);
- node token ``@ros2_lv/<domain>/<session id>/<node id>/<node id>/NN/<enclave>/<namespace>/<node>``, and per
  publisher (MP) or subscription (MS) ``.../<node id>/<entity id>/MP/<enclave>/<namespace>/<node>/<topic>/
  <DDS type>/<hash>/<qos>``, names "mangled" (``/`` -> ``%``; empty -> ``%``);
- QoS ``rel:dur:hist,depth:dl_s,dl_ns:ls_s,ls_ns:liv,lease_s,lease_ns``, fields at rmw_zenoh's defaults
  (RELIABLE, VOLATILE, KEEP_LAST 42) left empty: reliable depth 10 is ``::,10:,:,:,,``;
- payload: CDR with its 4-byte encapsulation header (little endian); with every sample an attachment
  of 33 bytes, ``int64 sequence, int64 source time (ns since the epoch), uint8 16, 16-byte GID``
  (a subscription drops samples without it).

Published: ``odom`` (nav_msgs/Odometry: the daemon's dead reckoning, frames odom -> base_link, twist from the
wheel speeds, covariance), ``tf`` (tf2_msgs/TFMessage, the same transform) and ``ir/range_<i>``
(sensor_msgs/Range, BEST_EFFORT depth 5, the range from the IR reading by the profile's reflectance curve).
Subscribed: ``cmd_vel`` (geometry_msgs/Twist, or TwistStamped), which becomes a velocity command for the loop
with the daemon's own validation, and expires after ``[robot] joystick_timeout_s`` (diff_drive's
``cmd_vel_timeout``, 0.5 s). CDR through ``rosbags``' typestores (the distro's own message layouts).
"""

from __future__ import annotations

import functools
import itertools
import logging
import math
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from .commands import CommandError, parse
from .config import Ros2Config
from .errors import UsageError

log = logging.getLogger("robotd.ros2")

ODOMETRY, TF, RANGE = "nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage", "sensor_msgs/msg/Range"
TWIST, TWIST_STAMPED = "geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"
NO_HASH = "TypeHashNotSupported"  # Humble: no type hashes in keys or tokens
RELIABLE, BEST_EFFORT = 1, 2


def typestore(distro: str):
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise UsageError("[ros2] needs rosbags for CDR: pip install 'robotd[ros2]'") from None
    return get_typestore({"jazzy": Stores.ROS2_JAZZY, "humble": Stores.ROS2_HUMBLE}[distro])


# -- names, keys and tokens (design.md) -----------------------------------------------------------------
def dds_type(ros_type: str) -> str:
    """``nav_msgs/msg/Odometry`` -> ``nav_msgs::msg::dds_::Odometry_``."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def mangle(name: str) -> str:
    return name.replace("/", "%") if name else "%"


def qualified(namespace: str, topic: str) -> str:
    """The fully qualified topic name: ``/robot1`` + ``odom`` -> ``/robot1/odom``."""
    return f"{namespace.rstrip('/')}/{topic.strip('/')}"


def qos(reliability: int = RELIABLE, depth: int = 42) -> str:
    """The QoS chunk with rmw_zenoh's defaults (RELIABLE, VOLATILE, KEEP_LAST 42) left empty."""
    rel = "" if reliability == RELIABLE else str(reliability)
    return f"{rel}::,{'' if depth == 42 else depth}:,:,:,,"


def data_key(domain: int, fq_name: str, ros_type: str, type_hash: str) -> str:
    return f"{domain}/{fq_name.strip('/')}/{dds_type(ros_type)}/{type_hash}"


def node_token(domain: int, zid: str, node_id: int, namespace: str, node: str, enclave: str = "") -> str:
    return f"@ros2_lv/{domain}/{zid}/{node_id}/{node_id}/NN/{mangle(enclave)}/{mangle(namespace)}/{node}"


def entity_token(domain: int, zid: str, node_id: int, entity_id: int, kind: str, namespace: str, node: str,
                 fq_name: str, ros_type: str, type_hash: str, qos_chunk: str, enclave: str = "") -> str:
    if kind not in ("MP", "MS", "SS", "SC"):
        raise ValueError(f"entity kind {kind!r}")
    return (f"@ros2_lv/{domain}/{zid}/{node_id}/{entity_id}/{kind}/{mangle(enclave)}/{mangle(namespace)}/{node}/"
            f"{mangle(fq_name)}/{dds_type(ros_type)}/{type_hash}/{qos_chunk}")


def attachment(seq: int, stamp_ns: int, gid: bytes) -> bytes:
    """rmw_zenoh's per-sample attachment: sequence, source time, GID length (16) and GID, little endian."""
    if len(gid) != 16:
        raise ValueError("a GID is 16 bytes")
    return struct.pack("<qqB", seq, stamp_ns, 16) + gid


class IrRange:
    """An IR reflectance reading -> metres, by ``reading = ir_max / (1 + (d / half_m)^2)`` (the simulator's
    curve; a real sensor's depends on the surface: calibrate ``[ros2] ir_half_range_m`` on the robot). Below
    ``floor`` (the reading's noise) nothing is in range: +inf, as REP 117 says for a ranger seeing nothing."""

    def __init__(self, ir_max: int, half_m: float, floor: float = 5.0) -> None:
        self.ir_max, self.half_m, self.floor = float(ir_max), half_m, floor
        self.limits = (0.0, self(floor + 1e-9))

    def __call__(self, reading: float) -> float:
        if reading < self.floor:
            return math.inf
        return self.half_m * math.sqrt(max(self.ir_max / min(float(reading), self.ir_max) - 1.0, 0.0))


# -- the daemon's side ---------------------------------------------------------------------------------
@dataclass
class _Topic:
    name: str  # the fully qualified topic name
    publisher: zenoh.Publisher
    ros_type: str
    gid: bytes
    token: object
    seq: itertools.count


def _stamp(ts, ns: int):
    return ts.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


class Ros2Node:
    """One ROS 2 node on the daemon's zenoh session: ``publish(state)`` each cycle, commands from ``cmd_vel``
    handed to ``on_command`` (the loop's queue), as a ``robotd.commands`` command."""

    def __init__(self, session: zenoh.Session, cfg: Ros2Config, *, ir_angles_deg, ir_range_m: IrRange,
                 wheel_base_m: float, on_command: Callable) -> None:
        import hashlib

        import numpy as np

        self.np = np
        self.cfg, self.session = cfg, session
        self.ts = typestore(cfg.distro)
        self.ir_angles = list(ir_angles_deg)
        self.ir_range_m, self.wheel_base = ir_range_m, wheel_base_m
        self.on_command = on_command
        # (topic, ROS type, its ros2msg definition, CDR bytes, stamp ns) of each message published: the recorder
        self.tap: Callable[[str, str, str, bytes, int], None] | None = None
        self._msgdefs: dict[str, str] = {}
        self.zid = str(session.info.zid())
        self.node_id, self._next_entity = 0, itertools.count(10)
        self.received = self.rejected = 0
        self._node_token = session.liveliness().declare_token(
            node_token(cfg.domain_id, self.zid, self.node_id, cfg.namespace, cfg.node))
        self._gid = lambda key: hashlib.blake2b(key.encode(), digest_size=16).digest()  # any 16 bytes per entity
        self.topics = {"odom": self._publisher("odom", ODOMETRY, qos(RELIABLE, 10)),
                       "tf": self._publisher("tf", TF, qos(RELIABLE, 100))}
        for i in range(len(self.ir_angles)):
            self.topics[f"ir{i}"] = self._publisher(f"ir/range_{i}", RANGE, qos(BEST_EFFORT, 5))
        self._subs: list = []
        self._sub_tokens: list = []
        for ros_type in (TWIST, TWIST_STAMPED):
            self._subscribe("cmd_vel", ros_type)
        self._last: tuple[float, float, float] | None = None  # (x, y, theta) of the last odometry

    def type_hash(self, ros_type: str) -> str:
        return NO_HASH if self.cfg.distro == "humble" else self.ts.hash_rihs01(ros_type)

    def _publisher(self, topic: str, ros_type: str, qos_chunk: str) -> _Topic:
        c = self.cfg
        fq, h = qualified(c.namespace, topic), self.type_hash(ros_type)
        token = entity_token(c.domain_id, self.zid, self.node_id, next(self._next_entity), "MP", c.namespace,
                             c.node, fq, ros_type, h, qos_chunk)
        pub = self.session.declare_publisher(data_key(c.domain_id, fq, ros_type, h))
        return _Topic(fq, pub, ros_type, self._gid(token), self.session.liveliness().declare_token(token),
                      itertools.count(1))

    def _subscribe(self, topic: str, ros_type: str) -> None:
        c = self.cfg
        fq, h = qualified(c.namespace, topic), self.type_hash(ros_type)
        token = entity_token(c.domain_id, self.zid, self.node_id, next(self._next_entity), "MS", c.namespace,
                             c.node, fq, ros_type, h, qos(RELIABLE, 10))
        self._sub_tokens.append(self.session.liveliness().declare_token(token))
        # any hash chunk: a publisher of another distro (or Humble's TypeHashNotSupported) still reaches us
        key = f"{c.domain_id}/{fq.strip('/')}/{dds_type(ros_type)}/*"
        self._subs.append(self.session.declare_subscriber(key, functools.partial(self._on_twist, ros_type=ros_type)))

    def _put(self, t: _Topic, msg, stamp_ns: int) -> None:
        raw = bytes(self.ts.serialize_cdr(msg, t.ros_type))
        t.publisher.put(raw, attachment=attachment(next(t.seq), stamp_ns, t.gid))
        if self.tap is not None:
            if t.ros_type not in self._msgdefs:
                self._msgdefs[t.ros_type] = self.ts.generate_msgdef(t.ros_type, ros_version=2)[0]
            self.tap(t.name, t.ros_type, self._msgdefs[t.ros_type], raw, stamp_ns)

    # -- out: the state ---------------------------------------------------------------------------
    def publish(self, state: dict, period_s: float) -> None:
        T, np = self.ts.types, self.np
        now = time.time_ns()
        stamp = _stamp(self.ts, now)
        p = state["pose"]
        x, y, th = float(p["x"]), float(p["y"]), float(p["theta"])
        left, right = state["wheels"]  # commanded wheel speeds (m/s): the twist the base is asked for
        v, w = (left + right) / 2.0, (right - left) / self.wheel_base
        Vector3, Quaternion = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
        q = Quaternion(x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2))
        header = T["std_msgs/msg/Header"](stamp=stamp, frame_id="odom")
        pose_cov = np.diag([0.01, 0.01, 1e6, 1e6, 1e6, 0.03]).reshape(-1)  # planar: z, roll, pitch unknown
        twist_cov = np.diag([0.005, 1e6, 1e6, 1e6, 1e6, 0.02]).reshape(-1)
        odom = T[ODOMETRY](
            header=header, child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                                 orientation=q), covariance=pose_cov),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T[TWIST](linear=Vector3(x=v, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=w)),
                covariance=twist_cov))
        self._put(self.topics["odom"], odom, now)
        tf = T[TF](transforms=[T["geometry_msgs/msg/TransformStamped"](
            header=header, child_frame_id="base_link",
            transform=T["geometry_msgs/msg/Transform"](translation=Vector3(x=x, y=y, z=0.0), rotation=q))])
        self._put(self.topics["tf"], tf, now)
        ir = state.get("ir")
        if ir is None:
            return
        Range = T[RANGE]
        fields = {f for f, _ in Range.__dataclass_fields__.items()}
        lo, hi = self.ir_range_m.limits
        for i, reading in enumerate(ir[: len(self.ir_angles)]):
            kw = dict(header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=f"ir_{i}"), radiation_type=1,
                      field_of_view=math.radians(30.0), min_range=lo, max_range=hi,
                      range=float(self.ir_range_m(reading)))
            if "variance" in fields:  # Iron and later (Jazzy); Humble's Range has none
                kw["variance"] = 0.0
            self._put(self.topics[f"ir{i}"], Range(**kw), now)

    # -- in: cmd_vel -------------------------------------------------------------------------------
    def _on_twist(self, sample, ros_type: str) -> None:
        try:
            msg = self.ts.deserialize_cdr(bytes(sample.payload.to_bytes()), ros_type)
            twist = msg.twist if ros_type == TWIST_STAMPED else msg
            cmd = parse({"mode": "velocity", "linear_mps": float(twist.linear.x),
                         "angular_rps": float(twist.angular.z)})
        except CommandError as e:
            self.rejected += 1
            log.warning("cmd_vel rejected: %s", e)
            return
        except Exception as e:  # bytes that are not this message: counted and said, never a crash
            self.rejected += 1
            log.warning("cmd_vel: unreadable %s (%s)", ros_type, type(e).__name__)
            return
        self.received += 1
        self.on_command(cmd)

    def close(self) -> None:
        for thing in [*self._subs, *self._sub_tokens, *(t.token for t in self.topics.values()),
                      *(t.publisher for t in self.topics.values()), self._node_token]:
            try:
                thing.undeclare()
            except Exception:
                pass
