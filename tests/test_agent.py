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


def test_the_look_alike_window_is_the_vision_stages_alone():
    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry
    from robotd.model.vision import LandmarkVision

    body = BodyGeometry.of(KOALA)
    p = Agent(body).params.place
    assert Agent(body, vision=LandmarkVision()).places.p.window_deg == p.window_deg < 180.0
    assert Agent(body).places.p.window_deg == p.abstract_window_deg == 180.0
    # the competition among cells at RT: Eq. 1 over l_k from images, the most active cell from abstract landmarks
    assert Agent(body, vision=LandmarkVision()).places.p.eq1_competition and p.eq1_competition
    assert Agent(body).places.p.eq1_competition == p.abstract_eq1_competition is False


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
    header["version"] = read(good)[0]["version"]  # a source's cell that is no place cell: named
    far = tmp_path / "far.npz"
    np.savez(far, header=np.frombuffer(json.dumps(header).encode(), np.uint8),
             **(arrays | {"motivation/cells_drink": np.array([3, 10 ** 6])}))
    agent = SimRun("one-room", seed=1).agent
    agent.load(good)
    before = agent.summary()
    for bad, match in ((newer, "newer"), (corrupt, "corrupt"), (tmp_path / "none.npz", "no such file"),
                       (far, r"inconsistent model file .*motivation/cells_drink holds \[1000000\]")):
        with pytest.raises(ModelFileError, match=match):
            agent.load(bad)
        assert agent.summary() == before


def test_a_model_file_of_format_1_with_dense_place_matrices_loads_as_its_pairs(explored, tmp_path):
    """Format 2 keeps the place cells as their learned (cell, landmark, azimuth) pairs; a file of format 1 (the
    dense cell x landmark matrices) loads to the same cells, and both give the same decisions."""
    import json

    new = tmp_path / "new.npz"
    explored.agent.save(new)
    header, arrays = read(new)
    assert header["version"] == 2 and "places/omega" not in arrays
    pc = explored.agent.places
    k, nl = int(pc.count[0]), pc.n_landmarks
    assert arrays["places/shape"].tolist() == [k, nl]
    assert len(arrays["places/pair_cell"]) == int(pc.omega[0, :k].sum()) < k * nl
    dense = {"places/omega": pc.omega[0, :k].copy(), "places/theta": pc.theta[0, :k].copy(),
             "places/length": pc.length[0, :k].copy()}
    old_arrays = {n: v for n, v in arrays.items() if not n.startswith("places/")} | dense
    old = tmp_path / "old.npz"
    np.savez(old, header=np.frombuffer(json.dumps(header | {"version": 1, "arrays": sorted(old_arrays)}).encode(),
                                       np.uint8), **old_arrays)
    a, b = SimRun("one-room", seed=2).agent, SimRun("one-room", seed=2).agent
    a.load(new)
    b.load(old)
    assert np.array_equal(a.places.omega[0, :k], b.places.omega[0, :k])
    assert np.array_equal(a.places.theta[0, :k], b.places.theta[0, :k])
    obs = record_observations(SimRun("one-room", seed=6), 200)
    assert decisions(a, obs) == decisions(b, obs)
    # pairs that do not fit the cells they declare are refused by name, the agent left as it was
    bad = tmp_path / "bad.npz"
    cells = arrays["places/pair_cell"].copy()
    cells[0] = k + 5
    np.savez(bad, header=np.frombuffer(json.dumps(header).encode(), np.uint8),
             **(arrays | {"places/pair_cell": cells}))
    before = a.summary()
    with pytest.raises(ModelFileError, match="inconsistent model file .*a pair outside"):
        a.load(bad)
    assert a.summary() == before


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
    agent.places.last_rotation[:] = 0.3  # as if the last view had been turned back (places.PlaceCells)
    blind = agent.step(Observation(obs.cycle + 1, obs.heading_deg, obs.encoders, obs.ir, landmarks=None))
    assert blind.place == -1 and blind.wheels != (0.0, 0.0) and "compass back: moving" in blind.events
    assert not agent.places.last_rotation.any()  # no view this cycle: none turned (not the last one again)


