"""The paper's claims, stage by stage, each a test that can fail."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import sparse

from robotd.model.cognitive_map import CognitiveMap
from robotd.model.field import NeuralField
from robotd.model.motivation import Motivation
from robotd.model.motor import MotorTransitions
from robotd.model.params import MapParams, MotivationParams, PlaceParams
from robotd.model.places import PlaceCells, best_guess, f_s, g_d
from robotd.model.planner import Planner, diffuse_literal, goal_activity
from robotd.model.transitions import TransitionCells

# -- Eq. 1 -----------------------------------------------------------------------------------------


def P(cells: PlaceCells, L, theta) -> np.ndarray:
    """P_k: the threshold's activity (``PlaceCells.activity`` folds the competition's E into it at RT)."""
    return cells.scores(L, theta)[0]


def test_f_s_and_g_d_as_written():
    assert f_s(np.array([0.2, 0.6, 1.0]), 0.5).tolist() == pytest.approx([0.0, 0.2, 1.0])
    assert g_d(np.array([0.0, 0.25 * math.pi, -0.5 * math.pi, math.pi]), 0.5).tolist() == pytest.approx(
        [1.0, 0.5, 0.0, 0.0])


EQ1 = {"quorum": 1.0, "window_deg": 180.0, "recruit_after": 1, "keep_margin": 0.0, "enter_after": 1,
       "compass_tolerance_deg": 0.0}  # Eq. 1 and its rule exactly


def test_eq1_hand_computed():
    # cell learned landmarks 0, 1, 2 at azimuths 0, pi/2, pi (l = 3); landmark 3 never used
    pc = PlaceCells(4, PlaceParams(rt=0.5, s=0.5, d=0.5, **EQ1))
    k = pc.learn_cell(np.array([1.0, 1.0, 1.0, 0.0]), np.array([0.0, math.pi / 2, math.pi, 0.0]))
    # now: L = (1, 0.75, 0.25, 1), azimuth errors (0, pi/8, 0, anything)
    L = np.array([1.0, 0.75, 0.25, 1.0])
    th = np.array([0.0, math.pi / 2 + math.pi / 8, math.pi, 2.0])
    # f_0.5: (1, 0.5, 0, 1); g_0.5: (1, 1 - (pi/8)/(pi/2) = 0.75, 1); landmark 3 has w = 0
    expected = (1 * 1 + 0.5 * 0.75 + 0 * 1) / 3
    assert P(pc, L, th)[k] == pytest.approx(expected)


def test_azimuth_error_wraps_around_north():
    pc = PlaceCells(3, PlaceParams(d=0.5, **EQ1))
    pc.learn_cell(np.ones(3), np.radians([359.0, 10.0, 180.0]))
    a = P(pc, np.ones(3), np.radians([1.0, 10.0, 180.0]))[0]  # 2 degrees off across north
    assert a == pytest.approx((g_d(math.radians(2.0), 0.5) + 2) / 3)


def test_recruitment_exactly_at_rt():
    view = np.array([1.0, 1.0, 1.0, 1.0]), np.array([0.1, 1.0, 2.0, 3.0])
    partial = np.array([1.0, 1.0, 1.0, 0.0]), view[1]  # 3 of the 4 learned landmarks: P = 0.75 exactly
    at = PlaceCells(4, PlaceParams(rt=0.75, d=1.0, min_landmarks=1, **EQ1))
    at.recognise(view[0][None], view[1][None])
    win, act, rec = at.recognise(partial[0][None], partial[1][None])
    assert (win[0], act[0], rec[0]) == (0, 0.75, False) and at.count[0] == 1
    above = PlaceCells(4, PlaceParams(rt=0.7500001, d=1.0, min_landmarks=1, **EQ1))
    above.recognise(view[0][None], view[1][None])
    win, act, rec = above.recognise(partial[0][None], partial[1][None])
    assert rec[0] and win[0] == 1 and above.count[0] == 2


def test_missed_landmarks_count_only_below_the_quorum():
    # a cell of 4 landmarks; quorum 0.5: up to 2 may be missed without loss, then P falls as 1/l_k would
    pc = PlaceCells(4, PlaceParams(quorum=0.5, window_deg=30.0, d=1.0, min_landmarks=1, compass_tolerance_deg=0.0))
    az = np.array([0.1, 1.0, 2.0, 3.0])
    pc.learn_cell(np.ones(4), az)
    assert P(pc, np.array([1.0, 1.0, 1.0, 0.0]), az)[0] == pytest.approx(1.0)
    assert P(pc, np.array([1.0, 1.0, 0.0, 0.0]), az)[0] == pytest.approx(1.0)
    assert P(pc, np.array([1.0, 0.0, 0.0, 0.0]), az)[0] == pytest.approx(1.0 / 2.0)
    # a found landmark off by 10 degrees counts g_d; one off by 40 (outside the window) is not this landmark
    off = az + np.radians([10.0, 0.0, 0.0, 40.0])
    g10 = 1.0 - 10.0 / 180.0
    assert P(pc, np.ones(4), off)[0] == pytest.approx((g10 + 1.0 + 1.0) / 3.0)
    # Eq. 1 literally would give (g10 + 1 + 1 + g40) / 4
    literal = PlaceCells(4, PlaceParams(d=1.0, min_landmarks=1, **EQ1))
    literal.learn_cell(np.ones(4), az)
    assert P(literal, np.ones(4), off)[0] == pytest.approx((g10 + 2.0 + 1.0 - 40.0 / 180.0) / 4.0)


def test_abstract_landmarks_count_every_seen_landmark_with_its_error():
    # The island the vision window allowed: a third of a cell's landmarks (the far ones) where it learned them,
    # the other two thirds 40 degrees off. With the look-alike window those are "not this landmark" and the third
    # left is a full quorum: P = 1, a place 1-2 m away recognised. Abstract identities are exact: every seen
    # landmark counts with its error, and the place is not recognised.
    az = np.linspace(0.2, 5.8, 9)
    off = az + np.radians([0.0, 0.0, 0.0, 40.0, 40.0, 40.0, -40.0, -40.0, -40.0])
    vision = PlaceParams(d=1.0, min_landmarks=1)
    abstract = vision.for_abstract_landmarks()
    assert (vision.window_deg, abstract.window_deg) == (15.0, abstract.abstract_window_deg) == (15.0, 180.0)
    p = {}
    for name, params in (("vision", vision), ("abstract", abstract)):
        pc = PlaceCells(9, params)
        pc.learn_cell(np.ones(9), az)
        p[name] = P(pc, np.ones(9), off)[0]
    assert p["vision"] == pytest.approx(1.0) and p["vision"] >= vision.rt
    assert p["abstract"] == pytest.approx((3 + 6 * (1 - 40 / 180)) / 9) and p["abstract"] < abstract.rt
    # landmarks not seen still count only below the quorum, in either mode; abstract landmarks are missed only by
    # the detector, so their quorum is higher (PlaceParams.abstract_quorum) and a new cell waits more frames
    assert abstract.quorum == vision.abstract_quorum > vision.quorum
    assert (abstract.recruit_after, abstract.keep_margin, abstract.enter_after) == (vision.abstract_recruit_after,
                                                                                   0.0, 1)
    for key, bad in (("abstract_quorum", 0.0), ("abstract_recruit_after", 0)):
        with pytest.raises(ValueError, match=key):
            replace(vision, **{key: bad}).for_abstract_landmarks()
    for name, params in (("vision", vision), ("abstract", abstract)):
        pc = PlaceCells(9, params)
        pc.learn_cell(np.ones(9), az)
        assert P(pc, np.r_[np.ones(7), np.zeros(2)], az)[0] == pytest.approx(1.0)
        # 3 of 9 found: at the vision quorum (a third), under the abstract one (P = 3 / (quorum * 9))
        assert P(pc, np.r_[np.ones(3), np.zeros(6)], az)[0] == pytest.approx(
            1.0 if name == "vision" else 3 / (9 * params.quorum))


def _windowed_rule(pc, L, th):
    """The place-cell rule of places.py written out cell by cell (the oracle for its index)."""
    out = []
    window, tol = math.radians(pc.p.window_deg), math.radians(pc.p.compass_tolerance_deg)
    for k in range(int(pc.count[0])):
        w, t = pc.omega[0, k], pc.theta[0, k].astype(float)
        dx = np.mod(t - th + math.pi, 2 * math.pi) - math.pi  # signed, learned minus seen
        seen = w & (L > 0)
        shift = 0.0
        near = seen & (np.abs(dx) <= window + tol + 1e-6)
        # (a cell that cannot reach RT whatever the compass error is not corrected: places.py's shortcut)
        hopeful = near.sum() * L[L > 0].max() >= pc.p.rt * max(pc.p.quorum * w.sum(), 1.0)
        if tol > 0 and hopeful:  # the compass's error: the median difference, near the window then within it
            shift = float(np.clip(np.median(dx[near]), -tol, tol)) if near.any() else 0.0
            found = seen & (np.abs(dx - shift) <= window + 1e-6)
            shift = float(np.clip(np.median(dx[found]), -tol, tol)) if found.any() else 0.0
        else:
            found = seen & (np.abs(dx) <= window + 1e-6)
        x = np.abs(dx - shift)
        num = (np.maximum(1 - x / (pc.p.d * math.pi), 0) * L)[found].sum()
        out.append(num / max(found.sum(), pc.p.quorum * w.sum(), 1.0))
    return np.array(out)


def test_a_compass_error_common_to_the_view_is_taken_out_up_to_the_tolerance():
    az = np.linspace(0.2, 6.0, 12)
    p = PlaceParams(d=1.0, min_landmarks=1)
    assert p.compass_tolerance_deg == 8.0 and p.for_abstract_landmarks().compass_tolerance_deg == 0.0
    pc, eq1 = PlaceCells(12, p), PlaceCells(12, replace(p, compass_tolerance_deg=0.0))
    tol_only = PlaceCells(12, replace(p, compass_search_deg=0.0))  # no search beyond the tolerance
    for c in (pc, eq1, tol_only):
        c.learn_cell(np.ones(12), az)
    turned = np.mod(az - math.radians(6.0), 2 * math.pi)  # the compass reads 6 degrees too much
    assert P(pc, np.ones(12), turned)[0] == pytest.approx(1.0, abs=1e-6) and pc.last_rotation[0] == 0.0
    assert P(eq1, np.ones(12), turned)[0] == pytest.approx(1 - 6 / 180) and p.rt > 1 - 6 / 180
    # beyond the tolerance the cell alone takes out only the tolerance: 12 degrees off is 4 degrees of error;
    # the view's rotation, looked for up to compass_search_deg, takes out all of it
    assert P(tol_only, np.ones(12), np.mod(az - math.radians(12.0), 2 * math.pi))[0] == pytest.approx(
        1 - 4 / 180, abs=1e-6)
    off20 = np.mod(az - math.radians(20.0), 2 * math.pi)
    assert P(tol_only, np.ones(12), off20)[0] == pytest.approx(1 - 12 / 180, abs=1e-6) and p.rt > 1 - 12 / 180
    assert P(pc, np.ones(12), off20)[0] == pytest.approx(1.0, abs=1e-6)
    assert math.degrees(pc.last_rotation[0]) == pytest.approx(20.0, abs=1e-4)
    # a move turns landmarks on either side opposite ways: no common rotation, nothing is taken out
    moved = az + np.radians(np.where(np.arange(12) % 2 == 0, 7.0, -7.0))
    assert P(pc, np.ones(12), moved)[0] == pytest.approx(1 - 7 / 180, abs=1e-6)
    assert p.rt > 1 - 7 / 180 and pc.last_rotation[0] == 0.0


def test_the_views_rotation_is_looked_for_only_beyond_the_tolerance_and_kept_only_where_it_recognises_better():
    """Within the tolerance the search changes no score, to the last bit (the figures measured before it stand);
    a rotation that recognises no better is not taken; its estimate follows the cells near the place, not the
    look-alikes of cells far away."""
    rng = np.random.default_rng(12)
    nl = 200
    p = PlaceParams()
    pc, blind = PlaceCells(nl, p), PlaceCells(nl, replace(p, compass_search_deg=0.0))
    for _ in range(300):  # cells learned elsewhere: their landmarks at other azimuths
        L, th = (rng.random(nl) < 0.15).astype(float), rng.uniform(0, 2 * math.pi, nl)
        for c in (pc, blind):
            c.learn_cell(L, th)
    here = (rng.random(nl) < 0.15).astype(float)
    az = rng.uniform(0, 2 * math.pi, nl)
    k = pc.learn_cell(here, az)
    blind.learn_cell(here, az)
    noisy = np.mod(az + rng.normal(0, math.radians(1.0), nl), 2 * math.pi)
    for off in (-7.0, 0.0, 5.0):
        view = np.mod(noisy + math.radians(off), 2 * math.pi)
        assert np.array_equal(pc.scores(here, view)[0], blind.scores(here, view)[0])
        assert pc.last_rotation[0] == 0.0
    for off in (-30.0, 20.0, 40.0):
        view = np.mod(noisy + math.radians(off), 2 * math.pi)
        assert blind.activity(here, view)[k] < p.rt <= pc.activity(here, view)[k]
        assert int(np.argmax(pc.activity(here, view))) == k
        assert math.degrees(pc.last_rotation[0]) == pytest.approx(-off, abs=1.0)
    # landmarks of another place: no rotation the search finds brings a cell to RT, so the view is read as it is
    for _ in range(20):
        other = (rng.random(nl) < 0.15).astype(float)
        view = rng.uniform(0, 2 * math.pi, nl)
        p_search, p_read = pc.scores(other, view)[0], blind.scores(other, view)[0]
        assert (p_read < p.rt).all() and np.array_equal(p_search, p_read) and pc.last_rotation[0] == 0.0


def test_a_turned_reading_needs_its_winner_to_find_the_share_of_its_landmarks():
    """compass_search_share: the view turned back is believed only where its winner finds that share of its
    landmarks (E): the place seen from near its own spot, not a field's edge. The search's constants are
    parameters, checked like the others."""
    az = np.linspace(0.2, 6.0, 12)
    some = (np.arange(12) < 7).astype(float)  # 7 of the cell's 12 landmarks found: E = 7 / 12 when turned back
    off20 = np.mod(az - math.radians(20.0), 2 * math.pi)
    for share, taken in ((0.5, True), (0.6, False)):
        pc = PlaceCells(12, PlaceParams(min_landmarks=1, compass_search_share=share))
        k = pc.learn_cell(np.ones(12), az)
        a = pc.activity(some, off20)[k]
        assert (a >= pc.p.rt) == taken and (pc.last_rotation[0] != 0.0) == taken
        if taken:
            assert math.degrees(pc.last_rotation[0]) == pytest.approx(20.0, abs=1e-4)
    for bad, key in ((dict(compass_search_share=1.5), "compass_search_share"),
                     (dict(compass_search_mode_deg=0), "compass_search_mode_deg"),
                     (dict(compass_search_mode_deg=7.5), "compass_search_mode_deg"),
                     (dict(compass_search_median_deg=0.0), "compass_search_median_deg")):
        with pytest.raises(ValueError, match=key):
            PlaceCells(3, PlaceParams(**bad))


@pytest.mark.parametrize("width", [1, 4, 6, 7])
def test_the_view_rotations_mode_is_centred_whatever_its_width(width):
    """The mode of the azimuth differences is the centre of the span of ``width`` degrees holding most of them:
    differences spread evenly over [12, 12 + width) degrees give 12 + width / 2, for an odd width and an even one
    (an even one was taken half a degree low)."""
    from robotd.model.places import _mode_centre

    rng = np.random.default_rng(width)
    d = np.concatenate([np.linspace(12.0, 12.0 + width, 40 * width, endpoint=False), rng.uniform(-40, 40, 20)])
    assert _mode_centre(d, 45.0, width) == pytest.approx(12.0 + width / 2)


@pytest.mark.parametrize(("window", "tol"), [(5.0, 0.0), (15.0, 0.0), (15.0, 8.0), (100.0, 8.0), (180.0, 0.0)])
def test_the_pair_index_gives_every_cell_its_windowed_rule(window, tol):
    rng = np.random.default_rng(int(window))
    nl = 120
    pc = PlaceCells(nl, PlaceParams(window_deg=window, d=1.0, compass_tolerance_deg=tol, compass_search_deg=0.0))
    for k in range(700):  # the index is built at the first query, then cells pile up beyond it, then rebuilt
        pc.learn_cell((rng.random(nl) < 0.15).astype(float), rng.uniform(0, 2 * math.pi, nl))
        if k in (5, 300, 699):
            L, th = (rng.random(nl) < 0.4).astype(float), rng.uniform(0, 2 * math.pi, nl)
            got = P(pc, L, th)
            assert got == pytest.approx(_windowed_rule(pc, L, th), abs=1e-6)  # (azimuths in float32)
            # a cell learned from this very view is found whole, wherever its azimuths sit by the bins
            k_new = pc.learn_cell(L, th)
            assert P(pc, L, th)[k_new] == pytest.approx(1.0)
    # the same cells indexed at once (as after loading a saved model) give the same values to the last bit
    fresh = PlaceCells(nl, PlaceParams(window_deg=window, d=1.0, compass_tolerance_deg=tol, compass_search_deg=0.0))
    fresh.load_state(pc.state())
    L, th = (rng.random(nl) < 0.4).astype(float), rng.uniform(0, 2 * math.pi, nl)
    assert np.array_equal(P(fresh, L, th), P(pc, L, th))


def test_ten_percent_missed_landmarks_do_not_recruit():
    rng = np.random.default_rng(5)
    az = rng.uniform(0, 2 * np.pi, 30)
    pc = PlaceCells(30, PlaceParams())
    pc.learn_cell(np.ones(30), az)
    for _ in range(200):
        seen = (rng.random(30) >= 0.1).astype(float)
        win, act, rec = pc.recognise(seen[None], np.mod(az + rng.normal(0, 0.01, 30), 2 * np.pi)[None])
        assert win[0] == 0 and not rec[0]
    assert pc.count[0] == 1


def test_winner_take_all_among_cells_above_rt():
    pc = PlaceCells(3, PlaceParams(rt=0.6, d=1.0, min_landmarks=1))
    pc.learn_cell(np.ones(3), np.array([0.0, 1.0, 2.0]))
    pc.learn_cell(np.ones(3), np.array([0.1, 1.1, 2.1]))
    win, act, rec = pc.recognise(np.ones((1, 3)), np.array([[0.09, 1.09, 2.09]]))
    assert win[0] == 1 and not rec[0]
    assert act[0] == pytest.approx(P(pc, np.ones(3), np.array([0.09, 1.09, 2.09])).max())


def test_among_cells_at_rt_eq1_decides_so_the_cell_finding_more_of_its_landmarks_wins():
    # cell 0 learned landmarks 0-11, cell 1 landmarks 0-5 and 12-17 (learned from elsewhere). Here 0-11 are seen,
    # 0-5 a little nearer to cell 1's azimuths: both are at RT (cell 1 through its quorum), cell 1 the more
    # active by P; but cell 0 finds all twelve of its landmarks and cell 1 half of its own: Eq. 1 (over l_k)
    # makes cell 0 the winner, as the paper's competition would
    pc = PlaceCells(18, PlaceParams(rt=0.97, d=1.0, quorum=1 / 3, window_deg=15.0, compass_tolerance_deg=0.0,
                                    recruit_after=1, keep_margin=0.0))
    az = np.radians(np.arange(18) * 20.0)
    seen = np.zeros(18)
    seen[:12] = 1.0
    other = np.zeros(18)
    other[:6], other[12:] = 1.0, 1.0
    pc.learn_cell(seen, az + np.radians(3.0) * (np.arange(18) < 6))  # its 0-5 learned 3 degrees off
    pc.learn_cell(other, az)
    p, e = pc.scores(seen, az)
    assert p[1] > p[0] >= 0.97 and e[0] > 0.97 > 0.6 > e[1]
    assert pc.winner(seen, az) == 0
    win, act, _ = pc.recognise(seen[None], az[None])
    assert win[0] == 0 and act[0] == pytest.approx(p[0])
    assert pc.winner(np.zeros(18), az) == -1  # nothing seen: no cell at RT, no winner
    # the experiments' best guess: the winner where there is one, else the most active cell below RT
    assert best_guess(p, e, 0.97) == 0
    far = az + np.radians(12.0) * (np.arange(18) % 2)  # half the landmarks 12 degrees off: no cell at RT
    p2, e2 = pc.scores(seen, far)
    assert p2.max() < 0.97 and pc.winner(seen, far) == -1 and best_guess(p2, e2, 0.97) == int(np.argmax(p2))
    assert best_guess(np.zeros(0), np.zeros(0), 0.97) == -1


def test_activity_is_at_rt_exactly_where_p_is_and_its_most_active_cell_is_the_models_answer():
    """A caller that reads only ``activity`` (a check on photographs: the most active cell, and is it at RT?)
    gets the model's answer: the same two cells as above, where P prefers the cell learned elsewhere."""
    pc = PlaceCells(18, PlaceParams(rt=0.97, d=1.0, quorum=1 / 3, window_deg=15.0, compass_tolerance_deg=0.0))
    az = np.radians(np.arange(18) * 20.0)
    seen, other = np.zeros(18), np.zeros(18)
    seen[:12] = 1.0
    other[:6], other[12:] = 1.0, 1.0
    pc.learn_cell(seen, az + np.radians(3.0) * (np.arange(18) < 6))
    pc.learn_cell(other, az)
    rng = np.random.default_rng(3)
    views = [(seen, az), (seen, az + np.radians(12.0) * (np.arange(18) % 2)), (other, az), (np.zeros(18), az)]
    views += [(seen, az + np.radians(rng.normal(0.0, 2.0, 18))) for _ in range(20)]
    for L, th in views:
        p, e = pc.scores(L, th)
        a = pc.activity(L, th)
        assert np.array_equal(a >= 0.97, p >= 0.97)  # recognised: the same cells
        assert int(np.argmax(a)) == best_guess(p, e, 0.97)  # the winner, or the most active below RT
        assert np.array_equal(a[p < 0.97], p[p < 0.97]) and (a <= 1.0).all()
    p, _ = pc.scores(seen, az)
    a = pc.activity(seen, az)
    assert p[1] > p[0] and a[0] > a[1] >= 0.97  # by P alone the cell learned elsewhere would have been taken


