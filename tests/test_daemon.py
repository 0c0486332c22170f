"""The daemon: configuration, commands, systemd notify, the loop on the simulator and on a pty, zenoh."""

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import zenoh

from robotd import config as C
from robotd.backends import HardwareBackend, SimBackend
from robotd.bus import Bus, client_config
from robotd.commands import CommandError, parse
from robotd.loop import Daemon
from robotd.messages import Command
from robotd.systemd import Notifier
from sim_backend.firmware import PtyFirmware
from tests.conftest import wait_until


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# -- configuration ---------------------------------------------------------------------------------


def test_defaults_and_a_full_file(tmp_path):
    cfg = C.load(None)
    assert (cfg.robot.backend, cfg.robot.rate_hz, cfg.zenoh.listen) == ("sim", 20.0, ("tcp/127.0.0.1:7447",))
    p = tmp_path / "robotd.toml"
    p.write_text('[robot]\nname = "koala1"\nbackend = "koala"\nport = "/dev/ttyUSB0"\nrate_hz = 10\n'
                 '[compass]\nport = "/dev/ttyUSB1"\nformat = "tcm2"\n[zenoh]\nlisten = ["tcp/0.0.0.0:7447"]\n'
                 '[zenoh.extra]\n"transport/auth/usrpwd/user" = "robot"\n')
    cfg = C.load(p)
    assert cfg.robot.rate_hz == 10.0 and cfg.compass.format == "tcm2"
    assert cfg.zenoh.extra == {"transport/auth/usrpwd/user": "robot"}


@pytest.mark.parametrize(
    "text,match",
    [
        ("[robot]\nspeed = 3\n", r"\[robot\] unknown key\(s\) \['speed'\]"),
        ("[robots]\n", r"unknown table\(s\) \['robots'\]"),
        ("[robot]\nrate_hz = \"fast\"\n", r"\[robot\] rate_hz = 'fast': must be a number"),
        ("[robot]\nrate_hz = -5\n", r"\[robot\] rate_hz = -5.0: must be in \(0, 200\]"),
        ("[robot]\nseed = -1\n", r"\[robot\] seed = -1: must be >= 0"),  # (numpy's own error, in the run, before)
        ("[robot]\nbackend = \"roomba\"\n", r"\[robot\] backend = 'roomba'"),
        ("[robot]\nbackend = \"koala\"\n", r"\[robot\] port = '': must be set for a hardware backend"),
        ("[compass]\nformat = \"kvh\"\n", r"\[compass\] format = 'kvh'"),
        ("[compass]\ntolerance_deg = 60\n", r"\[compass\] tolerance_deg = 60.0: must be in \[0, 45\]"),
        ("[compass]\nsearch_deg = 120\n", r"\[compass\] search_deg = 120.0: must be in \[0, 90\]"),
        ("[camera]\nexposure_ms = -5\n", r"\[camera\] exposure_ms = -5.0: must be in \[0, 500\]"),
        ("[compass]\ncalibrate = 1\n", r"\[compass\] calibrate = 1: must be true or false"),
        ("[zenoh]\nlisten = \"tcp/x\"\n", r"\[zenoh\] listen = 'tcp/x': must be a list of strings"),
        ("[robot\n", "not valid TOML"),
        ("[model.plans]\nx = 1\n", r"\[model.plans\] x: no parameter section 'plans'"),
        ("[model.place]\nrtt = 0.9\n", r"\[model.place\] rtt: place has no 'rtt'"),
        ("[model.place]\nrt = \"high\"\n", r"\[model.place\] rt = 'high': must be a number"),
        ("[model.motivation]\nsource_cells = 1\n", r"\[model.motivation\] source_cells = 1: must be true or false"),
        ("[model.place]\ncompass_tolerance_deg = 5\n", r"compass_tolerance_deg: set by \[compass\] tolerance_deg"),
        ("[model.vision]\nexposure_ms = 5\n", r"exposure_ms: set by \[camera\] exposure_ms"),
        ("[model.place]\nrt = 1.5\n", r"\[model\] place.rt=1.5: .*must be in \(0, 1\]"),  # the stage's own check
        ("[model]\nplace = 3\n", r"\[model\] place = 3: must be a table"),
    ],
)
def test_bad_config_names_the_key(tmp_path, text, match):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(C.ConfigError, match=match):
        C.load(p)


