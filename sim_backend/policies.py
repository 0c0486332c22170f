"""Exploration policies for the simulator, vectorised over animats.

:class:`RandomWalkAvoid` is the paper's "random exploration" (section 3) with a
Braitenberg-style reflex (section 8): a piecewise-constant random turn rate,
plus turning away from whichever side the IR sensors see closer, and slowing
down (then turning on the spot) when something is ahead. It is a baseline for
the simulator and its tests; the model's own exploration goes through the
neural field.
"""

from __future__ import annotations

import numpy as np

from firmware_protocol.profiles import Profile


class RandomWalkAvoid:
    def __init__(
        self,
        profile: Profile,
        n: int = 1,
        seed: int = 0,
        speed: float = 0.25,
        turn_sd: float = 1.0,  # rad/s, std of the random turn rate
        hold_s: tuple[float, float] = (0.5, 3.0),  # how long one random turn rate lasts
        near: float = 150.0,  # IR reading at which an obstacle fully counts (about 8 cm on a Koala)
    ) -> None:
        self.profile, self.n = profile, n
        self.rng = np.random.default_rng(seed)
        self.speed, self.turn_sd, self.hold_s, self.near = speed, turn_sd, hold_s, near
        a = np.radians(np.asarray(profile.ir_angles_deg, float))
        self._side = np.sin(a)  # > 0 for sensors on the left
        self._front = (np.cos(a) > np.cos(np.radians(50))).astype(float)
        self._turn = self.rng.normal(0.0, turn_sd, n)
        self._until = self.rng.uniform(*hold_s, n)
        self._t = 0.0

    def __call__(self, ir: np.ndarray, dt: float) -> np.ndarray:
        """Wheel speeds (n, 2) in m/s from IR readings (n, ir_count)."""
        self._t += dt
        due = self._t >= self._until
        if due.any():
            k = int(due.sum())
            self._turn[due] = self.rng.normal(0.0, self.turn_sd, k)
            self._until[due] = self._t + self.rng.uniform(*self.hold_s, k)
        p = np.clip(np.asarray(ir, float) / self.near, 0.0, 1.0)
        front = (p * self._front).max(axis=1)
        side = (p * self._side).sum(axis=1)  # > 0: the obstacle is on the left, turn right
        v = self.speed * (1.0 - front)
        w = self._turn * (1.0 - front) - 3.0 * np.tanh(2.0 * side)
        # blocked ahead: rotate on the spot, away from the nearer side (or the current random way)
        spin = np.where(side > 0.05, -1.0, np.where(side < -0.05, 1.0, np.sign(self._turn) + (self._turn == 0)))
        w = np.where(front > 0.8, 2.0 * spin, w)
        half = w * self.profile.wheel_base_m / 2.0
        return np.stack([v - half, v + half], axis=1)
