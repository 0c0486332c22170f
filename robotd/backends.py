"""What the loop drives: the simulator, or a real base with its compass and camera.

Both give the loop the same three things each cycle: ``sense()`` (the readings
of the cycle, with ``None`` for whatever is lost), ``act(wheels)``, and
``advance(dt)`` (the simulator's clock; a no-op on hardware). Faults are
readings, not exceptions: a lost base reads ``encoders=None`` and its motors
were stopped by the driver; a lost camera or compass reads ``None``.
"""

from __future__ import annotations

import collections

from drivers.errors import DriverError, LinkLost, RequestFailed
from firmware_protocol.profiles import PROFILES as _PROFILES

from .cycle import Readings

__all__ = ["BACKENDS", "HardwareBackend", "Readings", "SimBackend"]


class SimBackend:
    """The in-process simulator (``sim_backend.backend.Simulation``), abstract landmarks or camera frames."""

    kind = "sim"

    def __init__(self, world: str = "one-room", profile: str = "koala", seed: int = 0, vision: bool = False,
                 deadman_s: float = 0.5, *, sim=None, index: int = 0, noise=None, camera: dict | None = None) -> None:
        """One simulated robot; ``sim``/``index``: animat ``index`` of a shared (batched) simulation, whose
        clock the caller advances once per cycle for all of them; ``camera``: the simulated camera's options
        (``sim_backend.camera.PanoramicCamera``: exposure_s, noise_sd, ...)."""
        from sim_backend.backend import Simulation

        self.sim = sim if sim is not None else Simulation(world, profile, 1, seed=seed, noise=noise, camera=camera)
        self.index = index
        self.profile = self.sim.profile
        self.base = self.sim.base(index, deadman_s=deadman_s or None)
        self.compass = self.sim.compass(index)
        self.camera = self.sim.camera(index) if vision else None
        self.vision = vision

    def connect(self, on_retry=None) -> str:
        self.base.connect()
        return f"simulated {self.profile.name} in {self.sim.world.name}"

    def sense(self) -> Readings:
        sim, i = self.sim, self.index
        r = Readings(self.base.read_encoders(), self.base.read_ir(), self.compass.latest().reading.heading_deg,
                     on_source=sim.world.source_at(sim.animats.pose[i:i + 1, :2])[0],
                     true_xy=(float(sim.animats.pose[i, 0]), float(sim.animats.pose[i, 1])))
        if self.camera is not None:
            r.frame = self.camera.latest().image
        else:
            r.landmark_ids = sim.landmarks(i)
        return r

    def act(self, wheels: tuple[float, float]) -> None:
        self.base.set_speed(*wheels)

    def advance(self, dt: float) -> None:
        self.sim.step(dt)

    def stop(self) -> None:
        self.base.stop()

    def close(self) -> None:
        self.base.close()

    def status(self) -> dict:
        st = self.base.status()
        x, y, th = self.sim.animats.pose[self.index]
        return {"ok": st.ok, "reason": st.reason, "firmware": st.firmware, "counters": st.counters,
                "true_pose": [round(float(x), 3), round(float(y), 3), round(float(th), 3)]}