def test_goal_directed_behaviour_reaches_the_source():
    run = SimRun("one-room", seed=4)
    run.run(6000)  # explore: the sources get linked to the map on the way (latent learning)
    agent = run.agent
    assert agent.motivation.goal_nodes["drink"]
    agent.motivation.level[:] = 1.0
    agent.motivation.level[agent.motivation.index("drink")] = 0.1  # thirsty
    reached = run.run(2500, until=lambda obs, d: obs.on_source == "drink")
    assert reached


def _pinned(agent, cycles: int, wobble: int = 0, on_source=None, start: int = 0):
    """A robot that makes no net progress: its encoders stand still (or wobble back and forth by ``wobble``
    pulses), its compass reads north, a wall is in front of its IR."""
    from firmware_protocol.profiles import KOALA

    ir = [0] * len(KOALA.ir_angles_deg)
    ir[0] = 900
    out = []
    for c in range(start, start + cycles):
        e = wobble * (c % 2)
        out.append(agent.step(Observation(c, 0.0, (e, e), ir, on_source=on_source)))
    return out


@pytest.mark.parametrize("wobble", [0, 2000])
def test_a_robot_that_makes_no_progress_explores_its_way_out(wobble):
    """Standing or spinning on the spot (odometry wobbling by 9 cm: 2,000 pulses) for stuck_cycles: a bout of
    random exploration, said once as an event; then planning resumes."""
    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry

    agent = Agent(BodyGeometry.of(KOALA), rng=np.random.default_rng(5))
    ep = agent.params.explore
    ds = _pinned(agent, ep.stuck_cycles + 2, wobble=wobble)
    said = [i for i, d in enumerate(ds) if any(e.startswith("stuck: exploring") for e in d.events)]
    assert said == [ep.stuck_cycles]  # once, when the window without progress is full
    more = _pinned(agent, ep.detour_cycles[1] + ep.stuck_cycles, wobble=wobble, start=len(ds))
    assert sum(any(e.startswith("stuck") for e in d.events) for d in more) <= 2  # not every cycle


def test_the_way_out_leads_away_from_where_the_robot_faced():
    """The detour's direction is drawn around the robot's back (it faced north, the wall): of 40 seeds, most
    point south of east-west (86.6 % expected with a 60-degree spread; around the heading it would be 13 %)."""
    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry

    back = 0
    for seed in range(40):
        agent = Agent(BodyGeometry.of(KOALA), rng=np.random.default_rng(seed))
        _pinned(agent, agent.params.explore.stuck_cycles + 1)
        back += math.cos(agent._explore_dir) < 0  # azimuth from north: cos < 0 is the southern half
    assert back >= 30


def test_a_robot_resting_on_its_source_is_not_stuck():
    """Standing still on the source until sated is on purpose (a need that fills slowly: longer than the window)."""
    from dataclasses import replace

    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry
    from robotd.model.params import ModelParams, MotivationParams

    params = ModelParams(motivation=replace(MotivationParams(), rise=0.002))
    agent = Agent(BodyGeometry.of(KOALA), params, rng=np.random.default_rng(5))
    agent.set_mode("goal", goal="eat")
    agent.motivation.level[agent.motivation.index("eat")] = 0.05  # hungry: 450 cycles to sated at this rise
    ds = _pinned(agent, 3 * agent.params.explore.stuck_cycles, on_source="eat")
    assert all(d.mode == "goal" for d in ds)
    assert not any(e.startswith("stuck") for d in ds for e in d.events)


