"""Differential-drive bodies in a world, many at once (vectorised over animats).

Each step integrates the exact arc of constant wheel speeds, then checks the
disc against every wall: a move that would bring the body within its radius of
a wall, or carry its centre across one, is cut back (bisection) to where it
touches — the robot stops at the wall and cannot tunnel, whatever the speed.
The wheels keep turning against the wall, so the encoders still count (as on
a real robot pushing a wall). Encoders count pulses of the profile's
``mm_per_pulse``; slip and encoder noise are optional.

Sensors: IR by ray casts over a cone around each of the profile's sensor angles, with a response
curve to 0..ir_max; a compass heading (degrees clockwise from north, x being
east); landmark sightings (identity + azimuth from north) for the
abstract-landmark mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from firmware_protocol.profiles import Profile

from .world import World

STEP_S = 0.01  # K-Team speed unit is pulses per 10 ms: the emulator integrates in these steps
IR_CONE_DEG = 15.0  # chosen: half-width of an IR sensor's cone. Koala's sensors are 10-22.5 degrees apart from the
# front round to the sides, so neighbours' cones overlap there and nothing in front or beside falls between two


@dataclass(frozen=True)
class BodyNoise:
    wheel_slip: float = 0.0  # relative std of each wheel's actual speed vs. commanded, per step
    encoder_noise: float = 0.0  # relative std of counted vs. turned pulses
    ir_noise: float = 0.0  # std of IR readings, in IR units
    ir_range_m: float = 0.03  # IR reading halves at this distance from the body surface
    compass_noise_deg: float = 0.0
    compass_offset_deg: float = 0.0  # a fixed bias (magnetic disturbance, misalignment)
    compass_deviation_deg: float = 0.0  # an error that depends on the heading: this amplitude times the sine of
    # the true heading (the one-cycle deviation curve of a compass with an uncorrected hard-iron field nearby)
    azimuth_noise_deg: float = 0.0  # abstract mode: per-landmark azimuth noise
    detect_probability: float = 1.0  # abstract mode: chance a visible landmark is recognised
    max_landmark_range_m: float = math.inf

    def compass_error_deg(self, heading_deg: np.ndarray) -> np.ndarray:
        """The compass's systematic error at these true headings (degrees; noise not included)."""
        h = np.asarray(heading_deg, float)
        if not self.compass_deviation_deg:
            return np.full(h.shape, self.compass_offset_deg)
        return self.compass_offset_deg + self.compass_deviation_deg * np.sin(np.radians(h))


def heading_from_theta(theta: np.ndarray | float) -> np.ndarray:
    """World angle (rad, CCW from east) to compass heading (deg, clockwise from north)."""
    return np.mod(90.0 - np.degrees(theta), 360.0)


