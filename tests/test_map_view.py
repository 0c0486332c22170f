"""Where the places are: poses kept at recruitment, saved with the model, drawn by ``robotd map show``."""

import copy
import json
import subprocess
import sys

import cv2
import jsonschema
import numpy as np
import pytest

from robotd import mapview
from robotd import messages as M
from robotd.experiments import SimRun
from robotd.model.persistence import ModelFileError
from tests.conftest import model_file_without


@pytest.fixture(scope="module")
def walked():
    """A robot that explored one room for 1,500 cycles; the true position of each place at its recruitment
    and where the robot started, recorded beside the agent by the test."""
    run = SimRun("one-room", seed=3)
    start = run.sim.animats.pose[0, :2].copy()
    truth = []
    for _ in range(1500):
        here = run.sim.animats.pose[0, :2].copy()  # what the cycle senses, before the simulator moves on
        _, d = run.step()
        if d.recruited:
            truth.append(here)
    return run, start, np.array(truth)


def test_each_new_place_keeps_the_true_position_and_the_dead_reckoning(walked):
    run, start, truth = walked
    poses = run.agent.poses
    n = int(run.agent.places.count[0])
    assert n >= 5 and len(poses) == n == len(truth)
    assert np.allclose(poses.truth, truth)  # kept apart, exactly as the simulator said
    # the dead reckoning starts at 0 where the robot started, and follows the true path (encoders + compass)
    drift = np.hypot(*(poses.odometry - (truth - start)).T)
    assert np.median(drift) < 0.05 and poses.odometry.std(axis=0).min() > 0.2  # it moved, and odometry says so


def test_the_map_message_carries_the_positions(walked, tmp_path):
    run, _, _ = walked
    m = M.to_json(mapview.map_message(run.agent, run.cycle))
    jsonschema.validate(m, M.json_schema(M.MapMessage))
    assert len(m["place_xy"]) == len(m["place_true_xy"]) == m["place_cells"]
    assert len(m["motor"]) == m["nodes"]
    # a transition's averaged movement points roughly from its source place to its target place (section 6)
    xy = np.array(m["place_xy"])
    ts = np.array(m["transitions"])
    mv = np.array(m["motor"])
    between = xy[ts[:, 1]] - xy[ts[:, 0]]
    cos = (mv * between).sum(1) / (np.linalg.norm(mv, axis=1) * np.linalg.norm(between, axis=1) + 1e-9)
    assert np.median(cos) > 0.5
    assert m["place"] == run.agent.place and len(m["robot_xy"]) == 2


def test_the_poses_are_saved_and_a_file_from_before_them_loads_as_unknown(walked, tmp_path):
    run, _, _ = walked
    path = tmp_path / "model.npz"
    run.agent.save(path)
    again = SimRun("one-room", seed=4).agent
    again.load(path)
    assert np.array_equal(again.poses.odometry, run.agent.poses.odometry)
    assert np.array_equal(again.poses.truth, run.agent.poses.truth)
    assert np.array_equal(again.poses.position, run.agent.poses.position)
    # a model written before places kept their poses: same file without the poses arrays
    old = tmp_path / "old.npz"
    header, arrays = model_file_without(path, "poses/", old)
    again.load(old)
    assert len(again.poses) == int(again.places.count[0]) and np.isnan(again.poses.odometry).all()
    # one pose too few for the place cells: refused, naming what is wrong, the agent left as it was
    arrays["poses/odometry"] = run.agent.poses.odometry[:-1]
    arrays["poses/truth"] = run.agent.poses.truth
    arrays["poses/position"] = run.agent.poses.position
    header["arrays"] += ["poses/odometry", "poses/truth", "poses/position"]
    bad = tmp_path / "bad.npz"
    np.savez(bad, header=np.frombuffer(json.dumps(header).encode(), np.uint8), **arrays)
    with pytest.raises(ModelFileError, match="place poses"):
        again.load(bad)
    assert np.isnan(again.poses.odometry).all()


