"""Homing on a learned view (robotd/model/homing.py) and the agent's use of it on a source
(MotivationParams.source_homing)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from robotd.model.agent import Observation
from robotd.model.homing import home_direction

# twelve landmarks round a 4 m room (metres, east and north of its centre)
LANDMARKS = np.array([[-2.0, -1.5], [-2.0, 0.2], [-1.9, 1.8], [-0.6, 2.0], [0.7, 2.0], [2.0, 1.9],
                      [2.0, 0.4], [2.0, -1.1], [1.5, -2.0], [0.1, -2.0], [-1.2, -2.0], [-0.4, 1.3]])


def azimuths(x: float, y: float) -> np.ndarray:
    """Compass azimuths (radians, clockwise from north) of the landmarks from (x, y)."""
    d = LANDMARKS - [x, y]
    return np.arctan2(d[:, 0], d[:, 1]) % (2 * math.pi)


def bearing(dx: float, dy: float) -> float:
    return math.atan2(dx, dy) % (2 * math.pi)


def gap(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def test_the_direction_points_from_here_to_where_the_view_was_learned():
    seen = np.ones(len(LANDMARKS), bool)
    home = (0.3, -0.4)
    rng = np.random.default_rng(3)
    errors = []
    for _ in range(100):
        here = np.array(home) + rng.uniform(-0.5, 0.5, 2)
        d = home_direction(seen, azimuths(*here), seen, azimuths(*home), 45.0, 3)
        errors.append(gap(d, bearing(home[0] - here[0], home[1] - here[1])))
    assert np.median(errors) < math.radians(10) and max(errors) < math.radians(45)


def test_look_alikes_and_too_few_landmarks_give_no_direction_or_are_left_out():
    seen = np.ones(len(LANDMARKS), bool)
    home, here = (0.0, 0.0), (0.4, 0.0)
    now, then = azimuths(*here), azimuths(*home)
    west = bearing(-1.0, 0.0)
    # three landmarks taken for others half the room round: beyond the shift, left out, the answer holds
    fooled = now.copy()
    fooled[:3] = (fooled[:3] + math.pi) % (2 * math.pi)
    clean = home_direction(seen, now, seen, then, 45.0, 3)
    assert gap(clean, west) < math.radians(15)
    assert gap(home_direction(seen, fooled, seen, then, 45.0, 3), west) < math.radians(15)
    # counted in (no shift limit) they turn it
    assert gap(home_direction(seen, fooled, seen, then, 180.0, 3), west) > gap(clean, west) + math.radians(5)
    # two shared landmarks: no direction; at the learned spot itself: none either
    two = np.zeros(len(LANDMARKS), bool)
    two[:2] = True
    assert home_direction(two, now, seen, then, 45.0, 3) is None
    assert home_direction(seen, then, seen, then, 45.0, 3) is None


def _view(x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
    L = np.zeros(16)
    L[: len(LANDMARKS)] = 1.0
    th = np.zeros(16)
    th[: len(LANDMARKS)] = azimuths(x, y)
    return L, th


@pytest.mark.parametrize("homing", [True, False])
def test_in_the_sources_own_place_the_robot_heads_for_where_it_was_learned(homing):
    """A cell learned on the drink source (source_cells), entered from another place, is a goal; put down 0.35 m
    east of the source with drink pressing, in that cell: with source_homing the field's target is the way back
    (west), whatever the transitions say; without, the plan's transitions drive it (no homing)."""
    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry
    from robotd.model.params import ModelParams

    mp = ModelParams()
    mp = replace(mp, motivation=replace(mp.motivation, source_cells=True, source_homing=homing))
    agent = Agent(BodyGeometry.of(KOALA), mp)
    c = 0

    def feed(xy, n, on_source=None):
        nonlocal c
        out = []
        for _ in range(n):
            out.append(agent.step(Observation(c, 0.0, (10 * c, 10 * c), [0] * 16, landmarks=_view(*xy),
                                              on_source=on_source, true_xy=xy)))
            c += 1
        return out

    feed((-1.2, 0.9), 10)  # a place far off
    on = feed((0.0, 0.0), 3, "drink")
    src = on[-1].place
    assert agent.motivation.source_cells["drink"] == {src} and agent.motivation.goal_nodes["drink"]
    agent.learning = False
    agent.motivation.level[:] = 1.0
    agent.motivation.level[agent.motivation.index("drink")] = 0.05
    off = feed((0.35, 0.0), 30)  # (no longer: a robot that long in one place is taken for stuck)
    # (0.35 m off, P is under RT: with learning off the robot is still in the place it last entered)
    assert off[-1].mode == "goal" and agent.place == src
    if homing:
        assert all(d.homing for d in off[1:])
        assert gap(math.radians(off[-1].target_deg), bearing(-1.0, 0.0)) < math.radians(15)
    else:
        assert not any(d.homing for d in off)

