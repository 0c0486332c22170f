"""The daemon's configuration: a TOML file (``/etc/robotd/robotd.toml``) read with ``tomllib`` into dataclasses.

Every key is checked: an unknown key, a wrong type or a value out of range is a
:class:`ConfigError` naming the table and key. Command-line options override
the file; ``robotd config check FILE`` prints the effective configuration.

    [robot]
    name = "robot"            # zenoh keys live under robot/<name>/
    backend = "sim"           # sim | koala | labo3 | khepera
    port = ""                 # the base's serial device or URL (hardware backends)
    world = "one-room"        # sim backend: preset or world file
    rate_hz = 20.0
    state_dir = ""            # where the learned map is loaded from and saved to ("" = not kept)
    save_every_s = 60.0
    seed = 0
    joystick_timeout_s = 0.5  # joystick commands expire: resend faster than this (0 = never)

    [base]                    # deadman_s, timeout_s, retries, baudrate (0 = the profile's), start_timeout_s
    [compass]                 # port ("" = none), format, mode, baudrate; tolerance_deg = 8.0: the compass
                              # error the place cells take out of a view (about twice its stated accuracy);
                              # search_deg = 45.0: how far beyond it a view's own rotation is looked for
                              # (a compass that errs near steel; 0, or not above tolerance_deg = not);
                              # calibrate = true: the compass's deviation curve is measured by the camera
                              # while the robot turns, and taken out once known (and over 2 degrees)
    [camera]                  # source ("" = none); landmarks = "vision" (the paper's: camera images) or
                              # "abstract" (simulator only: exact landmark ids, with abstract_miss and
                              # abstract_azimuth_noise_deg as realistic noise); the old vision = true/false
                              # is still read; mirror_width, mirror_height, mirror_cx, mirror_cy,
                              # mirror_r_inner, mirror_r_outer: where the mirror sits in the frame (pixels);
                              # exposure_ms = 0: the camera's exposure time (0 = not known); with it, frames
                              # taken while turning fast teach the model nothing (the simulator blurs them)
    [zenoh]                   # listen, connect, config_file, publish_every, and [zenoh.extra] passed through
    [metrics]
    listen = ""               # "127.0.0.1:9108": a Prometheus /metrics endpoint ("" = none; robotd[metrics])
    [ros2]                    # enabled = true: ROS 2 topics as rmw_zenoh's (robotd[ros2]); domain_id, namespace,
                              # distro = "jazzy" | "humble"; robotd then connects to the rmw_zenoh router on 7447
    [model.motivation]        # the model's parameters other than their defaults, a [model.SECTION] table each
    source_cells = false      # (the fields of robotd/model/params.py, as `experiment --param SECTION.FIELD=V`
                              # takes them); the ones a table above sets (the compass's tolerance, search and
                              # calibration, the camera's exposure) are refused here
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from firmware_protocol.compass import FORMATS as COMPASS_FORMATS

from .backends import BACKENDS as _BACKENDS
from .errors import UsageError
from .model.params import CompassCalibrationParams, MirrorParams, ModelParams, PlaceParams

BACKENDS = tuple(_BACKENDS)  # the registry in robotd.backends


class ConfigError(UsageError):
    """A bad configuration value; the message names the table and key."""


@dataclass(frozen=True)
class RobotConfig:
    name: str = "robot"
    backend: str = "sim"
    port: str = ""
    world: str = "one-room"
    rate_hz: float = 20.0
    state_dir: str = ""
    save_every_s: float = 60.0
    seed: int = 0
    joystick_timeout_s: float = 0.5  # a joystick heading holds this long without a new command (0: forever)


@dataclass(frozen=True)
class BaseConfig:
    deadman_s: float = 0.5
    timeout_s: float = 0.1
    retries: int = 2
    baudrate: int = 0
    start_timeout_s: float = 20.0  # a handshake garbled by line noise is tried again for this long at start


@dataclass(frozen=True)
class CompassConfig:
    port: str = ""
    format: str = "hmr3000"
    mode: str = "stream"
    baudrate: int = 19200
    # the compass error the place cells take out of a view (model.params.PlaceParams.compass_tolerance_deg):
    # about twice the compass's stated accuracy (a cell is learned with one reading, recognised with another)
    tolerance_deg: float = PlaceParams.compass_tolerance_deg
    # how far beyond it a view's own rotation is looked for (PlaceParams.compass_search_deg; 0: not)
    search_deg: float = PlaceParams.compass_search_deg
    # the compass's deviation curve learned from the camera (model.compass_calibration)
    calibrate: bool = CompassCalibrationParams.calibrate

    def model_params(self, mp: ModelParams | None = None) -> ModelParams:
        """``mp`` (default: the model's defaults) with this compass's tolerance and calibration (the daemon's
        and its replay's)."""
        mp = ModelParams() if mp is None else mp
        return replace(mp, place=replace(mp.place, compass_tolerance_deg=self.tolerance_deg,
                                         compass_search_deg=self.search_deg),
                       compass=replace(mp.compass, calibrate=self.calibrate))


LANDMARK_MODES = ("vision", "abstract")


@dataclass(frozen=True)
class CameraConfig:
    source: str = ""
    landmarks: str = "vision"
    abstract_miss: float = 0.0  # abstract mode: chance a visible landmark is not recognised in a cycle
    abstract_azimuth_noise_deg: float = 0.0  # abstract mode: noise on each landmark's azimuth
    # where the mirror's image sits in the camera's frame (pixels; calibrate on the robot): the frame's size, the
    # mirror's centre, and the radii the panorama is unwrapped between (inside r_inner the camera sees itself)
    mirror_width: int = MirrorParams.width
    mirror_height: int = MirrorParams.height
    mirror_cx: float = MirrorParams.cx
    mirror_cy: float = MirrorParams.cy
    mirror_r_inner: float = MirrorParams.r_inner
    mirror_r_outer: float = MirrorParams.r_outer
    # the camera's exposure time, ms (0: not known): a frame is exposed while the robot turns, and one smeared by
    # more than vision.max_blur_columns teaches the model nothing (model.params.VisionParams.exposure_ms); the
    # simulator's camera smears its frames by it
    exposure_ms: float = 0.0

    @property
    def vision(self) -> bool:
        return self.landmarks == "vision"

    def model_params(self, mp: ModelParams) -> ModelParams:
        """``mp`` with this camera's exposure time (the daemon's and its replay's)."""
        return replace(mp, vision=replace(mp.vision, exposure_ms=float(self.exposure_ms)))

    def mirror(self) -> MirrorParams:
        """The vision stage's :class:`robotd.model.params.MirrorParams` from these keys."""
        return MirrorParams(self.mirror_width, self.mirror_height, self.mirror_cx, self.mirror_cy,
                            self.mirror_r_inner, self.mirror_r_outer)


@dataclass(frozen=True)
class ZenohConfig:
    listen: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    connect: tuple[str, ...] = ()
    config_file: str = ""
    publish_every: int = 1
    extra: dict = field(default_factory=dict)  # zenoh config keys passed through (auth, TLS, access_control)


@dataclass(frozen=True)
class MetricsConfig:
    listen: str = ""  # host:port of a Prometheus endpoint ("" = none)

    def address(self) -> tuple[str, int] | None:
        """(host, port), or None when off; a bad value raises ValueError saying what is expected."""
        if not self.listen:
            return None
        host, sep, port = self.listen.rpartition(":")
        if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError("host:port, e.g. 127.0.0.1:9108")
        return host.strip("[]"), int(port)


ROS2_DISTROS = ("jazzy", "humble")


@dataclass(frozen=True)
class Ros2Config:
    enabled: bool = False
    domain_id: int = 0  # ROS_DOMAIN_ID
    namespace: str = ""  # e.g. "/robot1": the topics become /robot1/odom, ...
    distro: str = "jazzy"  # message layouts and type hashes: humble has no hashes and an older Range
    node: str = "robotd"  # the ROS node name the topics belong to
    router: str = "tcp/127.0.0.1:7447"  # the rmw_zenoh router (rmw_zenohd) robotd connects to
    ir_half_range_m: float = 0.03  # /ir/range_<i>: the distance at which an IR reading halves (calibrate)


@dataclass(frozen=True)
class Config:
    robot: RobotConfig = field(default_factory=RobotConfig)
    base: BaseConfig = field(default_factory=BaseConfig)
    compass: CompassConfig = field(default_factory=CompassConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    zenoh: ZenohConfig = field(default_factory=ZenohConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    ros2: Ros2Config = field(default_factory=Ros2Config)
    # {"section.field": value}: the model's parameters other than their defaults ([model.SECTION] tables)
    model: dict = field(default_factory=dict)

    def model_params(self) -> ModelParams:
        """The model the daemon runs (and its replay): [model]'s parameters, the compass's tolerance, search
        and calibration, and the camera's exposure."""
        from .sweep import with_params

        return self.camera.model_params(self.compass.model_params(with_params(self.model)))

    def as_dict(self) -> dict:
        return asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.as_dict(), indent=2)


def _section(origin: str, table: str, cls, data: dict):
    if not isinstance(data, dict):
        raise ConfigError(f"{origin}: [{table}] must be a table")
    known = {f.name: f for f in fields(cls)}
    unknown = set(data) - set(known)
    if unknown:
        raise ConfigError(f"{origin}: [{table}] unknown key(s) {sorted(unknown)}; known: {sorted(known)}")
    values = {key: _typed(f"{origin}: [{table}] {key} = {value!r}", getattr(cls(), key), value)
              for key, value in data.items()}
    return cls(**values)


def _typed(where: str, default, value):
    """``value`` as a key whose default is ``default`` takes it; a ConfigError beginning with ``where`` if it is
    not of that type (a default of None, a limit of the model's that is off by default: a number)."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: must be true or false")
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: must be an integer")
    elif isinstance(default, float) or default is None:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ConfigError(f"{where}: must be a number")
        value = float(value)
    elif isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"{where}: must be a string")
    elif isinstance(default, tuple):
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"{where}: must be a list of strings")
        value = tuple(value)
    elif isinstance(default, dict) and not isinstance(value, dict):
        raise ConfigError(f"{where}: must be a table")
    return value


def validate(cfg: Config, origin: str = "config") -> Config:
    r, b, c = cfg.robot, cfg.base, cfg.compass
    checks = [
        (r.backend in BACKENDS, "robot", "backend", r.backend, f"one of {BACKENDS}"),
        (bool(r.name) and "/" not in r.name and "*" not in r.name, "robot", "name", r.name,
         "a non-empty zenoh key chunk (no '/' or '*')"),
        (r.rate_hz > 0 and r.rate_hz <= 200, "robot", "rate_hz", r.rate_hz, "in (0, 200]"),
        (r.save_every_s > 0, "robot", "save_every_s", r.save_every_s, "> 0"),
        (r.seed >= 0, "robot", "seed", r.seed, ">= 0 (it seeds numpy's generators)"),
        (r.joystick_timeout_s >= 0, "robot", "joystick_timeout_s", r.joystick_timeout_s, ">= 0 (0: no timeout)"),
        (r.backend == "sim" or bool(r.port), "robot", "port", r.port, "set for a hardware backend"),
        (b.deadman_s >= 0, "base", "deadman_s", b.deadman_s, ">= 0 (0 disables)"),
        (b.timeout_s > 0, "base", "timeout_s", b.timeout_s, "> 0"),
        (b.retries >= 0, "base", "retries", b.retries, ">= 0"),
        (b.start_timeout_s >= 0, "base", "start_timeout_s", b.start_timeout_s, ">= 0"),
        (b.baudrate >= 0, "base", "baudrate", b.baudrate, ">= 0 (0 = the profile's)"),
        (c.format in COMPASS_FORMATS, "compass", "format", c.format, f"one of {COMPASS_FORMATS}"),
        (c.mode in ("stream", "poll"), "compass", "mode", c.mode, "stream or poll"),
        (0.0 <= c.tolerance_deg <= 45.0, "compass", "tolerance_deg", c.tolerance_deg,
         "in [0, 45] degrees (0: the azimuths as read, Eq. 1)"),
        (0.0 <= c.search_deg <= 90.0, "compass", "search_deg", c.search_deg,
         "in [0, 90] degrees (0: no compass error looked for beyond tolerance_deg)"),
        (cfg.camera.landmarks in LANDMARK_MODES, "camera", "landmarks", cfg.camera.landmarks,
         f"one of {LANDMARK_MODES}"),
        (r.backend == "sim" or cfg.camera.landmarks == "vision", "camera", "landmarks", cfg.camera.landmarks,
         '"vision" on a robot (abstract landmarks exist only in the simulator)'),
        (0.0 <= cfg.camera.abstract_miss < 1.0, "camera", "abstract_miss", cfg.camera.abstract_miss, "in [0, 1)"),
        (0.0 <= cfg.camera.exposure_ms <= 500.0, "camera", "exposure_ms", cfg.camera.exposure_ms,
         "in [0, 500] (milliseconds; 0 = not known)"),
        (cfg.camera.abstract_azimuth_noise_deg >= 0, "camera", "abstract_azimuth_noise_deg",
         cfg.camera.abstract_azimuth_noise_deg, ">= 0"),
        (cfg.camera.mirror_width > 0 and cfg.camera.mirror_height > 0, "camera", "mirror_width",
         (cfg.camera.mirror_width, cfg.camera.mirror_height), "> 0 with mirror_height (the frame's size, pixels)"),
        (0 <= cfg.camera.mirror_cx <= cfg.camera.mirror_width, "camera", "mirror_cx", cfg.camera.mirror_cx,
         f"in [0, mirror_width = {cfg.camera.mirror_width}]"),
        (0 <= cfg.camera.mirror_cy <= cfg.camera.mirror_height, "camera", "mirror_cy", cfg.camera.mirror_cy,
         f"in [0, mirror_height = {cfg.camera.mirror_height}]"),
        (0 < cfg.camera.mirror_r_inner < cfg.camera.mirror_r_outer, "camera", "mirror_r_inner",
         cfg.camera.mirror_r_inner, f"> 0 and below mirror_r_outer = {cfg.camera.mirror_r_outer}"),
        (r.backend != "sim" or cfg.camera.mirror() == CameraConfig().mirror(), "camera", "mirror_*",
         {k: getattr(cfg.camera, k) for k in CameraConfig.__dataclass_fields__ if k.startswith("mirror_")},
         "left as they are with the sim backend (its camera's mirror is fixed)"),
        (cfg.zenoh.publish_every >= 1, "zenoh", "publish_every", cfg.zenoh.publish_every, ">= 1"),
        (0 <= cfg.ros2.domain_id <= 232, "ros2", "domain_id", cfg.ros2.domain_id, "in [0, 232] (ROS_DOMAIN_ID)"),
        (cfg.ros2.distro in ROS2_DISTROS, "ros2", "distro", cfg.ros2.distro, f"one of {ROS2_DISTROS}"),
        (_ros_name(cfg.ros2.namespace, namespace=True), "ros2", "namespace", cfg.ros2.namespace,
         'empty or a ROS namespace ("/robot1": letters, digits, "_" and "/")'),
        (_ros_name(cfg.ros2.node), "ros2", "node", cfg.ros2.node, "a ROS node name (letters, digits, '_')"),
        (cfg.ros2.ir_half_range_m > 0, "ros2", "ir_half_range_m", cfg.ros2.ir_half_range_m, "> 0 metres"),
    ]
    for ok, table, key, value, want in checks:
        if not ok:
            raise ConfigError(f"{origin}: [{table}] {key} = {value!r}: must be {want}")
    try:
        cfg.metrics.address()
    except ValueError as e:
        raise ConfigError(f"{origin}: [metrics] listen = {cfg.metrics.listen!r}: must be {e}") from None
    return cfg


def _ros_name(name: str, namespace: bool = False) -> bool:
    """A ROS 2 node name or (``namespace``) an empty or absolute namespace, by ROS's naming rules."""
    import re

    if namespace:
        return name == "" or re.fullmatch(r"(/[A-Za-z_][A-Za-z0-9_]*)+", name) is not None
    return re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name) is not None


def from_dict(d: dict, origin: str = "config") -> Config:
    tables = {"robot": RobotConfig, "base": BaseConfig, "compass": CompassConfig, "camera": CameraConfig,
              "zenoh": ZenohConfig, "metrics": MetricsConfig, "ros2": Ros2Config}
    unknown = set(d) - set(tables) - {"model"}
    if unknown:
        raise ConfigError(f"{origin}: unknown table(s) {sorted(unknown)}; known: {sorted([*tables, 'model'])}")
    cam = d.get("camera")
    if isinstance(cam, dict) and "vision" in cam:  # robotd 0.1's key
        cam = dict(cam)
        v = cam.pop("vision")
        if not isinstance(v, bool):
            raise ConfigError(f"{origin}: [camera] vision = {v!r}: must be true or false (or use landmarks = ...)")
        cam.setdefault("landmarks", "vision" if v else "abstract")
        d = dict(d, camera=cam)
    parts = {k: _section(origin, k, cls, d.get(k, {})) for k, cls in tables.items()}
    cfg = validate(Config(**parts, model=_model_table(origin, d.get("model", {}))), origin)
    if cfg.model:  # each stage checks its own values: refused here by name, not by the daemon's traceback
        from .sweep import check_params

        try:
            check_params([(k, [v]) for k, v in cfg.model.items()], cfg.camera.landmarks, f"{origin}: [model]")
        except UsageError as e:
            raise ConfigError(str(e)) from None
    return cfg


# the model's parameters that a table above sets: not a second time in [model]
_MODEL_KEYS_SET_ABOVE = {"place.compass_tolerance_deg": "[compass] tolerance_deg",
                         "place.compass_search_deg": "[compass] search_deg",
                         "compass.calibrate": "[compass] calibrate", "vision.exposure_ms": "[camera] exposure_ms"}


def _model_table(origin: str, data) -> dict:
    """``[model.SECTION]`` tables -> ``{"section.field": value}``, each a parameter of robotd/model/params.py
    with a value of its type (what ``experiment --param`` takes)."""
    from .sweep import param_default

    if not isinstance(data, dict):
        raise ConfigError(f"{origin}: [model] must be a table of [model.SECTION] tables")
    out = {}
    for section, table in data.items():
        if not isinstance(table, dict):
            raise ConfigError(f"{origin}: [model] {section} = {table!r}: must be a table ([model.{section}] and "
                              f"its fields, e.g. [model.motivation] source_cells = true)")
        for name, value in table.items():
            key, where = f"{section}.{name}", f"{origin}: [model.{section}] {name}"
            if key in _MODEL_KEYS_SET_ABOVE:
                raise ConfigError(f"{where}: set by {_MODEL_KEYS_SET_ABOVE[key]}, not here")
            try:
                default = param_default(key, where)
            except UsageError as e:
                raise ConfigError(str(e)) from None
            if not isinstance(default, bool | int | float) and default is not None:
                raise ConfigError(f"{where}: a {type(default).__name__} parameter: not set by the config")
            out[key] = _typed(f"{where} = {value!r}", default, value)
    return dict(sorted(out.items()))


def load(path: str | Path | None) -> Config:
    if path is None:
        return Config()
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise ConfigError(f"{p}: cannot read ({e.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{p}: not valid TOML: {e}") from None
    return from_dict(data, str(p))


def ros2_network(cfg: Config) -> Config:
    """With ``[ros2] enabled``, robotd joins the rmw_zenoh network: it connects to the router (``[ros2]
    router``, rmw_zenohd listens on 7447) instead of listening on 7447 itself, unless ``[zenoh] listen`` was
    set to something else. Without ``[ros2]``, the configuration as it is."""
    z = cfg.zenoh
    if not cfg.ros2.enabled or z.listen != ZenohConfig().listen:
        return cfg
    connect = z.connect if cfg.ros2.router in z.connect else (*z.connect, cfg.ros2.router)
    return replace(cfg, zenoh=replace(z, listen=("tcp/127.0.0.1:0",), connect=connect))


def override(cfg: Config, table: str, **values) -> Config:
    """Command-line overrides (None means "not given"), validated like the file."""
    values = {k: v for k, v in values.items() if v is not None}
    if not values:
        return cfg
    new = replace(cfg, **{table: replace(getattr(cfg, table), **values)})
    return validate(new, "command line")
