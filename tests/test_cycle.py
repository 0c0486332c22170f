"""One cycle implementation: the daemon, replay and the experiments run the same kernel; declared messages."""

import ast
import json
import pathlib

import pytest
from mcap.reader import make_reader

from robotd import messages as M
from robotd.backends import SimBackend
from robotd.config import Config
from robotd.cycle import Cycle, Readings
from robotd.experiments import ExplorationRun, SimRig, explore_world
from robotd.loop import Daemon
from robotd.messages import Command
from robotd.model.params import ModelParams
from robotd.recorder import Recorder
from tests.test_daemon import FakeTime

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_daemon_and_experiment_give_identical_decisions_for_a_seed():
    ft = FakeTime()
    # (no joystick timeout: the experiments have no operator to lose; the timeout has its own test)
    daemon = Daemon(SimBackend("one-room", seed=5), rate_hz=10, seed=5, clock=ft.clock, sleep=ft.sleep,
                    joystick_timeout_s=0)
    daemon.start()
    rig = SimRig("one-room", 1, seed=5)  # the experiments' rig: Table 1, goals, figures
    ours, theirs = [], []
    for k in range(600):
        if k == 300:  # a command through each path
            daemon.submit(Command(mode="joystick", heading_deg=30.0))
        daemon.cycle()
        ours.append((daemon.last_decision.wheels, daemon.last_decision.place))
        out = rig.step([Command(mode="joystick", heading_deg=30.0)] if k == 300 else ())[0]
        theirs.append((out.decision.wheels, out.decision.place))
    daemon.shutdown()
    assert ours == theirs
    assert len({p for _, p in ours}) > 5  # it explored: places were recruited and left


def test_table1_runs_the_kernel_of_each_animat():
    res = explore_world("one-room", 2, 300, ModelParams().place, seed=3, run=ExplorationRun(landmarks="abstract"))
    rig = SimRig("one-room", 2, seed=3)
    assert len(res["nbp"]) == 2 and all(n > 3 for n in res["nbp"])
    assert rig.kernels[0].agent is not rig.kernels[1].agent


def _calls(tree: ast.AST, name: str) -> int:
    return sum(isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr == name
               for n in ast.walk(tree))


def test_one_cycle_implementation():
    """Only the kernel steps an agent; the daemon, replay and the experiments call the kernel."""
    stepping = {}
    for path in sorted((ROOT / "robotd").glob("*.py")):
        tree = ast.parse(path.read_text())
        if any(isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr == "step"
               and isinstance(n.func.value, ast.Attribute) and n.func.value.attr == "agent" for n in ast.walk(tree)):
            stepping[path.name] = True
    assert set(stepping) == {"cycle.py"}
    for name in ("loop.py", "recorder.py", "experiments.py"):
        tree = ast.parse((ROOT / "robotd" / name).read_text())
        assert _calls(tree, "step") >= 1, name
    assert "kernel.step" in (ROOT / "robotd" / "loop.py").read_text()
    assert "kernel.step" in (ROOT / "robotd" / "recorder.py").read_text()


def test_vision_rule_in_one_place():
    import numpy as np

    from robotd.model.agent import BodyGeometry

    body = BodyGeometry(0.3, 0.05, (0.0,), 0.5)
    frame = np.zeros((480, 640), np.uint8)
    r = Readings((0, 0), [0], 10.0, frame=frame, landmark_ids=(np.array([1]), np.array([5.0])))
    seeing, blind = Cycle.create(body, seed=0, vision=True), Cycle.create(body, seed=0, vision=False)
    assert seeing.observation(0, r).frame is frame and seeing.observation(0, r).landmark_ids is None
    assert blind.observation(0, r).frame is None and blind.observation(0, r).landmark_ids is not None
    r.faults["camera"] = "unplugged"
    assert seeing.observation(0, r).frame is None and blind.observation(0, r).landmark_ids is None


def test_every_recorded_channel_declares_a_schema_with_properties(tmp_path):
    path = tmp_path / "run.mcap"
    ft = FakeTime()
    rec = Recorder(str(path), config=Config().as_dict(), seed=1)
    d = Daemon(SimBackend("one-room", seed=1), rate_hz=20, seed=1, clock=ft.clock, sleep=ft.sleep, recorder=rec)
    d.start()
    for _ in range(20):
        d.cycle()
    d.shutdown()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    robotd_channels = [c for c in summary.channels.values() if not c.topic.startswith("/serial/")]
    assert {c.topic for c in robotd_channels} >= {"/cycle", "/state", "/events", "/camera", "/camera/model"}
    for c in robotd_channels:
        schema = json.loads(summary.schemas[c.schema_id].data)
        assert schema["type"] == "object" and schema["properties"], c.topic


