"""Motor transitions (paper section 6): the movement that goes with each transition.

While the robot is in a place, its elementary displacements (from the wheel
encoders, oriented by the compass) add up into the integrated vector (I.V.).
When it enters a new place B from A, the I.V. is the movement of transition AB:
learned as it is the first time, averaged with the learned one every later time.
The I.V. is reset on entering a place. Vectors are (east, north) in metres, so
a direction is an azimuth from north, clockwise.
"""

from __future__ import annotations

import math

import numpy as np


class MotorTransitions:
    def __init__(self) -> None:
        self.vec = np.zeros((64, 2))
        self.uses = np.zeros(64, np.int64)
        self.iv = np.zeros(2)

    def integrate(self, distance_m: float, azimuth: float) -> None:
        """Add one elementary displacement (metres, along azimuth radians from north)."""
        self.iv += distance_m * np.array([math.sin(azimuth), math.cos(azimuth)])

    def arrive(self, node: int) -> np.ndarray:
        """Transition ``node`` completed: learn or average its vector, reset the I.V."""
        if node >= len(self.vec):
            grow = max(node + 1, 2 * len(self.vec))
            self.vec = np.vstack([self.vec, np.zeros((grow - len(self.vec), 2))])
            self.uses = np.concatenate([self.uses, np.zeros(grow - len(self.uses), np.int64)])
        self.vec[node] = self.iv if self.uses[node] == 0 else (self.vec[node] + self.iv) / 2.0
        self.uses[node] += 1
        self.iv = np.zeros(2)
        return self.vec[node]

    def reset(self) -> None:
        self.iv = np.zeros(2)

    def direction(self, nodes: np.ndarray) -> np.ndarray:
        """Azimuths (radians from north, clockwise) of the learned movements."""
        v = self.vec[np.asarray(nodes, dtype=np.int64)]
        return np.mod(np.arctan2(v[:, 0], v[:, 1]), 2 * math.pi)

    def remaining(self, nodes: np.ndarray, here: np.ndarray) -> np.ndarray:
        """Azimuths of the movement still to make for each transition: for those out of the place the robot
        is in (``here``), the learned vector less the I.V. already moved since entering it, while some of
        it is still ahead; the learned vector itself for the others (out of another current place: the
        I.V. was not counted from there).

        The learned vector is the whole movement from entering A to entering B (section 6); a robot some
        way into A that follows it whole overshoots sideways by what it has already moved, which at a door
        is the jamb."""
        nodes = np.asarray(nodes, dtype=np.int64)
        v = self.vec[nodes]
        rest = v - self.iv[None, :]
        ahead = np.asarray(here, bool) & ((rest * v).sum(axis=1) > 0.0)
        d = np.where(ahead[:, None], rest, v)
        return np.mod(np.arctan2(d[:, 0], d[:, 1]), 2 * math.pi)

    def norm(self, nodes: np.ndarray) -> np.ndarray:
        return np.linalg.norm(self.vec[np.asarray(nodes, dtype=np.int64)], axis=1)

    def state(self) -> dict[str, np.ndarray]:
        n = int(np.count_nonzero(self.uses)) and int(np.max(np.nonzero(self.uses)[0]) + 1)
        return {"vec": self.vec[:n].copy(), "uses": self.uses[:n].copy(), "iv": self.iv.copy()}

    def load_state(self, st: dict[str, np.ndarray]) -> None:
        n = len(st["vec"])
        self.vec = np.zeros((max(64, n), 2))
        self.uses = np.zeros(max(64, n), np.int64)
        self.vec[:n], self.uses[:n], self.iv = st["vec"], st["uses"], st["iv"].astype(float).copy()
