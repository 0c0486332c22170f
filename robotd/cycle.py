"""One control cycle, pure: readings + commands -> decision + the cycle's record.

This is the only implementation of the per-cycle flow. The daemon's loop
(:mod:`robotd.loop`) is scheduling and sinks around it (base, zenoh, MCAP,
systemd); ``robotd replay`` rebuilds its input from a recording and checks its
output; every experiment (Table 1, goals, recognition, figures) drives the
simulator through it, one kernel per animat. No I/O, no clock: the cycle number
is given, randomness is the agent's own generator.

What the kernel decides, in order:

1. commands (validated by :mod:`robotd.commands`) change the mode and learning;
2. the readings become the model's observation. The vision rule lives here and
   nowhere else: an agent with a vision stage gets the camera frame, an agent
   without one gets the simulator's abstract landmarks; a camera fault gives
   neither (obstacle avoidance goes on, place recognition pauses);
3. the agent steps (sections 3-8) and the decision says whether to command the
   wheels (not when the base is lost: its driver has stopped the motors);
4. the cycle's record (:class:`robotd.messages.CycleRecord`) says what went in
   and what came out, which is all replay needs.

Adding a sensor: a field on :class:`Readings`, the backend that fills it, and
its use in :meth:`Cycle.observation` (plus the record field if replay needs it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .messages import Command, CycleRecord, DecisionView
from .model.agent import Agent, BodyGeometry, Decision, Observation
from .model.params import MirrorParams, ModelParams


@dataclass
class Readings:
    """What a backend read this cycle; ``None`` for whatever is lost (faults are readings, not exceptions)."""

    encoders: tuple[int, int] | None
    ir: list[int] | None
    heading_deg: float | None
    frame: np.ndarray | None = None
    landmark_ids: tuple[np.ndarray, np.ndarray] | None = None  # abstract mode: (ids, azimuths deg)
    on_source: str | None = None
    faults: dict[str, str] = field(default_factory=dict)  # what is lost, and why
    true_xy: tuple[float, float] | None = None  # simulator only: the true position, for pictures of the map

    @classmethod
    def from_record(cls, r: dict, frame: np.ndarray | None = None) -> Readings:
        """The kernel's input rebuilt from a ``/cycle`` record (schema 1 or 2)."""
        lm = r.get("landmarks")
        return cls(None if r["encoders"] is None else (int(r["encoders"][0]), int(r["encoders"][1])), r["ir"],
                   r["heading_deg"], frame=frame,
                   landmark_ids=None if lm is None else (np.array(lm[0], np.int64), np.array(lm[1], float)),
                   on_source=r.get("on_source"), faults=dict(r.get("faults") or {}))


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


@dataclass
class CycleOutput:
    decision: Decision
    wheels: tuple[float, float] | None  # what to command; None: leave the base alone (it is lost)
    events: list[tuple[str, dict]]  # (kind, detail) for the event sinks
    save: bool  # a command asked for the model to be saved
    readings: Readings
    commands: list[Command]
    observation: Observation  # what the agent was given (the rule of :meth:`Cycle.observation` applied)

    @property
    def used_frame(self) -> bool:
        return self.observation.frame is not None

    def record(self, cycle: int) -> CycleRecord:
        r, d = self.readings, self.decision
        lm = self.observation.landmark_ids  # what the agent was given: the rule is Cycle.observation's alone
        return CycleRecord(
            cycle=cycle, heading_deg=r.heading_deg,
            encoders=None if r.encoders is None else [int(r.encoders[0]), int(r.encoders[1])],
            ir=None if r.ir is None else [int(v) for v in r.ir],
            landmarks=None if lm is None else [np.asarray(lm[0]).tolist(), np.asarray(lm[1]).tolist()],
            on_source=r.on_source, faults=dict(r.faults), frame=self.used_frame, commands=list(self.commands),
            decision=DecisionView(wheels=[float(w) for w in d.wheels], mode=d.mode, place=d.place))