@pytest.mark.parametrize("name", sorted(M.MESSAGES))
def test_messages_validate_against_their_own_schema(name):
    jsonschema = pytest.importorskip("jsonschema")
    schema = M.json_schema(M.MESSAGES[name], name)
    jsonschema.Draft202012Validator.check_schema(schema)


def test_published_state_and_events_follow_the_schema():
    jsonschema = pytest.importorskip("jsonschema")
    ft = FakeTime()
    d = Daemon(SimBackend("one-room", seed=2), rate_hz=20, seed=2, clock=ft.clock, sleep=ft.sleep)
    d.start()
    d.submit(Command(mode="stop"))
    for _ in range(5):
        state = d.cycle()
    jsonschema.validate(state, M.json_schema(M.State))
    assert state["schema_version"] == M.SCHEMA_VERSION and state["landmarks"] == "abstract"
    for ev in d.events:
        jsonschema.validate(ev, M.json_schema(M.Event))
    jsonschema.validate(d.map_json(), M.json_schema(M.MapMessage))
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(dict(state, mode=3), M.json_schema(M.State))
    d.shutdown()


def test_readme_documents_the_messages_from_the_same_source():
    readme = (ROOT / "README.md").read_text()
    start, end = "<!-- messages: begin (robotd messages) -->", "<!-- messages: end -->"
    assert start in readme and end in readme
    section = readme.split(start)[1].split(end)[0].strip()
    assert section == M.markdown().strip()


def test_a_recording_of_robotd_0_1_still_replays():
    """tests/data/format1_sim.mcap was recorded by the code before the kernel (format 1: untyped JSON,
    commands applied by hand, no faults field): the kernel must give the same wheel commands."""
    from robotd.recorder import replay

    res = replay(str(ROOT / "tests" / "data" / "format1_sim.mcap"))
    assert res["format"] == 1 and res["cycles"] == 200 and res["summary"]["mode"] == "joystick"


def test_a_vision_run_replays_from_its_recorded_frames(tmp_path):
    from robotd.recorder import replay

    path = tmp_path / "vision.mcap"
    ft = FakeTime()
    rec = Recorder(str(path), config=Config().as_dict(), seed=4)
    d = Daemon(SimBackend("one-room", seed=4, vision=True), rate_hz=20, seed=4, clock=ft.clock, sleep=ft.sleep,
               recorder=rec)
    d.start()
    for _ in range(25):
        d.cycle()
    d.shutdown()
    assert d.last_state["landmarks"] == "vision" and d.agent.vision.n > 10
    res = replay(str(path))
    assert res["cycles"] == 25 and res["summary"]["place_cells"] == d.agent.summary()["place_cells"]


def test_a_run_that_knows_its_cameras_exposure_replays_with_it(tmp_path):
    # frames taken while turning fast teach nothing (VisionParams.max_blur_columns): the replay must know the
    # recorded exposure too, or it would learn from them and diverge
    from dataclasses import replace

    from robotd.recorder import replay

    cfg = Config()
    cfg = replace(cfg, camera=replace(cfg.camera, exposure_ms=30.0))
    path = tmp_path / "exposed.mcap"
    ft = FakeTime()
    rec = Recorder(str(path), config=cfg.as_dict(), seed=4)
    d = Daemon(SimBackend("one-room", seed=4, vision=True, camera={"exposure_s": 0.03}), rate_hz=20, seed=4,
               clock=ft.clock, sleep=ft.sleep, recorder=rec, params=cfg.camera.model_params(cfg.compass.model_params()))
    d.start()
    for _ in range(40):
        d.cycle()
    d.shutdown()
    assert d.agent.blurred_frames > 0
    res = replay(str(path))
    assert res["cycles"] == 40 and res["summary"]["place_cells"] == d.agent.summary()["place_cells"]


def test_a_recording_without_the_runs_metadata_still_names_its_mode():
    from robotd.recorder import recorded_vision

    cfg = Config().as_dict()
    assert recorded_vision({"config": cfg}) is True  # the default: vision on the simulator
    cfg["camera"]["landmarks"] = "abstract"
    assert recorded_vision({"config": cfg}) is False
    old = {"config": {"robot": {"backend": "sim"}, "camera": {"source": "", "vision": False}}}  # robotd 0.1
    assert recorded_vision(old) is False
