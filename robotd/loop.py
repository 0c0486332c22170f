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

The disk can fail under the daemon (full, a file size limit, an I/O error): a
recording that cannot be written stops, with an event and a log line saying
why, and control goes on; a map save that fails keeps the last saved map, is
reported and retried every ``SAVE_RETRY_S``. The periodic save copies the model at the end of a cycle and
writes it from a thread while the loop waits for the next cycle's deadline; the next cycle starts once it is
written (the model does not step while it is), so the write costs the loop only what the wait does not cover.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import messages as M
from .cycle import Cycle, Odometry, Readings
from .diagnostics import Diagnostics
from .logs import event_level
from .mapview import map_message
from .messages import Command
from .metrics import Metrics
from .model.agent import Agent, BodyGeometry, Decision
from .model.params import MirrorParams, ModelParams
from .seams import Backend, Bus, Recorder
from .systemd import Notifier

__all__ = ["Daemon", "LoopStats", "Odometry", "STAGES"]

STAGES = ("sense", "model", "act", "publish")
SAVE_RETRY_S = 10.0  # a failed map save is tried again this much later (not at the next save_every_s)

log = logging.getLogger("robotd.loop")


RATE_WINDOW = 20  # cycles over which the achieved rate is measured and a lost rate is judged


@dataclass
class LoopStats:
    cycles: int = 0
    overruns: int = 0
    lateness_s: float = 0.0  # of the current cycle's start
    max_lateness_s: float = 0.0
    stage_ms: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))
    lateness_hist: list[float] = field(default_factory=list)  # the last 1,000 cycles
    ends: list[float] = field(default_factory=list)  # clock at the end of the last RATE_WINDOW + 1 cycles
    overran: list[bool] = field(default_factory=list)  # of the last RATE_WINDOW cycles
    rate_held: bool = True
    sense_ms: list[float] = field(default_factory=list)  # of the last RATE_WINDOW cycles

    @property
    def rate_hz(self) -> float:
        if len(self.ends) < 2 or self.ends[-1] <= self.ends[0]:
            return 0.0
        return (len(self.ends) - 1) / (self.ends[-1] - self.ends[0])