def test_batched_recognition_picks_each_agents_winner():  # (each agent its own pair index)
    rng = np.random.default_rng(3)
    for d in (0.3, 1.0, 2.0):
        pc = PlaceCells(25, PlaceParams(rt=0.9, d=d, recruit_after=1, keep_margin=0.0, enter_after=1), batch=4)
        L, th = (rng.random((4, 25)) < 0.6).astype(float), rng.uniform(0, 2 * np.pi, (4, 25))
        for step in range(300):
            if step % 4 == 0:
                L = (rng.random((4, 25)) < 0.6).astype(float)
                th = rng.uniform(0, 2 * np.pi, (4, 25))
            th = np.mod(th + rng.normal(0, 0.04, th.shape), 2 * np.pi)
            expected = []
            for b in range(4):
                w = pc.winner(L[b], th[b], b) if pc.count[b] else -1
                expected.append(w if w >= 0 else int(pc.count[b]))
            win, _, _ = pc.recognise(L, th)
            assert win.tolist() == expected


def test_cells_grow_past_their_capacity_and_too_few_landmarks_is_no_place():
    # (each view here is the last turned by 29 degrees, which the search beyond the compass tolerance would take
    # for the compass's error, the same place: these are five places)
    pc = PlaceCells(5, PlaceParams(rt=0.99, min_landmarks=3, recruit_after=1, compass_search_deg=0.0), capacity=2)
    for i in range(5):
        pc.recognise(np.ones((1, 5)), np.full((1, 5), 0.5 * i))
    assert pc.count[0] == 5 and pc.capacity >= 5
    win, _, rec = pc.recognise(np.array([[1.0, 1.0, 0, 0, 0]]), np.zeros((1, 5)))
    assert win[0] == -1 and not rec[0]


