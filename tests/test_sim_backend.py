"""The simulator behind the real interfaces: in-process backend, and the real drivers over ptys."""

import subprocess
import sys

import cv2
import numpy as np
import pytest

from drivers import open_base
from drivers.base import Base
from drivers.compass import Compass
from firmware_protocol.profiles import KOALA
from sim_backend.backend import Simulation
from sim_backend.body import WorldBody
from sim_backend.firmware import KTeamFirmware, PtyCompass, PtyFirmware
from sim_backend.world import World
from tests.conftest import wait_until


def test_sim_base_implements_the_base_interface():
    sim = Simulation("one-room")
    base = sim.base()
    assert isinstance(base, Base)
    with base:
        base.set_speed(0.1, 0.1)
        for _ in range(20):
            sim.step(0.1)
            base.set_speed(0.1, 0.1)
        left, right = base.read_encoders()
        # quantised like the firmware: 0.1 m/s is 22 units = 0.099 m/s
        assert left == right == pytest.approx(0.099 * 2.0 / (KOALA.mm_per_pulse / 1000), abs=1)
        assert len(base.read_ir()) == 16
        assert base.status().ok
    assert sim.animats.wheels[0].tolist() == [0.0, 0.0]


def test_sim_deadman_runs_on_simulated_time():
    sim = Simulation("one-room")
    base = sim.base(deadman_s=0.5)
    base.connect()
    base.set_speed(0.2, 0.2)
    for _ in range(4):
        sim.step(0.1)
    assert sim.animats.wheels[0, 0] > 0
    for _ in range(3):
        sim.step(0.1)
    assert sim.animats.wheels[0].tolist() == [0.0, 0.0] and base.status().counters["deadman_stops"] == 1


def test_sim_compass_camera_and_landmarks():
    sim = Simulation("two-rooms", poses=np.array([[1.0, 1.0, np.pi / 2]]))
    assert sim.compass().latest().reading.heading_deg == pytest.approx(0.0)  # facing north
    frame = sim.camera().latest()
    assert frame.image.shape == (480, 640, 3) and sim.camera().status().ok
    ids, az = sim.landmarks()
    assert len(ids) == len(az) > 5 and ((az >= 0) & (az < 360)).all()
    assert set(ids) < set(sim.world.landmark_ids)  # the other room's landmarks are hidden


def test_sim_camera_frames_blur_while_the_base_turns():
    # with an exposure time the frame is taken as the robot moves: turning in place smears it along the
    # panorama, standing still (or driving straight) does not
    pose = np.array([[1.0, 1.0, 0.3]])
    sims = {e: Simulation("one-room", poses=pose.copy(), camera={"exposure_s": e, "noise_sd": 0}) for e in (0.0, 0.03)}
    still = {e: s.camera().latest().image.astype(float) for e, s in sims.items()}
    for s in sims.values():
        s.base(deadman_s=None).set_speed(-0.2, 0.2)  # in place, ~1.5 rad/s: ~11 panorama columns in 30 ms
        s.animats.t += 0.05  # a new instant, the same pose: a new frame
    turning = {e: s.camera().latest().image.astype(float) for e, s in sims.items()}
    assert np.array_equal(turning[0.0], still[0.0])  # no exposure time: as sharp as a still frame
    sharpness = {k: np.abs(np.diff(v[..., 0], axis=1)).mean() for k, v in (("still", still[0.03]),
                                                                       ("turning", turning[0.03]))}
    assert sharpness["turning"] < 0.9 * sharpness["still"]


def test_real_koala_driver_moves_the_simulated_robot_in_a_preset(tmp_path, clock):
    world = World.load("two-rooms")
    body = WorldBody.in_world(KOALA, world, pose=(3.0, 3.3, 0.0))  # facing the dividing wall
    front = KOALA.ir_angles_deg.index(5.0)
    with PtyFirmware(KTeamFirmware(KOALA, body, clock=clock), link_path=str(tmp_path / "ttyKoala")) as dev:
        with open_base("koala", dev.path, deadman_s=None) as base:
            readings = []
            base.set_speed(0.2, 0.2)
            for _ in range(6):
                readings.append(base.read_ir()[front])
                clock.advance(1.0)
            assert body.pose[0] == pytest.approx(4.0 - KOALA.body_radius_m, abs=0.01)  # stopped by the wall
            assert readings == sorted(readings) and readings[-1] > 800 > 50 > readings[0]
            left, _ = base.read_encoders()
            assert left == 44 * 600  # the wheels turned all along: 44 units x 100 steps/s x 6 s


def test_compass_pty_serves_the_simulated_heading(tmp_path):
    body = WorldBody.in_world(KOALA, World.load("one-room"), pose=(2.0, 2.0, 0.0))
    dev = PtyCompass("hmr3000", heading=body.compass_heading, rate_hz=20, link_path=str(tmp_path / "ttyCompass"))
    with dev, Compass(dev.path, "hmr3000") as compass:
        assert compass.read(timeout=2.0).reading.heading_deg == pytest.approx(90.0)  # east
        body.animats.pose[0, 2] = np.pi  # now west
        assert wait_until(lambda: compass.latest().reading.heading_deg == pytest.approx(270.0))


def test_render_command_writes_pngs(tmp_path):
    out, pano, traj = tmp_path / "w.png", tmp_path / "p.png", tmp_path / "t.csv"
    np.savetxt(traj, [[1.0, 1.0], [2.0, 2.0], [3.0, 1.5]], delimiter=",")
    r = subprocess.run([sys.executable, "-m", "sim_backend.render", "one-room", "--out", str(out),
                        "--trajectory", str(traj), "--panorama", str(pano)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    img = cv2.imread(str(out))
    assert img.shape == (440, 440, 3)
    lm = World.load("one-room").landmark_xy[0]
    u, v = int(20 + lm[0] * 100), int(440 - 20 - lm[1] * 100)
    assert tuple(img[v, u]) == (200, 40, 0)  # a blue cross on the landmark
    assert cv2.imread(str(pano)).shape == (480, 640, 3)
    bad = subprocess.run([sys.executable, "-m", "sim_backend.render", "nowhere", "--out", str(out)],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "nowhere" in bad.stderr


def test_emulator_command_serves_a_robot_on_a_pty(tmp_path):
    import os
    import signal

    link = tmp_path / "ttySim"
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    proc = subprocess.Popen([sys.executable, "-m", "sim_backend.firmware", "--world", "two-rooms",
                             "--link", str(link)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert "koala in two-rooms" in proc.stdout.readline()
        with open_base("koala", str(link), deadman_s=None) as base:
            assert base.status().firmware == "6.01/5.02" and len(base.read_ir()) == 16
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=5) == 0
