"""Differential-drive bodies: kinematics, collisions, encoders, sensors, many animats at once."""

import math

import numpy as np
import pytest

from firmware_protocol.profiles import KOALA, LABO3
from sim_backend.body import Animats, BodyNoise, heading_from_theta
from sim_backend.world import World


def animat(pose=(2.0, 2.0, 0.0), world=None, profile=KOALA, **kw):
    return Animats(world or World.rectangle(6.0, 6.0), profile, 1, np.array([pose]), **kw)


def test_straight_line_and_encoder_pulses():
    a = animat((1.0, 2.0, 0.0))
    a.set_wheels([[0.2, 0.2]])
    for _ in range(50):
        a.step(0.1)
    assert a.pose[0, 0] == pytest.approx(2.0) and a.pose[0, 1] == pytest.approx(2.0)
    np.testing.assert_allclose(a.pulses[0], 1.0 / (KOALA.mm_per_pulse / 1000.0))  # 1 m in pulses


def test_turn_on_the_spot_and_an_arc():
    a = animat()
    v = 0.1
    a.set_wheels([[-v, v]])
    a.step(1.0)
    assert a.pose[0, 2] == pytest.approx(2 * v / KOALA.wheel_base_m)
    assert a.pose[0, :2] == pytest.approx([2.0, 2.0])
    b = animat((3.0, 2.0, math.pi / 2))
    b.set_wheels([[0.1, 0.2]])  # radius = B/2 * (vr + vl) / (vr - vl)
    radius = KOALA.wheel_base_m / 2 * 3
    period = 2 * math.pi * radius / 0.15
    for _ in range(100):
        b.step(period / 200)  # half a circle
    assert b.pose[0, 0] == pytest.approx(3.0 - 2 * radius, abs=1e-9)
    assert b.pose[0, 1] == pytest.approx(2.0, abs=1e-9)


def test_full_speed_into_a_wall_stops_at_the_wall_and_never_tunnels():
    w = World.load("two-rooms")
    a = Animats(w, KOALA, 1, np.array([[3.0, 3.3, 0.0]]))  # facing the dividing wall at x = 4
    a.set_wheels([[KOALA.max_speed_mps, KOALA.max_speed_mps]])
    before = a.pulses.copy()
    for _ in range(200):
        a.step(0.5)  # 0.29 m per step: larger than the body radius
        assert w.clearance(a.pose[:, :2])[0] >= KOALA.body_radius_m - 1e-9
        assert a.pose[0, 0] < 4.0
    assert a.pose[0, 0] == pytest.approx(4.0 - KOALA.body_radius_m, abs=0.01)  # touching
    assert a.collisions[0] > 100
    assert (a.pulses - before)[0, 0] > 1e6  # the wheels still turned against the wall


def test_ir_rises_as_the_wall_nears_and_follows_the_profile():
    a = animat((1.2, 3.0, 0.0), world=World.rectangle(3.0, 6.0))
    front = KOALA.ir_angles_deg.index(5.0)
    readings = []
    a.set_wheels([[0.1, 0.1]])
    for _ in range(20):
        readings.append(a.proximity()[0, front])
        a.step(1.0)
    assert readings == sorted(readings) and readings[0] < 20 and readings[-1] > 800
    assert animat(profile=LABO3).proximity().shape == (1, 12)


def test_ir_cones_see_a_door_post_the_axis_rays_miss():
    # The case measured in four rooms: a wall along y = 3 ending at x = 4.1 (a door post), the robot's centre a
    # body radius east of the end and just below the wall's line, heading 252 degrees (west-south-west). The
    # post is 18 degrees to the right of straight ahead; no sensor's axis passes through it.
    world = World.from_dict({"name": "post", "size": [8, 6], "start": [1, 1, 0], "walls": [[0, 3, 4.1, 3]]},
                            clearance=0.0)
    a = animat((4.1 + KOALA.body_radius_m + 0.002, 2.997, math.radians(90 - 252)), world=world)
    axes = a.pose[:, 2:3] + a._ir_angles[None, :]
    assert np.isinf(world.ray_distance(a.pose[:, :2], axes, max_range=2.0)).all()  # blind along the axes
    ir = a.proximity()[0]
    ahead = np.abs(np.asarray(KOALA.ir_angles_deg)) <= 45
    assert ir[ahead].max() >= 0.9 * KOALA.ir_max  # the cone sees it, 2 mm from the body
    assert ir[~ahead].max() <= 0.1 * KOALA.ir_max  # and nothing else does


