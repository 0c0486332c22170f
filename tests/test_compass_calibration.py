"""The compass's deviation curve, learned from the landmarks' azimuths while the robot turns."""

import math

import numpy as np
import pytest

from firmware_protocol.profiles import KOALA
from robotd.model.agent import Agent, BodyGeometry, Observation
from robotd.model.compass_calibration import CompassCalibration
from robotd.model.params import CompassCalibrationParams, ModelParams
from tests.conftest import model_file_without

WORLD_AZ = np.random.default_rng(7).uniform(0.0, 360.0, 30)  # 30 landmarks' true azimuths (degrees)


def reading(true_deg, amplitude, harmonic=1):
    """A compass with an uncorrected iron field: the true heading plus an error that depends on it."""
    return (true_deg + amplitude * np.sin(harmonic * np.radians(true_deg) + 0.4)) % 360.0


def turn(cal, amplitude, headings, step_m=0.0, harmonic=1):
    """Frames of a robot turning through ``headings`` (true, degrees), ``step_m`` apart: every landmark seen, at
    its true azimuth plus the compass's error (the view's azimuths are the compass reading plus the bearing)."""
    for k, h in enumerate(headings):
        raw = reading(h, amplitude, harmonic)
        theta = np.radians((WORLD_AZ + (raw - h)) % 360.0)
        cal.observe(raw, np.array([k * step_m, 0.0]), np.ones(len(WORLD_AZ)), theta)


def spread_after(cal, amplitude, harmonic=1):
    """Across all headings, max - min of (corrected reading - true heading): 0 for a compass fully corrected
    (a constant left over cancels in every comparison of azimuths)."""
    true = np.arange(0.0, 360.0, 3.0)
    left = np.array([(cal.correct(float(reading(h, amplitude, harmonic))) - h + 180.0) % 360.0 - 180.0
                     for h in true])
    return float(np.ptp(left))


def test_a_turning_robot_learns_its_compass_curve_and_the_correction_removes_it():
    cal = CompassCalibration()
    headings = np.arange(0.0, 5 * 360.0, 7.0)  # five turns in place, 7 degrees a frame (257 frames: min_pairs is 200)
    turn(cal, 12.0, headings)
    assert cal.active and 10.0 < cal.amplitude() < 14.0
    assert spread_after(cal, 12.0) < 1.0  # 24 degrees uncorrected
    # the two-cycle curve of soft iron too
    cal2 = CompassCalibration()
    turn(cal2, 8.0, headings, harmonic=2)
    assert cal2.active and spread_after(cal2, 8.0, harmonic=2) < 1.0


@pytest.mark.parametrize("why", ["exact", "small", "one sector", "moving far", "slow"])
def test_no_curve_is_applied_without_the_evidence_for_one(why):
    cal = CompassCalibration()
    headings = np.arange(0.0, 5 * 360.0, 7.0)
    if why == "exact":
        turn(cal, 0.0, headings)
    elif why == "small":  # the place cells' tolerance takes out what is below apply_deg
        turn(cal, 1.0, headings)
    elif why == "one sector":  # back and forth over 60 degrees: the curve is not known elsewhere
        turn(cal, 12.0, np.concatenate([np.arange(0.0, 60.0, 6.0), np.arange(60.0, 0.0, -6.0)] * 40))
    elif why == "moving far":  # frames 10 cm apart: the parallax is too large for a pair
        turn(cal, 12.0, headings, step_m=0.1)
    else:  # turning 2 degrees a frame: within history_frames the turn reaches min_turn_deg and pairs are made
        turn(cal, 12.0, np.arange(0.0, 5 * 360.0, 2.0))
    if why == "slow":
        assert cal.active and spread_after(cal, 12.0) < 1.0  # (slower turns still calibrate: the control)
    else:
        assert not cal.active and cal.correct(123.0) == 123.0 and cal.deviation(123.0) == 0.0
    assert (cal.pairs == 0) == (why == "moving far")


def test_calibration_off_learns_nothing():
    cal = CompassCalibration(CompassCalibrationParams(calibrate=False))
    turn(cal, 12.0, np.arange(0.0, 5 * 360.0, 7.0))
    assert cal.pairs == 0 and not cal.active


def _agent(calibrate=True):
    return Agent(BodyGeometry.of(KOALA), ModelParams(compass=CompassCalibrationParams(calibrate=calibrate)))


