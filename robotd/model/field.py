"""The neural field that turns proposed directions into one movement (paper section 8, Eq. 2).

    tau df(x,t)/dt = -f(x,t) + I(x,t) + h + sum_z w(z) s(f(x - z, t))

over x = azimuth from north (n neurons around the circle), with h < 0 the
resting level, w a difference-of-Gaussians lateral kernel (local excitation,
wider inhibition, a global inhibition) applied by circular convolution (FFT),
and s a logistic output (Amari's field needs a bounded output; the paper
writes f, we read it as the field's output). Inputs are Gaussian-smoothed
Diracs (section 8: "convolution of the Dirac like signal ... with a
Gaussian"): positive at the directions of the candidate transitions, weighted
by goal activity x origin recognition, and negative towards obstacles seen by
the IR sensors (the Braitenberg-like reflex). Close inputs merge into one
attractor at their mean; far apart, two attractors (bifurcation); a peak, once
formed, holds against a competitor of equal strength (hysteresis, so the robot
does not oscillate between two directions).

Movement: the robot turns along the slope of the field at its current heading
(the paper: rotation proportional to the field's derivative at x_c). The
activity is first smoothed widely, so that a peak behind the robot still gives
a slope to follow, and a bump that an obstacle holds below threshold still
steers; at the peak the turn rate goes to zero.
"""

from __future__ import annotations

import math

import numpy as np

from .params import FieldParams


def circular_gaussian(x: np.ndarray, centre, sigma: float) -> np.ndarray:
    """exp(-d^2 / 2 sigma^2) with d the circular distance; ``centre`` may be an array (one row each)."""
    c = np.atleast_1d(np.asarray(centre, dtype=float))
    d = np.mod(x[None, :] - c[:, None] + math.pi, 2 * math.pi) - math.pi
    return np.exp(-0.5 * (d / sigma) ** 2)


class NeuralField:
    def __init__(self, params: FieldParams | None = None) -> None:
        self.p = p = params or FieldParams()
        if p.h >= 0:
            raise ValueError(f"field.h={p.h} must be negative (Eq. 2: a negative resting level)")
        if p.n < 36:
            raise ValueError(f"field.n={p.n}: at least 36 neurons are needed")
        self.x = 2 * math.pi * np.arange(p.n) / p.n
        self.dx = 2 * math.pi / p.n
        z = np.mod(self.x + math.pi, 2 * math.pi) - math.pi
        kernel = (p.exc_amp * np.exp(-0.5 * (z / math.radians(p.exc_sigma_deg)) ** 2)
                  - p.inh_amp * np.exp(-0.5 * (z / math.radians(p.inh_sigma_deg)) ** 2)
                  - p.global_inh)
        self._kernel_f = np.fft.rfft(kernel * self.dx)  # an integral over angle: independent of n
        read = np.exp(-0.5 * (z / math.radians(p.readout_sigma_deg)) ** 2)
        self._read_f = np.fft.rfft(read / read.sum())
        self.u = np.full(p.n, p.h)

    def reset(self) -> None:
        self.u = np.full(self.p.n, self.p.h)

    def output(self, u: np.ndarray | None = None) -> np.ndarray:
        u = self.u if u is None else u
        return 1.0 / (1.0 + np.exp(-self.p.beta * u))

    def lateral(self, out: np.ndarray) -> np.ndarray:
        return np.fft.irfft(np.fft.rfft(out) * self._kernel_f, n=self.p.n)

    # -- inputs ----------------------------------------------------------------------------------
    def target_input(self, azimuths, weights) -> np.ndarray:
        az, w = np.atleast_1d(np.asarray(azimuths, float)), np.atleast_1d(np.asarray(weights, float))
        if not len(az):
            return np.zeros(self.p.n)
        g = circular_gaussian(self.x, az, math.radians(self.p.input_sigma_deg))
        return self.p.input_gain * (w[:, None] * g).sum(axis=0)

    def obstacle_input(self, heading: float, ir, ir_angles_deg) -> np.ndarray:
        """Negative input towards each IR sensor that sees something; ``heading`` is the robot's azimuth.

        Sensor angles are counter-clockwise from the robot's front, azimuths clockwise from north:
        sensor j looks at azimuth ``heading - angle_j``."""
        strength = np.clip(np.asarray(ir, float) / self.p.obstacle_ir_scale, 0.0, 1.0)
        if not strength.any():
            return np.zeros(self.p.n)
        az = heading - np.radians(np.asarray(ir_angles_deg, float))
        g = circular_gaussian(self.x, az, math.radians(self.p.obstacle_sigma_deg))
        return -self.p.obstacle_gain * (strength[:, None] * g).sum(axis=0)

    # -- dynamics ----------------------------------------------------------------------------------
    def step(self, inp: np.ndarray, steps: int | None = None) -> np.ndarray:
        """Euler steps of Eq. 2 (dt = 1 in units of the control step; tau in the same units)."""
        p = self.p
        for _ in range(p.settle_steps if steps is None else steps):
            self.u = self.u + (-self.u + inp + p.h + self.lateral(self.output())) / p.tau
        return self.u

    def peak(self) -> float:
        return float(self.x[int(np.argmax(self.u))])

    def peaks(self, level: float = 0.0) -> list[float]:
        """Azimuths of the local maxima above ``level`` (the field's attractors being occupied)."""
        u = self.u
        left, right = np.roll(u, 1), np.roll(u, -1)
        idx = np.nonzero((u > level) & (u >= left) & (u > right))[0]
        return [float(self.x[i]) for i in idx]

    def turn_rate(self, heading: float) -> float:
        """Turn rate (rad/s, clockwise positive) along the smoothed output's slope at ``heading``."""
        p = self.p
        # The activity itself, not the output: a bump held below threshold by an obstacle still has a slope
        smooth = np.fft.irfft(np.fft.rfft(self.u) * self._read_f, n=p.n)
        pos = (heading % (2 * math.pi)) / self.dx
        i = int(pos) % p.n
        slope = (smooth[(i + 1) % p.n] - smooth[(i - 1) % p.n]) / (2 * self.dx)
        return float(np.clip(p.turn_gain * slope * p.n, -p.max_turn, p.max_turn))
