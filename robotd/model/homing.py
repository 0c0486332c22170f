"""Homing on a learned view: the direction from where the robot is to where a place cell was learned.

Section 5 makes the source's place the goal, but says nothing of how the robot finds the source inside that
place: a place cell from images wins over ~0.5 m, a source is a disc of 0.25 m (README, "The last metre"). The
view a cell learned (its landmarks' compass azimuths, Eq. 1's theta) holds the answer: for a landmark at
distance D seen at azimuth a now and b from the learned spot, the unit vectors u(a) - u(b) sum to about
(home - here) / D. This is the average-landmark-vector model of insect homing (Lambrinos et al. 2000, after
Cartwright & Collett 1983), computed here over the landmarks the view and the cell share, as the snapshot
model pairs them; it needs no distances, only the compass azimuths the place cells already hold.
"""

from __future__ import annotations

import math

import numpy as np


def home_direction(seen_now: np.ndarray, theta_now: np.ndarray, seen_then: np.ndarray, theta_then: np.ndarray,
                   max_shift_deg: float, min_pairs: int) -> float | None:
    """Compass direction (radians) from here to where the view ``(seen_then, theta_then)`` was learned, from the
    landmarks seen in both (boolean masks over the landmark neurons; azimuths in radians). A landmark found more
    than ``max_shift_deg`` from its learned azimuth is taken for a look-alike and left out; None with fewer than
    ``min_pairs`` landmarks left, or when their vectors cancel (here is the learned spot, as near as they tell)."""
    n = min(len(seen_now), len(seen_then))
    both = np.asarray(seen_now[:n], bool) & np.asarray(seen_then[:n], bool)
    a, b = np.asarray(theta_now[:n], float)[both], np.asarray(theta_then[:n], float)[both]
    shift = np.abs((a - b + math.pi) % (2 * math.pi) - math.pi)
    keep = shift <= math.radians(max_shift_deg)
    if np.count_nonzero(keep) < min_pairs:
        return None
    a, b = a[keep], b[keep]
    v = np.array([np.cos(a).sum() - np.cos(b).sum(), np.sin(a).sum() - np.sin(b).sum()])
    if not np.hypot(*v) > 1e-9:
        return None
    # u(a) points from the robot to the landmark: the sum of u(a) - u(b) points from here towards home
    return float(math.atan2(v[1], v[0]) % (2 * math.pi))
