"""The look-alike gate (robotd/model/look_alike_gate.py, MapParams.max_jump_m)."""

from dataclasses import replace

import numpy as np
import pytest

from robotd.model.agent import Observation


def _walk(agent, plan, pulses_per_cycle: int):
    """Feed ``agent`` (view k, cycles[, the source it stands on]) steps while the encoders advance
    ``pulses_per_cycle`` a cycle, heading north; view k shows landmark neurons 8k..8k+7 (places nothing alike).
    The last decision of each step, with the events of all its cycles."""
    out, c = [], getattr(agent, "_test_cycle", 0)
    for k, n, *on in plan:
        L, th = np.zeros(40), np.zeros(40)
        L[8 * k: 8 * k + 8] = 1.0
        th[8 * k: 8 * k + 8] = np.radians(np.arange(8) * 45.0 + 10.0 * k)
        events = []
        for _ in range(n):
            enc = pulses_per_cycle * c
            d = agent.step(Observation(c, 0.0, (enc, enc), [0] * 16, landmarks=(L, th), on_source=(on or [None])[0]))
            events += d.events
            c += 1
        d.events = events
        out.append(d)
    agent._test_cycle = c
    return out


@pytest.mark.parametrize("case", ["learning", "trial", "off"])
def test_a_place_winning_far_from_where_it_was_learned_is_a_look_alike(case):
    """MapParams.max_jump_m: place A learned, the robot moves 3 m on (in B), and A's view wins again. Learning,
    a new place is learned there (B -> new, no B -> A); with learning off (a goal trial) A is not entered, the
    robot stays in B; with the gate off (0) A is entered, B -> A."""
    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry
    from robotd.model.params import ModelParams

    body = BodyGeometry.of(KOALA)
    per_cycle = round(50.0 / body.mm_per_pulse)  # 5 cm a cycle
    mp = ModelParams()
    agent = Agent(body, replace(mp, map=replace(mp.map, max_jump_m=0.0 if case == "off" else 1.5)))
    a, b = _walk(agent, [(0, 3), (1, 60)], per_cycle)  # B learned 15 cm on, then 2.85 m more in it
    assert a.place >= 0 and b.place >= 0 and a.place != b.place
    if case == "trial":
        agent.learning = False
    (again,) = _walk(agent, [(0, 5)], per_cycle)
    far = [e for e in again.events if "from where it was learned" in e]
    if case == "learning":
        assert agent.place not in (a.place, b.place) and len(far) == 1 and "a new place here" in far[0]
        assert agent.transitions.lookup(b.place, agent.place) >= 0 and agent.transitions.lookup(b.place, a.place) < 0
    elif case == "trial":
        assert agent.place == b.place and len(far) == 1 and "not entered" in far[0]
        assert agent.transitions.lookup(b.place, a.place) < 0
    else:
        assert agent.place == a.place and not far and agent.transitions.lookup(b.place, a.place) >= 0
    # carried (relocated): where it is is not known, and the first place it sees is entered
    agent.relocated()
    (back,) = _walk(agent, [(0, 5)], 0)
    assert back.place >= 0 and not [e for e in back.events if "from where" in e]


def test_the_look_alike_gate_is_saved_with_the_model(tmp_path):
    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry
    from robotd.model.params import ModelParams

    body = BodyGeometry.of(KOALA)
    mp = ModelParams()
    agent = Agent(body, replace(mp, map=replace(mp.map, max_jump_m=1.5)))
    _walk(agent, [(0, 3), (1, 60), (2, 20)], round(50.0 / body.mm_per_pulse))
    agent.save(tmp_path / "m.npz")
    fresh = Agent(body, agent.params)
    fresh.load(tmp_path / "m.npz")
    saved, loaded = agent.gate.state(3), fresh.gate.state(3)
    assert np.isfinite(saved["xy"]).all() and saved["xy"][:, 1].max() > 2.0  # learned along 4 m north
    for k in saved:
        np.testing.assert_array_equal(loaded[k], saved[k])


def test_three_look_alikes_in_a_row_mean_the_position_was_wrong():
    """Put down where place A is (its view; the robot was in fact carried 3 m on, say): C, D and E, learned 3 m
    from A, win in turn with no movement. C and D are not entered; the third says the position is what was
    wrong: E is entered and the position is E's, so D, seen next, is entered too."""
    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry
    from robotd.model.params import ModelParams

    body = BodyGeometry.of(KOALA)
    mp = ModelParams()
    agent = Agent(body, replace(mp, map=replace(mp.map, max_jump_m=1.5)))
    learned = _walk(agent, [(0, 3), (1, 60), (2, 3)], round(50.0 / body.mm_per_pulse))
    more = _walk(agent, [(3, 3), (4, 3)], round(50.0 / body.mm_per_pulse))
    a, c, d, e = learned[0].place, learned[2].place, more[0].place, more[1].place
    assert len({a, c, d, e, learned[1].place}) == 5
    agent.learning = False
    agent.relocated()
    seen = _walk(agent, [(0, 3), (2, 3), (3, 3), (4, 3), (3, 3)], 0)
    assert [s.place for s in seen] == [a, a, a, e, d]
    events = [ev for s in seen for ev in s.events if "from where it was learned" in ev]
    assert len(events) == 3 and all("not entered" in ev for ev in events[:2]) and "the third" in events[2]


def test_a_place_learned_on_a_source_by_the_gate_is_one_of_the_source_s():
    """With MotivationParams.source_cells: the source's cell wins again 3 m from where it was learned (the position
    drifted), so a new place is learned there, on the source: it is a cell of the source, and the way into it is
    linked to the need."""
    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry
    from robotd.model.params import ModelParams

    body = BodyGeometry.of(KOALA)
    per_cycle = round(50.0 / body.mm_per_pulse)  # 5 cm a cycle
    mp = ModelParams()
    agent = Agent(body, replace(mp, map=replace(mp.map, max_jump_m=1.5),
                                motivation=replace(mp.motivation, source_cells=True)))
    src, b, again = _walk(agent, [(1, 3, "drink"), (0, 60), (1, 5, "drink")], per_cycle)
    assert [e for e in again.events if "a new place here" in e] and again.place not in (src.place, b.place)
    assert agent.motivation.source_cells["drink"] == {src.place, again.place}
    assert agent.motivation.goal_nodes["drink"] == {agent.transitions.lookup(b.place, again.place)}
