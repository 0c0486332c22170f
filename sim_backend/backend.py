"""The simulator as an in-process backend: a Base, a compass and a camera on a world.

This is the fast path (``robotd run --backend sim``, experiments): no serial
port, and simulated time advances only when :meth:`Simulation.step` is called,
so it may run faster than real time. :class:`SimBase` implements the same
:class:`drivers.base.Base` interface as the real bases and quantises speeds to
the profile's D units as the firmware would; its deadman runs on simulated time.
"""

from __future__ import annotations

import time

import numpy as np

from drivers.base import Base, BaseStatus
from drivers.camera import CameraStatus, Frame
from drivers.compass import CompassSample, CompassStatus
from firmware_protocol.compass import CompassReading
from firmware_protocol.profiles import Profile, get_profile

from .body import Animats, BodyNoise
from .camera import MirrorGeometry, PanoramicCamera
from .world import World


class Simulation:
    def __init__(
        self,
        world: World | str = "one-room",
        profile: Profile | str = "koala",
        n: int = 1,
        *,
        poses: np.ndarray | None = None,
        noise: BodyNoise | None = None,
        seed: int = 0,
        geometry: MirrorGeometry | None = None,
        camera: dict | None = None,
    ) -> None:
        """``camera``: options of the :class:`PanoramicCamera` (style, noise_sd, gain, gain_jitter, ...)."""
        self.world = world if isinstance(world, World) else World.load(world)
        self.profile = profile if isinstance(profile, Profile) else get_profile(profile)
        self.animats = Animats(self.world, self.profile, n, poses, noise, seed)
        self.seed = seed
        self._geometry = geometry
        self._camera_options = dict(camera or {})
        self._camera_model: PanoramicCamera | None = None
        self._bases: dict[int, SimBase] = {}
        self._sensed: dict[str, object] = {}
        self._sensed_at: bytes = b""

    def _once(self, what: str, read):
        """One reading per sensor per instant for all animats: with n animats each read through its own
        base/compass must not cast n times the rays, nor draw the sensor noise n times."""
        key = self.animats.pose.tobytes() + np.float64(self.animats.t).tobytes()
        if key != self._sensed_at:
            self._sensed, self._sensed_at = {}, key
        if what not in self._sensed:
            self._sensed[what] = read()
        return self._sensed[what]

    def proximity(self) -> np.ndarray:
        return self._once("ir", self.animats.proximity)

    def compass_heading(self) -> np.ndarray:
        return self._once("compass", self.animats.compass_heading)

    @property
    def t(self) -> float:
        return self.animats.t

    def step(self, dt: float) -> None:
        for base in self._bases.values():
            base._check_deadman(self.t + dt)
        self.animats.step(dt)

    def camera_model(self) -> PanoramicCamera:
        if self._camera_model is None:
            self._camera_model = PanoramicCamera(self.world, self._geometry, seed=self.seed, **self._camera_options)
        return self._camera_model

    def base(self, i: int = 0, deadman_s: float | None = 0.5) -> SimBase:
        b = SimBase(self, i, deadman_s)
        self._bases[i] = b
        return b

    def compass(self, i: int = 0) -> SimCompass:
        return SimCompass(self, i)

    def camera(self, i: int = 0) -> SimCamera:
        return SimCamera(self, i)

    def landmarks(self, i: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Abstract-landmark mode: (ids, azimuths in degrees from north) recognised by animat ``i``."""
        seen, az = self._once("landmarks", self.animats.landmark_sightings)
        return self.world.landmark_ids[seen[i]], az[i, seen[i]]


class SimBase(Base):
    def __init__(self, sim: Simulation, index: int = 0, deadman_s: float | None = 0.5) -> None:
        self.sim, self.index, self.deadman_s = sim, index, deadman_s
        self.profile = sim.profile
        self._connected = False
        self._last_cmd_t = sim.t
        self.units = (0, 0)
        self.counters = {"commands": 0, "clamped": 0, "deadman_stops": 0}

    def connect(self, start_timeout_s: float = 20.0, on_retry=None) -> None:
        self._connected = True  # (a simulated base always answers its handshake)
        self._apply(0, 0)
        self.reset_encoders()

    def _apply(self, left: int, right: int) -> None:
        self.units = (left, right)
        p = self.profile
        self.sim.animats.wheels[self.index] = (p.units_to_mps(left), p.units_to_mps(right))

    def set_speed(self, left_mps: float, right_mps: float) -> None:
        left, right, scaled = self.profile.wheel_units(left_mps, right_mps)
        self.counters["clamped"] += scaled
        self.counters["commands"] += 1
        self._last_cmd_t = self.sim.t
        self._apply(left, right)

    def stop(self) -> None:
        self._last_cmd_t = self.sim.t
        self._apply(0, 0)

    def _check_deadman(self, t: float) -> None:
        if self.deadman_s and self.units != (0, 0) and t - self._last_cmd_t > self.deadman_s:
            self._apply(0, 0)
            self.counters["deadman_stops"] += 1

    def reset_encoders(self) -> None:
        self._offset = self.sim.animats.pulses[self.index].copy()

    def read_encoders(self) -> tuple[int, int]:
        c = np.trunc(np.round(self.sim.animats.pulses[self.index] - self._offset, 6))
        return int(c[0]), int(c[1])

    def read_ir(self) -> list[int]:
        return self.sim.proximity()[self.index].tolist()

    def close(self) -> None:
        self._apply(0, 0)
        self._connected = False

    def status(self) -> BaseStatus:
        return BaseStatus(ok=self._connected, reason="" if self._connected else "not connected",
                          firmware="sim", counters=dict(self.counters))


class SimCompass:
    """Same reading interface as :class:`drivers.compass.Compass`; times are simulated seconds."""

    def __init__(self, sim: Simulation, index: int = 0) -> None:
        self.sim, self.index = sim, index

    def latest(self) -> CompassSample:
        h = float(self.sim.compass_heading()[self.index])
        return CompassSample(CompassReading(round(h, 1) % 360.0, sentence="SIM"), self.sim.t)

    def read(self, timeout: float = 0.0) -> CompassSample:
        return self.latest()

    def status(self) -> CompassStatus:
        return CompassStatus(True)

    def close(self) -> None:
        pass


class SimCamera:
    """Same frame interface as :class:`drivers.camera.Camera`, rendered on demand at the current pose."""

    def __init__(self, sim: Simulation, index: int = 0) -> None:
        self.sim, self.index = sim, index
        self._cache: Frame | None = None
        self._seq = 0
        self.occluder: tuple[float, float] | None = None  # (world azimuth, half width) of an object in view

    def latest(self) -> Frame:
        if self._cache is None or self._cache.t != self.sim.t:
            a = self.sim.animats
            x, y, th = a.pose[self.index]
            self._seq += 1
            # the frame is taken as the robot moves (PanoramicCamera.exposure_s)
            img = self.sim.camera_model().render(x, y, th, frame=self._seq, occluder=self.occluder,
                                                 turn_rate=float(a.turn_rates()[self.index]))
            self._cache = Frame(img, self.sim.t, self._seq, time.time())
        return self._cache

    def status(self) -> CameraStatus:
        return CameraStatus(True, "ok")

    def close(self) -> None:
        pass
