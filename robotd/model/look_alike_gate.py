"""A place recognised far from where the robot's own movement says it was learned is a look-alike.

Section 4 codes "two successively reached places" as a transition. From images a place is sometimes
recognised in another room (two rooms, vision, seed 1, 30,000 cycles: place 4 won once 5 m from where it was
learned); the robot did not reach it, and the two transitions made then (into it and out of it) join places
5 m apart. The plan takes such a transition as a short cut and follows it from the real place 4, away from the
door, round and back (README, "A place seen in the other room"). The motor transitions (section 6) already
integrate the movement between places; this gate keeps that integration anchored to the map: each place gets
the integrated position where it was learned, the position is set to a place's when the robot enters it (so
the error is never more than the movement since the last place entered, plus where in a place field it
entered), and a place that wins farther than ``max_jump_m`` from its own position is not entered.

Three look-alikes in a row with no place entered near between them say the position is what is wrong (a
carry the daemon was not told of, a wheel slip, a first place after a carry that was itself a look-alike):
the third is entered and the position set to it.

It has a frame of its own, apart from ``PlacePoses`` (the plain dead reckoning, for pictures of the map): set
back to a place on every entry, it would make the stuck detector and the compass's calibration see jumps.
"""

from __future__ import annotations

import numpy as np


class LookAlikeGate:
    STRIKES = 3  # look-alikes in a row that say the position is lost (the module's docstring)

    def __init__(self, max_jump_m: float) -> None:
        if not max_jump_m >= 0.0:
            raise ValueError(f"map.max_jump_m={max_jump_m} must be 0 (off) or a distance in metres")
        self.max_jump_m = float(max_jump_m)
        self.position = np.zeros(2)
        self.known = False  # False: carried, or just started: the next place entered says where the robot is
        self._xy = np.full((64, 2), np.nan)
        self.strikes = 0  # look-alikes since a place was last entered near where it was learned

    @property
    def on(self) -> bool:
        return self.max_jump_m > 0.0

    def move(self, east_m: float, north_m: float) -> None:
        self.position = self.position + (east_m, north_m)

    def distance(self, cell: int) -> float:
        """Metres from here to where ``cell`` was learned (NaN: not known)."""
        if not self.known or cell >= len(self._xy):
            return float("nan")
        return float(np.hypot(*(self._xy[cell] - self.position)))

    def allows(self, cell: int) -> bool:
        """``cell`` may be entered: the gate is off, or where it was learned is not known, or it is near."""
        d = self.distance(cell)
        return not self.on or not d > self.max_jump_m

    def judge(self, cell: int) -> bool:
        """The place cells' winner ``cell`` is about to be entered: False if it is a look-alike (counted); True if
        it may be, or if it is the third look-alike in a row (the position is forgotten: ``entered`` sets it)."""
        if self.allows(cell):
            return True
        self.strikes += 1
        if self.strikes < self.STRIKES:
            return False
        self.known, self.strikes = False, 0
        return True

    def recruited(self, cell: int) -> None:
        """``cell`` was learned here (a frame starts where the first one is)."""
        if cell >= len(self._xy):
            grow = np.full((max(cell + 1, 2 * len(self._xy)) - len(self._xy), 2), np.nan)
            self._xy = np.vstack([self._xy, grow])
        self._xy[cell] = self.position
        self.known = True

    def entered(self, cell: int) -> None:
        """The robot entered ``cell``: it is where that place was learned, as far as the map knows."""
        if cell < len(self._xy) and np.isfinite(self._xy[cell]).all():
            self.position, self.known, self.strikes = self._xy[cell].copy(), True, 0

    def relocated(self) -> None:
        self.known, self.strikes = False, 0

    def state(self, n_places: int) -> dict[str, np.ndarray]:
        xy = np.full((n_places, 2), np.nan)
        m = min(n_places, len(self._xy))
        xy[:m] = self._xy[:m]
        return {"xy": xy, "position": np.array([*self.position, float(self.known), float(self.strikes)])}

    def load_state(self, st: dict[str, np.ndarray], n_places: int) -> None:
        """``st`` may be empty (a model saved before the gate): no place's position known, all allowed."""
        self._xy = np.full((max(64, n_places), 2), np.nan)
        if not st:
            self.position, self.known = np.zeros(2), False
            return
        xy, pos = np.asarray(st["xy"], float), np.asarray(st["position"], float)
        if xy.shape != (n_places, 2) or pos.shape != (4,):
            raise ValueError(f"look-alike gate: shapes {xy.shape} and {pos.shape}, expected ({n_places}, 2) and (4,)")
        self._xy[:n_places] = xy
        self.position, self.known, self.strikes = pos[:2].copy(), bool(pos[2]), int(pos[3])
