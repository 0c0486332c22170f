"""The mirror's place in a camera's frames, measured (robotd/mirror_fit.py and `robotd calibrate-mirror`)."""

import math

import cv2
import numpy as np
import pytest

from robotd import cli
from robotd.mirror_fit import MirrorFitError, fit_mirror
from robotd.model.params import MirrorParams
from sim_backend.camera import PanoramicCamera
from sim_backend.world import World


@pytest.fixture(scope="module")
def walk():
    """20 frames of the simulator's camera along a turning walk (the robot moving, as calibration asks)."""
    world = World.load("two-rooms")
    cam = PanoramicCamera(world, seed=5)
    rng = np.random.default_rng(2)
    free = world.free_cells(0.25)
    x, y = free[rng.integers(len(free))]
    th, frames = 0.0, []
    for i in range(20):
        th += rng.uniform(-0.5, 0.5)
        nx, ny = x + 0.1 * math.cos(th), y + 0.1 * math.sin(th)
        if world.clearance(np.array([[nx, ny]]))[0] > 0.2:
            x, y = nx, ny
        else:
            th += 2.0
        frames.append(cam.render(x, y, th, frame=i))
    return frames


def test_the_simulated_mirror_is_found(walk):
    m, fit = MirrorParams(), fit_mirror(walk)
    p = fit.params
    assert (p.width, p.height) == (m.width, m.height)
    assert abs(p.cx - m.cx) < 0.5 and abs(p.cy - m.cy) < 0.5 and abs(p.r_outer - m.r_outer) < 1.5
    assert abs(p.r_inner - m.r_inner) < 4  # (the lens's blur widens the dark centre by a pixel or two)


def test_a_larger_frame_with_the_mirror_off_centre_and_cut_by_the_border(walk):
    # twice the resolution, cropped so that the mirror sits off-centre and its top is cut off
    frames = [cv2.resize(f, (1280, 960), interpolation=cv2.INTER_LINEAR)[50:770, 100:1060] for f in walk]
    m, p = MirrorParams(), fit_mirror(frames).params
    want = (2 * m.cx + 0.5 - 100, 2 * m.cy + 0.5 - 50, 2 * m.r_inner, 2 * m.r_outer)
    assert (p.width, p.height) == (960, 720)
    assert abs(p.cx - want[0]) < 1 and abs(p.cy - want[1]) < 1 and abs(p.r_outer - want[3]) < 2
    assert abs(p.r_inner - want[2]) < 6


def test_frames_without_a_mirror_are_refused():
    with pytest.raises(MirrorFitError, match="no bright region"):
        fit_mirror([np.zeros((48, 64), np.uint8)])
    with pytest.raises(MirrorFitError, match="several sizes"):
        fit_mirror([np.zeros((48, 64), np.uint8), np.zeros((40, 64), np.uint8)])
    with pytest.raises(MirrorFitError, match="border"):  # a bright frame, nothing round in it
        fit_mirror([np.full((48, 64), 200, np.uint8)])


def test_the_command_prints_the_config_keys(walk, tmp_path, capsys):
    for i, f in enumerate(walk):
        cv2.imwrite(str(tmp_path / f"f_{i:03d}.png"), f)
    assert cli.main(["calibrate-mirror", "--source", str(tmp_path / "f_%03d.png"), "--frames", "20",
                     "--every-s", "0"]) == 0
    out = capsys.readouterr().out
    assert "[camera]" in out and "mirror_width = 640" in out
    cx = float(next(line for line in out.splitlines() if line.startswith("mirror_cx")).split("=")[1])
    assert abs(cx - MirrorParams().cx) < 0.5
    assert cli.main(["calibrate-mirror", "--source", str(tmp_path / "none_%03d.png"), "--timeout", "2"]) == 2
    assert "no frame" in capsys.readouterr().err
    assert cli.main(["calibrate-mirror", "--source", "0", "--timeout", "-1"]) == 2
    assert "timeout > 0" in capsys.readouterr().err