def test_a_new_cell_only_after_recruit_after_cycles_without_a_place():
    az = np.linspace(0.0, 6.0, 6)
    pc = PlaceCells(12, PlaceParams(recruit_after=3))
    seen = np.zeros((1, 12))
    seen[0, :6] = 1.0
    theta = np.zeros((1, 12))
    theta[0, :6] = az
    elsewhere = np.zeros((1, 12))
    elsewhere[0, 6:] = 1.0
    for expected in (-1, -1, 0):  # nothing known: a place only on the third cycle in a row
        win, _, rec = pc.recognise(seen, theta)
        assert win[0] == expected and rec[0] == (expected == 0)
    # one unfamiliar frame between recognised ones (a noisy frame): no new place, the count starts again
    for view in (elsewhere, seen, elsewhere, elsewhere, seen):
        win, act, rec = pc.recognise(view, theta)
        assert not rec[0]
        assert win[0] == (0 if view is seen else -1)
        if view is elsewhere:
            assert act[0] == pytest.approx(P(pc, view[0], theta[0]).max())  # the best P, below RT
    assert pc.count[0] == 1
    win, _, rec = pc.recognise(elsewhere, theta)
    assert win[0] == -1 and pc.count[0] == 1
    win, _, rec = pc.recognise(elsewhere, theta)
    assert win[0] == -1 and not rec[0]
    win, _, rec = pc.recognise(elsewhere, theta)
    assert win[0] == 1 and rec[0] and pc.count[0] == 2  # the third in a row
    for _ in range(5):  # learning off: never a new cell, however long it lasts (azimuths out of the window)
        win, _, rec = pc.recognise(seen, np.mod(theta + 1.0, 2 * np.pi), learn=False)
        assert win[0] == -1 and not rec[0]
    with pytest.raises(ValueError, match="recruit_after"):
        PlaceCells(3, PlaceParams(recruit_after=0))


