"""The issue's acceptance run: 50,000 steps of random walk with avoidance in each preset."""

import numpy as np
import pytest

from firmware_protocol.profiles import KOALA
from sim_backend.explore import explore
from sim_backend.world import PRESETS


def crossings(segments, p0, p1):
    """Independent check (not the world's code): does any move p0 -> p1 properly cross a segment?"""
    a, b = segments[:, :2], segments[:, 2:]

    def orient(p, q, r):  # sign of the turn p -> q -> r, broadcast (M, N)
        cross = (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
        return np.sign(cross)

    P0, P1 = p0[:, None, :], p1[:, None, :]
    A, B = a[None], b[None]
    o1, o2 = orient(P0, P1, A), orient(P0, P1, B)
    o3, o4 = orient(A, B, P0), orient(A, B, P1)
    return ((o1 * o2 < 0) & (o3 * o4 < 0)).any(axis=1)


def min_distance(segments, pts):
    a, b = segments[:, :2][None], segments[:, 2:][None]
    p = pts[:, None, :]
    ab = b - a
    t = np.clip(((p - a) * ab).sum(-1) / (ab * ab).sum(-1), 0, 1)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1).min(axis=1)


@pytest.mark.slow
@pytest.mark.parametrize("name", PRESETS)
def test_random_walk_explores_without_passing_through_walls(name):
    run = explore(name, steps=50_000, seed=1)
    xy = run.positions[:, 0, :]
    segs = run.world.segments
    for lo in range(0, len(xy) - 1, 10_000):  # chunks keep the (moves x segments) arrays small
        hi = min(lo + 10_000, len(xy) - 1)
        assert not crossings(segs, xy[lo:hi], xy[lo + 1 : hi + 1]).any()
        assert min_distance(segs, xy[lo:hi]).min() >= KOALA.body_radius_m - 1e-6
    coverage = run.coverage()
    print(f"{name}: coverage of the free area {coverage:.1%} after 50,000 steps")
    assert coverage >= 0.8
