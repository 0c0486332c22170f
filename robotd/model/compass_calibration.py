"""The compass's deviation curve, learned from what the robot sees (section 2's azimuths need a true north).

Eq. 1 compares azimuths "relative to the north given by a compass". A magnetic compass on a robot errs by an
amount that depends on the heading: the motors' magnets and the chassis' steel (hard and soft iron) add a curve
of one and two cycles a turn, easily 10-20 degrees uncorrected, while the place cells' compass tolerance takes
out 8 (``PlaceParams.compass_tolerance_deg``): beyond it a place is no longer recognised at every heading.

The world does not turn when the robot does, so the camera measures that curve. Between two frames taken a few
centimetres apart and a few degrees of heading apart, a landmark neuron seen in both should keep its azimuth; the
median change of the azimuths of the landmarks seen in both is the change of the compass's error between the two
headings (the move's parallax turns landmarks on either side opposite ways, so it largely cancels in the
median). Each such pair of frames is one equation ``e(h2) - e(h1) = median change``, with ``e`` a sum of
sines and cosines of one and two times the true heading (the classic deviation curve of a ship's compass);
least squares over the last ``memory_pairs`` of them gives ``e`` up to a constant, and a constant common to
every reading cancels in every comparison of azimuths. Once the pairs cover the circle of headings and the
curve found is larger than ``apply_deg``, every heading the model reads is corrected by it; a compass that is
right (the simulator's) stays uncorrected, bit for bit.

Plain arrays in, a heading out: no clock, no I/O (CompassCalibrationParams: why these values).
"""

from __future__ import annotations

import math

import numpy as np

from .params import CompassCalibrationParams

_GRID = np.radians(np.arange(0.0, 360.0, 5.0))  # where the curve's size is read


def _basis(h_rad: float | np.ndarray) -> np.ndarray:
    """sin h, cos h, sin 2h, cos 2h: a compass's deviation curve (one and two cycles a turn)."""
    h = np.asarray(h_rad, float)
    s, c = np.sin(h), np.cos(h)
    return np.stack([s, c, 2 * s * c, c * c - s * s], axis=-1)  # (twice the angle from the once: half the trig)


def _wrap_deg(a):
    return np.mod(np.asarray(a, float) + 180.0, 360.0) - 180.0