def test_the_cameras_exposure_reaches_the_model_and_the_simulated_camera(tmp_path):
    from robotd.cli import make_backend

    p = tmp_path / "c.toml"
    p.write_text("[camera]\nexposure_ms = 20\n")
    cfg = C.load(p)
    mp = cfg.camera.model_params(cfg.compass.model_params())
    assert mp.vision.exposure_ms == 20.0 and mp.place.compass_tolerance_deg == cfg.compass.tolerance_deg
    backend = make_backend(cfg)
    assert backend.sim.camera_model().exposure_s == pytest.approx(0.02)
    assert C.Config().camera.model_params(C.Config().compass.model_params()).vision.exposure_ms == 0.0


def test_the_compass_search_reaches_the_place_cells_and_the_config_turns_it_off(tmp_path):
    assert C.Config().compass.model_params().place.compass_search_deg == 45.0
    p = tmp_path / "c.toml"
    p.write_text("[compass]\nsearch_deg = 0\n")
    cfg = C.load(p)
    assert cfg.camera.model_params(cfg.compass.model_params()).place.compass_search_deg == 0.0


def test_the_compass_calibration_is_on_by_default_and_the_config_turns_it_off(tmp_path):
    assert C.Config().compass.model_params().compass.calibrate
    p = tmp_path / "c.toml"
    p.write_text("[compass]\ncalibrate = false\n")
    cfg = C.load(p)
    assert not cfg.camera.model_params(cfg.compass.model_params()).compass.calibrate


def test_the_model_table_reaches_the_daemons_model(tmp_path):
    """[model.SECTION] sets the model's parameters the daemon runs, beside the tables that set some of them."""
    p = tmp_path / "c.toml"
    p.write_text("[compass]\ntolerance_deg = 4\n[model.motivation]\nsource_cells = false\n"
                 "[model.map]\nmax_jump_m = 1.5\n[model.place]\nrecruit_after = 3\n")
    cfg = C.load(p)
    assert cfg.model == {"map.max_jump_m": 1.5, "motivation.source_cells": False, "place.recruit_after": 3}
    mp = cfg.model_params()
    assert not mp.motivation.source_cells and mp.map.max_jump_m == 1.5 and mp.place.recruit_after == 3
    assert mp.place.compass_tolerance_deg == 4.0
    assert C.Config().model_params() == C.Config().camera.model_params(C.Config().compass.model_params())
    d = Daemon(SimBackend("one-room", seed=0), rate_hz=20, seed=0, params=mp)
    assert not d.agent.params.motivation.source_cells and d.agent.params.place.recruit_after == 3


def test_the_daemon_says_at_start_which_model_parameters_are_not_the_defaults(tmp_path):
    """A user who set a model option sees it in the start lines (from [model] or from [compass]), and a run with
    the defaults prints no such line."""
    p = tmp_path / "c.toml"
    p.write_text("[compass]\ntolerance_deg = 4\n[model.place]\nrecruit_after = 5\n")

    def run(*extra):
        return subprocess.run([sys.executable, "-m", "robotd", "run", "--duration", "0.5", "--no-status",
                               "--landmarks", "abstract", "--zenoh-listen", f"tcp/127.0.0.1:{free_port()}", *extra],
                              capture_output=True, text=True, timeout=60, check=True,
                              env=dict(os.environ, PYTHONPATH=os.getcwd())).stdout

    lines = [ln for ln in run("--config", str(p)).splitlines() if "other than the defaults" in ln]
    assert len(lines) == 1 and "place.compass_tolerance_deg = 4.0" in lines[0], lines
    assert "place.recruit_after = 5" in lines[0]
    assert "other than the defaults" not in run()


def test_the_command_loads_numpy_with_one_blas_thread():
    """OPENBLAS_NUM_THREADS=1 is set before numpy is first imported by the command (its BLAS reads it once, when
    it loads: set later, in main(), it was set for the workers only); a setting of the user's own wins."""
    probe = ("import os, sys\n"
             "seen = []\n"
             "class Probe:\n"
             "    def find_spec(self, name, path=None, target=None):\n"
             "        if name == 'numpy' and not seen:\n"
             "            seen.append(os.environ.get('OPENBLAS_NUM_THREADS'))\n"
             "        return None\n"
             "sys.meta_path.insert(0, Probe())\n"
             "import robotd.cli\n"
             "print(seen)\n")
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "['1']"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                         env=dict(env, OPENBLAS_NUM_THREADS="2"))
    assert out.stdout.strip() == "['2']"