def test_a_frame_that_cannot_tell_a_new_place_does_not_count_towards_one():
    # count=False (a frame smeared by a turn): it recognises as any other, but an unfamiliar one is no
    # evidence of a new place: it neither adds to the frames in a row nor recruits
    pc = PlaceCells(12, PlaceParams(recruit_after=3))
    view, theta = np.zeros((1, 12)), np.zeros((1, 12))
    view[0, :6], theta[0, :6] = 1.0, np.linspace(0.0, 6.0, 6)
    for _ in range(2):
        pc.recognise(view, theta)
    for _ in range(4):
        win, _, rec = pc.recognise(view, theta, learn=False, count=False)
        assert win[0] == -1 and not rec[0]
    assert pc.unrecognised[0] == 2 and pc.count[0] == 0
    win, _, rec = pc.recognise(view, theta)  # the third that counts
    assert win[0] == 0 and rec[0]
    win, _, rec = pc.recognise(view, theta, learn=False, count=False)
    assert win[0] == 0  # a smeared frame still recognises


def test_the_current_place_holds_against_a_challenger_within_keep_margin():
    # (two cells learned 0.06 rad apart at every landmark: with no compass tolerance, which would take that out)
    pc = PlaceCells(3, PlaceParams(rt=0.9, d=1.0, min_landmarks=1, keep_margin=0.01, recruit_after=1,
                                   compass_tolerance_deg=0.0, enter_after=1))
    pc.learn_cell(np.ones(3), np.array([0.0, 1.0, 2.0]))
    pc.learn_cell(np.ones(3), np.array([0.06, 1.06, 2.06]))
    L = np.ones((1, 3))

    def at(offset):
        th = np.array([[0.0, 1.0, 2.0]]) + offset
        p = P(pc, L[0], th[0])
        win, _, _ = pc.recognise(L, th)
        return int(win[0]), p

    assert at(0.0)[0] == 0  # its own view: cell 0
    win, p = at(0.04)  # cell 1 is now more active, by less than the margin: cell 0 holds
    assert p[1] > p[0] and p[1] - p[0] < 0.01 and win == 0
    win, p = at(0.06)  # by more than the margin: cell 1 wins, and then holds in its turn
    assert p[1] - p[0] > 0.01 and win == 1
    win, p = at(0.02)
    assert p[0] > p[1] and p[0] - p[1] < 0.01 and win == 1
    assert at(0.0)[0] == 0
    free = PlaceCells(3, PlaceParams(rt=0.9, d=1.0, min_landmarks=1, keep_margin=0.0, recruit_after=1,
                                     enter_after=1))
    free.learn_cell(np.ones(3), np.array([0.0, 1.0, 2.0]))
    free.learn_cell(np.ones(3), np.array([0.06, 1.06, 2.06]))
    free.recognise(L, np.array([[0.0, 1.0, 2.0]]))
    assert free.recognise(L, np.array([[0.04, 1.04, 2.04]]))[0][0] == 1  # no margin: the frame decides