class CompassCalibration:
    def __init__(self, params: CompassCalibrationParams | None = None) -> None:
        self.p = p = params or CompassCalibrationParams()
        for ok, name, want in ((p.memory_pairs >= 1, "memory_pairs", ">= 1"),
                               (1 <= p.min_pairs <= p.memory_pairs, "min_pairs", "in [1, memory_pairs]"),
                               (p.history_frames >= 1, "history_frames", ">= 1"),
                               (p.min_common >= 1, "min_common", ">= 1"),
                               (0.0 < p.min_turn_deg < 180.0, "min_turn_deg", "in (0, 180)"),
                               (p.max_move_m >= 0.0, "max_move_m", ">= 0"),
                               (0.0 <= p.apply_deg <= p.max_deg, "apply_deg", "in [0, max_deg]"),
                               (0.0 < p.max_resultant <= 1.0, "max_resultant", "in (0, 1]")):
            if not ok:
                raise ValueError(f"compass.{name}={getattr(p, name)} must be {want}")
        self._buf = np.zeros((self.p.memory_pairs, 3))  # the last pairs: reading 1, reading 2, median change
        self._n = 0  # pairs held (up to memory_pairs)
        self._next = 0  # where the next one goes
        self.coef = np.zeros(4)  # the curve in use (zeros until applied)
        self.active = False
        self.pairs = 0  # pairs of frames counted, ever
        self._anchor: tuple[float, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._since = 0  # frames since the anchor
        # the raw reading each place cell was learned with while no curve was applied (NaN: learned with
        # one): when one is, their azimuths are turned by its error there (``uncorrected_cells``)
        self._cell_reading = np.zeros(0)

    # -- reading ------------------------------------------------------------------------------------
    @property
    def applied(self) -> bool:
        """A curve is known and in use: not while ``calibrate`` is off, even with one learned before (a model
        file keeps it; turned on again, it is used again)."""
        return self.active and self.p.calibrate

    def deviation(self, heading_deg: float) -> float:
        """The compass's error at this reading (degrees; 0 while no curve is applied)."""
        if not self.applied:
            return 0.0
        return float(_wrap_deg(heading_deg - self.correct(heading_deg)))

    def correct(self, heading_deg: float) -> float:
        """The reading with the learned error taken out (degrees, [0, 360)); as it is while none is applied."""
        if not self.applied:
            return heading_deg
        return float(_true(np.array([heading_deg]), self.coef)[0])

    def amplitude(self) -> float:
        """The largest error of the curve in use over all headings (degrees)."""
        return float(np.abs(_basis(_GRID) @ self.coef).max())

    # -- learning -----------------------------------------------------------------------------------
    def observe(self, heading_deg: float, position: np.ndarray, L: np.ndarray, theta_rad: np.ndarray) -> bool:
        """One frame: the raw compass reading, the odometry's position (metres) and the view with azimuths
        from that raw reading (radians; L > 0 where a landmark neuron is active). True when it made a pair."""
        p = self.p
        if not p.calibrate:
            return False
        idx = np.flatnonzero(np.asarray(L) > 0)
        here = (float(heading_deg), np.asarray(position, float).copy(), idx, np.asarray(theta_rad)[idx].astype(float))
        a = self._anchor
        self._since += 1
        if a is None or self._since > p.history_frames or float(np.hypot(*(here[1] - a[1]))) > p.max_move_m:
            self._anchor, self._since = here, 0  # too far (parallax) or too long ago: start again from here
            return False
        if abs(float(_wrap_deg(here[0] - a[0]))) < p.min_turn_deg:
            return False  # not turned enough for the change of error to show
        self._anchor, self._since = here, 0
        _, i_old, i_new = np.intersect1d(a[2], idx, assume_unique=True, return_indices=True)
        if len(i_old) < p.min_common:
            return False
        d = _wrap_deg(np.degrees(here[3][i_new] - a[3][i_old]))
        med = float(np.median(d))
        if float(np.median(np.abs(d - med))) > p.max_spread_deg:
            return False  # the landmarks disagree (look-alikes answered): no measurement
        self._buf[self._next] = a[0], here[0], med
        self._next = (self._next + 1) % len(self._buf)
        self._n = min(self._n + 1, len(self._buf))
        self.pairs += 1
        if self._n >= p.min_pairs and self.pairs % (REFIT_APPLIED if self.active else REFIT_EVERY) == 0:
            self._solve()
        return True

    def _solve(self) -> None:
        p = self.p
        r0, r1, med = self._buf[: self._n].T
        both = np.radians(np.concatenate([r0, r1]))
        for k in (1, 2):  # the headings must cover the circle, or the curve is not known all round
            if math.hypot(float(np.mean(np.sin(k * both))), float(np.mean(np.cos(k * both)))) > p.max_resultant:
                return
        # least squares in the true headings, which depend on the curve: start from the readings and refit
        # at the headings the last fit gives (three rounds; a fourth would move a 10-degree curve by 0.09
        # degrees, a 20-degree one by 0.4: what a 20-degree curve is left with, 0.7 in the tests, is mostly this)
        coef = np.zeros(4)
        readings = np.concatenate([r0, r1])
        for _ in range(3):
            b = _basis(np.radians(_true(readings, coef)))
            x = b[self._n:] - b[: self._n]
            coef = np.linalg.lstsq(x, med, rcond=None)[0]
        size = float(np.abs(_basis(_GRID) @ coef).max())
        if size > p.max_deg:  # no compass errs that much and still reads headings: the pairs are wrong
            self.active, self.coef = False, np.zeros(4)
            return
        # applied from apply_deg up, dropped below half of it (no flicker at the edge)
        self.active = size >= p.apply_deg or (self.active and size >= p.apply_deg / 2)
        self.coef = coef if self.active else np.zeros(4)

    def cell_learned(self, cell: int, heading_deg: float) -> None:
        """Place cell ``cell`` was learned now, from the raw reading ``heading_deg``."""
        if cell >= len(self._cell_reading):
            grown = np.full(max(64, 2 * (cell + 1)), np.nan)
            grown[: len(self._cell_reading)] = self._cell_reading
            self._cell_reading = grown
        self._cell_reading[cell] = np.nan if self.applied else heading_deg

    def uncorrected_cells(self) -> tuple[np.ndarray, np.ndarray]:
        """Once a curve is applied: the cells learned before it and how far (radians) to turn their azimuths,
        minus the curve's error at the reading they were learned with, so that they read as views read now;
        each is given once. (Nothing while no curve is applied.)"""
        if not self.applied:
            return np.zeros(0, np.int64), np.zeros(0)
        cells = np.flatnonzero(~np.isnan(self._cell_reading))
        delta = -np.radians([self.deviation(float(h)) for h in self._cell_reading[cells]])
        self._cell_reading[cells] = np.nan
        return cells, delta

    def restart(self) -> None:
        """The robot was carried elsewhere: the last frame is no neighbour of the next (the curve stays)."""
        self._anchor, self._since = None, 0

    # -- persistence --------------------------------------------------------------------------------
    def state(self) -> dict[str, np.ndarray]:
        order = (np.arange(self._n) + (self._next - self._n)) % len(self._buf)  # oldest first
        return {"pairs": self._buf[order].copy(), "coef": self.coef.copy(),
                "scalars": np.array([float(self.active), float(self.pairs)]), "cells": self._cell_reading.copy()}

    def load_state(self, st: dict[str, np.ndarray]) -> None:
        buf, coef, sc = (np.asarray(st[k], float) for k in ("pairs", "coef", "scalars"))
        if buf.ndim != 2 or buf.shape[1] != 3 or coef.shape != (4,) or sc.shape != (2,):
            raise ValueError("compass calibration arrays have the wrong shapes")
        buf = buf[-len(self._buf):]
        self._buf[: len(buf)], self._n, self._next = buf, len(buf), len(buf) % len(self._buf)
        self.coef, self.active, self.pairs = coef, bool(sc[0]), int(sc[1])
        self._cell_reading = np.asarray(st.get("cells", np.zeros(0)), float).reshape(-1).copy()
        self._anchor, self._since = None, 0


REFIT_EVERY = 10  # pairs between fits until a curve is applied (pairs come every few frames)
REFIT_APPLIED = 100  # and once one is: it changes slowly (a fit over 2,000 pairs takes a few milliseconds)


def _true(reading_deg: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """The headings h whose readings are these, h + e(h) = reading (degrees): the curve is a function of the
    true heading (an iron field's error turns with the robot), found by four fixed-point steps (they converge
    where |e'| < 1, for any compass that reads headings at all; left: 0.003 degrees of a one-cycle curve of 10,
    0.09 of 20; 0.11 of a two-cycle curve of 12, 1.6 of 20, where the steps converge slowly)."""
    r = np.radians(np.asarray(reading_deg, float))
    if not coef.any():
        return np.degrees(r) % 360.0
    h = r
    for _ in range(4):
        h = r - np.radians(_basis(h) @ coef)
    return np.degrees(h) % 360.0
