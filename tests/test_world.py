"""Worlds: presets, validation errors naming the field, and geometry against independent reference code."""

import json
import math

import numpy as np
import pytest

from sim_backend.world import PRESETS, World, WorldError


def brute_visible(world, point, landmark):
    """Reference: a sight line is blocked if it properly crosses any segment (float64, one at a time)."""
    p = np.asarray(point, float)
    d = np.asarray(landmark, float) - p
    for x1, y1, x2, y2 in world.segments:
        s = np.array([x2 - x1, y2 - y1])
        w = np.array([x1, y1]) - p
        den = d[0] * s[1] - d[1] * s[0]
        if abs(den) < 1e-12:
            continue
        t = (w[0] * s[1] - w[1] * s[0]) / den
        u = (w[0] * d[1] - w[1] * d[0]) / den
        if 1e-6 < t < 1 - 1e-3 and 0 <= u <= 1:
            return False
    return True


@pytest.mark.parametrize("name", PRESETS)
def test_presets_load_with_doors_wide_enough(name):
    w = World.load(name)
    assert len(w.landmarks) >= 16 and {s.kind for s in w.sources} == {"eat", "drink", "rest"}
    # every free cell is reachable from the start: doors let a 0.32 m robot through
    free = w.free_cells(0.1)
    area = w.size[0] * w.size[1]
    assert len(free) * 0.01 > 0.6 * area
    # every room has most of its floor reachable from the start
    side = 3.0 if name == "four-rooms" else 4.0
    for rx in np.arange(0.0, w.size[0], side):
        for ry in np.arange(0.0, w.size[1], side):
            inside = (free[:, 0] > rx) & (free[:, 0] < rx + side) & (free[:, 1] > ry) & (free[:, 1] < ry + side)
            assert inside.sum() * 0.01 > 0.5 * side * side, f"room at {rx, ry} is not reachable"


@pytest.mark.parametrize(
    "change,match",
    [
        ({"colour": "red"}, r"unknown key\(s\) \['colour'\]"),
        ({"size": [4.0]}, "size must be a list of 2"),
        ({"start": [0.05, 2.0, 0.0]}, "start .* is inside west outer wall"),
        ({"start": [2.8, 1.2, 0.0]}, "start .* inside an obstacle"),
        ({"sources": [{"kind": "eat", "pos": [0.1, 2.0], "radius": 0.3}]}, r"sources\[0\] .* overlaps west outer wall"),
        ({"sources": [{"kind": "sleep", "pos": [1.0, 2.0]}]}, r"sources\[0\].kind='sleep'"),
        ({"landmarks": [{"id": 1, "pos": [9.0, 1.0]}]}, r"landmarks\[0\].pos .* outside"),
        ({"landmarks": [{"id": 1, "pos": [1, 1]}, {"id": 1, "pos": [2, 2]}]}, r"landmarks\[1\].id=1 must be a unique"),
        ({"walls": [[1, 1, 1, 1]]}, r"walls\[0\] has zero length"),
        ({"obstacles": [[2, 2, 1, 3]]}, r"obstacles\[0\] needs xmin < xmax"),
    ],
)
def test_invalid_worlds_name_the_field(change, match):
    d = {"name": "t", "size": [4.0, 4.0], "start": [1.0, 1.0, 0.0], "obstacles": [[2.6, 1.0, 3.1, 1.5]]}
    d.update(change)
    with pytest.raises(WorldError, match=match):
        World.from_dict(d, "t.toml")


def test_a_user_world_file_in_json_and_a_bad_file(tmp_path):
    p = tmp_path / "lab.json"
    p.write_text(json.dumps({"name": "lab", "size": [3, 2], "start": [1, 1, 0],
                             "landmarks": [{"pos": [0.1, 0.1]}], "sources": [{"kind": "rest", "pos": [2.5, 1.0]}]}))
    w = World.load(p)
    assert w.name == "lab" and w.landmarks[0].id == 0
    bad = tmp_path / "bad.toml"
    bad.write_text("size = [3, ")
    with pytest.raises(WorldError, match="bad.toml: not valid TOML"):
        World.load(bad)
    with pytest.raises(WorldError, match="no such preset"):
        World.load("five-rooms")


def test_ray_cast_in_a_rectangle_is_hand_computable():
    w = World.rectangle(4.0, 2.0, start=(1.0, 1.0, 0.0))
    angles = np.array([[0.0, math.pi / 2, math.pi, -math.pi / 2, math.atan2(1, 3)]])
    dist, seg, u = w.ray_cast(np.array([[1.0, 1.0]]), angles)
    np.testing.assert_allclose(dist[0], [3.0, 1.0, 1.0, 1.0, math.hypot(3, 1)], rtol=1e-12)
    assert seg[0, 0] == 1 and u[0, 0] == pytest.approx(0.5)  # east wall, half way up
    assert w.ray_distance(np.array([[1.0, 1.0]]), angles, max_range=1.5)[0, 0] == np.inf


def test_clearance_crossing_and_collision():
    w = World.load("two-rooms")
    assert w.clearance([[1.0, 1.0]])[0] == pytest.approx(1.0)
    assert w.crosses_wall([[3.9, 1.0]], [[4.1, 1.0]])[0]  # through the dividing wall
    assert not w.crosses_wall([[3.9, 2.0]], [[4.1, 2.0]])[0]  # through the door
    assert w.disc_collides([[3.9, 1.0]], 0.16)[0] and not w.disc_collides([[3.0, 2.0]], 0.16)[0]


@pytest.mark.parametrize("name", PRESETS)
def test_landmark_visibility_matches_the_reference(name):
    w = World.load(name)
    pts = np.random.default_rng(7).choice(w.free_cells(0.1), 25)
    vis, bearing, dist = w.landmark_view(pts)
    for i, p in enumerate(pts):
        for j, lm in enumerate(w.landmark_xy):
            assert vis[i, j] == brute_visible(w, p, lm), (p, w.landmarks[j])
    np.testing.assert_allclose(dist, np.hypot(*(w.landmark_xy[None] - pts[:, None]).transpose(2, 0, 1)))
    if name != "one-room":
        assert 0.1 < vis.mean() < 0.9  # walls hide some landmarks, not all


def test_sources_are_found_by_position():
    w = World.load("one-room")
    s = w.sources[0]
    assert w.source_at([[s.x, s.y], [2.0, 2.0]]) == [s.kind, None]
