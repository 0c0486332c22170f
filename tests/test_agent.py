"""The whole model on the simulator: determinism, modes, faults, persistence."""

import copy
import math

import numpy as np
import pytest

from robotd.experiments import SimRun
from robotd.model.agent import Observation
from robotd.model.persistence import ModelFileError, read


def record_observations(run: SimRun, cycles: int):
    out = []
    for _ in range(cycles):
        obs, _ = run.step()
        out.append(obs)
    return out


def decisions(agent, observations):
    return [(d.wheels, d.mode, d.place, d.transition, d.target_deg) for d in map(agent.step, observations)]


@pytest.fixture(scope="module")
def _explored_once():
    run = SimRun("one-room", seed=3)
    run.run(4000)
    return run


@pytest.fixture
def explored(_explored_once):
    """A fresh copy for each test: tests change modes and step the agent; none sees another's changes."""
    return copy.deepcopy(_explored_once)


def test_exploration_learns_places_and_transitions_without_collisions(explored):
    s = explored.agent.summary()
    assert 60 < s["place_cells"] < 400 and s["transitions"] > 1.5 * s["place_cells"]
    assert explored.sim.animats.collisions[0] < 20
    xy = np.array(explored.trajectory)[:, :2]
    assert np.ptp(xy[:, 0]) > 2.5 and np.ptp(xy[:, 1]) > 2.5  # it went round the room


def test_same_observations_same_decisions_bit_for_bit(explored):
    obs = record_observations(SimRun("one-room", seed=5), 300)
    a, b = SimRun("one-room", seed=9).agent, SimRun("one-room", seed=9).agent
    assert decisions(a, obs) == decisions(b, obs)


def test_save_then_load_gives_identical_decisions(explored, tmp_path):
    path = tmp_path / "map.npz"
    explored.agent.save(path)
    assert [p.name for p in tmp_path.iterdir()] == ["map.npz"]  # no temporary file left behind
    obs = record_observations(SimRun("one-room", seed=6), 300)
    first = SimRun("one-room", seed=2).agent
    first.load(path)
    second = SimRun("one-room", seed=2).agent
    second.load(path)
    learned = int(explored.agent.places.count[0])
    assert first.places.count[0] == learned
    d1, d2 = decisions(first, obs), decisions(second, obs)
    assert d1 == d2
    # the loaded map is used: places are recognised, hardly any new ones
    assert sum(1 for d in d1 if d[2] >= 0) > 250
    assert first.places.count[0] - learned < 0.2 * learned


def test_bad_model_files_get_clear_errors_and_change_nothing(explored, tmp_path):
    good = tmp_path / "good.npz"
    explored.agent.save(good)
    header, arrays = read(good)
    newer = tmp_path / "newer.npz"
    header["version"] = 99
    import json

    np.savez(newer, header=np.frombuffer(json.dumps(header).encode(), np.uint8), **arrays)
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 2])
    agent = SimRun("one-room", seed=1).agent
    agent.load(good)
    before = agent.summary()
    for bad, match in ((newer, "newer"), (corrupt, "corrupt"), (tmp_path / "none.npz", "no such file")):
        with pytest.raises(ModelFileError, match=match):
            agent.load(bad)
        assert agent.summary() == before


def test_joystick_and_stop_modes(explored):
    agent = explored.agent
    obs = explored.observation()
    agent.set_mode("stop")
    assert agent.step(obs).wheels == (0.0, 0.0)
    agent.set_mode("joystick", heading_deg=(obs.heading_deg + 90) % 360)  # a quarter turn to the right
    for i in range(30):
        d = agent.step(Observation(obs.cycle + i, obs.heading_deg, obs.encoders, np.zeros(16)))
    assert d.turn_rate < 0 and abs(((d.target_deg - obs.heading_deg) % 360) - 90) < 5
    with pytest.raises(ValueError, match="finite heading_deg"):
        agent.set_mode("joystick", heading_deg=math.nan)
    with pytest.raises(ValueError, match="mode 'fly'"):
        agent.set_mode("fly")
    agent.set_mode("explore")


def test_lost_compass_holds_and_lost_camera_keeps_avoiding(explored):
    agent = explored.agent
    obs = explored.observation()
    held = agent.step(Observation(obs.cycle, None, obs.encoders, obs.ir))
    assert held.wheels == (0.0, 0.0) and "compass lost" in held.events[0]
    still = agent.step(Observation(obs.cycle, None, obs.encoders, obs.ir))  # said once, not every cycle
    assert still.wheels == (0.0, 0.0) and still.events == []
    blind = agent.step(Observation(obs.cycle + 1, obs.heading_deg, obs.encoders, obs.ir, landmarks=None))
    assert blind.place == -1 and blind.wheels != (0.0, 0.0) and "compass back: moving" in blind.events


def test_goal_directed_behaviour_reaches_the_source():
    run = SimRun("one-room", seed=4)
    run.run(6000)  # explore: the sources get linked to the map on the way (latent learning)
    agent = run.agent
    assert agent.motivation.goal_nodes["drink"]
    agent.motivation.level[:] = 1.0
    agent.motivation.level[agent.motivation.index("drink")] = 0.1  # thirsty
    reached = run.run(2500, until=lambda obs, d: obs.on_source == "drink")
    assert reached
