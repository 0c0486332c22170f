"""Section 8 / Fig. 7: the neural field merges close inputs, bifurcates for distant ones, and holds the
attractor it is on (hysteresis); measured by robotd.field_sweep, with a control."""

import dataclasses
import json

import cv2
import pytest

from robotd.cli import main
from robotd.field_sweep import Sweep, field_sweep
from robotd.model.params import FieldParams


@pytest.fixture(scope="module")
def sweep():
    return field_sweep(sweep=Sweep(step_deg=10.0))


def test_close_inputs_merge_at_their_weighted_mean(sweep):
    w = sweep["params"]["weaker"]
    for s, r in zip(sweep["separations_deg"], sweep["up"], strict=True):
        if s <= 40:
            assert r["attractors"] == 1 and abs(r["peak_deg"] - s * w / (1 + w)) <= 3.0


def test_distant_inputs_give_two_attractors_and_the_occupied_one_holds(sweep):
    assert 40 < sweep["bifurcation_up_deg"] <= 100
    for s, up, down in zip(sweep["separations_deg"], sweep["up"], sweep["down"], strict=True):
        if s >= 100:
            assert abs(up["peak_deg"]) <= 3.0  # grown apart from the mean: on A, the stronger
            assert abs(down["peak_deg"] - s) <= 3.0  # started on B: stays on B, though B is weaker
    lo, hi = sweep["hysteresis_deg"]
    assert lo <= 70 and hi == sweep["separations_deg"][-1]


def test_without_lateral_excitation_there_is_no_hysteresis():
    # the control: the kernel's local excitation is what holds an attractor once occupied
    r = field_sweep(dataclasses.replace(FieldParams(), exc_amp=0.0), Sweep(step_deg=10.0))
    assert r["hysteresis_deg"] is None
    assert all(abs(d["peak_deg"]) <= 3.0 for s, d in zip(r["separations_deg"], r["down"], strict=True) if s >= 80)


def test_the_command_prints_json_and_draws_the_figure(tmp_path, capsys):
    out = tmp_path / "fig7.png"
    assert main(["experiment", "field", "--step", "20", "--json", "--out", str(out)]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["separations_deg"] == [0.0, 20.0, 40.0, 60.0, 80.0, 100.0, 120.0]
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] > 300 and (img < 128).any()


def test_a_figure_that_could_not_be_written_is_refused_before_the_run(tmp_path, capsys):
    assert main(["experiment", "field", "--out", str(tmp_path / "fig7.jpgg")]) == 2
    assert "ending in .png" in capsys.readouterr().err
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    assert main(["experiment", "field", "--out", str(blocked / "fig7.png")]) == 2
    assert "not a writable directory" in capsys.readouterr().err