def test_going_round_without_nearing_the_goal_is_a_dead_end_too():
    """Goal mode: a robot that moves (odometry sees progress) but reaches no place of higher goal activity
    within goal_stuck_cycles is in a loop; nearing the goal, resting on the source or a new goal restart the clock."""
    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry

    agent = Agent(BodyGeometry.of(KOALA), rng=np.random.default_rng(5))
    n = agent.params.explore.goal_stuck_cycles
    loop = [agent._no_nearer(c, "eat", 0.5, False) for c in range(n + 1)]
    assert not any(loop[:n]) and loop[n]
    agent._goal_track = None
    nearing = [agent._no_nearer(c, "eat", 0.5 + 1e-3 * (c // 20), False) for c in range(3 * n)]
    assert not any(nearing)  # a nearer place every 20 cycles
    resting = [agent._no_nearer(c, "eat", 0.5, c % 100 == 0) for c in range(3 * n)]
    assert not any(resting)
    other = [agent._no_nearer(c, ("eat", "drink")[(c // 100) % 2], 0.5, False) for c in range(3 * n)]
    assert not any(other)


def test_standing_still_on_command_is_not_being_stuck():
    """Stopped by the operator (or holding for the compass), the robot does not move on purpose: when exploring
    resumes, the clock without progress starts again instead of calling the pause a dead end."""
    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry

    agent = Agent(BodyGeometry.of(KOALA), rng=np.random.default_rng(5))
    n = agent.params.explore.stuck_cycles
    _pinned(agent, n // 2)
    agent.set_mode("stop")
    _pinned(agent, 3 * n, start=n // 2)
    agent.set_mode("explore")
    ds = _pinned(agent, n + 1, start=n // 2 + 3 * n)
    said = [i for i, d in enumerate(ds) if any(e.startswith("stuck") for e in d.events)]
    assert said == [n]  # a full window after resuming, not at once


def test_learning_off_leaves_the_goal_links_as_they_are(explored):
    # A robot sent to its goals with learning off (goal trials, a replay) must not relearn its map's links to
    # the sources from what it does then; with learning on, the same run links more transitions to the source
    agent = explored.agent
    agent.motivation.level[:] = 1.0
    agent.motivation.level[agent.motivation.index("drink")] = 0.1
    before = {k: v.copy() for k, v in agent.motivation.state().items() if k.startswith("goal")}
    learner = copy.deepcopy(explored)
    agent.learning = False
    explored.run(800)
    after = {k: v for k, v in agent.motivation.state().items() if k.startswith("goal")}
    assert before.keys() == after.keys() and all(np.array_equal(before[k], after[k]) for k in before)
    learner.run(800)
    counted = {k: v for k, v in learner.agent.motivation.state().items() if k.startswith("goal")}
    assert any(not np.array_equal(before[k], counted[k]) for k in before)


def _view(*ks: int) -> tuple[np.ndarray, np.ndarray]:
    """(L, theta) of views ``ks`` seen at once: view k shows landmark neurons 8k..8k+7 at azimuths 45 degrees
    apart, turned 10k degrees."""
    L, th = np.zeros(24), np.zeros(24)
    for k in ks:
        L[8 * k: 8 * k + 8] = 1.0
        th[8 * k: 8 * k + 8] = np.radians(np.arange(8) * 45.0 + 10.0 * k)
    return L, th


def _views(agent, plan, turned=None):
    """Feed ``agent`` a sequence of (view, cycles, on_source): view k shows landmark neurons 8k..8k+7 at
    azimuths 45 degrees apart (three places nothing alike); the last decision of each, with the events of all
    its cycles. ``turned``: {step of the plan: degrees}, that step's view with its first two landmarks that
    much further round (the same place seen from a little way off)."""
    out, c = [], 0
    for step, (k, n, on_source) in enumerate(plan):
        L, th = _view(k)
        if turned and step in turned:
            th[8 * k: 8 * k + 2] += np.radians(turned[step])
        events = []
        for _ in range(n):
            d = agent.step(Observation(c, 0.0, (10 * c, 10 * c), [0] * 16, landmarks=(L, th), on_source=on_source))
            events += d.events
            c += 1
        d.events = events
        out.append(d)
    return out


@pytest.mark.parametrize("source_places", [True, False])
def test_every_transition_into_a_place_where_a_source_was_found_leads_to_the_goal(source_places):
    """Section 5: "when a transition leads to a place cell where a source can be found". A robot enters B off
    the source, then finds the source in B: the way in (A -> B) is linked then, and C -> B, taken later off the
    source, too. Off (``source_places=False``, the default: measured, see params) only a transition completed on
    the source is linked: none."""
    from dataclasses import replace

    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry
    from robotd.model.params import ModelParams

    mp = ModelParams()
    # (source_cells off: with it the source would be a place of its own, the next test)
    agent = Agent(BodyGeometry.of(KOALA), replace(mp, motivation=replace(mp.motivation, source_places=source_places,
                                                                         source_cells=False)))
    a, b_in, b_found, c, b_again = _views(agent, [(0, 10, None), (1, 10, None), (1, 10, "drink"), (2, 10, None),
                                                  (1, 10, None)])
    places = [d.place for d in (a, b_in, c)]
    assert len(set(places)) == 3 and b_found.place == b_again.place == places[1]
    ab, cb = agent.transitions.lookup(places[0], places[1]), agent.transitions.lookup(places[2], places[1])
    assert ab >= 0 and cb >= 0
    learned = [e for d in (b_in, b_found, c, b_again) for e in d.events if e.startswith("learned")]
    if source_places:
        assert agent.motivation.goal_nodes["drink"] == {ab, cb}
        assert learned == [f"learned drink at transition {ab}", f"learned drink at transition {cb}"]  # once each
    else:
        assert agent.motivation.goal_nodes["drink"] == set() and learned == []


@pytest.mark.parametrize("source_cells", [True, False])
def test_a_source_gets_a_place_of_its_own(source_cells):
    """MotivationParams.source_cells: on a source where no cell learned on it is at RT, a cell is learned for the
    view there and the robot is in it, so the transition into it is completed on the source and linked (section
    5); back on the source it is recognised (no second cell) and the way in is linked again. Off: the robot
    stays in the place it was in (the source lies somewhere in it), and only a transition that happens to be
    completed on the source is linked."""
    from dataclasses import replace

    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry
    from robotd.model.params import ModelParams

    mp = ModelParams()
    agent = Agent(BodyGeometry.of(KOALA), replace(mp, motivation=replace(mp.motivation, source_cells=source_cells)))
    # view 1 off the source, then view 1 seen from the source: two of its landmarks 3 degrees round (P at RT)
    a, b, on, a2, on2 = _views(agent, [(0, 10, None), (1, 10, None), (1, 10, "drink"), (0, 10, None),
                                       (1, 10, "drink")], turned={2: 3.0, 4: 3.0})
    own = [e for e in on.events if "a place of its own" in e]
    if source_cells:
        assert own == ["a place of its own for the drink source"] and on.place not in (a.place, b.place)
        assert on2.place == on.place and not [e for e in on2.events if "place" in e and "new" in e]
        assert agent.motivation.source_cells["drink"] == {on.place}
        into = {agent.transitions.lookup(b.place, on.place), agent.transitions.lookup(a2.place, on.place)}
        assert -1 not in into and agent.motivation.goal_nodes["drink"] == into
        saved = agent.motivation.state()
        fresh = Agent(BodyGeometry.of(KOALA), agent.params)
        fresh.motivation.load_state(saved)
        assert fresh.motivation.source_cells == agent.motivation.source_cells
        # on another source with nothing in view (the camera covered): too few landmarks to be a place, no cell
        d = agent.step(Observation(500, 0.0, (5000, 5000), [0] * 16, landmarks=(np.zeros(24), np.zeros(24)),
                                   on_source="eat"))
        assert not [e for e in d.events if "of its own" in e] and agent.motivation.source_cells["eat"] == set()
    else:
        assert own == [] and on.place == b.place and on2.place == b.place
        assert agent.motivation.goal_nodes["drink"] == {agent.transitions.lookup(a2.place, b.place)}


def test_with_source_cells_only_a_way_into_the_source_s_own_cell_is_linked():
    """MotivationParams.source_cells: the source's place is the goal (section 5). A transition completed on the
    source's edge into a place beside it (a cell of the source at RT, another place winning) is not linked to the
    need; the way into the source's own cell is."""
    from dataclasses import replace

    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry
    from robotd.model.params import ModelParams

    mp = ModelParams()
    agent = Agent(BodyGeometry.of(KOALA), replace(mp, motivation=replace(mp.motivation, source_cells=True)))
    src, a, b = _views(agent, [(1, 10, "drink"), (0, 10, None), (2, 10, None)])
    assert agent.motivation.source_cells["drink"] == {src.place}
    # on the source's edge: B's view whole, the source's two landmarks 3 degrees round (its cell at RT, B's at 1)
    L, th = _view(1, 2)
    th[8:10] += np.radians(3.0)
    _views(agent, [(0, 10, None)])
    for c in range(500, 510):
        edge = agent.step(Observation(c, 0.0, (10 * c, 10 * c), [0] * 16, landmarks=(L, th), on_source="drink"))
    assert edge.place == b.place and agent.places.last_activity[0][src.place] >= agent.places.p.rt
    assert agent.motivation.goal_nodes["drink"] == set()  # a -> b, completed on the source, is not its way in
    (back,) = _views(agent, [(1, 10, "drink")])
    assert back.place == src.place
    assert agent.motivation.goal_nodes["drink"] == {agent.transitions.lookup(b.place, src.place)}


def test_a_transition_that_leads_elsewhere_twice_is_left_out_of_the_choice(explored):
    """PlanParams.habituate_after: a transition followed out of its place whose whole learned movement was made,
    but which entered another place than its target, failed; after habituate_after failures it is no longer a
    candidate, until the goal changes. Leaving the place before the movement was made (two neighbouring places
    flickering) or entering the target is no failure; with habituate_after = 0 nothing is left out."""
    from dataclasses import replace

    agent = explored.agent
    agent.learning = False
    agent.params = replace(agent.params, plan=replace(agent.params.plan, habituate_after=2))
    goal = next(k for k, nodes in agent.motivation.goal_nodes.items() if nodes)
    agent.set_mode("goal", goal=goal)
    view = agent.perceive(explored.observation())
    cands = agent._plan(view, 0, goal)
    assert cands
    agent.place = int(agent.transitions.source[0, cands[0].node])  # in the place the best candidate leaves
    agent._plan(view, 0, goal)
    assert agent._following == cands[0].node
    f = agent._following
    a, b = int(agent.transitions.source[0, f]), int(agent.transitions.target[0, f])
    other = next(p for p in range(int(agent.places.count[0])) if p not in (a, b))
    v = agent.motor.vec[f]

    def failures() -> int:
        return int(agent._failures[f]) if f < len(agent._failures) else 0

    def leave(iv_fraction: float, entered: int) -> None:
        agent.place, agent._following, agent.motor.iv = a, f, iv_fraction * v
        agent._judge_following(entered)

    leave(0.3, other)  # left early: a flicker, not a failure
    leave(1.2, b)  # the target: a success
    assert failures() == 0
    leave(1.2, other)
    assert failures() == 1 and f in [c.node for c in agent._plan(view, 0, goal)]
    leave(1.2, other)
    assert failures() == 2
    assert f not in [c.node for c in agent._plan(view, 0, goal)]  # left out now
    other_goal = next((k for k, nodes in agent.motivation.goal_nodes.items() if nodes and k != goal), None)
    if other_goal is not None:
        agent._plan(view, 0, other_goal)
        assert failures() == 0  # counted for one goal only
    agent._failures[f] = 5
    agent.params = replace(agent.params, plan=replace(agent.params.plan, habituate_after=0))
    assert f in [c.node for c in agent._plan(view, 0, goal)]  # off: everything is a candidate
    from robotd.model.params import PlanParams
    from robotd.model.planner import Planner

    with pytest.raises(ValueError, match="plan.habituate_after"):
        Planner(PlanParams(habituate_after=-1))


def test_learning_off_freezes_what_the_model_knows_from_camera_frames():
    """{"learning": false} (robotd.commands): a robot driving on through frames it has not seen learns no place
    cell, transition, landmark neuron or prototype; the same drive with learning on does (the control)."""
    from robotd.experiments import SimRun

    run = SimRun("one-room", seed=4, vision=True)
    run.run(150)
    learner = copy.deepcopy(run)

    def known(r):
        a = r.agent
        st = a.places.state()
        return (int(a.places.count[0]), int(a.transitions.count[0]), a.vision.n, a.vision.prototypes.copy(),
                {k: v.copy() for k, v in st.items()})

    before = known(run)
    run.agent.learning = False
    run.run(150)
    after = known(run)
    assert before[:3] == after[:3]
    assert np.array_equal(before[3], after[3])
    assert before[4].keys() == after[4].keys() and all(np.array_equal(before[4][k], after[4][k]) for k in before[4])
    learner.run(150)
    learned = known(learner)
    assert learned[0] > before[0] and learned[2] > before[2] and not np.array_equal(learned[3][: before[2]], before[3])