def _observations(amplitude, n=400, step_deg=7.0):
    out = []
    for c in range(n):
        h = (c * step_deg) % 360.0
        raw = float(reading(h, amplitude))
        az = (WORLD_AZ + (raw - h)) % 360.0
        out.append(Observation(c, raw, (0, 0), None, landmark_ids=(np.arange(len(WORLD_AZ)), az)))
    return out


def test_the_agent_corrects_its_compass_and_says_so_once():
    agent = _agent()
    events = [e for obs in _observations(12.0) for e in agent.step(obs).events if e.startswith("compass:")]
    assert len(events) == 1 and "corrected" in events[0]
    # its views now carry the landmarks' azimuths with the compass's error taken out: the same at any heading
    diffs = []
    for obs in _observations(12.0, n=52)[::4]:
        L, th = agent.perceive(obs)
        ids = np.array([agent.abstract.index[i] for i in range(len(WORLD_AZ))])
        diffs.append((np.degrees(th[ids]) - WORLD_AZ + 180.0) % 360.0 - 180.0)
    d = np.array(diffs)
    assert np.ptp(d) < 1.5  # uncorrected: the compass's 24 degrees
    # and the places learned before the curve was known were turned to match: each cell's azimuths against
    # the landmarks' true ones are off by the same angle (learned uncorrected: up to the compass's 24 degrees)
    off = [np.median((np.degrees(agent.places.theta[0, k, ids]) - WORLD_AZ + 180.0) % 360.0 - 180.0)
           for k in range(int(agent.places.count[0]))]
    assert len(off) >= 2 and np.ptp(np.concatenate([off, np.median(d, axis=1)])) < 1.5


def test_with_an_exact_compass_the_calibration_changes_nothing_bit_for_bit():
    obs = _observations(0.0)
    on, off = _agent(True), _agent(False)
    a = [(d.wheels, d.place, d.target_deg) for d in map(on.step, obs)]
    b = [(d.wheels, d.place, d.target_deg) for d in map(off.step, obs)]
    assert a == b and on.compass.pairs > 0 and not on.compass.active
    # the control: with a deviating compass the two agents part
    obs = _observations(12.0)
    on, off = _agent(True), _agent(False)
    assert [d.target_deg for d in map(on.step, obs)] != [d.target_deg for d in map(off.step, obs)]


def test_the_curve_is_saved_and_a_model_from_before_it_loads_uncalibrated(tmp_path):
    agent = _agent()
    for obs in _observations(12.0):
        agent.step(obs)
    assert agent.compass.active
    path = tmp_path / "model.npz"
    agent.save(path)
    again = _agent()
    again.load(path)
    assert again.compass.active and np.array_equal(again.compass.coef, agent.compass.coef)
    assert again.compass.correct(200.0) == agent.compass.correct(200.0)
    # [compass] calibrate = false: the curve a model file holds is kept but not used
    off = _agent(calibrate=False)
    off.load(path)
    assert off.compass.active and not off.compass.applied and off.compass.correct(200.0) == 200.0
    obs = _observations(12.0, n=3)[2]
    ids, az = obs.landmark_ids
    cols = np.array([off.abstract.index[i] for i in ids.tolist()])
    assert np.allclose(np.degrees(off.perceive(obs)[1][cols]), az % 360.0)  # the azimuths as the compass read them
    assert not np.allclose(np.degrees(again.perceive(obs)[1][cols]), az % 360.0)  # (the control: corrected)
    old = tmp_path / "old.npz"
    model_file_without(path, "compass/", old)  # the same file as a robotd of before the calibration wrote it
    again.load(old)
    assert not again.compass.active and again.compass.pairs == 0
    assert int(again.places.count[0]) == int(agent.places.count[0])


def test_a_calibration_of_the_wrong_shape_is_refused():
    st = CompassCalibration().state()
    st["coef"] = np.zeros(3)
    with pytest.raises(ValueError, match="compass calibration"):
        CompassCalibration().load_state(st)
    assert math.isclose(CompassCalibration().amplitude(), 0.0)


@pytest.mark.parametrize("change,name", [({"min_pairs": 0}, "min_pairs"), ({"min_pairs": 5000}, "min_pairs"),
                                         ({"min_turn_deg": 0.0}, "min_turn_deg"),
                                         ({"max_resultant": 0.0}, "max_resultant")])
def test_a_calibration_parameter_out_of_range_is_refused_by_name(change, name):
    with pytest.raises(ValueError, match=rf"compass\.{name}="):
        CompassCalibration(CompassCalibrationParams(**change))
