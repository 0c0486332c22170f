"""Random exploration runs: the trajectory and the coverage of the free area."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_protocol.profiles import KOALA, Profile

from .body import Animats
from .policies import RandomWalkAvoid
from .world import World


@dataclass
class Exploration:
    world: World
    positions: np.ndarray  # (steps, n, 2)
    collisions: np.ndarray  # (n,)

    def coverage(self, cell: float = 0.25) -> float:
        """Fraction of the reachable free cells that some animat's centre visited."""
        free = self.world.free_cells(cell)
        key = lambda xy: set(map(tuple, np.floor(xy / cell).astype(int)))  # noqa: E731
        free_keys = key(free)
        return len(key(self.positions.reshape(-1, 2)) & free_keys) / len(free_keys)


def explore(world: World | str, steps: int, n: int = 1, dt: float = 0.1, seed: int = 0,
            profile: Profile = KOALA, speed: float = 0.25) -> Exploration:
    w = world if isinstance(world, World) else World.load(world)
    a = Animats(w, profile, n, seed=seed)
    policy = RandomWalkAvoid(profile, n, seed=seed, speed=speed)
    out = np.empty((steps, n, 2))
    for k in range(steps):
        a.set_wheels(policy(a.proximity(), dt))
        a.step(dt)
        out[k] = a.pose[:, :2]
    return Exploration(w, out, a.collisions.copy())
