"""The fixed-rate perception -> plan -> act loop.

Scheduling is on absolute deadlines of the monotonic clock (cycle k is due at
``t0 + k * period``), not ``sleep(period)``, so time spent computing does not
accumulate as drift; a cycle that ends after the next deadline is an overrun and
the schedule skips ahead instead of bursting. Per cycle: read sensors (the
camera is captured in its own thread by its driver), step the model, command the
wheels, publish, and notify systemd's watchdog while healthy.

Faults are events, and the loop keeps running: base lost -> motors stopped (by
the driver), the model holds; camera lost -> no place recognition, obstacle
avoidance goes on; compass lost -> hold. Each change is published on
``robot/<name>/events``.

SIGTERM/SIGINT: the loop finishes its cycle, stops the base (``D,0,0``), saves
the model, and returns.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .model.agent import Agent, BodyGeometry, Observation
from .systemd import Notifier

STAGES = ("sense", "model", "act", "publish")


@dataclass
class LoopStats:
    cycles: int = 0
    overruns: int = 0
    lateness_s: float = 0.0  # of the current cycle's start
    max_lateness_s: float = 0.0
    stage_ms: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))
    lateness_hist: list[float] = field(default_factory=list)  # the last 1,000 cycles


class Odometry:
    """Dead reckoning from the encoders along the compass heading (the state's ``pose``)."""

    def __init__(self, mm_per_pulse: float) -> None:
        self.k = mm_per_pulse / 1000.0
        self.x = self.y = 0.0
        self.theta = 0.0  # radians, counter-clockwise from east
        self._last: tuple[int, int] | None = None

    def update(self, enc: tuple[int, int] | None, heading_deg: float | None) -> None:
        if heading_deg is not None:
            self.theta = math.pi / 2 - math.radians(heading_deg)
        if enc is None:
            return
        if self._last is not None:
            d = ((enc[0] - self._last[0]) + (enc[1] - self._last[1])) / 2.0 * self.k
            self.x += d * math.cos(self.theta)
            self.y += d * math.sin(self.theta)
        self._last = enc


class Daemon:
    def __init__(self, backend, *, name: str = "robot", rate_hz: float = 20.0, agent: Agent | None = None,
                 bus=None, notifier: Notifier | None = None, state_dir: str = "", save_every_s: float = 60.0,
                 publish_every: int = 1, seed: int = 0, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] | None = None, on_cycle: Callable[[dict], None] | None = None,
                 recorder=None) -> None:
        self.backend = backend
        self.name = name
        self.period = 1.0 / rate_hz
        prof = backend.profile
        body = BodyGeometry.of(prof)
        vision = None
        if getattr(backend, "vision", False):
            from .model.vision import LandmarkVision

            vision = LandmarkVision()
        self.agent = agent or Agent(body, rng=np.random.default_rng(seed), vision=vision)
        self.bus = bus
        self.notifier = notifier or Notifier()
        self.state_dir = state_dir
        self.save_every_s = save_every_s
        self.publish_every = publish_every
        self.clock = clock
        self._stop = threading.Event()
        self._sleep = sleep or self._stop.wait
        self.on_cycle = on_cycle
        self.stats = LoopStats()
        self.odometry = Odometry(prof.mm_per_pulse)
        self.faults: dict[str, str] = {}
        self.events: list[dict] = []
        self.last_state: dict = {}
        self.last_decision = None
        self.model_path = os.path.join(state_dir, "model.npz") if state_dir else ""
        self.recorder = recorder
        self._applied: list[dict] = []

    # -- lifecycle ----------------------------------------------------------------------------------
    def request_stop(self, *_args) -> None:
        self._stop.set()

    def event(self, kind: str, **detail) -> None:
        ev = {"t": round(self.clock(), 3), "cycle": self.stats.cycles, "event": kind, **detail}
        self.events.append(ev)
        del self.events[:-200]
        if self.bus is not None:
            self.bus.publish_event(ev)
        if self.recorder is not None:
            self.recorder.event(ev)

    def start(self) -> str:
        if self.model_path and os.path.exists(self.model_path):
            from .model.persistence import ModelFileError

            try:
                self.agent.load(self.model_path)
                self.event("model_loaded", path=self.model_path, **self.agent.summary())
            except ModelFileError as e:
                # Keep the robot running, and keep the bad file: the next save must not overwrite it.
                aside = f"{self.model_path}.unreadable-{int(time.time())}"
                os.replace(self.model_path, aside)
                self.event("model_unreadable", reason=str(e), moved_to=aside)
            if self.recorder is not None:
                self.recorder.attach_model(self.model_path)
        if self.recorder is not None and hasattr(self.backend, "base") and hasattr(self.backend.base, "link"):
            self.recorder.tap(self.backend.base.link)  # raw serial TX/RX, for the replay:// mock
        what = self.backend.connect()
        self.event("started", backend=what)
        self.notifier.ready(f"{what}: running")
        return what

    def save(self) -> str | None:
        if not self.model_path:
            return None
        os.makedirs(self.state_dir, exist_ok=True)
        self.agent.save(self.model_path)
        self.event("model_saved", path=self.model_path)
        return self.model_path

    def shutdown(self) -> None:
        self.notifier.stopping()
        try:
            self.backend.close()  # stops the base first
        finally:
            self.save()
            self.event("stopped")
            if self.recorder is not None:
                self.recorder.close()

    # -- the loop ---------------------------------------------------------------------------------------
    def run(self, duration_s: float | None = None, max_cycles: int | None = None) -> LoopStats:
        t0 = self.clock()
        next_save = t0 + self.save_every_s
        k = 0
        try:
            while not self._stop.is_set():
                due = t0 + k * self.period
                now = self.clock()
                if now < due:
                    self._sleep(due - now)
                    if self._stop.is_set():
                        break
                    now = self.clock()
                lateness = now - due
                self.cycle(lateness)
                k += 1
                end = self.clock()
                behind = int((end - t0) / self.period) - k
                if behind >= 0:  # finished after the next deadline: skip, do not burst
                    self.stats.overruns += 1
                    k += behind + 1
                if self.model_path and end >= next_save:
                    self.save()
                    next_save = end + self.save_every_s
                if duration_s is not None and end - t0 >= duration_s:
                    break
                if max_cycles is not None and self.stats.cycles >= max_cycles:
                    break
        finally:
            self.shutdown()
        return self.stats

    def _apply_commands(self) -> None:
        if self.bus is None:
            return
        while True:
            try:
                cmd, _ = self.bus.commands.get_nowait()
            except Exception:
                return
            if cmd.mode is not None:
                self.agent.set_mode(cmd.mode, heading_deg=cmd.heading_deg, goal=cmd.goal)
                self.event("mode", mode=cmd.mode, heading_deg=cmd.heading_deg, goal=cmd.goal)
            if cmd.learning is not None:
                self.agent.learning = cmd.learning
            self._applied.append({"mode": cmd.mode, "heading_deg": cmd.heading_deg, "goal": cmd.goal,
                                  "learning": cmd.learning})
            if cmd.save:
                self.save()

    def cycle(self, lateness: float = 0.0) -> dict:
        st = self.stats
        times = {}
        t = self.clock()
        self._apply_commands()
        r = self.backend.sense()
        self._faults(r.faults)
        self.odometry.update(r.encoders, r.heading_deg)
        times["sense"] = self.clock() - t

        t = self.clock()
        obs = Observation(st.cycles, r.heading_deg, r.encoders, r.ir,
                          landmark_ids=r.landmark_ids if "camera" not in r.faults else None,
                          on_source=r.on_source, frame=r.frame)
        d = self.agent.step(obs)
        self.last_decision = d
        for e in d.events:
            self.event("model", detail=e)
        if self.recorder is not None:
            lm = obs.landmark_ids
            if obs.frame is not None and self.agent.vision is not None:
                self.recorder.frame(st.cycles, obs.frame, for_model=True)
            self.recorder.cycle({
                "cycle": st.cycles, "heading_deg": r.heading_deg, "encoders": r.encoders, "ir": r.ir,
                "landmarks": None if lm is None else [lm[0], lm[1]], "on_source": r.on_source,
                "commands": self._applied, "decision": {"wheels": list(d.wheels), "mode": d.mode, "place": d.place},
            })
        self._applied = []
        times["model"] = self.clock() - t

        t = self.clock()
        if r.encoders is not None:
            self.backend.act(d.wheels)
        self.backend.advance(self.period)
        times["act"] = self.clock() - t

        t = self.clock()
        healthy = "base" not in self.faults
        self.notifier.watchdog(healthy)
        st.cycles += 1
        st.lateness_s = lateness
        st.max_lateness_s = max(st.max_lateness_s, lateness)
        st.lateness_hist.append(lateness)
        del st.lateness_hist[:-1000]
        state = self.state(r, d)
        if self.bus is not None and st.cycles % self.publish_every == 0:
            self.bus.publish_state(state)
        if self.recorder is not None:
            self.recorder.state(state)
        times["publish"] = self.clock() - t
        st.stage_ms = {k: round(1e3 * v, 3) for k, v in times.items()}
        self.last_state = state
        if self.on_cycle is not None:
            self.on_cycle(state)
        return state

    def _faults(self, now: dict[str, str]) -> None:
        for what, why in now.items():
            if what not in self.faults:
                self.event(f"{what}_lost", reason=why)
        for what in list(self.faults):
            if what not in now:
                self.event(f"{what}_recovered")
        self.faults = dict(now)

    def state(self, r, d) -> dict:
        a = self.agent
        st = self.stats
        od = self.odometry
        return {
            "name": self.name, "cycle": st.cycles, "t": round(self.clock(), 3), "mode": a.mode,
            "pose": {"x": round(od.x, 4), "y": round(od.y, 4), "theta": round(od.theta, 4)},
            "wheels": [round(w, 4) for w in d.wheels],
            "encoders": list(r.encoders) if r.encoders is not None else None,
            "ir": list(map(int, r.ir)) if r.ir is not None else None,
            "heading_deg": None if r.heading_deg is None else round(r.heading_deg, 2),
            "place": {"id": d.place, "activity": round(d.place_activity, 4)},
            "place_cells": int(a.places.count[0]), "transitions": int(a.transitions.count[0]),
            "links": a.map.n_links, "goal": a.motivation.active,
            "motivations": dict(zip(a.motivation.kinds, np.round(a.motivation.level, 3).tolist(), strict=True)),
            "target_deg": None if d.target_deg is None else round(d.target_deg, 1),
            "base": self.backend.status(), "faults": dict(self.faults),
            "loop": {"period": self.period, "lateness": round(st.lateness_s, 5),
                     "max_lateness": round(st.max_lateness_s, 5), "overruns": st.overruns, "stage_ms": st.stage_ms},
        }

    def map_json(self) -> dict:
        a = self.agent
        t = self.stats.cycles
        w = a.map.weights(t) if a.map.n_links else np.zeros(0)
        return {"nodes": a.map.n_nodes, "place_cells": int(a.places.count[0]),
                "transitions": [[int(s), int(g)] for s, g in zip(a.transitions.state()["source"],
                                                                 a.transitions.state()["target"], strict=True)],
                "links": [[int(s), int(g), round(float(x), 4)] for s, g, x in zip(a.map.src, a.map.dst, w,
                                                                                   strict=True)],
                "goals": {k: sorted(v) for k, v in a.motivation.goal_nodes.items()}}