class HardwareBackend:
    """A K-Team base on a serial/CAN port, with an optional compass and camera."""

    kind = "hardware"

    def __init__(self, profile: str, port: str, *, deadman_s: float = 0.5, timeout_s: float = 0.1,
                 retries: int = 2, baudrate: int = 0, compass=None, camera=None, listener=None,
                 vision: bool | None = None, start_timeout_s: float = 20.0) -> None:
        """``vision``: the robot runs the vision stage (the default when a camera is given); without a
        camera it reports the camera missing, as a missing compass is reported."""
        from drivers import open_base

        if port.lower().startswith("replay://"):
            import sim_backend  # noqa: F401  (registers the replay:// handler with pyserial)
        # The driver's own events (base_ready, base_counters_reset, ...) come from its threads; the loop takes
        # them each cycle (drain_events) and publishes them.
        self._events: collections.deque[tuple[str, str]] = collections.deque(maxlen=100)

        def on_event(kind: str, detail: str) -> None:
            self._events.append((kind, detail))
            if listener is not None:
                listener(kind, detail)

        options = {"timeout": timeout_s, "retries": retries, "deadman_s": deadman_s or None, "listener": on_event}
        if baudrate:
            options["baudrate"] = baudrate
        self.base = open_base(profile, port, **options)
        self.start_timeout_s = start_timeout_s
        self.link_s_per_cycle = 0.0  # measured at start: what one cycle's requests cost on this line
        self.link_description = ""
        self.profile = self.base.profile
        self.compass = compass
        self.camera = camera
        self.vision = camera is not None if vision is None else vision
        self._last_ir: list[int] | None = None

    def connect(self, on_retry=None) -> str:
        self.base.connect(start_timeout_s=self.start_timeout_s, on_retry=on_retry)
        self._probe_link()
        if self.compass is not None:
            self.compass.start()
        if self.camera is not None:
            self.camera.start()
        return f"{self.profile.name} on {self.base.link.name}, firmware {self.base.firmware}"

    PROBE_CYCLES = 3  # recorded with the run: replay sends the same requests at start

    def drain_events(self) -> list[tuple[str, str]]:
        out = []
        while self._events:
            out.append(self._events.popleft())
        return out

    def _probe_link(self) -> None:
        """Time a cycle's requests a few times (the driver's ``time_cycle_requests``): a slow line shows
        here, before the loop finds out by overrunning every cycle."""
        seconds = self.base.time_cycle_requests(self.PROBE_CYCLES)
        if seconds is None:
            return
        self.link_s_per_cycle = seconds
        settings = getattr(self.base.link, "settings", None)
        at = f" at {settings.baudrate} baud" if settings is not None else ""
        self.link_description = (f"{self.base.link.name}{at}: {1e3 * self.link_s_per_cycle:.0f} ms for a cycle's "
                                 "3 requests, measured at start")

    def sense(self) -> Readings:
        faults: dict[str, str] = {}
        try:
            enc = self.base.read_encoders()
            ir = self.base.read_ir()
        except (LinkLost, RequestFailed, DriverError) as e:
            enc, ir = None, None
            faults["base"] = str(e)
        heading = None
        if self.compass is not None:
            st = self.compass.status()
            sample = self.compass.latest()
            if st.ok and sample is not None:
                heading = sample.reading.heading_deg
            else:
                faults["compass"] = st.reason or "no reading"
        else:
            faults["compass"] = "no compass configured"
        frame = None
        if self.camera is None and self.vision:
            faults["camera"] = "no camera configured ([camera] source)"
        if self.camera is not None:
            st = self.camera.status()
            f = self.camera.latest()
            if st.ok and f is not None:
                frame = f.image
            else:
                faults["camera"] = st.reason or st.state
        return Readings(enc, ir, heading, frame=frame, faults=faults)

    def act(self, wheels: tuple[float, float]) -> None:
        try:
            self.base.set_speed(*wheels)
        except (LinkLost, RequestFailed):
            pass  # reported by the next sense(); the driver has stopped the motors

    def advance(self, dt: float) -> None:
        pass

    def stop(self) -> None:
        try:
            self.base.stop()
        except (LinkLost, RequestFailed):
            pass

    def close(self) -> None:
        self.base.close()  # D,0,0 first, always
        if self.compass is not None:
            self.compass.close()
        if self.camera is not None:
            self.camera.close()

    def status(self) -> dict:
        st = self.base.status()
        return {"ok": st.ok, "reason": st.reason, "firmware": st.firmware, "counters": st.counters}


# The backend registry (python-can's BACKENDS way): the config validation and the CLI read the names from here.
BACKENDS: dict[str, type] = {"sim": SimBackend, **dict.fromkeys(_PROFILES, HardwareBackend)}