class Daemon:
    def __init__(self, backend: Backend, *, name: str = "robot", rate_hz: float = 20.0, agent: Agent | None = None,
                 bus: Bus | None = None, notifier: Notifier | None = None, state_dir: str = "",
                 save_every_s: float = 60.0, publish_every: int = 1, seed: int = 0,
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] | None = None, on_cycle: Callable[[dict], None] | None = None,
                 recorder: Recorder | None = None, joystick_timeout_s: float = 0.5,
                 params: ModelParams | None = None, mirror: MirrorParams | None = None) -> None:
        self.backend = backend
        self.name = name
        self.period = 1.0 / rate_hz
        prof = backend.profile
        body = BodyGeometry.of(prof)
        joystick = Cycle.cycles_for(joystick_timeout_s, rate_hz)
        if agent is not None:
            self.kernel = Cycle(agent, prof.mm_per_pulse, joystick)
        else:
            self.kernel = Cycle.create(body, seed=seed, vision=bool(getattr(backend, "vision", False)),
                                       params=params, joystick_timeout=joystick, mirror=mirror)
        self.agent = self.kernel.agent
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
        self.odometry = self.kernel.odometry
        self.faults: dict[str, str] = {}
        self.events: list[dict] = []
        self.last_state: dict = {}
        self.last_decision: Decision | None = None
        self.model_path = os.path.join(state_dir, "model.npz") if state_dir else ""
        self.recorder = recorder
        self._pending: list[Command] = []
        self.save_failures = 0  # consecutive failed map saves (0: the last save worked)
        self._writing: tuple[threading.Thread, dict] | None = None  # a periodic save being written (_start_save)
        self.diagnostics = Diagnostics()
        self.metrics: Metrics | None = None  # the [metrics] endpoint, given each cycle's state
        self.ros2: Any = None  # a robotd.ros2.Ros2Node with [ros2] enabled: the state as ROS 2 topics
        self.ros2_errors = 0
        self.recording_error: str | None = None  # why the recording stopped, if it did

    def model_view(self, cycle: int, heading_deg: float | None) -> M.ModelView:
        """The place cells' activities and the neural field now (``robot/<name>/model``)."""
        a = self.agent
        field = a.field
        u = np.interp(np.arange(360.0), np.degrees(field.x), field.u, period=360.0)
        return M.ModelView(cycle, int(a.place), np.round(a.places.last_activity[0], 4).tolist(),
                           np.round(u, 3).tolist(), round(math.degrees(field.peak()), 1),
                           None if heading_deg is None else round(float(heading_deg), 1))

    # -- lifecycle ----------------------------------------------------------------------------------
    def request_stop(self, *_args) -> None:
        self._stop.set()

    def event(self, kind: str, **detail) -> None:
        ev = M.to_json(M.Event(round(self.clock(), 3), self.stats.cycles, kind, detail))
        self.events.append(ev)
        del self.events[:-200]
        log.log(event_level(kind), "%s%s", kind, "".join(f" {k}={v}" for k, v in detail.items()))
        if self.bus is not None:
            self.bus.publish_event(ev)
        if self.recorder is not None:
            self.recorder.event(ev)
            self._check_recording()

    def _check_recording(self) -> None:
        """A recording whose write failed is stopped and reported once; the loop goes on without it."""
        rec = self.recorder
        if rec is None or rec.error is None:
            return
        self.recorder = None  # first: the event below must not write to it again
        path = rec.path
        self.recording_error = f"{path}: {rec.error}"
        self.event("recording_stopped", path=path, reason=str(rec.error),
                   recover=f"robotd log recover {path} FIXED.mcap")

    def start(self) -> str:
        if self.state_dir and os.path.isdir(self.state_dir):
            # a save killed half-way (kill -9, power loss) leaves its temporary file: the map itself is intact
            for name in sorted(os.listdir(self.state_dir)):
                if name.startswith(".model-") and name.endswith(".npz.tmp"):
                    with contextlib.suppress(OSError):
                        os.remove(os.path.join(self.state_dir, name))
                        self.event("stale_temporary_removed", path=os.path.join(self.state_dir, name))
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
        what = self.backend.connect(on_retry=self._start_retry)
        if self.recorder is not None:
            from .sweep import all_params  # (every parameter: a replay runs this model after a default changes)

            self.recorder.run_started(self.kernel.landmarks, getattr(self.backend, "PROBE_CYCLES", 0),
                                      all_params(self.kernel.agent.params))
        self.event("started", backend=what, landmarks=self.kernel.landmarks)
        link_s = getattr(self.backend, "link_s_per_cycle", 0.0)
        if link_s > 0.8 * self.period:  # the line alone needs (almost) the whole period: say so now, and why
            self.stats.rate_held = False
            link = getattr(self.backend, "link_description", "")
            self.event("rate_not_held", target_hz=round(1.0 / self.period, 2), rate_hz=round(1.0 / link_s, 2),
                       why=f"the base link is too slow for this rate ({link}); raise the baud rate of the base "
                           "and of [base] baudrate, or lower [robot] rate_hz")
        self.notifier.ready(f"{what}: running")
        return what

    def _start_retry(self, attempt: int, seconds_left: float, error: BaseException) -> None:
        """The base's handshake was garbled (line noise): it is tried again; systemd is told to wait."""
        self.notifier.extend_timeout(seconds_left + 5.0)
        log.warning("base handshake attempt %d failed (%s); trying again for %.1f s more", attempt, error,
                    seconds_left)

    def save(self) -> str | None:
        """Save the learned map (atomically: a failed save leaves the last one as it was). Returns the path,
        or None if there is nowhere to save or the save failed (reported as ``model_save_failed``)."""
        self._finish_save()  # (a periodic save under way is written first: one writer at a time)
        if not self.model_path:
            return None
        try:
            os.makedirs(self.state_dir, exist_ok=True)
            self.agent.save(self.model_path)
        except OSError as e:
            self._save_failed(e)
            return None
        return self._saved()

    def _start_save(self) -> None:
        """The periodic save: the model copied now (``persistence.snapshot``), written by a thread while the loop
        waits for the next deadline; ``_finish_save`` joins it before the next cycle."""
        from .model.persistence import snapshot, write

        header, arrays = snapshot(self.agent)
        path, outcome = self.model_path, {}

        def work() -> None:
            try:
                os.makedirs(self.state_dir, exist_ok=True)
                write(path, header, arrays)
            except BaseException as e:  # (reported, or raised, by the loop's thread in _finish_save)
                outcome["error"] = e

        writer = threading.Thread(target=work, name="robotd-save", daemon=True)
        writer.start()
        self._writing = (writer, outcome)

    def _finish_save(self) -> str | None | bool:
        """The periodic save under way, once written: its path, None if it failed (reported), False if none."""
        if self._writing is None:
            return False
        writer, outcome = self._writing
        writer.join()
        self._writing = None
        error = outcome.get("error")
        if error is None:
            return self._saved()
        if isinstance(error, OSError):
            self._save_failed(error)
            return None
        raise error

    def _save_failed(self, e: OSError) -> None:
        """Reported; the last saved map is left as it was, and the save is tried again (SAVE_RETRY_S)."""
        self.save_failures += 1
        kept = self.model_path if os.path.isfile(self.model_path) else None  # the last saved map, untouched
        self.event("model_save_failed", path=self.model_path, reason=str(e), attempt=self.save_failures,
                   kept=kept, retry_in_s=min(SAVE_RETRY_S, self.save_every_s))

    def _saved(self) -> str:
        if self.save_failures:
            self.event("model_saved", path=self.model_path, after_failures=self.save_failures)
        else:
            self.event("model_saved", path=self.model_path)
        self.save_failures = 0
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
                self._check_recording()

    # -- the loop ---------------------------------------------------------------------------------------
    def run(self, duration_s: float | None = None, max_cycles: int | None = None) -> LoopStats:
        t0 = self.clock()
        next_save, saving_from = t0 + self.save_every_s, t0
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
                if self._writing is not None:  # the periodic save, written while the loop waited
                    saved = self._finish_save()
                    next_save = saving_from + self.save_every_s if saved else \
                        self.clock() + min(SAVE_RETRY_S, self.save_every_s)
                    now = self.clock()
                lateness = now - due
                self.cycle(lateness)
                k += 1
                end = self.clock()
                behind = int((end - t0) / self.period) - k
                if behind >= 0:  # finished after the next deadline: skip, do not burst
                    self.stats.overruns += 1
                    k += behind + 1
                self._rate(end, behind >= 0)
                if self.model_path and end >= next_save and self._writing is None:
                    self._start_save()
                    saving_from, next_save = end, math.inf  # (set again once it is written)
                if duration_s is not None and end - t0 >= duration_s:
                    break
                if max_cycles is not None and self.stats.cycles >= max_cycles:
                    break
        finally:
            self.shutdown()
        return self.stats

    def _rate(self, end: float, overran: bool) -> None:
        """Judge, over the last RATE_WINDOW cycles, whether the loop holds its rate: most cycles overrunning
        is an event naming the achieved rate and where the time goes (a slow serial line shows in sense)."""
        st = self.stats
        st.ends = (st.ends + [end])[-(RATE_WINDOW + 1):]
        st.overran = (st.overran + [overran])[-RATE_WINDOW:]
        st.sense_ms = (st.sense_ms + [st.stage_ms.get("sense", 0.0)])[-RATE_WINDOW:]
        if len(st.overran) < RATE_WINDOW:
            return
        share = sum(st.overran) / RATE_WINDOW
        if st.rate_held and share >= 0.5:
            st.rate_held = False
            self.event("rate_not_held", rate_hz=round(st.rate_hz, 2), target_hz=round(1.0 / self.period, 2),
                       overran=f"{sum(st.overran)}/{RATE_WINDOW}", stage_ms=dict(st.stage_ms),
                       sense_ms_median=round(float(np.median(st.sense_ms)), 2),
                       why=self._slow_stage())
        elif not st.rate_held and share == 0:
            st.rate_held = True
            self.event("rate_held", rate_hz=round(st.rate_hz, 2))

    def _slow_stage(self) -> str:
        st = self.stats
        stage = max(st.stage_ms, key=lambda k: st.stage_ms[k]) if st.stage_ms else "?"
        link = getattr(self.backend, "link_description", None)
        if stage == "sense" and link:
            return f"reading the sensors takes {st.stage_ms['sense']:.0f} ms a cycle ({link})"
        return f"the {stage} stage takes {st.stage_ms.get(stage, 0.0):.0f} ms of a {1e3 * self.period:.0f} ms period"

    def submit(self, cmd: Command) -> None:
        """A validated command for the next cycle, from this process (the bus's queryable feeds the same)."""
        self._pending.append(cmd)

    def _commands(self) -> list[Command]:
        out, self._pending = self._pending, []
        if self.bus is None:
            return out
        while True:
            try:
                cmd, _ = self.bus.commands.get_nowait()
            except queue.Empty:
                return out
            out.append(cmd)

    def cycle(self, lateness: float = 0.0) -> dict:
        """One cycle: sense, the kernel, act, sinks. Everything the model does is in :mod:`robotd.cycle`."""
        st = self.stats
        times = {}
        t = self.clock()
        commands = self._commands()
        r = self.backend.sense()
        self._faults(r.faults)
        for kind, detail in getattr(self.backend, "drain_events", list)():
            if kind not in ("base_lost", "base_recovered", "base_ready"):  # (those are the faults' events)
                self.event(kind, detail=detail)
        times["sense"] = self.clock() - t

        t = self.clock()
        out = self.kernel.step(st.cycles, r, commands)
        d = self.last_decision = out.decision
        for kind, detail in out.events:
            self.event(kind, **detail)
        if out.save:
            self.save()
        if self.recorder is not None:
            if out.observation.frame is not None:
                self.recorder.frame(st.cycles, out.observation.frame, for_model=True)
            self.recorder.cycle(out.record(st.cycles))
        times["model"] = self.clock() - t

        t = self.clock()
        if out.wheels is not None:
            self.backend.act(out.wheels)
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
        state = M.to_json(self.state_message(r, d))
        if self.bus is not None and st.cycles % self.publish_every == 0:
            self.bus.publish_state(state)
        if self.ros2 is not None:
            try:
                self.ros2.publish(state, self.period)
            except Exception as e:  # the ROS side must never stop the robot's loop
                self.ros2_errors += 1
                if self.ros2_errors == 1:
                    log.warning("ros2: publishing failed (%s: %s); counting further failures", type(e).__name__, e)
        if self.bus is not None:  # live views, only while someone subscribes (bus.py)
            now = self.clock()
            self.bus.offer_camera(r.frame, now)
            self.bus.offer_model(lambda: M.to_json(self.model_view(st.cycles - 1, r.heading_deg)), now)
        if self.recorder is not None:
            self.recorder.state(state)
            self._check_recording()
        times["publish"] = self.clock() - t
        st.stage_ms = {k: round(1e3 * v, 3) for k, v in times.items()}
        self.last_state = state
        if self.metrics is not None:
            self.metrics.observe(state)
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

    def state_message(self, r: Readings, d) -> M.State:
        a = self.agent
        st = self.stats
        od = self.odometry
        base = self.backend.status()
        loop = M.LoopHealth(self.period, round(st.lateness_s, 5), round(st.max_lateness_s, 5), st.overruns,
                            dict(st.stage_ms), round(st.rate_hz, 2), st.rate_held)
        return M.State(
            name=self.name, cycle=st.cycles, t=round(self.clock(), 3), mode=a.mode,
            landmarks="vision" if self.kernel.landmarks == "vision" else "abstract",
            pose=M.Pose(round(od.x, 4), round(od.y, 4), round(od.theta, 4)),
            wheels=[round(w, 4) for w in d.wheels],
            encoders=list(r.encoders) if r.encoders is not None else None,
            ir=list(map(int, r.ir)) if r.ir is not None else None,
            heading_deg=None if r.heading_deg is None else round(r.heading_deg, 2),
            place=M.PlaceView(d.place, round(d.place_activity, 4)),
            place_cells=int(a.places.count[0]), transitions=int(a.transitions.count[0]),
            links=a.map.n_links, goal=a.motivation.active,
            motivations=dict(zip(a.motivation.kinds, np.round(a.motivation.level, 3).tolist(), strict=True)),
            target_deg=None if d.target_deg is None else round(d.target_deg, 1),
            base=M.BaseHealth(**base), faults=dict(self.faults),
            loop=loop, diagnostics=self.diagnostics(
                self.faults, base, loop, self.kernel.landmarks == "vision",
                None if self.recorder is None else str(self.recorder.path), self.recording_error,
                self.save_failures, self.model_path,
                round(a.compass.amplitude(), 1) if a.compass.applied else None,
                round(math.degrees(float(a.places.last_rotation[0])), 1) if a.places.last_rotation[0] else None))

    def map_json(self) -> dict:
        return M.to_json(map_message(self.agent, self.stats.cycles))
