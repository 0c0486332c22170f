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
        self._odo = np.full((64, 2), np.nan)  # grows by doubling; rows past len(self) unused
        self._truth = np.full((64, 2), np.nan)
        self._n = 0
        self.position = np.zeros(2)  # the current dead reckoning, east and north, metres

    def __len__(self) -> int:
        return self._n

    @property
    def odometry(self) -> np.ndarray:
        """(places, 2) the dead reckoning at each recruitment (NaN: unknown), a view."""
        return self._odo[: self._n]

    @property
    def truth(self) -> np.ndarray:
        """(places, 2) the true position at each recruitment (NaN: unknown), a view."""
        return self._truth[: self._n]

    def move(self, east_m: float, north_m: float) -> None:
        self.position = self.position + (east_m, north_m)

    def recruited(self, cell: int, truth_xy: tuple[float, float] | None = None) -> None:
        """Place cell ``cell`` was recruited now: it gets the current dead reckoning and, if known, the true
        position. Cells before it without a pose (learned by ``PlaceCells.learn_cell`` directly) stay unknown."""
        if cell >= len(self._odo):
            grow = np.full((max(cell + 1, 2 * len(self._odo)) - len(self._odo), 2), np.nan)
            self._odo, self._truth = np.vstack([self._odo, grow]), np.vstack([self._truth, grow])
        self._n = max(self._n, cell + 1)
        self._odo[cell] = self.position
        self._truth[cell] = np.nan if truth_xy is None else np.asarray(truth_xy, float).reshape(2)

    def state(self, n_places: int | None = None) -> dict[str, np.ndarray]:
        """``n_places``: the place-cell count; cells without a pose are saved as unknown (NaN)."""
        n = max(self._n, n_places or 0)
        odo, truth = np.full((n, 2), np.nan), np.full((n, 2), np.nan)
        odo[: self._n], truth[: self._n] = self.odometry, self.truth
        return {"odometry": odo, "truth": truth, "position": self.position.copy()}

    def load_state(self, st: dict[str, np.ndarray], n_places: int) -> None:
        """``st`` may be empty (a model saved before places kept their poses): every place unknown (NaN)."""
        if not st:
            odo, truth, pos = np.full((n_places, 2), np.nan), np.full((n_places, 2), np.nan), np.zeros(2)
        else:
            odo, truth = np.asarray(st["odometry"], float), np.asarray(st["truth"], float)
            pos = np.asarray(st["position"], float)
        if odo.shape != (n_places, 2) or truth.shape != (n_places, 2):
            raise ValueError(f"place poses have shapes {odo.shape} and {truth.shape}, expected ({n_places}, 2) "
                             f"for {n_places} place cells")
        if pos.shape != (2,) or not np.isfinite(pos).all():
            raise ValueError(f"place poses: the current position {pos.tolist()} is not two finite numbers")
        cap = max(64, n_places)
        self._odo, self._truth = np.full((cap, 2), np.nan), np.full((cap, 2), np.nan)
        self._odo[:n_places], self._truth[:n_places], self._n = odo, truth, n_places
        self.position = pos.copy()
