"""Where each place cell was recruited: for pictures of the map, never read by the model.

The paper's map is topological: a place is a set of landmarks and azimuths (section 3), a transition
a pair of places (section 4), and nothing in planning needs coordinates. People looking at a learned
map do, so each new place keeps two positions beside it:

- ``odometry``: the robot's own dead reckoning (encoders along the compass heading, metres east and
  north) when the place was recruited. It is what a real robot knows; it drifts, and a robot carried
  elsewhere takes its old position along. ``position`` (the current dead reckoning) is saved with the
  model, so a restarted daemon goes on in the same frame.
- ``truth``: where the robot really was, when the caller knows it (the simulator); NaN otherwise. Kept
  apart from odometry so that a picture can show either, and how far they drifted apart.
"""

from __future__ import annotations

import numpy as np


class PlacePoses:
    def __init__(self) -> None:
        self.odometry = np.zeros((0, 2))
        self.truth = np.zeros((0, 2))
        self.position = np.zeros(2)  # the current dead reckoning, east and north, metres

    def __len__(self) -> int:
        return len(self.odometry)

    def move(self, east_m: float, north_m: float) -> None:
        self.position = self.position + (east_m, north_m)

    def recruited(self, truth_xy: tuple[float, float] | None = None) -> None:
        """A new place cell now: it gets the current dead reckoning and, if known, the true position."""
        self.odometry = np.vstack([self.odometry, self.position])
        t = np.full(2, np.nan) if truth_xy is None else np.asarray(truth_xy, float).reshape(2)
        self.truth = np.vstack([self.truth, t])

    def state(self, n_places: int | None = None) -> dict[str, np.ndarray]:
        """``n_places``: the place-cell count; cells learned without a pose (``PlaceCells.learn_cell`` called
        directly: tests, map editing) are saved as unknown (NaN)."""
        odo, truth = self.odometry, self.truth
        if n_places is not None and n_places > len(odo):
            pad = np.full((n_places - len(odo), 2), np.nan)
            odo, truth = np.vstack([odo, pad]), np.vstack([truth, pad])
        return {"odometry": odo.copy(), "truth": truth.copy(), "position": self.position.copy()}

    def load_state(self, st: dict[str, np.ndarray], n_places: int) -> None:
        """``st`` may be empty (a model saved before places kept their poses): every place unknown (NaN)."""
        if not st:
            self.odometry = np.full((n_places, 2), np.nan)
            self.truth = np.full((n_places, 2), np.nan)
            self.position = np.zeros(2)
            return
        odo, truth = np.asarray(st["odometry"], float), np.asarray(st["truth"], float)
        pos = np.asarray(st["position"], float)
        if odo.shape != (n_places, 2) or truth.shape != (n_places, 2):
            raise ValueError(f"place poses have shapes {odo.shape} and {truth.shape}, expected ({n_places}, 2) "
                             f"for {n_places} place cells")
        if pos.shape != (2,) or not np.isfinite(pos).all():
            raise ValueError(f"place poses: the current position {pos.tolist()} is not two finite numbers")
        self.odometry, self.truth, self.position = odo.copy(), truth.copy(), pos.copy()
