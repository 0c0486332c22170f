"""One robot's model: the stages chained, ``step(observation) -> decision``.

perception (landmark neurons + azimuths) -> place cells (section 3) ->
transition cells (section 4) -> cognitive map + motivations (section 5) ->
motor transitions (section 6) -> planning (section 7) -> neural field
(section 8) -> wheel speeds.

Behaviour (section 5 and 8): ``explore`` (a random direction, held for a
while, learning on); when a motivation triggers and the map knows where its
source is, ``goal`` (planning through the map); back to ``explore`` when the
need is sated. ``joystick`` follows an operator's heading through the same
field and obstacle reflex (Fig. 8); ``stop`` stands still.

Nothing here reads a clock, a port or a global RNG: time is the cycle number in
the observation, randomness a ``numpy.random.Generator`` passed in, so the same
observations give the same decisions bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .cognitive_map import CognitiveMap
from .compass_calibration import CompassCalibration
from .field import NeuralField
from .homing import home_direction
from .landmarks import AbstractLandmarks
from .look_alike_gate import LookAlikeGate
from .motivation import Motivation
from .motor import MotorTransitions
from .params import ModelParams
from .place_poses import PlacePoses
from .places import PlaceCells, f_s
from .planner import Candidate, Planner, activity_from_costs
from .transitions import TransitionCells

MODES = ("explore", "goal", "joystick", "velocity", "stop")  # velocity: wheel speeds from (v, w), e.g. ROS cmd_vel


@dataclass(frozen=True)
class BodyGeometry:
    """What the model needs to know of the body (no import of the drivers' profiles)."""

    wheel_base_m: float
    mm_per_pulse: float
    ir_angles_deg: tuple[float, ...]
    max_speed_mps: float

    @classmethod
    def of(cls, profile) -> BodyGeometry:
        """From anything with a robot profile's fields (``firmware_protocol.profiles.Profile``)."""
        return cls(profile.wheel_base_m, profile.mm_per_pulse, tuple(profile.ir_angles_deg), profile.max_speed_mps)


@dataclass
class Observation:
    cycle: int
    heading_deg: float | None  # compass, clockwise from north; None: compass lost
    encoders: tuple[int, int] | None  # cumulative pulses; None: base lost
    ir: np.ndarray | list[int] | None
    landmarks: tuple[np.ndarray, np.ndarray] | None = None  # (L, theta rad); None: camera lost
    landmark_ids: tuple[np.ndarray, np.ndarray] | None = None  # abstract mode: (ids, azimuths deg)
    on_source: str | None = None
    frame: np.ndarray | None = None  # a camera frame, for an agent with a vision stage
    true_xy: tuple[float, float] | None = None  # simulator only: where the robot really is (metres); kept with
    # each new place for pictures of the map (PlacePoses), never used by the model


@dataclass
class Decision:
    wheels: tuple[float, float]
    mode: str
    place: int = -1
    place_activity: float = 0.0
    recruited: bool = False
    transition: int = -1
    new_transition: bool = False
    goal: str | None = None
    candidates: list[Candidate] = field(default_factory=list)
    target_deg: float | None = None  # the field's peak, azimuth
    homing: bool = False  # homing on the view learned on the goal's source (MotivationParams.source_homing)
    turn_rate: float = 0.0  # rad/s, counter-clockwise positive
    events: list[str] = field(default_factory=list)


class Agent:
    def __init__(self, body: BodyGeometry, params: ModelParams | None = None,
                 rng: np.random.Generator | None = None, vision=None) -> None:
        self.params = p = params or ModelParams()
        if not 0.0 <= p.vision.exposure_ms <= 500.0:
            raise ValueError(f"vision.exposure_ms={p.vision.exposure_ms} must be in [0, 500] (ms; 0: not known)")
        if not p.vision.max_blur_columns >= 0.0:
            raise ValueError(f"vision.max_blur_columns={p.vision.max_blur_columns} must be >= 0 (panorama columns)")
        self.vision = vision  # a LandmarkVision for camera frames; None: abstract landmarks only
        self.body = body
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.abstract = AbstractLandmarks()
        # the look-alike window is the vision stage's; abstract identities are exact (PlaceParams)
        self.places = PlaceCells(16, p.place if vision is not None else p.place.for_abstract_landmarks(),
                                 capacity=64)
        self.transitions = TransitionCells(1, p.map.max_neighbours)
        self.gate = LookAlikeGate(p.map.max_jump_m)  # (off at 0: MapParams.max_jump_m)
        self._rejected = -1  # the look-alike the gate last kept the robot out of (one event per look-alike)
        self.map = CognitiveMap(p.map)
        self.motivation = Motivation(p.motivation)
        self.motor = MotorTransitions()
        self.planner = Planner(p.plan)
        self.field = NeuralField(p.field_)
        self.compass = CompassCalibration(p.compass)  # the compass's deviation curve, seen by the camera
        self._view_shift = 0.0  # the correction (degrees) the last view's azimuths were given
        self.mode = "explore"
        self.learning = True
        self.planning = True  # False: goal mode without the map (the goals experiment's random-walk control)
        self.joystick_deg = 0.0
        self.velocity = (0.0, 0.0)  # velocity mode's (m/s, rad/s)
        self.place = -1
        self._entered_by = -1  # the transition that led into the current place (-1: none known)
        self._last_enc: tuple[int, int] | None = None
        self._last_wheels = (0.0, 0.0)  # the last wheel command (m/s): the frame now was exposed as it drove
        self.blurred_frames = 0  # frames not learned from: taken while turning fast (VisionParams.max_blur_columns)
        self._holding = False  # holding still for want of a compass heading
        self._heading = 0.0
        self._explore_dir = float(self.rng.uniform(0, 2 * math.pi))
        self._explore_until = 0
        # where each place was recruited (for pictures; the model never reads it) and the integrated
        # odometry (east, north, metres), which also measures progress, for being stuck
        self.poses = PlacePoses()
        self._anchor = (0, np.zeros(2))  # (cycle, odometry) when the robot last made progress
        self._detour_until = -1  # exploring out of a dead end until this cycle
        self._stuck_last = -2  # the last cycle the dead-end clock ran (it runs in explore and goal modes only)
        self._goal_track: tuple[str | None, float, int] | None = None  # (goal, best goal activity, since cycle)
        self._plan_cache: tuple | None = None
        self.strict = p.plan.strict
        # goal mode: the transition being followed out of the current place, and how often each transition failed
        # in this goal episode (PlanParams.habituate_after), for the goal they were counted for
        self._following = -1
        self._failures = np.zeros(64, np.int32)
        self._failures_goal: str | None = None

    # -- commands from outside -----------------------------------------------------------------
    def set_mode(self, mode: str, heading_deg: float | None = None, goal: str | None = None,
                 velocity: tuple[float, float] | None = None) -> None:
        """``velocity``: with mode velocity, (forward m/s, counter-clockwise rad/s), driven as they are (a
        teleoperation or a ROS 2 ``cmd_vel``; the model goes on learning places on the way, as in joystick mode)."""
        if mode not in MODES:
            raise ValueError(f"mode {mode!r} not one of {MODES}")
        if mode == "velocity":
            if velocity is None or not all(math.isfinite(x) for x in velocity):
                raise ValueError("velocity mode needs a finite (linear m/s, angular rad/s)")
            self.velocity = (float(velocity[0]), float(velocity[1]))
        if mode == "joystick":
            if heading_deg is None or not math.isfinite(heading_deg):
                raise ValueError("joystick mode needs a finite heading_deg")
            self.joystick_deg = float(heading_deg) % 360.0
        if mode == "goal":
            self.motivation.force(goal)
            self._forget_failures(None)  # a new goal episode
        self.mode = mode

    def relocated(self) -> None:
        """The robot was carried somewhere else (a new trial; picked up and put down): what it knew of where
        it was no longer holds. Forgets the current place (the next one starts no transition), the encoder
        baseline and the integrated vector (the carry is no movement of a transition), the field's state and the
        exploration's held direction."""
        self.place = self._entered_by = -1
        self.places.current[:] = -1  # no place holds against a challenger, and no count of unfamiliar frames
        self.places.challenger[:], self.places.challenges[:] = -1, 0
        self.places.unrecognised[:] = 0
        self._last_enc = None
        self._last_wheels = (0.0, 0.0)  # put down, not turning
        self.compass.restart()
        self.motor.reset()
        self.field.reset()
        self._anchor = (-1, self.poses.position.copy())
        self.gate.relocated()
        self._detour_until = -1
        # the exploration's direction is drawn anew (a trial's cycles may count from 0 again: the direction held
        # until a cycle of the old count held through the whole trial, and the goals experiment's random-walk
        # control drove straight on in the exploration's last direction until it was stuck)
        self._explore_until = -1
        self._goal_track = None
        self._forget_failures(None)

    def _forget_failures(self, goal: str | None) -> None:
        self._failures[:] = 0
        self._failures_goal, self._following = goal, -1

    # -- the cycle ---------------------------------------------------------------------------------
    def step(self, obs: Observation) -> Decision:
        events: list[str] = []
        # no view turned until one is scored this cycle (the compass lost, stopped, the camera lost: none is; a
        # diagnostic that counts the views turned back must not count the last one again each cycle)
        self.places.last_rotation[:] = 0.0
        if self.mode == "stop" or obs.heading_deg is None or obs.encoders is None:
            self._last_enc = obs.encoders if obs.encoders is not None else self._last_enc
            if obs.heading_deg is None and self.mode != "stop" and not self._holding:
                events.append("compass lost: holding")  # once when it starts, not every cycle it lasts
            self._holding = obs.heading_deg is None and self.mode != "stop"
            self._last_wheels = (0.0, 0.0)
            return Decision((0.0, 0.0), self.mode, self.place, events=events)
        if self._holding:
            events.append("compass back: moving")
        self._holding = False
        # the compass's own error taken out, once the camera has measured it (compass_calibration.py)
        heading = math.radians(self.compass.correct(obs.heading_deg % 360.0))
        self._heading = heading
        self._odometry(obs.encoders, heading)

        # needs and behaviour switching (section 5)
        active = self.motivation.step(obs.on_source)
        if self.mode == "explore" and active and self.motivation.goal_nodes[active]:
            self.mode = "goal"
            events.append(f"goal: {active}")
        elif self.mode == "goal" and active is None:
            self.mode = "explore"
            events.append("sated: exploring")
            self._forget_failures(None)

        # perception -> places -> transitions -> map (sections 3-6)
        dec = Decision((0.0, 0.0), self.mode, goal=active if self.mode == "goal" else None, events=events)
        full_before = self.vision is not None and self.vision.dropped > 0
        sharp = self.frame_blur_columns() <= self.params.vision.max_blur_columns
        self.blurred_frames += not sharp
        view = self.perceive(obs, learn=self.learning and sharp)
        if view is not None:
            self._calibrate(obs.heading_deg % 360.0, view, dec, sharp)
            self._recognise(view, obs, dec, sharp)
        if self.vision is not None and self.vision.dropped and not full_before:  # said once: the map stops growing
            dec.events.append(f"landmark neurons full ({self.vision.n}): new views are no longer learned")

        # inputs to the field (section 8)
        inp = self._targets(obs, view, dec)
        if obs.ir is not None:
            inp = inp + self.field.obstacle_input(heading, obs.ir, self.body.ir_angles_deg)
        self.field.step(inp)
        dec.target_deg = math.degrees(self.field.peak())
        dec.wheels, dec.turn_rate = self._wheels(heading, obs.ir, obs.on_source, active)
        self._last_wheels = dec.wheels
        return dec

    def _calibrate(self, raw_heading_deg: float, view, dec: Decision, sharp: bool) -> None:
        """The view's azimuths, from the raw compass reading, to the compass's deviation curve (learning, sharp
        frames only); said once when the curve is first applied."""
        if not (self.learning and sharp and self.params.compass.calibrate):
            return
        was = self.compass.applied
        L, th = view
        self.compass.observe(raw_heading_deg, self.poses.position, L, th + math.radians(self._view_shift))
        if self.compass.applied:
            # the places learned with no curve applied: their azimuths as the corrected compass would have read
            # them (once; none are left after the first cycle with a curve, but for a model file's curve turned
            # back on, whose cells learned meanwhile wait here)
            cells, delta = self.compass.uncorrected_cells()
            self.places.rotate(cells, delta)
            if not was:
                dec.events.append(f"compass: a deviation of up to {self.compass.amplitude():.1f} deg "
                                  f"measured by the camera, corrected ({len(cells)} places learned before)")

    def frame_blur_columns(self) -> float:
        """How many panorama columns the frame now is smeared by: the turn of the last wheel command over the
        camera's exposure (``VisionParams.exposure_ms``; 0 when it is not known, or without a vision stage)."""
        vp = self.params.vision
        if self.vision is None or vp.exposure_ms <= 0:
            return 0.0
        left, right = self._last_wheels
        turn = abs(right - left) / self.body.wheel_base_m * vp.exposure_ms / 1000.0
        return turn / (2 * math.pi) * vp.pano_width

    def _odometry(self, enc: tuple[int, int], heading: float) -> None:
        if self._last_enc is not None:
            dl, dr = enc[0] - self._last_enc[0], enc[1] - self._last_enc[1]
            dist = (dl + dr) / 2.0 * self.body.mm_per_pulse / 1000.0
            self.motor.integrate(dist, heading)
            self.poses.move(dist * math.sin(heading), dist * math.cos(heading))
            self.gate.move(dist * math.sin(heading), dist * math.cos(heading))
        self._last_enc = (int(enc[0]), int(enc[1]))

    def _stuck(self, cycle: int, dec: Decision, resting: bool) -> bool:
        """True while a detour out of a dead end lasts; starts one after ``stuck_cycles`` without progress
        (ExploreParams: why these values). ``resting``: standing still on purpose (on the goal's source)."""
        ep = self.params.explore
        if cycle != self._stuck_last + 1:  # back from stop, joystick or a lost compass: the clock starts now
            self._anchor, self._goal_track = (cycle, self.poses.position.copy()), None
        self._stuck_last = cycle
        if cycle < self._detour_until:
            return True
        since, where = self._anchor
        if resting or since < 0 or float(np.hypot(*(self.poses.position - where))) >= ep.stuck_progress_m:
            self._anchor = (cycle, self.poses.position.copy())
            return False
        if cycle - since < ep.stuck_cycles:
            return False
        self._detour(cycle, dec, "stuck")
        return True

    def _no_nearer(self, cycle: int, goal: str | None, value: float, resting: bool) -> bool:
        """Goal mode: True after ``goal_stuck_cycles`` in which no place with a higher goal activity was reached
        (going round in a loop: moving, so odometry sees progress, but never nearer the goal)."""
        track = self._goal_track
        if resting or track is None or track[0] != goal or value > track[1] + 1e-9:
            self._goal_track = (goal, value, cycle)
            return False
        return cycle - track[2] >= self.params.explore.goal_stuck_cycles

    def _detour(self, cycle: int, dec: Decision, why: str) -> None:
        ep = self.params.explore
        lo, hi = ep.detour_cycles
        self._detour_until = cycle + int(self.rng.integers(lo, hi + 1))
        self._explore_until = self._detour_until
        # away from where it faced: the wall, or the corner, is ahead
        away = self._heading + math.pi + self.rng.normal(0.0, math.radians(ep.turn_sd_deg))
        self._explore_dir = float(away % (2 * math.pi))
        self._anchor = (self._detour_until, self.poses.position.copy())
        self._goal_track = None
        dec.events.append(f"{why}: exploring for {self._detour_until - cycle} cycles")

    def perceive(self, obs: Observation, learn: bool | None = None) -> tuple[np.ndarray, np.ndarray] | None:
        """Section 2: the observation's landmarks as (L, theta) per landmark neuron, padded to the place
        cells' width; None when there is nothing to see (camera lost). Vision learns only if ``learn`` (by
        default: if learning is on)."""
        # azimuths from the compass with its learned deviation taken out (0 until one is applied)
        raw = obs.heading_deg
        shift = self._view_shift = self.compass.deviation(raw % 360.0) if raw is not None else 0.0
        if obs.frame is not None and self.vision is not None:
            L, th = self.vision.process(obs.frame, raw - shift if raw is not None else raw,
                                        learn=self.learning if learn is None else learn)
        elif obs.landmark_ids is not None:
            ids, az = obs.landmark_ids
            L, th = self.abstract.encode(ids, np.asarray(az, float) - shift if shift else az)
        elif obs.landmarks is not None:
            L, th = (np.asarray(a, float) for a in obs.landmarks)
            if shift:
                th = np.where(L > 0, np.mod(th - math.radians(shift), 2 * math.pi), th)
        else:
            return None
        if len(L) > self.places.n_landmarks:
            self.places.grow_landmarks(len(L))
        n = self.places.n_landmarks
        return np.pad(L, (0, n - len(L))), np.pad(th, (0, n - len(th)))

    def _recognise(self, view, obs: Observation, dec: Decision, sharp: bool = True) -> None:
        self._enter(view, obs, dec, sharp)
        if (self.learning and self.params.motivation.source_places and obs.on_source is not None
                and self.motivation.found(self.place, obs.on_source, self._entered_by)):
            dec.events.append(f"learned {obs.on_source} at transition {self._entered_by}")

    def _enter(self, view, obs: Observation, dec: Decision, sharp: bool = True) -> None:
        """Sections 3-5: the winning place; entering a new one is a transition of the map. A frame smeared by
        a turn (not ``sharp``) recognises places but recruits none (VisionParams.max_blur_columns)."""
        L, th = view
        win, act, rec = self.places.recognise(L[None], th[None], learn=self.learning and sharp, count=sharp)
        w = int(win[0])
        dec.place, dec.place_activity, dec.recruited = w, float(act[0]), bool(rec[0])
        if (self.learning and sharp and not rec[0] and self.params.motivation.source_cells
                and np.count_nonzero(L > 0) >= self.places.p.min_landmarks  # (too few to be a place: none)
                and self.motivation.source_cell_needed(obs.on_source, self.places.last_activity[0],
                                                       self.places.p.rt)):  # (the cells' own threshold)
            w = self._learn_here(L, th)
            self.motivation.source_cells[str(obs.on_source)].add(w)
            dec.place, dec.place_activity, dec.recruited = w, 1.0, True
            dec.events.append(f"a place of its own for the {obs.on_source} source")
        if not dec.recruited and w >= 0 and w != self.place and not self.gate.allows(w):
            # a look-alike (MapParams.max_jump_m; counted once, however long it wins): learning, a place of its own
            # is learned here; else it is not entered. The third in a row: the position is what was wrong
            far, again = self.gate.distance(w), w == self._rejected
            if again or not self.gate.judge(w):
                self._rejected = w
                if not again and self.learning and sharp and np.count_nonzero(L > 0) >= self.places.p.min_landmarks:
                    dec.events.append(f"place {w} won {far:.1f} m from where it was learned: a new place here")
                    w = self._learn_here(L, th)
                    dec.place, dec.place_activity, dec.recruited = w, 1.0, True
                else:
                    if not again:
                        dec.events.append(f"place {w} won {far:.1f} m from where it was learned: not entered")
                    self.places.current[0] = self.place  # (the place cells' hysteresis holds from the robot's)
                    dec.place = self.place
                    return
            else:
                dec.events.append(f"place {w} won {far:.1f} m from where it was learned, the third such in a row: "
                                  "the position was wrong, entered")
        if dec.recruited:
            dec.events.append(f"new place {w}")
            if self.params.motivation.source_cells and obs.on_source in self.motivation.source_cells:
                # (however it was recruited, a cell learned from the view on the source is one of the source's)
                self.motivation.source_cells[str(obs.on_source)].add(w)
            if obs.heading_deg is not None:
                self.compass.cell_learned(w, obs.heading_deg % 360.0)
            self.poses.recruited(w, obs.true_xy)
            self.gate.recruited(w)
        if w < 0 or w == self.place:
            return
        if self.place >= 0 and self._following >= 0:
            self._judge_following(w)
        self._following = -1
        if self.place >= 0:
            if self.learning:
                t, created = self.transitions.observe(self.place, w)
            else:
                t, created = self.transitions.lookup(self.place, w), False
            if t >= 0:
                self.map.use(t, obs.cycle)
                self.motor.arrive(t)
                if self.learning:
                    kinds = [obs.on_source] if obs.on_source is not None else []
                    if self.params.motivation.source_cells:  # the source's place is the goal (section 5): a way
                        # completed on the disc's edge into a place beside it is not (traced: README, seed 2)
                        kinds = [k for k in kinds if w in self.motivation.source_cells.get(k, ())]
                    if self.params.motivation.source_places:  # a place where a source can be found (section 5)
                        kinds += [k for k in self.motivation.sources_at(w) if k != obs.on_source]
                    for kind in kinds:
                        if self.motivation.learn(t, kind):
                            dec.events.append(f"learned {kind} at transition {t}")
                dec.transition, dec.new_transition = t, created
        else:
            t = -1
            self.motor.reset()
        if not dec.recruited:
            self.gate.entered(w)
            self._rejected = -1
        self.place, self._entered_by = w, t

    def _learn_here(self, L: np.ndarray, th: np.ndarray) -> int:
        """A cell for this view, whatever the place cells' rule says (a source's own place, a look-alike's
        replacement), and the robot in it now."""
        w = self.places.learn_cell(L, th)
        pc = self.places
        pc.current[:], pc.challenger[:], pc.challenges[:], pc.unrecognised[:] = w, -1, 0, 0
        return w

    def _judge_following(self, entered: int) -> None:
        """Leaving the place by another way than the transition followed out of it: a failure of that transition
        if the robot made its whole learned movement on the way (PlanParams.habituate_after)."""
        f = self._following
        if int(self.transitions.source[0, f]) != self.place or int(self.transitions.target[0, f]) == entered:
            return
        v = self.motor.vec[f]
        if float(np.dot(self.motor.iv, v)) >= float(np.dot(v, v)):
            if f >= len(self._failures):
                self._failures = np.concatenate([self._failures, np.zeros(f + 1, np.int32)])
            self._failures[f] += 1

    def _targets(self, obs: Observation, view, dec: Decision) -> np.ndarray:
        f = self.field
        if self.mode == "joystick":
            return f.target_input([math.radians(self.joystick_deg)], [1.0])
        if self.mode == "velocity":  # the wheels follow the command, not the field
            return np.zeros(f.p.n)
        resting = self.mode == "goal" and obs.on_source is not None and obs.on_source == dec.goal
        self._following = -1  # (set again below when a plan is followed)
        if self.mode in ("explore", "goal") and self._stuck(obs.cycle, dec, resting):
            return f.target_input([self._explore_dir], [1.0])
        if self.mode == "goal" and view is not None and self.planning:
            home = self._home(view, dec.goal)
            if home is not None:
                dec.homing = True
                return f.target_input([home], [1.0])
            cands = self._plan(view, obs.cycle, dec.goal)
            dec.candidates = cands
            if cands and self._no_nearer(obs.cycle, dec.goal, max(c.goal for c in cands), resting):
                self._detour(obs.cycle, dec, "no nearer the goal")
                dec.candidates, self._following = [], -1
                return f.target_input([self._explore_dir], [1.0])
            if cands:
                nodes = np.array([c.node for c in cands], dtype=np.int64)
                az = self.motor.remaining(nodes, self.transitions.source[0, nodes] == self.place)
                return f.target_input(az, [c.weight for c in cands])
        # exploration: a random direction, held for a while, then a new one near the current heading
        if obs.cycle >= self._explore_until:
            lo, hi = self.params.explore.hold_cycles
            self._explore_until = obs.cycle + int(self.rng.integers(lo, hi + 1))
            spread = math.radians(self.params.explore.turn_sd_deg)
            self._explore_dir = float((self._heading + self.rng.normal(0.0, spread)) % (2 * math.pi))
        return f.target_input([self._explore_dir], [1.0])

    def _home(self, view, goal: str | None) -> float | None:
        """In a cell learned on ``goal``'s source (MotivationParams.source_homing): the direction to where it was
        learned, from the view now (turned as the place cells read it) and the cell's; None otherwise."""
        mp = self.params.motivation
        if not (mp.source_homing and goal is not None and self.place in self.motivation.source_cells.get(goal, ())):
            return None
        L, th = view
        seen, then = self.places.learned_view(self.place)
        now = np.asarray(th, float) + float(self.places.last_rotation[0])
        return home_direction(f_s(L, self.places.p.s) > 0, now, seen, then, mp.homing_max_shift_deg,
                              mp.homing_min_pairs)

    def _plan(self, view, cycle: int, goal: str | None) -> list[Candidate]:
        if goal is None:
            return []
        goals = np.array(sorted(self.motivation.goal_nodes[goal]), dtype=np.int64)
        key = (goal, self.map.n_links, self.map.n_nodes, cycle // 50)
        if self._plan_cache is None or self._plan_cache[0] != key:
            self._plan_cache = (key, activity_from_costs(self.map.reversed_costs(cycle), goals))
        activity = self._plan_cache[1]
        L, th = view
        pact = self.places.scores(L, th)[0]  # P: the threshold's activity (near places, candidates' weights)
        near_place = self.params.plan.near_place
        near = np.nonzero(pact >= (self.params.place.rt if near_place is None else near_place))[0]
        if self.place >= 0 and self.place not in near:
            near = np.append(near, self.place)
        nodes, origin = [], []
        for place in near.tolist():
            out = self.transitions.outgoing(place)
            out = out[out < len(activity)]
            nodes.extend(out.tolist())
            origin.extend([float(pact[place]) if place < len(pact) else 1.0] * len(out))
        if not nodes:
            return []
        nodes_a, origin_a = np.array(nodes, dtype=np.int64), np.array(origin)
        if goal != self._failures_goal:
            self._forget_failures(goal)
        k = self.params.plan.habituate_after
        if k > 0:
            n = len(self._failures)
            ok = self._failures[np.minimum(nodes_a, n - 1)] * (nodes_a < n) < k
            nodes_a, origin_a = nodes_a[ok], origin_a[ok]
            if not len(nodes_a):
                return []
        cands = self.planner.select(nodes_a, activity[nodes_a], origin_a, strict=self.strict)
        out_here = [c.node for c in cands if int(self.transitions.source[0, c.node]) == self.place]
        self._following = out_here[0] if out_here else -1
        return cands

    def _wheels(self, heading: float, ir, on_source: str | None, active: str | None):
        fp = self.params.field_
        if self.mode == "velocity":
            v, w = self.velocity
        else:
            turn_cw = self.field.turn_rate(heading)
            w = -turn_cw  # counter-clockwise positive, as the body turns
            front = 0.0
            if ir is not None:
                a = np.radians(np.asarray(self.body.ir_angles_deg, float))
                strength = np.clip(np.asarray(ir, float) / fp.obstacle_ir_scale, 0, 1)
                front = float((strength * (np.cos(a) > math.cos(math.radians(50)))).max())
            v = fp.speed * (1.0 - front) * max(0.0, 1.0 - 0.8 * abs(w) / fp.max_turn)
        if self.mode == "goal" and active is not None and on_source == active:
            v, w = 0.0, 0.0  # at the source: stay until sated
        half = w * self.body.wheel_base_m / 2.0
        left, right = v - half, v + half
        peak = max(abs(left), abs(right))
        if peak > self.body.max_speed_mps:
            left, right = left * self.body.max_speed_mps / peak, right * self.body.max_speed_mps / peak
        return (float(left), float(right)), float(w)

    # -- persistence ---------------------------------------------------------------------------------------
    def save(self, path, extra: dict | None = None) -> None:
        from .persistence import save

        save(self, path, extra)

    def load(self, path) -> dict:
        from .persistence import load_into

        return load_into(self, path)

    # -- inspection -------------------------------------------------------------------------------------
    def summary(self) -> dict:
        return {
            "mode": self.mode, "place": self.place, "place_cells": int(self.places.count[0]),
            "transitions": int(self.transitions.count[0]), "links": self.map.n_links,
            "motivations": dict(zip(self.motivation.kinds, self.motivation.level.round(3).tolist(), strict=True)),
            "goal": self.motivation.active,
        }
