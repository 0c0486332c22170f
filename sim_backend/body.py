"""A differential-drive body in a plain rectangular room.

This is the body behind the firmware emulator until the simulator's worlds
exist: wheels follow the commanded speed units of the profile, encoders count
pulses (0.045 mm each on a Koala), and each IR sensor sees the distance to the
nearest wall along its direction. Kinematics are integrated exactly for
piecewise-constant wheel speeds in 10 ms steps (the firmware's speed period).
"""

from __future__ import annotations

import math

import numpy as np

from firmware_protocol.profiles import Profile

STEP_S = 0.01  # K-Team speed unit is pulses per 10 ms


class RectRoomBody:
    def __init__(
        self,
        profile: Profile,
        room: tuple[float, float] = (3.0, 3.0),
        pose: tuple[float, float, float] | None = None,
        ir_range_m: float = 0.03,
        ir_noise: float = 0.0,
        seed: int = 0,
    ) -> None:
        self.profile = profile
        self.room = room
        x, y, th = pose if pose is not None else (room[0] / 2, room[1] / 2, 0.0)
        self.x, self.y, self.theta = float(x), float(y), float(th)
        self.speed_units = (0, 0)  # commanded D units
        self.pulses = np.zeros(2)  # float pulse counts; the firmware reports int()
        self.ir_range_m = ir_range_m  # IR value halves at this distance from the body surface
        self.ir_noise = ir_noise
        self.collisions = 0
        self._rng = np.random.default_rng(seed)
        self._angles = np.radians(np.asarray(profile.ir_angles_deg, dtype=float))
        self._rest = 0.0  # time not yet integrated (below one step)
        # Pulses one speed unit turns in one step (exactly 1 on K-Team bases, by definition of the unit).
        self._pulses_per_unit_step = round(profile.speed_unit_mps * STEP_S * 1000.0 / profile.mm_per_pulse, 9)

    # -- motion ------------------------------------------------------------------
    def set_speed_units(self, left: int, right: int) -> None:
        self.speed_units = (int(left), int(right))

    def wheel_mps(self) -> tuple[float, float]:
        return self.profile.units_to_mps(self.speed_units[0]), self.profile.units_to_mps(self.speed_units[1])

    def advance(self, dt: float) -> None:
        """Integrate ``dt`` seconds at the current wheel speeds."""
        if dt <= 0:
            return
        total = self._rest + dt
        steps = int(total / STEP_S + 1e-9)  # 2.0 / 0.01 is 199.99999...
        self._rest = total - steps * STEP_S
        if steps == 0:
            return
        vl, vr = self.wheel_mps()
        # Encoders count what the wheels turned even if the body is blocked (wheel slip at a wall).
        self.pulses += np.array(self.speed_units, dtype=float) * (steps * self._pulses_per_unit_step)
        v, w = (vl + vr) / 2.0, (vr - vl) / self.profile.wheel_base_m
        r = self.profile.body_radius_m
        for _ in range(min(steps, 100_000)):
            if abs(w) < 1e-12:
                nx = self.x + v * STEP_S * math.cos(self.theta)
                ny = self.y + v * STEP_S * math.sin(self.theta)
            else:
                th2 = self.theta + w * STEP_S
                nx = self.x + v / w * (math.sin(th2) - math.sin(self.theta))
                ny = self.y - v / w * (math.cos(th2) - math.cos(self.theta))
            self.theta = (self.theta + w * STEP_S + math.pi) % (2 * math.pi) - math.pi
            cx = min(max(nx, r), self.room[0] - r)
            cy = min(max(ny, r), self.room[1] - r)
            if (cx, cy) != (nx, ny):
                self.collisions += 1
            self.x, self.y = cx, cy

    # -- sensors -----------------------------------------------------------------
    def wall_distances(self) -> np.ndarray:
        """Distance from the body surface to the room wall along each IR direction."""
        a = self.theta + self._angles
        c, s = np.cos(a), np.sin(a)
        with np.errstate(divide="ignore", invalid="ignore"):
            tx = np.where(c > 0, (self.room[0] - self.x) / c, np.where(c < 0, -self.x / c, np.inf))
            ty = np.where(s > 0, (self.room[1] - self.y) / s, np.where(s < 0, -self.y / s, np.inf))
        return np.maximum(np.minimum(tx, ty) - self.profile.body_radius_m, 0.0)

    def proximity(self) -> list[int]:
        d = self.wall_distances()
        vmax = self.profile.ir_max
        v = vmax / (1.0 + (d / self.ir_range_m) ** 2)
        if self.ir_noise:
            v = v + self._rng.normal(0.0, self.ir_noise, size=v.shape)
        return [int(x) for x in np.clip(np.rint(v), 0, vmax)]

    def ambient(self) -> list[int]:
        # A dim, uniform room: high values mean dark on K-Team ambient sensors.
        return [450] * self.profile.ir_count