def test_config_check_command(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[robot]\nname = \"r2\"\n")
    out = subprocess.run([sys.executable, "-m", "robotd", "config", "check", str(p)], capture_output=True, text=True)
    assert out.returncode == 0 and json.loads(out.stdout)["robot"]["name"] == "r2"
    p.write_text("[robot]\nname = \"a/b\"\n")
    out = subprocess.run([sys.executable, "-m", "robotd", "config", "check", str(p)], capture_output=True, text=True)
    assert out.returncode == 2 and "[robot] name" in out.stderr


# -- commands and sd_notify --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "payload,field",
    [(b"{not json", "payload"), (b"[1, 2]", "payload"), (b"{}", "payload"), (b'{"mode": "fly"}', "mode"),
     (b'{"mode": "joystick"}', "heading_deg"), (b'{"mode": "joystick", "heading_deg": "north"}', "heading_deg"),
     (b'{"mode": "goal", "goal": "sleep"}', "goal"), (b'{"goal": "eat"}', "goal"), (b'{"speed": 1}', "speed"),
     (b'{"save": "yes"}', "save"), (b'{"mode": "velocity"}', "linear_mps"),
     (b'{"linear_mps": 0.1}', "linear_mps"), (b'{"mode": "velocity", "angular_rps": 1e9}', "angular_rps"),
     (b'{"mode": "velocity", "linear_mps": true}', "linear_mps"),
     (b'{"mode": "velocity", "linear_mps": NaN}', "linear_mps")],
)
def test_malformed_commands_name_the_field(payload, field):
    with pytest.raises(CommandError) as e:
        parse(payload)
    assert e.value.field == field and e.value.as_reply()["field"] == field


def test_good_commands():
    assert parse(b'{"mode": "joystick", "heading_deg": 450}').heading_deg == 90.0
    assert parse('{"mode": "goal", "goal": "drink"}').goal == "drink"
    assert parse({"save": True}).save
    v = parse(b'{"mode": "velocity", "angular_rps": -0.5}')
    assert (v.mode, v.linear_mps, v.angular_rps) == ("velocity", 0.0, -0.5)


def test_sd_notify_over_a_datagram_socket(tmp_path):
    path = str(tmp_path / "notify")
    rx = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    rx.bind(path)
    rx.settimeout(1.0)
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "200000", "WATCHDOG_PID": str(os.getpid())})
    assert n.watchdog_interval == pytest.approx(0.1)
    n.ready("up")
    assert rx.recv(100) == b"READY=1\nSTATUS=up"
    assert n.watchdog(True, now=10.0) and rx.recv(100) == b"WATCHDOG=1"
    assert not n.watchdog(True, now=10.05)  # not due yet
    assert not n.watchdog(False, now=11.0)  # unhealthy: no ping, so systemd restarts us
    n.stopping()
    assert rx.recv(100) == b"STOPPING=1"
    assert not Notifier({}).ready()  # not under systemd: a no-op
    rx.close()


# -- the loop ------------------------------------------------------------------------------------------