def test_map_show_draws_a_saved_model(walked, tmp_path):
    run, _, _ = walked
    (tmp_path / "state").mkdir()
    run.agent.save(tmp_path / "state" / "model.npz")
    for extra, name in (([], "odo.png"), (["--truth"], "truth.png")):
        out = tmp_path / name
        r = subprocess.run([sys.executable, "-m", "robotd", "map", "show", "--state-dir", str(tmp_path / "state"),
                            "--out", str(out), *extra], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        img = cv2.imread(str(out))
        assert img is not None and img.shape[0] > 500
        # every place is a filled dot in the place colour (a few pixels each, exact at its centre)
        dots = np.all(img == np.array(mapview.PLACE, np.uint8), axis=2).sum()
        assert dots >= 5 * int(run.agent.places.count[0])
    # a model that has no true positions cannot be drawn at them: said, exit 1
    robot = copy.deepcopy(run.agent)
    robot.poses.truth[:] = np.nan
    robot.save(tmp_path / "robot.npz")
    r = subprocess.run([sys.executable, "-m", "robotd", "map", "show", "--model", str(tmp_path / "robot.npz"),
                        "--truth", "--out", str(tmp_path / "x.png")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "no true positions" in r.stderr and not (tmp_path / "x.png").exists()
    r = subprocess.run([sys.executable, "-m", "robotd", "map", "show", "--model", str(tmp_path / "none.npz")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "no such file" in r.stderr
    r = subprocess.run([sys.executable, "-m", "robotd", "map", "show", "--state-dir", str(tmp_path / "state"),
                        "--out", str(tmp_path / "nowhere" / "m.png")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "--out" in r.stderr and "Traceback" not in r.stderr


def test_cells_learned_without_a_pose_do_not_shift_the_others():
    """PlaceCells.learn_cell called directly (map editing) gives a cell no pose; the next recruited one still
    gets its own."""
    from robotd.model.place_poses import PlacePoses

    p = PlacePoses()
    p.move(1.0, 2.0)
    p.recruited(0, (5.0, 6.0))
    p.move(1.0, 0.0)
    p.recruited(3)  # cells 1 and 2 were learned by hand
    assert len(p) == 4 and np.allclose(p.odometry[[0, 3]], [[1.0, 2.0], [2.0, 2.0]])
    assert np.isnan(p.odometry[1:3]).all() and np.isnan(p.truth[3]).all() and np.allclose(p.truth[0], [5, 6])
    st = p.state(6)  # two more learned by hand since: saved as unknown
    assert st["odometry"].shape == (6, 2) and np.isnan(st["odometry"][4:]).all()
    q = PlacePoses()
    q.load_state(st, 6)
    assert np.array_equal(q.odometry, st["odometry"], equal_nan=True) and np.allclose(q.position, [2.0, 2.0])


def test_a_saved_map_is_read_with_the_link_decay_it_was_learned_with(tmp_path):
    from dataclasses import replace

    from robotd.model.params import MapParams, ModelParams

    run = SimRun("one-room", seed=5, params=ModelParams(map=replace(MapParams(), decay=1e-3)))
    run.run(1500)
    run.agent.save(tmp_path / "m.npz")
    live = np.array(M.to_json(mapview.map_message(run.agent, run.cycle))["links"])[:, 2]
    saved = np.array(mapview.from_model_file(tmp_path / "m.npz")["links"])[:, 2]
    assert np.allclose(saved, live, rtol=0.01)
    assert live.min() < 0.6  # fast decay: some links are near the floor (with the default decay none would be)


def test_a_live_map_is_checked_before_it_is_drawn(walked, tmp_path):
    """``map show --connect`` draws what a robot answers; an answer that is not a map robotd can draw (another
    program on the key, a broken robot) is one line naming what is wrong and exit 1, not a traceback."""
    import zenoh

    from robotd.bus import JSON
    from tests.test_daemon import free_port

    run, _, _ = walked
    good = json.dumps(M.to_json(mapview.map_message(run.agent, 1500)))
    assert mapview.parse_map(good)["place_cells"] == int(run.agent.places.count[0])  # ours reads back
    answers = {"good": good, "garbled": "{", "wrong": json.dumps({"nodes": 1}),
               "dangling": json.dumps(dict(json.loads(good), links=[[0, 10 ** 6, 0.9]]))}
    port = free_port()
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    with zenoh.open(cfg) as robot:
        qs = [robot.declare_queryable(f"robot/{name}/map",
                                      lambda q, text=text: q.reply(q.key_expr, text, encoding=JSON))
              for name, text in answers.items()]
        results = {}
        for name in answers:
            out = tmp_path / f"{name}.png"
            r = subprocess.run([sys.executable, "-m", "robotd", "map", "show", "--connect", f"tcp/127.0.0.1:{port}",
                                "--name", name, "--out", str(out)], capture_output=True, text=True, timeout=60)
            results[name] = (r.returncode, r.stderr, out.exists())
        del qs
    assert results["good"][0] == 0 and results["good"][2], results["good"][1]
    for name, why in (("garbled", "not JSON"), ("wrong", "'place_cells' is a required property"),
                      ("dangling", "links: a transition index outside")):
        rc, err, drawn = results[name]
        assert rc == 1 and why in err and f"robot/{name}/map" in err and "Traceback" not in err and not drawn, err