def test_another_place_is_entered_only_after_winning_enter_after_cycles_in_a_row():
    """PlaceParams.enter_after: a neighbouring cell that wins a frame or two (the frames' noise) is not entered;
    one that goes on winning is, on its enter_after-th cycle in a row; with 1, the frame decides."""
    def cells(enter_after):
        pc = PlaceCells(3, PlaceParams(rt=0.9, d=1.0, min_landmarks=1, keep_margin=0.0, recruit_after=1,
                                       compass_tolerance_deg=0.0, enter_after=enter_after))
        pc.learn_cell(np.ones(3), np.array([0.0, 1.0, 2.0]))
        pc.learn_cell(np.ones(3), np.array([0.3, 1.3, 2.3]))
        return pc

    L = np.ones((1, 3))
    a, b = np.array([[0.0, 1.0, 2.0]]), np.array([[0.3, 1.3, 2.3]])  # cell 0's view, cell 1's view
    pc = cells(3)
    assert pc.recognise(L, a)[0][0] == 0
    flicker = [int(pc.recognise(L, v)[0][0]) for v in (b, a, b, b, a)]
    assert flicker == [0] * 5  # cell 1 wins one or two frames at a time: the agent stays in 0
    assert P(pc, L[0], b[0])[1] > P(pc, L[0], b[0])[0]
    stays = [int(pc.recognise(L, b)[0][0]) for _ in range(4)]
    assert stays == [0, 0, 1, 1]  # entered on the third cycle in a row, then it is the place
    gone = PlaceCells(3, PlaceParams(rt=0.9, d=1.0, min_landmarks=1, keep_margin=0.0, recruit_after=1,
                                     compass_tolerance_deg=0.0, enter_after=3))
    gone.learn_cell(np.ones(3), np.array([0.0, 1.0, 2.0]))
    gone.recognise(L, a)
    none = np.array([[3.0, 4.0, 5.0]])  # no cell at RT between two frames of cell 1: the count starts again
    gone.learn_cell(np.ones(3), np.array([0.3, 1.3, 2.3]))
    seq = [int(gone.recognise(L, v, learn=False)[0][0]) for v in (b, b, none, b, b, b)]
    assert seq == [0, 0, -1, 0, 0, 1]
    frame_by_frame = cells(1)
    frame_by_frame.recognise(L, a)
    assert [int(frame_by_frame.recognise(L, v)[0][0]) for v in (b, a, b)] == [1, 0, 1]
    with pytest.raises(ValueError, match="enter_after"):
        PlaceCells(3, PlaceParams(enter_after=0))