class Animats:
    def __init__(
        self,
        world: World,
        profile: Profile,
        n: int = 1,
        poses: np.ndarray | None = None,
        noise: BodyNoise | None = None,
        seed: int = 0,
    ) -> None:
        self.world, self.profile, self.n = world, profile, n
        self.noise = noise or BodyNoise()
        self.rng = np.random.default_rng(seed)
        if poses is None:
            poses = np.tile(np.asarray(world.start, float), (n, 1))
        self.pose = np.array(poses, dtype=float).reshape(n, 3)  # x, y, theta
        self.wheels = np.zeros((n, 2))  # commanded m/s
        self.pulses = np.zeros((n, 2))  # turned pulses (float; firmware reports int)
        self.collisions = np.zeros(n, dtype=int)
        self.t = 0.0
        self.radius = profile.body_radius_m
        self._ir_angles = np.radians(np.asarray(profile.ir_angles_deg, float))
        self._pulses_per_m = 1000.0 / profile.mm_per_pulse
        bad = world.clearance(self.pose[:, :2]) < self.radius - 1e-9
        if bad.any():
            raise ValueError(f"animat(s) {np.nonzero(bad)[0].tolist()} start inside a wall")

    # -- motion -----------------------------------------------------------------------
    def set_wheels(self, left_right_mps: np.ndarray) -> None:
        self.wheels[:] = np.asarray(left_right_mps, dtype=float).reshape(self.n, 2)

    def turn_rates(self, v_wheels: np.ndarray | None = None) -> np.ndarray:
        """(n,) rad/s counter-clockwise of wheel speeds ``v_wheels`` (n, 2) m/s (default: the commanded ones)."""
        v = self.wheels if v_wheels is None else v_wheels
        return (v[:, 1] - v[:, 0]) / self.profile.wheel_base_m

    def step(self, dt: float) -> None:
        """Advance every animat by ``dt`` seconds at its commanded wheel speeds."""
        if dt <= 0:
            return
        v_wheels = self.wheels
        if self.noise.wheel_slip:
            v_wheels = v_wheels * (1.0 + self.rng.normal(0.0, self.noise.wheel_slip, v_wheels.shape))
        turned = v_wheels * dt * self._pulses_per_m
        if self.noise.encoder_noise:
            turned = turned * (1.0 + self.rng.normal(0.0, self.noise.encoder_noise, turned.shape))
        self.pulses += turned
        v = v_wheels.mean(axis=1)
        w = self.turn_rates(v_wheels)
        x, y, th = self.pose.T
        dth = w * dt
        # exact arc; the straight-line limit where |w| is tiny
        small = np.abs(dth) < 1e-9
        safe_w = np.where(small, 1.0, w)
        nx = np.where(small, x + v * dt * np.cos(th), x + v / safe_w * (np.sin(th + dth) - np.sin(th)))
        ny = np.where(small, y + v * dt * np.sin(th), y - v / safe_w * (np.cos(th + dth) - np.cos(th)))
        old = self.pose[:, :2].copy()
        new = np.empty_like(old)
        new[:, 0], new[:, 1] = nx, ny
        blocked = self._blocked(old, new)
        if blocked.any():
            new[blocked] = self._cut_back(old[blocked], new[blocked])
            self.collisions += blocked
        self.pose[:, 0], self.pose[:, 1] = new[:, 0], new[:, 1]
        self.pose[:, 2] = np.mod(th + dth + np.pi, 2 * np.pi) - np.pi
        self.t += dt

    def _blocked(self, old: np.ndarray, new: np.ndarray) -> np.ndarray:
        blocked = self.world.clearance(new) < self.radius
        # A move shorter than the body's diameter that ends clear of every wall cannot
        # have crossed one (it would have passed within half the move of both ends);
        # only longer moves need the swept test.
        long = ((new - old) ** 2).sum(axis=1) >= (2 * self.radius) ** 2
        if long.any():
            blocked[long] |= self.world.crosses_wall(old[long], new[long])
        return blocked

    def _cut_back(self, old: np.ndarray, new: np.ndarray, iterations: int = 6) -> np.ndarray:
        lo = np.zeros(len(old))  # a safe fraction of the move
        hi = np.ones(len(old))
        for _ in range(iterations):
            mid = (lo + hi) / 2
            cand = old + (new - old) * mid[:, None]
            bad = self._blocked(old, cand)
            hi = np.where(bad, mid, hi)
            lo = np.where(bad, lo, mid)
        return old + (new - old) * lo[:, None]

    # -- sensors ----------------------------------------------------------------------------
    def wall_distances(self) -> np.ndarray:
        """(n, ir_count) distance from the body surface to the nearest wall in each IR sensor's cone.

        An IR proximity sensor sees a lobe, not a line: here a cone of ``IR_CONE_DEG`` either side of its
        axis, sampled by the axis and the two edges, and every wall end (door post, corner) inside it. Walls
        have no thickness, so along the axis alone a wall's end was invisible: a robot pressed against a door
        post read 0 on every sensor, drove on at full speed and never moved again (measured: goal trials in
        four rooms standing at a post for 300-500 cycles). Wall ends are not tested for occlusion: the reading
        is negligible beyond a few body radii (``ir_range_m``), where that would matter."""
        n, k = self.n, len(self._ir_angles)
        cone = math.radians(IR_CONE_DEG)
        axes = self.pose[:, 2:3] + self._ir_angles[None, :]
        rays = np.concatenate([axes - cone, axes, axes + cone], axis=1)
        dist = self.world.ray_distance(self.pose[:, :2], rays, max_range=2.0).reshape(n, 3, k).min(axis=1)
        ends = self.world.endpoints
        if len(ends):
            rel = ends[None, :, :] - self.pose[:, None, :2]  # (n, ends, 2)
            d_end = np.hypot(rel[..., 0], rel[..., 1])
            off = np.mod(np.arctan2(rel[..., 1], rel[..., 0])[:, None, :] - axes[:, :, None] + np.pi, 2 * np.pi) - np.pi
            inside = (np.abs(off) <= cone) & (d_end[:, None, :] <= 2.0)
            dist = np.minimum(dist, np.where(inside, d_end[:, None, :], np.inf).min(axis=2))
        return np.maximum(dist - self.radius, 0.0)

    def proximity(self) -> np.ndarray:
        d = self.wall_distances()
        vmax = self.profile.ir_max
        v = vmax / (1.0 + (d / self.noise.ir_range_m) ** 2)
        if self.noise.ir_noise:
            v = v + self.rng.normal(0.0, self.noise.ir_noise, v.shape)
        return np.clip(np.rint(v), 0, vmax).astype(int)

    def compass_heading(self) -> np.ndarray:
        h = heading_from_theta(self.pose[:, 2])
        h = h + self.noise.compass_error_deg(h)
        if self.noise.compass_noise_deg:
            h = h + self.rng.normal(0.0, self.noise.compass_noise_deg, h.shape)
        return np.mod(h, 360.0)

    def landmark_sightings(self) -> tuple[np.ndarray, np.ndarray]:
        """``seen`` (n, L) and ``azimuth_deg`` (n, L, clockwise from north; NaN where unseen):
        what the perception stage would deliver (abstract-landmark mode)."""
        visible, bearing, dist = self.world.landmark_view(self.pose[:, :2])
        nz = self.noise
        seen = visible & (dist <= nz.max_landmark_range_m)
        if nz.detect_probability < 1.0:
            seen &= self.rng.random(seen.shape) < nz.detect_probability
        # (an azimuth is the compass heading plus the bearing from the robot's front: it carries the compass's error)
        az = heading_from_theta(bearing) + nz.compass_error_deg(heading_from_theta(self.pose[:, 2]))[:, None]
        if nz.azimuth_noise_deg:
            az = az + self.rng.normal(0.0, nz.azimuth_noise_deg, az.shape)
        return seen, np.where(seen, np.mod(az, 360.0), np.nan)

    def landmark_sightings_rad(self) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`landmark_sightings`, azimuths in radians and 0 where unseen (the fast path
        for experiments feeding place cells directly)."""
        nz = self.noise
        if (nz.detect_probability < 1.0 or nz.azimuth_noise_deg or nz.compass_deviation_deg
                or math.isfinite(nz.max_landmark_range_m)):
            seen, az = self.landmark_sightings()
            return seen, np.where(seen, np.radians(np.nan_to_num(az)), 0.0)
        visible, bearing, _ = self.world.landmark_view(self.pose[:, :2])
        az = np.mod(math.pi / 2 - bearing + math.radians(nz.compass_offset_deg), 2 * math.pi)
        return visible, np.where(visible, az, 0.0)

    def on_source(self) -> list[str | None]:
        return self.world.source_at(self.pose[:, :2])


class WorldBody:
    """One animat as the firmware emulator's body: wheels in D units, pulses, IR."""

    def __init__(self, animats: Animats, index: int = 0) -> None:
        self.animats, self.index = animats, index
        self.profile = animats.profile
        self.speed_units = (0, 0)

    @classmethod
    def in_world(cls, profile: Profile, world: World, pose=None, noise: BodyNoise | None = None,
                 seed: int = 0) -> WorldBody:
        poses = None if pose is None else np.asarray([pose], float)
        return cls(Animats(world, profile, 1, poses, noise, seed))

    @classmethod
    def in_rectangle(cls, profile: Profile, room=(3.0, 3.0), pose=None, **kw) -> WorldBody:
        return cls.in_world(profile, World.rectangle(*room), pose, **kw)

    def set_speed_units(self, left: int, right: int) -> None:
        self.speed_units = (int(left), int(right))
        self.animats.wheels[self.index] = (self.profile.units_to_mps(left), self.profile.units_to_mps(right))

    def advance(self, dt: float) -> None:
        """Integrate in the firmware's 10 ms steps (the rest carries over to the next call)."""
        self._rest = getattr(self, "_rest", 0.0) + dt
        steps = int(self._rest / STEP_S + 1e-9)  # 2.0 / 0.01 is 199.99999...
        self._rest -= steps * STEP_S
        if steps:
            for _ in range(steps):
                self.animats.step(STEP_S)

    @property
    def pulses(self) -> np.ndarray:
        # Rounded to a micro-pulse: 22 units x 200 steps must count 4400, not 4399.999...
        return np.round(self.animats.pulses[self.index], 6)

    @property
    def pose(self) -> tuple[float, float, float]:
        x, y, th = self.animats.pose[self.index]
        return float(x), float(y), float(th)

    def proximity(self) -> list[int]:
        return self.animats.proximity()[self.index].tolist()

    def ambient(self) -> list[int]:
        return [450] * self.profile.ir_count  # a dim, uniform room (high = dark on K-Team sensors)

    def compass_heading(self) -> float:
        return float(self.animats.compass_heading()[self.index])