HELD = ("joystick", "velocity")  # modes a teleoperation client must keep sending


class Cycle:
    """The kernel: one agent and its odometry.

    ``joystick_timeout``: cycles a joystick or velocity command holds; without a new one the robot stops and a
    ``joystick_timeout`` event says so (an operator's client that disappears must not leave the robot
    driving; ROS 2 diff_drive's ``cmd_vel_timeout`` is 0.5 s). Counted in cycles, not read off a clock,
    so a replay stops at the same cycle. 0: no timeout."""

    def __init__(self, agent: Agent, mm_per_pulse: float, joystick_timeout: int = 0) -> None:
        self.agent = agent
        self.odometry = Odometry(mm_per_pulse)
        self.joystick_timeout = joystick_timeout
        self._joystick_at = 0  # the cycle of the last joystick command

    @staticmethod
    def cycles_for(seconds: float, rate_hz: float) -> int:
        """A timeout in seconds as the kernel counts it: whole cycles at ``rate_hz``, rounded up (0: none)."""
        return math.ceil(seconds * rate_hz) if seconds > 0 else 0

    @classmethod
    def create(cls, body: BodyGeometry, *, seed: int, vision: bool, params: ModelParams | None = None,
               joystick_timeout: int = 0, mirror: MirrorParams | None = None) -> Cycle:
        """The one way the daemon, replay and the experiments build a robot's model. ``mirror``: where the
        mirror sits in the camera's frame (:class:`robotd.model.params.MirrorParams`; None: the default)."""
        lv = None
        if vision:
            from .model.vision import LandmarkVision

            lv = LandmarkVision((params or ModelParams()).vision, mirror)
        return cls(Agent(body, params, rng=np.random.default_rng(seed), vision=lv), body.mm_per_pulse,
                   joystick_timeout)

    @property
    def landmarks(self) -> str:
        return "vision" if self.agent.vision is not None else "abstract"

    def apply(self, cmd: Command) -> list[tuple[str, dict]]:
        events = []
        if cmd.mode is not None:
            velocity = None if cmd.mode != "velocity" else (cmd.linear_mps or 0.0, cmd.angular_rps or 0.0)
            self.agent.set_mode(cmd.mode, heading_deg=cmd.heading_deg, goal=cmd.goal, velocity=velocity)
            detail = {"mode": cmd.mode, "heading_deg": cmd.heading_deg, "goal": cmd.goal}
            if velocity is not None:
                detail |= {"linear_mps": velocity[0], "angular_rps": velocity[1]}
            events.append(("mode", detail))
        if cmd.learning is not None:
            self.agent.learning = cmd.learning
        return events

    def observation(self, n: int, r: Readings) -> Observation:
        camera_ok = "camera" not in r.faults
        frame = r.frame if camera_ok and self.agent.vision is not None else None
        ids = r.landmark_ids if camera_ok and self.agent.vision is None else None
        return Observation(n, r.heading_deg, r.encoders, r.ir, landmark_ids=ids, on_source=r.on_source, frame=frame,
                           true_xy=r.true_xy)

    def step(self, n: int, r: Readings, commands: Sequence[Command] = ()) -> CycleOutput:
        events: list[tuple[str, dict]] = []
        save = False
        for cmd in commands:
            events += self.apply(cmd)
            save = save or cmd.save
            if cmd.mode in HELD:
                self._joystick_at = n
        if self.joystick_timeout and self.agent.mode in HELD and n - self._joystick_at >= self.joystick_timeout:
            self.agent.set_mode("stop")
            events.append(("joystick_timeout", {"after_cycles": n - self._joystick_at, "mode": "stop"}))
        self.odometry.update(r.encoders, r.heading_deg)
        obs = self.observation(n, r)
        d = self.agent.step(obs)
        events += [("model", {"detail": e}) for e in d.events]
        return CycleOutput(d, d.wheels if r.encoders is not None else None, events, save, r, list(commands), obs)
