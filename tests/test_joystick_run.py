"""Section 8 / Fig. 8: with the joystick saying "go straight", the robot's turns are the obstacle reflex acting
on the neural field (measured by robotd.joystick_run), with the control of the reflex switched off."""

import dataclasses
import json

import cv2
import pytest

from robotd.cli import main
from robotd.joystick_run import joystick_run
from robotd.model.params import ModelParams


def test_the_field_follows_the_joystick_when_free_and_turns_at_the_obstacle(tmp_path, capsys):
    out = tmp_path / "fig8.png"
    assert main(["experiment", "joystick", "--json", "--out", str(out)]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["A"]["bubble"] and abs(r["A"]["peak_off_joystick_deg"]) <= 5.0
    assert abs(r["B"]["peak_off_joystick_deg"]) >= 30.0 and r["B"]["ir_max"] >= 100
    # free of obstacles the field's peak is the joystick's heading; the body follows, later while it turns back
    assert r["collisions"] == 0 and r["quiet_peak_within_10deg"] >= 0.9 and r["quiet_on_heading_within_10deg"] >= 0.5
    x_end, y_end = r["trajectory"][-1]
    assert x_end > 2.6 and abs(y_end - 1.25) > 0.3  # round the obstacle (x 2.6-3.1, y 1-1.5), then on east
    img = cv2.imread(str(out))
    assert img is not None and img.shape[1] > 1000


def test_without_the_obstacle_reflex_the_robot_stays_blocked():
    mp = ModelParams()
    mp = dataclasses.replace(mp, field_=dataclasses.replace(mp.field_, obstacle_gain=0.0))
    r = joystick_run(params=mp)
    assert r["trajectory"][-1][0] < 2.6  # never past the obstacle's face
    assert abs(r["B"]["peak_off_joystick_deg"]) <= 5.0  # the field never turned


def test_a_start_outside_the_free_space_is_refused(capsys):
    assert main(["experiment", "joystick", "--start", "2.8,1.2"]) == 2
    assert "not free space" in capsys.readouterr().err


def test_a_heading_that_is_no_number_is_refused(capsys):
    with pytest.raises(SystemExit):
        main(["experiment", "joystick", "--heading", "nan"])
    assert "not a finite number" in capsys.readouterr().err