def test_compass_convention_and_noise_seed():
    assert heading_from_theta(0.0) == pytest.approx(90.0)  # facing east
    assert heading_from_theta(math.pi / 2) == pytest.approx(0.0)  # north
    assert heading_from_theta(math.pi) == pytest.approx(270.0)
    noisy = BodyNoise(compass_noise_deg=2.0, compass_offset_deg=10.0)
    h1 = [animat(noise=noisy, seed=3).compass_heading()[0] for _ in range(2)]
    assert h1[0] == h1[1] and h1[0] != pytest.approx(100.0, abs=1e-9)
    assert h1[0] == pytest.approx(100.0, abs=10)


def test_a_compass_deviation_follows_the_heading_and_carries_into_the_azimuths():
    dev = BodyNoise(compass_deviation_deg=5.0)
    for theta in (0.0, math.pi / 2, math.pi, -math.pi / 2):  # headings 90, 0, 270, 180
        a = animat(noise=dev, world=World.load("one-room"))
        a.pose[0, 2] = theta
        true = heading_from_theta(theta)
        err = 5.0 * math.sin(math.radians(true))
        assert a.compass_heading()[0] == pytest.approx((true + err) % 360.0, abs=1e-9)
        vis, bearing, _ = a.world.landmark_view(a.pose[:, :2])
        seen, az = a.landmark_sightings()
        assert seen.sum() >= 3
        np.testing.assert_allclose(az[seen], np.mod(heading_from_theta(bearing[seen]) + err, 360.0))
        _, rad = a.landmark_sightings_rad()
        np.testing.assert_allclose(np.degrees(rad[seen]), az[seen], atol=1e-9)


def test_abstract_landmark_sightings():
    w = World.load("one-room")
    a = Animats(w, KOALA, 1)
    seen, az = a.landmark_sightings()
    vis, bearing, _ = w.landmark_view(a.pose[:, :2])
    assert (seen == vis).all()
    np.testing.assert_allclose(az[seen], heading_from_theta(bearing[seen]))
    flaky = Animats(w, KOALA, 1, noise=BodyNoise(detect_probability=0.5, azimuth_noise_deg=3.0), seed=1)
    s2, az2 = flaky.landmark_sightings()
    assert 0 < s2.sum() < seen.sum() and np.isnan(az2[~s2]).all()


def test_animats_are_independent_when_vectorised():
    w = World.load("four-rooms")
    poses = np.array([[1.0, 1.0, 0.0], [4.0, 4.0, 1.0], [1.5, 5.0, -2.0]])
    wheels = np.array([[0.2, 0.25], [0.3, 0.1], [0.5, 0.5]])
    together = Animats(w, KOALA, 3, poses)
    together.set_wheels(wheels)
    alone = [Animats(w, KOALA, 1, poses[i : i + 1]) for i in range(3)]
    for i, a in enumerate(alone):
        a.set_wheels(wheels[i : i + 1])
    for _ in range(300):
        together.step(0.1)
        for a in alone:
            a.step(0.1)
    np.testing.assert_allclose(together.pose, np.vstack([a.pose for a in alone]))
    np.testing.assert_allclose(together.pulses, np.vstack([a.pulses for a in alone]))


def test_start_inside_a_wall_is_refused():
    with pytest.raises(ValueError, match=r"animat\(s\) \[0\] start inside a wall"):
        Animats(World.load("one-room"), KOALA, 1, np.array([[0.05, 2.0, 0.0]]))


def test_wheel_slip_and_encoder_noise_are_seeded_and_change_odometry():
    runs = []
    for seed in (4, 4, 5):
        a = animat((1.0, 2.0, 0.0), noise=BodyNoise(wheel_slip=0.05, encoder_noise=0.02), seed=seed)
        a.set_wheels([[0.2, 0.2]])
        for _ in range(20):
            a.step(0.1)
        runs.append((a.pose.copy(), a.pulses.copy()))
    assert (runs[0][0] == runs[1][0]).all() and (runs[0][1] == runs[1][1]).all()
    assert not (runs[0][1] == runs[2][1]).all()
    assert runs[0][1][0, 0] != runs[0][1][0, 1]  # the wheels no longer count alike
    assert abs(runs[0][0][0, 2]) > 1e-4  # and the robot no longer drives straight