class FakeTime:
    """The loop's clock and sleep: simulated time runs as fast as the machine allows."""

    def __init__(self) -> None:
        self.t = 0.0

    def clock(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


def test_loop_on_the_simulator_explores_and_reports(tmp_path):
    ft = FakeTime()
    d = Daemon(SimBackend("one-room", seed=2), rate_hz=20, state_dir=str(tmp_path), clock=ft.clock, sleep=ft.sleep)
    d.start()
    stats = d.run(max_cycles=400)
    st = d.last_state
    for key in ("cycle", "t", "mode", "pose", "wheels", "encoders", "ir", "heading_deg", "place", "place_cells",
                "transitions", "motivations", "base", "loop"):
        assert key in st
    assert stats.cycles == 400 and st["place_cells"] > 3 and st["base"]["ok"]
    assert {k: v["level"] for k, v in st["diagnostics"].items()} == dict.fromkeys(
        ("base", "compass", "camera", "loop", "recording", "storage"), "OK")
    assert (tmp_path / "model.npz").exists()  # saved at shutdown
    again = Daemon(SimBackend("one-room", seed=2), rate_hz=20, state_dir=str(tmp_path))
    again.start()
    assert again.agent.places.count[0] == d.agent.places.count[0]  # loaded at start
    again.run(max_cycles=1)


def test_the_state_says_when_the_camera_turns_views_back_from_a_compass_far_off(tmp_path):
    """A compass that starts reading 25 degrees off where the places were learned (steel nearby): the place
    cells find the views' rotation (PlaceParams.compass_search_deg) and the daemon's state says how many of the
    last 20 views they turned back and by how much, through the loop's own wiring (checked each cycle against
    the place cells' own ``last_rotation``); with the compass as it learned, a view is turned once in a while
    at most (a field's edge: the control)."""
    import re
    import statistics
    from dataclasses import replace

    ft = FakeTime()
    backend = SimBackend("one-room", seed=2, vision=True)
    d = Daemon(backend, rate_hz=20, state_dir=str(tmp_path), clock=ft.clock, sleep=ft.sleep)
    d.start()
    rotations: list[float] = []

    def turned(cycles: int) -> list[int]:
        """Views turned of the last 20, each cycle, as the state's compass diagnostic says."""
        out = []
        for _ in range(cycles):
            d.cycle()
            ft.t += d.period
            rotations.append(abs(math.degrees(float(d.agent.places.last_rotation[0]))))
            m = re.search(r"(\d+) of the last (\d+) views read ([\d.]+) deg off",
                          d.last_state["diagnostics"]["compass"]["message"])
            last = [r for r in rotations[-20:] if r]
            if m is None:
                assert not last
                out.append(0)
                continue
            assert (int(m.group(1)), int(m.group(2))) == (len(last), len(rotations[-20:]))
            assert float(m.group(3)) == pytest.approx(statistics.median(round(r, 1) for r in last), abs=0.051)
            out.append(int(m.group(1)))
        return out

    try:
        clean = turned(600)
        animats = backend.sim.animats
        animats.noise = replace(animats.noise, compass_offset_deg=25.0)
        steel = turned(30)
    finally:
        d.shutdown()
    assert max(steel) >= 10 > max(clean)
    # the view's rotation; each cell's own correction within the tolerance (8 degrees) takes out the rest
    assert 17.0 <= statistics.median(r for r in rotations[600:] if r) <= 33.0


def test_an_unreadable_map_is_kept_aside_and_the_robot_starts(tmp_path):
    (tmp_path / "model.npz").write_bytes(b"half a file")
    d = Daemon(SimBackend("one-room"), rate_hz=20, state_dir=str(tmp_path))
    d.start()
    assert any(e["event"] == "model_unreadable" for e in d.events)
    kept = [p for p in tmp_path.iterdir() if p.name.startswith("model.npz.unreadable-")]
    assert len(kept) == 1 and kept[0].read_bytes() == b"half a file"
    d.run(max_cycles=2)
    assert (tmp_path / "model.npz").exists()  # a fresh map, saved beside the kept one


def test_deadline_scheduling_does_not_drift_and_skips_after_an_overrun():
    ft = FakeTime()
    d = Daemon(SimBackend("one-room"), rate_hz=10, clock=ft.clock, sleep=ft.sleep)
    d.start()
    d.run(max_cycles=50)
    # 50 cycles at 10 Hz start at 0.0, 0.1, ... 4.9, whatever each cycle took
    assert ft.t == pytest.approx(4.9, abs=1e-9) and d.stats.overruns == 0
    slow = FakeTime()
    d2 = Daemon(SimBackend("one-room"), rate_hz=10, clock=slow.clock, sleep=slow.sleep)
    d2.start()
    real_cycle = d2.cycle

    def cycle(lateness=0.0):
        slow.t += 0.25 if d2.stats.cycles == 3 else 0.0  # one cycle takes 2.5 periods
        return real_cycle(lateness)

    d2.cycle = cycle
    d2.run(max_cycles=10)
    assert d2.stats.overruns == 1 and d2.stats.max_lateness_s < 0.1  # skipped ahead, no burst of late cycles


@pytest.fixture
def bus_daemon():
    port = free_port()
    zc = C.ZenohConfig(listen=(f"tcp/127.0.0.1:{port}",))
    d = Daemon(SimBackend("one-room"), name="t1", rate_hz=50, joystick_timeout_s=60.0)  # (watch reads it later)
    d.bus = Bus("t1", zc, map_provider=d.map_json)
    d.start()
    import threading

    th = threading.Thread(target=d.run, kwargs={"duration_s": 30}, daemon=True)
    th.start()
    session = zenoh.open(client_config([f"tcp/127.0.0.1:{port}"]))
    yield d, session, port
    session.close()
    d.request_stop()
    th.join(5)
    d.bus.close()


def ask(session, key, payload):
    replies = list(session.get(key, payload=payload, timeout=3.0))
    assert replies, f"no reply from {key}"
    r = replies[0]
    return (True, json.loads(r.ok.payload.to_string())) if r.ok is not None else (False, json.loads(
        r.err.payload.to_string()))


def test_zenoh_state_commands_map_and_liveliness(bus_daemon):
    d, session, _ = bus_daemon
    states = []
    session.declare_subscriber("robot/t1/state", lambda s: states.append(json.loads(s.payload.to_string())))
    assert wait_until(lambda: len(states) > 5)
    assert states[-1]["name"] == "t1" and states[-1]["mode"] == "explore"
    ok, reply = ask(session, "robot/t1/cmd", '{"mode": "nowhere"}')
    assert not ok and reply["field"] == "mode"
    seen = d.stats.cycles
    assert wait_until(lambda: d.stats.cycles >= seen + 3)  # cycles that would have applied it have run
    assert d.agent.mode == "explore"  # nothing malformed changed anything
    ok, reply = ask(session, "robot/t1/cmd", '{"mode": "stop"}')
    assert ok and reply["ok"]
    assert wait_until(lambda: states[-1]["mode"] == "stop" and states[-1]["wheels"] == [0.0, 0.0])
    ok, m = ask(session, "robot/t1/map", "")
    assert ok and m["place_cells"] >= 1 and "links" in m
    alive = [str(r.ok.key_expr) for r in session.liveliness().get("robot/**", timeout=2.0)]
    assert "robot/t1" in alive


def test_send_and_watch_commands(bus_daemon):
    _, _, port = bus_daemon
    ep = f"tcp/127.0.0.1:{port}"
    good = subprocess.run([sys.executable, "-m", "robotd", "send", "--name", "t1", "--connect", ep,
                           '{"mode": "joystick", "heading_deg": 90}'], capture_output=True, text=True, timeout=30)
    assert good.returncode == 0 and json.loads(good.stdout)["ok"]
    bad = subprocess.run([sys.executable, "-m", "robotd", "send", "--name", "t1", "--connect", ep, '{"mode": 3}'],
                         capture_output=True, text=True, timeout=30)
    assert bad.returncode == 1 and '"field": "mode"' in bad.stderr
    watch = subprocess.run([sys.executable, "-m", "robotd", "watch", "--name", "t1", "--connect", ep, "--once"],
                           capture_output=True, text=True, timeout=30)
    assert watch.returncode == 0 and "place cells" in watch.stdout and "mode joystick" in watch.stdout


def test_map_show_draws_a_live_robot(bus_daemon, tmp_path):
    _, session, port = bus_daemon
    # (a first place needs a few cycles: recruit_after)
    assert wait_until(lambda: ask(session, "robot/t1/map", "")[1].get("place_cells", 0) > 0)
    ok, m = ask(session, "robot/t1/map", "")
    assert ok and len(m["place_xy"]) == m["place_cells"] and len(m["place_true_xy"]) == m["place_cells"]
    out = tmp_path / "live.png"
    r = subprocess.run([sys.executable, "-m", "robotd", "map", "show", "--name", "t1", "--connect",
                        f"tcp/127.0.0.1:{port}", "--out", str(out)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert "places" in r.stdout and out.stat().st_size > 1000
    r = subprocess.run([sys.executable, "-m", "robotd", "map", "show", "--name", "nobody", "--connect",
                        f"tcp/127.0.0.1:{port}", "--timeout", "1", "--out", str(tmp_path / "x.png")],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "no answer from robot/nobody/map" in r.stderr


def test_hardware_backend_on_a_pty_stops_the_base_on_sigterm(tmp_path):
    port = free_port()
    with PtyFirmware(link_path=str(tmp_path / "ttyKoala")) as dev:
        env = dict(os.environ, PYTHONPATH=os.getcwd())
        proc = subprocess.Popen([sys.executable, "-m", "robotd", "run", "--backend", "koala", "--port", dev.path,
                                 "--rate", "20", "--zenoh-listen", f"tcp/127.0.0.1:{port}", "--no-status"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        try:
            assert "koala on" in proc.stdout.readline()
            assert wait_until(lambda: sum(1 for c in dev.received if c == b"H") >= 20, timeout=10)
            t0 = time.monotonic()
            n0 = sum(1 for c in dev.received if c == b"H")
            assert wait_until(lambda: sum(1 for c in dev.received if c == b"H") >= n0 + 20, timeout=10)
            rate = (sum(1 for c in dev.received if c == b"H") - n0) / (time.monotonic() - t0)
        finally:
            proc.send_signal(signal.SIGTERM)
            code = proc.wait(timeout=10)
        assert code == 0, proc.stderr.read()
        assert 5 < rate <= 21  # polls at the configured 20 Hz, never faster (the lower bound only catches a hang)
        assert dev.received[0] == b"B" and dev.received[-1] == b"D,0,0"


def test_a_robot_running_vision_without_a_camera_says_so(tmp_path):
    with PtyFirmware(link_path=str(tmp_path / "tty")) as dev:
        d = Daemon(HardwareBackend("koala", dev.path, deadman_s=0, vision=True), rate_hz=100)
        d.start()
        for _ in range(3):
            d.cycle()
        assert d.last_state["landmarks"] == "vision" and "camera" in d.last_state["faults"]
        assert any(e["event"] == "camera_lost" for e in d.events) and d.last_state["place_cells"] == 0
        d.shutdown()


def test_hardware_fault_is_an_event_and_the_loop_goes_on(tmp_path, clock):
    with PtyFirmware(link_path=str(tmp_path / "tty")) as dev:
        b = HardwareBackend("koala", dev.path, deadman_s=0)
        d = Daemon(b, rate_hz=100)
        d.start()
        for _ in range(5):
            d.cycle()
        dev.unplug()
        for _ in range(5):
            d.cycle()
        assert "base" in d.faults and any(e["event"] == "base_lost" for e in d.events)
        assert d.last_state["base"]["ok"] is False and d.last_state["wheels"] == [0.0, 0.0]
        health = d.last_state["diagnostics"]
        assert health["base"]["level"] == "ERROR" and health["base"]["message"].startswith("lost")
        assert health["compass"]["level"] == "ERROR" and "no compass configured" in health["compass"]["message"]
        dev.replug()
        assert wait_until(lambda: (d.cycle(), "base" not in d.faults)[1], timeout=5)
        assert any(e["event"] == "base_recovered" for e in d.events)
        assert d.last_state["diagnostics"]["base"]["level"] in ("OK", "WARN")  # back (its link errors may show)
        d.shutdown()
        assert dev.received[-1] == b"D,0,0"
    assert np.isfinite(d.stats.max_lateness_s)


def test_the_readmes_access_control_example_is_a_valid_config():
    import re
    import tomllib
    from pathlib import Path

    from robotd.bus import zenoh_config

    text = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    block = re.search(r"```toml\n(\[zenoh\].*?)```", text, re.S).group(1)
    cfg = C.from_dict(tomllib.loads(block), "README")
    zc = zenoh_config(cfg.zenoh)  # zenoh itself accepts every key
    assert json.loads(zc.get_json("access_control"))["rules"][0]["key_exprs"] == ["robot/*/state"]
    with pytest.raises(ValueError, match=r"\[zenoh.extra\] no/such/key"):
        zenoh_config(C.ZenohConfig(extra={"no/such/key": 1}))


def test_run_against_a_missing_port_fails_with_its_name(tmp_path):
    port = str(tmp_path / "ttyNONE")
    r = subprocess.run([sys.executable, "-m", "robotd", "run", "--backend", "koala", "--port", port, "--no-status",
                        "--zenoh-listen", f"tcp/127.0.0.1:{free_port()}"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "ttyNONE" in r.stderr and "Traceback" not in r.stderr


# -- hostile commands (issue 10.1): every payload an answer naming the field, none echoed in full ----------------

HOSTILE = [
    (b'{"mode": "joystick", "heading_deg": ' + b"9" * 400 + b"}", "heading_deg"),  # OverflowError in float()
    (b'{"mode": "joystick", "heading_deg": 1' + b"0" * 4095 + b"}", "payload"),  # over the size bound
    (b"[" * 2000 + b"]" * 2000, "payload"),  # RecursionError in json
    (b'{"mode": "' + b"x" * 3000 + b'"}', "mode"),
    (b'{"mode": ["explore"]}', "mode"), (b'{"goal": {"eat": 1}}', "goal"),
    (b"x" * 1_000_000, "payload"),
]


@pytest.mark.parametrize("payload,field", HOSTILE, ids=[f"{f}-{len(p)}" for p, f in HOSTILE])
def test_hostile_commands_are_errors_naming_the_field_and_never_echo_the_payload(payload, field):
    with pytest.raises(CommandError) as e:
        parse(payload)
    assert e.value.field == field
    assert len(json.dumps(e.value.as_reply())) < 300  # 1 MB in must not be 1 MB out


def test_a_flood_of_bad_commands_is_answered_and_logged_once_per_field(bus_daemon, caplog):
    d, session, _ = bus_daemon
    before = d.bus.rejected
    with caplog.at_level("WARNING", logger="robotd.bus"):
        for payload, field in HOSTILE * 3:
            ok, reply = ask(session, "robot/t1/cmd", payload)
            assert not ok and reply["field"] == field and len(reply["error"]) < 300
    assert d.bus.rejected - before == 3 * len(HOSTILE)
    lines = [r for r in caplog.records if r.name == "robotd.bus"]
    assert len(lines) == len({f for _, f in HOSTILE})  # one line per field, not 21
    ok, reply = ask(session, "robot/t1/cmd", '{"mode": "stop"}')  # and the port still works
    assert ok and reply["ok"]


def test_a_noisy_line_at_start_delays_the_start_and_tells_systemd_to_wait(tmp_path):
    """Issue 10.5 through the daemon: the handshake is retried, each retry extends systemd's start timeout."""
    from sim_backend.firmware import Faults

    path = str(tmp_path / "notify")
    rx = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    rx.bind(path)
    with rx, PtyFirmware(link_path=str(tmp_path / "tty"), faults=Faults(noise_probability=0.85, seed=5)) as dev:
        d = Daemon(HardwareBackend("koala", dev.path, deadman_s=0), rate_hz=100,
                   notifier=Notifier({"NOTIFY_SOCKET": path}))
        d.start()
        sent = d.notifier.sent
        extends = [m for m in sent if m.startswith("EXTEND_TIMEOUT_USEC=")]
        assert extends and all(int(m.split("=")[1]) > 5_000_000 for m in extends)
        assert sent[-1].startswith("READY=1")  # and then it started
        d.shutdown()


# -- the loop's rate (issue 10.6) ----------------------------------------------------------------------------------


def test_a_slow_line_is_named_at_start_and_the_lost_rate_is_in_the_state(tmp_path):
    """9,600 baud paced for real by the pty firmware: a cycle's requests need more than the 50 ms period."""
    import dataclasses

    from firmware_protocol.profiles import KOALA
    from sim_backend.firmware import Faults

    slow = dataclasses.replace(KOALA.serial, baudrate=9600)
    with PtyFirmware(link_path=str(tmp_path / "tty"), settings=slow, faults=Faults(throttle=True)) as dev:
        d = Daemon(HardwareBackend("koala", dev.path, deadman_s=0, baudrate=9600, timeout_s=0.5), rate_hz=20)
        d.start()
        first = [e for e in d.events if e["event"] == "rate_not_held"]
        assert first and "9600 baud" in first[0]["why"] and first[0]["rate_hz"] < 20
        th = __import__("threading").Thread(target=d.run, kwargs={"duration_s": 3.0})
        th.start()
        th.join(20)
        loop = d.last_state["loop"]
        assert loop["rate_held"] is False and 0 < loop["rate_hz"] < 15
        assert loop["stage_ms"]["sense"] > 50  # where the time goes: reading the sensors over the line


def test_a_base_at_another_baud_rate_is_named(tmp_path):
    from drivers import BaudMismatch
    from firmware_protocol.profiles import KOALA
    from sim_backend.firmware import Faults

    with PtyFirmware(link_path=str(tmp_path / "tty"), faults=Faults(baud_check=True)) as dev:
        b = HardwareBackend("koala", dev.path, deadman_s=0, baudrate=9600, start_timeout_s=1.0)
        with pytest.raises(BaudMismatch, match=rf"at 9600 baud.*another baud rate.*default is {KOALA.serial.baudrate}"):
            b.connect()
        b.close()
        ok = HardwareBackend("koala", dev.path, deadman_s=0, start_timeout_s=1.0)  # the profile's own rate
        assert "firmware" in ok.connect()
        ok.close()


def test_sustained_overruns_are_an_event_and_recovery_another(tmp_path):
    ft = FakeTime()
    slow = {"on": True}

    class SlowSensing(SimBackend):  # a backend whose sensors take 80 ms of (fake) time while slow is on
        def sense(self):
            if slow["on"]:
                ft.t += 0.08
            return super().sense()

    d = Daemon(SlowSensing("one-room", seed=1), rate_hz=20, clock=ft.clock, sleep=ft.sleep)
    d.start()
    d.run(max_cycles=60)
    ev = [e for e in d.events if e["event"] == "rate_not_held"]
    assert len(ev) == 1 and ev[0]["rate_hz"] < 13 and "sense" in ev[0]["why"]
    assert d.last_state["loop"]["rate_held"] is False
    slow["on"] = False
    d._stop.clear()
    d.run(max_cycles=120)
    assert any(e["event"] == "rate_held" for e in d.events) and d.last_state["loop"]["rate_held"] is True
    assert d.last_state["loop"]["rate_hz"] == pytest.approx(20, rel=0.05)


def test_a_power_cycled_base_keeps_the_pose_continuous_and_says_so(tmp_path):
    """Issue 10.7 through the daemon: counters back at 0 after a replug do not move the odometry."""
    with PtyFirmware(link_path=str(tmp_path / "tty")) as dev:
        d = Daemon(HardwareBackend("koala", dev.path, deadman_s=0), rate_hz=100)
        d.start()
        d.cycle()
        d.backend.base.set_speed(0.2, 0.2)  # (without a compass the model holds still: drive the base itself)
        time.sleep(0.5)
        d.backend.base.set_speed(0.0, 0.0)
        d.cycle()
        pose = (d.odometry.x, d.odometry.y)
        assert pose[0] > 0.05
        dev.unplug()
        for _ in range(3):
            d.cycle()
        dev.firmware.reboot()
        dev.replug()
        assert wait_until(lambda: (d.cycle(), "base" not in d.faults)[1], timeout=5)
        jump = np.hypot(d.odometry.x - pose[0], d.odometry.y - pose[1])
        assert jump < 0.02 and any(e["event"] == "base_counters_reset" for e in d.events)
        d.shutdown()


def test_a_joystick_heading_expires_and_the_robot_stops(tmp_path):
    """Issue 10.8: an operator's client that goes away must not leave the robot driving."""
    ft = FakeTime()
    d = Daemon(SimBackend("one-room", seed=1), rate_hz=20, clock=ft.clock, sleep=ft.sleep, joystick_timeout_s=0.5)
    d.start()
    d.submit(Command(mode="joystick", heading_deg=90.0))
    for _ in range(8):  # 0.4 s: still driving, and a repeated command keeps it so
        d.cycle()
    assert d.agent.mode == "joystick"
    d.submit(Command(mode="joystick", heading_deg=90.0))
    for _ in range(10):  # the cycle that applies it, and 9 more
        d.cycle()
    assert d.agent.mode == "joystick"
    d.cycle()  # 10 cycles (0.5 s) after the last command
    assert d.agent.mode == "stop" and d.last_state["wheels"] == [0.0, 0.0]
    ev = [e for e in d.events if e["event"] == "joystick_timeout"]
    assert len(ev) == 1 and ev[0]["after_cycles"] == 10
    off = Daemon(SimBackend("one-room", seed=1), rate_hz=20, clock=ft.clock, sleep=ft.sleep, joystick_timeout_s=0)
    off.start()
    off.submit(Command(mode="joystick", heading_deg=90.0))
    for _ in range(100):
        off.cycle()
    assert off.agent.mode == "joystick"  # 0: the old behaviour, on purpose


def test_a_late_monitor_gets_the_last_state_and_the_start_up_events(bus_daemon):
    """Issue 10.9: events published before anyone subscribed are latched in queryables."""
    d, session, _ = bus_daemon
    assert wait_until(lambda: d.stats.cycles > 3)
    ok, events = ask(session, "robot/t1/events", "")
    assert ok and events[0]["event"] == "started" and len(events) <= 50
    ok, state = ask(session, "robot/t1/state", "")
    assert ok and state["name"] == "t1" and state["cycle"] >= 3


def test_live_watch_marks_a_robot_that_went_silent_as_stale(bus_daemon):
    d, _, port = bus_daemon
    w = subprocess.Popen([sys.executable, "-m", "robotd", "watch", "--name", "t1", "--connect",
                          f"tcp/127.0.0.1:{port}", "--duration", "6"], stdout=subprocess.PIPE, text=True)
    for line in w.stdout:  # watch is up and showing live states (however slow it was to start)
        if "place cells" in line:
            break
    d.request_stop()  # the robot stops publishing; watch keeps its last state on screen
    out, _ = w.communicate(timeout=30)
    assert "STALE" in out


def test_watch_draws_the_live_neural_field(bus_daemon, tmp_path):
    _, _, port = bus_daemon
    out = tmp_path / "field.png"
    r = subprocess.run([sys.executable, "-m", "robotd", "watch", "--name", "t1", "--connect", f"tcp/127.0.0.1:{port}",
                        "--field-out", str(out), "--timeout", "10"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert "neural field" in r.stdout and out.stat().st_size > 1000
    r = subprocess.run([sys.executable, "-m", "robotd", "watch", "--name", "nobody", "--connect",
                        f"tcp/127.0.0.1:{port}", "--field-out", str(tmp_path / "x.png"), "--timeout", "1"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "no model view from robot/nobody/model" in r.stderr
