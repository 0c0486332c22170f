"""The abstract-landmark front end: (landmark id, azimuth) pairs to landmark-neuron activities.

What the vision stage (:mod:`robotd.model.vision`) delivers from images — a
landmark-neuron activity L_i and an azimuth theta_i per neuron — the
simulator's abstract mode delivers directly: a recognised landmark identity is
a neuron with activity 1. Identities are mapped to neuron indices in the order
they are first seen, so the model needs no list of landmarks in advance.
"""

from __future__ import annotations

import numpy as np


class AbstractLandmarks:
    def __init__(self) -> None:
        self.index: dict[int, int] = {}

    @property
    def n(self) -> int:
        return len(self.index)

    def encode(self, ids, azimuths_deg) -> tuple[np.ndarray, np.ndarray]:
        """``L`` (n,) and ``theta`` (n,) in radians from north; unseen neurons have L = 0."""
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        az = np.asarray(azimuths_deg, dtype=float).reshape(-1)
        if len(ids) != len(az):
            raise ValueError(f"landmarks: {len(ids)} ids but {len(az)} azimuths")
        if len(az) and not np.isfinite(az).all():
            raise ValueError("landmarks: azimuths must be finite degrees")
        for i in ids.tolist():
            if i not in self.index:
                self.index[i] = len(self.index)
        L = np.zeros(self.n)
        theta = np.zeros(self.n)
        cols = np.array([self.index[i] for i in ids.tolist()], dtype=np.int64)
        L[cols] = 1.0
        theta[cols] = np.radians(np.mod(az, 360.0))
        return L, theta

    def state(self) -> dict[str, np.ndarray]:
        ids = sorted(self.index, key=lambda i: self.index[i])
        return {"ids": np.array(ids, dtype=np.int64)}

    def load_state(self, st: dict[str, np.ndarray]) -> None:
        self.index = {int(i): k for k, i in enumerate(st["ids"].tolist())}