def test_pruning_drops_a_landmark_a_cell_never_finds_again_near_its_spot_and_is_off_by_default():
    # a cell learned with 12 landmarks, two of them a passer-by's (10, 11): afterwards only 0-9 are there to see
    az = np.linspace(0.0, 5.5, 12)
    seen_now = np.ones(12)
    seen_now[10:] = 0.0
    params = PlaceParams(rt=0.9, min_landmarks=3, recruit_after=1, keep_margin=0.0, compass_tolerance_deg=0.0,
                         prune_below=0.2, prune_every=5, prune_near_e=0.5)
    for on in (True, False):
        pc = PlaceCells(12, params if on else replace(params, prune_below=0.0))
        k = pc.learn_cell(np.ones(12), az)
        for _ in range(4):
            assert pc.recognise(seen_now[None], az[None])[0][0] == k
        assert pc.omega[0, k].sum() == 12  # not yet: four wins of five
        assert pc.recognise(seen_now[None], az[None])[0][0] == k
        assert pc.omega[0, k, 10:].any() != on and pc.omega[0, k, :10].all()
        assert pc.length[0, k] == (10 if on else 12)
        assert P(pc, seen_now, az)[0] == pytest.approx(1.0)
        # the pair index built before the pruning is not read again: the dropped landmarks, seen, count nowhere
        assert pc.scores(np.ones(12), az)[1][0] == pytest.approx(1.0)
    # nor does a cell recognised with learning off, or one that would keep fewer than 8 landmarks
    pc = PlaceCells(12, params)
    k = pc.learn_cell(np.ones(12), az)
    for _ in range(10):
        pc.recognise(seen_now[None], az[None], learn=False)
    assert pc.length[0, k] == 12
    few = np.zeros(12)
    few[:7] = 1.0
    pc = PlaceCells(12, replace(params, rt=0.5, quorum=0.5))
    k = pc.learn_cell(np.ones(12), az)
    for _ in range(10):
        assert pc.recognise(few[None], az[None])[0][0] == k
    assert pc.length[0, k] == 12
    for bad, key in ((dict(prune_below=1.0), "prune_below"), (dict(prune_every=0), "prune_every"),
                     (dict(prune_near_e=1.5), "prune_near_e")):
        with pytest.raises(ValueError, match=key):
            PlaceCells(3, PlaceParams(**bad))


# -- transitions ----------------------------------------------------------------------------------


def test_transitions_only_between_successive_winners():
    tc = TransitionCells(max_neighbours=2)
    winners = [0, 0, 1, 2, 2, 1, 3, 1, 0, 1, 2]
    first_seen = []
    for a, b in zip(winners, winners[1:], strict=False):
        if a != b:
            t, created = tc.observe(a, b)
            assert created == ((a, b) not in first_seen)
            if created:
                first_seen.append((a, b))
                assert t == len(first_seen) - 1
    stored = list(zip(tc.state()["source"].tolist(), tc.state()["target"].tolist(), strict=True))
    assert stored == first_seen == [(0, 1), (1, 2), (2, 1), (1, 3), (3, 1), (1, 0)]
    assert tc.succ.shape[2] >= 3  # place 1 has 3 successors: the M x N table widened past N = 2
    assert sorted(tc.target[0, tc.outgoing(1)].tolist()) == [0, 2, 3]
    assert tc.lookup(0, 2) == -1  # never observed, never created
    with pytest.raises(ValueError, match="two different places"):
        tc.observe(2, 2)


# -- cognitive map -----------------------------------------------------------------------------------


def test_links_start_below_one_are_reinforced_when_used_and_decay_when_not():
    p = MapParams(link_init=0.8, reinforce=0.5, decay=0.01, link_floor=0.5)
    m = CognitiveMap(p)
    m.use(0, t=0)
    e = m.use(1, t=0)
    assert m.weights(0)[e] == pytest.approx(0.8)
    m.use(0, t=10)
    m.use(1, t=10)  # used again: 0.8 decayed for 10 cycles, then half way to 1
    w10 = 0.5 + 0.3 * math.exp(-0.1)
    assert m.weights(10)[e] == pytest.approx(w10 + 0.5 * (1 - w10))
    assert m.weights(1000)[e] == pytest.approx(0.5, abs=1e-3)  # unused: back to the floor
    with pytest.raises(ValueError, match="link_init"):
        CognitiveMap(MapParams(link_init=1.0))


# -- planning -------------------------------------------------------------------------------------------


def test_exact_diffusion_equals_the_literal_iteration_on_random_graphs():
    rng = np.random.default_rng(11)
    for n, e in ((30, 80), (200, 900), (500, 1500)):
        pairs = np.unique(rng.integers(0, n, (e, 2)), axis=0)  # one link per ordered pair, as in the map
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
        w = sparse.csr_matrix((rng.uniform(0.3, 0.99, len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        goals = rng.choice(n, 3, replace=False)
        literal, iters = diffuse_literal(w, goals)
        assert iters > 2
        np.testing.assert_allclose(goal_activity(w, goals), literal, rtol=1e-10, atol=1e-300)


def test_diffusion_prefers_the_shorter_path_and_flows_against_links():
    # 0 -> 1 -> 3 (goal) and 0 -> 2 -> 4 -> 3
    w = sparse.csr_matrix(([0.9, 0.9, 0.9, 0.9, 0.9], ([0, 1, 0, 2, 4], [1, 3, 2, 4, 3])), shape=(5, 5))
    a = goal_activity(w, [3])
    assert a[3] == 1 and a[1] == pytest.approx(0.9) and a[0] == pytest.approx(0.81)
    assert a[2] == pytest.approx(0.81) and a[4] == pytest.approx(0.9)


def test_soft_competition_keeps_several_candidates_strict_one():
    pl = Planner()
    nodes, goal, origin = np.array([5, 6, 7, 8]), np.array([0.9, 0.85, 0.5, 0.0]), np.array([1.0, 1.0, 1.0, 1.0])
    soft = pl.select(nodes, goal, origin)
    strict = pl.select(nodes, goal, origin, strict=True)
    assert [c.node for c in soft] == [5, 6] and [c.node for c in strict] == [5]
    assert soft[0].weight == 1.0 and soft[1].weight == pytest.approx(0.85 / 0.9)
    assert pl.select(nodes, np.zeros(4), origin) == []


# -- motor transitions and motivations --------------------------------------------------------------------


def test_motor_transition_integrates_resets_and_averages():
    mt = MotorTransitions()
    mt.integrate(1.0, 0.0)  # 1 m north
    mt.integrate(1.0, math.pi / 2)  # 1 m east
    v = mt.arrive(3)
    assert v.tolist() == pytest.approx([1.0, 1.0]) and mt.iv.tolist() == [0.0, 0.0]
    assert math.degrees(mt.direction([3])[0]) == pytest.approx(45.0)
    mt.integrate(2.0, math.pi / 2)
    mt.arrive(3)  # averaged with the learned (1, 1): ((1 + 2) / 2, (1 + 0) / 2)
    assert mt.vec[3].tolist() == pytest.approx([1.5, 0.5]) and mt.uses[3] == 2


def test_motor_transition_leaves_what_was_already_moved():
    mt = MotorTransitions()
    mt.integrate(1.0, math.pi / 2)  # A -> B (transition 0) was 1 m east from entering A
    mt.arrive(0)
    mt.integrate(1.0, 0.0)  # A -> C (transition 1): 1 m north
    mt.arrive(1)
    mt.integrate(math.sqrt(0.5), math.pi / 4)  # now 0.5 m east and 0.5 m north into A
    here = np.array([True, True, False])
    az = np.degrees(mt.remaining([0, 1, 0], here))
    # B is 0.5 m east and 0.5 m south of here; C 0.5 m north, 0.5 m west; out of another place: the whole vector
    assert az.tolist() == pytest.approx([135.0, 315.0, 90.0])
    mt.integrate(0.8, math.pi / 2)  # 1.3 m east: B's movement is behind, its whole direction again
    assert np.degrees(mt.remaining([0], np.array([True])))[0] == pytest.approx(90.0)


def test_motivation_falls_triggers_is_satisfied_and_learns_latently():
    mo = Motivation(MotivationParams(fall=0.1, rise=0.3, threshold=0.35, sated=0.9))
    assert [mo.step(None) for _ in range(6)][-1] is None  # 1 - 0.6 = 0.4
    assert mo.step(None) == "eat"  # all equal: the first kind below threshold
    assert mo.learn(12, "drink") and not mo.learn(12, "drink") and mo.goal_nodes["drink"] == {12}
    for _ in range(4):
        mo.step("eat")
    assert mo.active != "eat" and mo.level[0] > 0.9
    with pytest.raises(ValueError, match="unknown motivation 'sleep'"):
        mo.force("sleep")


def test_a_place_where_a_source_was_found_is_remembered_and_saved():
    """Section 5: "a place cell where a source can be found". Found once, the place is kept; the transition
    that led into it is linked then, and an older file without source places loads with none."""
    mo = Motivation()
    assert mo.found(5, "drink", 12) and mo.goal_nodes["drink"] == {12} and mo.sources_at(5) == ["drink"]
    assert not mo.found(5, "drink", 13) and mo.goal_nodes["drink"] == {12}  # already known: no new link
    assert not mo.found(6, "eat", -1) and mo.sources_at(6) == ["eat"]  # entered by no known transition
    assert not mo.found(-1, "eat", 3) and not mo.found(7, None, 3) and mo.sources_at(7) == []
    again = Motivation()
    again.load_state(mo.state())
    assert again.source_places == mo.source_places and again.goal_nodes == mo.goal_nodes
    older = Motivation()
    older.load_state({k: v for k, v in mo.state().items() if not k.startswith("places_")})
    assert older.goal_nodes == mo.goal_nodes and not any(older.source_places.values())


# -- neural field (section 8, Eq. 2) ----------------------------------------------------------------------


def settle(f, inp, steps=300):
    for _ in range(steps):
        f.step(inp, 1)
    return f


def deg(a):
    return (math.degrees(a) + 180) % 360 - 180


def test_field_settles_on_a_single_inputs_angle():
    for target in (0.0, 73.0, 200.0):
        f = settle(NeuralField(), NeuralField().target_input([math.radians(target)], [1.0]))
        assert f.peaks() == [pytest.approx(math.radians(target), abs=math.radians(1.0))]
    empty = settle(NeuralField(), np.zeros(360))
    assert empty.u.max() == pytest.approx(NeuralField().p.h)  # no input: the resting level h < 0


def test_two_close_inputs_merge_near_their_mean():
    for start in (-1, 1):
        f = NeuralField()
        settle(f, f.target_input([math.radians(180 + 15 * start)], [1.0]), 50)
        settle(f, f.target_input(np.radians([165.0, 195.0]), [1.0, 1.0]))
        assert [math.degrees(p) for p in f.peaks()] == [pytest.approx(180.0, abs=2.0)]


def test_two_far_inputs_give_two_attractors_bifurcation():
    ends = []
    for start in (-1, 1):
        f = NeuralField()
        settle(f, f.target_input([math.radians(180 + 45 * start)], [1.0]), 50)
        settle(f, f.target_input(np.radians([135.0, 225.0]), [1.0, 1.0]))
        ends.append([round(math.degrees(p)) for p in f.peaks()])
    # each start ends on the input it began near: two attractors, hysteresis, no averaging to 180
    assert ends == [[135], [225]]


def test_an_obstacle_moves_the_chosen_heading_away():
    ir_angles = [30.0, 0.0, -30.0]  # left, front, right of the robot
    f0 = settle(NeuralField(), NeuralField().target_input([0.0], [1.0]))
    f = NeuralField()
    inp = f.target_input([0.0], [1.0]) + f.obstacle_input(0.0, [0, 0, 400], ir_angles)  # something on the right
    settle(f, inp)
    assert deg(f0.peak()) == pytest.approx(0.0, abs=1.0)
    assert deg(f.peak()) < -5.0  # turned left (anticlockwise), away from it
    assert f.turn_rate(0.0) < 0  # and the robot, facing the goal, turns left too


def test_turn_rate_follows_the_slope_and_vanishes_at_the_peak():
    f = settle(NeuralField(), NeuralField().target_input([math.radians(90.0)], [1.0]))
    assert abs(f.turn_rate(math.radians(90.0))) < 0.05
    assert f.turn_rate(math.radians(60.0)) > 0.3 > -0.3 > f.turn_rate(math.radians(120.0))


def test_the_map_keeps_its_own_time_when_the_cycle_count_starts_again():
    # A restarted daemon (its saved model loaded) and a goal trial on a copy of an explored agent count
    # cycles from 0 again; links last used at cycle ~1,000 must not read as used in the future (the closed
    # form would grow them past one, to no cost at all)
    m = CognitiveMap(MapParams(link_init=0.8, reinforce=0.5, decay=0.01, link_floor=0.5))
    for c, node in enumerate([0, 1, 2, 0, 1, 3, 2, 0] * 5):
        m.use(node, t=100 + 25 * c)
    last = 100 + 25 * 39
    w_then, cost_then = m.weights(last).copy(), m.reversed_costs(last).toarray()
    assert (w_then < 1).all()
    np.testing.assert_allclose(m.weights(0), w_then)  # the counter restarted: the map's time goes on
    np.testing.assert_allclose(m.reversed_costs(0).toarray(), cost_then)
    m.reversed_costs(50)  # 50 cycles on from the restart: 50 cycles of decay
    w_later = m.weights(50)
    np.testing.assert_allclose(w_later, 0.5 + (w_then - 0.5) * math.exp(-0.01 * 50))
    fresh = CognitiveMap(m.p)  # and through the saved state: the time goes on from where it was saved
    fresh.load_state({k: np.array(v) for k, v in m.state().items()})
    np.testing.assert_allclose(fresh.weights(0), w_later)
    np.testing.assert_allclose(fresh.reversed_costs(7).toarray(), m.reversed_costs(50).toarray())  # its first cycle
    np.testing.assert_allclose(fresh.reversed_costs(14).toarray(), m.reversed_costs(57).toarray())  # 7 on
    old = {k: v for k, v in m.state().items() if k != "clock"}  # a file from before the clock was kept
    older = CognitiveMap(m.p)
    older.load_state(old)
    np.testing.assert_allclose(older.weights(0), w_then)  # its time resumes at the latest use's


def test_the_maps_last_cycle_reads_the_links_as_they_are_now():
    """``last_cycle``: the last cycle number the map was given, so that a reader (bench/routes.py) gets the
    links' values now without moving the map's time on."""
    m = CognitiveMap(MapParams(link_init=0.8, reinforce=0.5, decay=0.01, link_floor=0.5))
    assert m.last_cycle is None
    for c, node in enumerate([0, 1, 2, 0]):
        m.use(node, t=10 * c)
    assert m.last_cycle == 30.0
    now = m.weights(m.last_cycle).copy()
    m.reversed_costs(80)  # the robot plans 50 cycles on: the reader's "now" moves with it
    assert m.last_cycle == 80.0
    assert (m.weights(m.last_cycle) < now).all()


def test_reversed_costs_follow_reinforcement_and_decay():
    m = CognitiveMap(MapParams(link_init=0.8, reinforce=0.5, decay=0.01, link_floor=0.5))
    for node in (0, 1, 2, 0, 1):
        m.use(node, t=0)
    rev = m.reversed_costs(5.0)
    dense = rev.toarray()
    w = m.weights(5.0)
    for e, (a, b) in enumerate(zip(m.src, m.dst, strict=True)):
        assert dense[b, a] == pytest.approx(-math.log(w[e]))
    m.use(2, t=7)  # reinforces 1 -> 2 on an existing structure
    e = m._index[(1, 2)]
    assert m.reversed_costs(9.0).toarray()[2, 1] == pytest.approx(-math.log(m.weights(9.0)[e]))
    np.testing.assert_allclose(goal_activity(m.matrix(9.0), [2]),
                               __import__("robotd.model.planner", fromlist=["x"]).activity_from_costs(
                                   m.reversed_costs(9.0), [2]))
