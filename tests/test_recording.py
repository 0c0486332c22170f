"""Recording the daemon to MCAP, replaying it through the model, and recovering a killed recording."""

import dataclasses
import os
import signal
import subprocess
import sys

import pytest
from mcap.reader import make_reader

from drivers.recording import read_messages
from robotd.backends import SimBackend
from robotd.errors import RecordingError
from robotd.loop import Daemon
from robotd.messages import Command, DecisionView
from robotd.recorder import Divergence, Recorder, recover, replay
from tests.conftest import wait_until
from tests.test_daemon import FakeTime, free_port


def record_sim(path, cycles=300, recorder_cls=Recorder, commands=()):
    ft = FakeTime()
    rec = recorder_cls(str(path), config=__import__("robotd.config", fromlist=["x"]).Config().as_dict(), seed=3)
    d = Daemon(SimBackend("one-room", seed=3), rate_hz=20, seed=3, clock=ft.clock, sleep=ft.sleep, recorder=rec)
    d.start()
    for k in range(cycles):
        for at, cmd in commands:
            if at == k:
                d.submit(Command(**cmd))
        d.cycle()
    d.shutdown()
    return d


def test_a_recording_replays_with_zero_divergence(tmp_path):
    path = tmp_path / "run.mcap"
    d = record_sim(path, 300, commands=[(120, {"mode": "joystick", "heading_deg": 45.0}), (200, {"mode": "explore"})])
    res = replay(str(path))
    assert res["cycles"] == 300 and res["summary"]["place_cells"] == d.agent.summary()["place_cells"]
    topics = {m.topic for m in read_messages(path)}
    assert {"/cycle", "/state", "/events"} <= topics
    with open(path, "rb") as f:  # a finished, indexed file with its metadata
        reader = make_reader(f)
        assert reader.get_summary().statistics.message_count > 300
        assert [m.name for m in reader.iter_metadata()] == ["robotd", "robotd.run"]


def test_a_different_decision_is_named_by_its_cycle(tmp_path):
    class Tampered(Recorder):
        def cycle(self, record):
            if record.cycle == 42:
                record = dataclasses.replace(record, decision=DecisionView([0.123, 0.456], record.decision.mode,
                                                                           record.decision.place))
            super().cycle(record)

    path = tmp_path / "bad.mcap"
    record_sim(path, 100, recorder_cls=Tampered)
    with pytest.raises(Divergence) as e:
        replay(str(path))
    assert e.value.cycle == 42 and e.value.expected == [0.123, 0.456]
    r = subprocess.run([sys.executable, "-m", "robotd", "replay", str(path)], capture_output=True, text=True)
    assert r.returncode == 1 and "cycle 42" in r.stderr


@pytest.mark.parametrize("off, diverges", [(1e-12, False), (1e-6, True)])
def test_a_replay_allows_the_last_bits_another_library_rounds_and_nothing_more(tmp_path, off, diverges):
    """Another numpy or CPU rounds a last bit otherwise (recorder.WHEEL_TOLERANCE_MPS): a wheel command 1e-12 m/s
    off replays, and says by how much; 1e-6 m/s off (a thousandth of the base's speed unit) is a divergence."""
    class Nudged(Recorder):
        def cycle(self, record):
            if record.cycle == 42:
                wheels = [w + off for w in record.decision.wheels]
                record = dataclasses.replace(record, decision=DecisionView(wheels, record.decision.mode,
                                                                           record.decision.place))
            super().cycle(record)

    path = tmp_path / "nudged.mcap"
    record_sim(path, 60, recorder_cls=Nudged)
    if diverges:
        with pytest.raises(Divergence) as e:
            replay(str(path))
        assert e.value.cycle == 42
    else:
        res = replay(str(path))
        assert res["cycles"] == 60 and 0.5 * off <= res["max_wheel_difference"] <= 2 * off


def test_a_killed_recording_is_recovered(tmp_path):
    path, fixed = tmp_path / "cut.mcap", tmp_path / "fixed.mcap"
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    proc = subprocess.Popen([sys.executable, "-m", "robotd", "run", "--rate", "50", "--record", str(path),
                             "--landmarks", "abstract",
                             "--zenoh-listen", f"tcp/127.0.0.1:{free_port()}", "--no-status"],
                            stdout=subprocess.PIPE, text=True, env=env)
    assert "simulated" in proc.stdout.readline()
    # a few flushes' worth: the recorder flushes every second, so the file grows in steps
    assert wait_until(lambda: path.exists() and path.stat().st_size > 30_000, timeout=30)
    proc.send_signal(signal.SIGKILL)
    proc.wait(5)
    with open(path, "rb") as f, pytest.raises(Exception):  # noqa: B017 - no footer: the indexed reader fails
        make_reader(f).get_summary().statistics.message_count  # noqa: B018
    counts = recover(str(path), str(fixed))
    assert counts["messages"] > 50 and counts["metadata"] == 2
    with open(fixed, "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == counts["messages"]
    assert replay(str(fixed))["cycles"] > 20  # and what was saved still replays exactly
    r = subprocess.run([sys.executable, "-m", "robotd", "log", "recover", str(path), str(tmp_path / "f2.mcap")],
                       capture_output=True, text=True)
    assert r.returncode == 0 and "messages" in r.stdout


def test_a_hardware_run_records_serial_traffic_and_replays(tmp_path):
    from sim_backend.firmware import PtyCompass, PtyFirmware

    path = tmp_path / "hw.mcap"
    with PtyFirmware(link_path=str(tmp_path / "tty")) as dev:
        body = dev.firmware.body
        compass = PtyCompass("hmr3000", heading=body.compass_heading, rate_hz=20, link_path=str(tmp_path / "cmp"))
        conf = tmp_path / "robotd.toml"
        conf.write_text(f'[compass]\nport = "{compass.path}"\nformat = "hmr3000"\n')
        env = dict(os.environ, PYTHONPATH=os.getcwd())
        with compass:
            proc = subprocess.Popen([sys.executable, "-m", "robotd", "run", "--config", str(conf), "--backend",
                                     "koala", "--port", dev.path, "--duration", "3", "--record", str(path),
                                     "--zenoh-listen", f"tcp/127.0.0.1:{free_port()}", "--no-status"],
                                    stdout=subprocess.PIPE, text=True, env=env)
            assert proc.wait(30) == 0
        moves = {c for c in dev.received if c.startswith(b"D,") and c != b"D,0,0"}
        assert moves  # with a compass the model drives the robot
    serial = [m for m in read_messages(path) if m.topic.startswith("/serial/")]
    assert serial and serial[0].data["direction"] == "tx"
    res = replay(str(path))
    assert res["cycles"] >= 30 and res["driver"]  # the real driver ran against the recorded bytes


def test_bad_files_are_refused_by_name(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a recording at all")
    with pytest.raises(ValueError, match="junk.mcap: not an MCAP file"):
        recover(str(junk), str(tmp_path / "out.mcap"))
    assert not (tmp_path / "out.mcap").exists()
    with pytest.raises(ValueError, match="no such recording"):
        replay(str(tmp_path / "missing.mcap"))
    r = subprocess.run([sys.executable, "-m", "robotd", "log", "recover", str(tmp_path / "missing.mcap"),
                        str(tmp_path / "o.mcap")], capture_output=True, text=True)
    assert r.returncode == 2 and "missing.mcap" in r.stderr and "Traceback" not in r.stderr


# -- any prefix of a recording recovers (issue 10.4) ---------------------------------------------------------------

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@pytest.fixture(scope="module")
def finished_recording(tmp_path_factory):
    """A finished recording, and where each of its chunks ends with how many messages it holds (read with
    mcap's own chunk decoder: independent of ``recover``)."""
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    path = tmp_path_factory.mktemp("rec") / "full.mcap"
    record_sim(path, 120)
    with open(path, "rb") as f:
        ends = sorted(ci.chunk_start_offset + ci.chunk_length for ci in make_reader(f).get_summary().chunk_indexes)
    with open(path, "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    counts = [sum(isinstance(x, Message) for x in breakup_chunk(c)) for c in chunks]
    assert len(ends) == len(counts) >= 4
    return path, list(zip(ends, counts, strict=True))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_any_prefix_of_a_recording_recovers_every_complete_chunk(finished_recording, tmp_path, data):
    path, chunks = finished_recording
    raw = path.read_bytes()
    cut = data.draw(st.integers(8, len(raw)), label="cut")  # from the magic on (shorter is "not an MCAP file")
    src, dst = tmp_path / f"cut{cut}.mcap", tmp_path / f"out{cut}.mcap"
    src.write_bytes(raw[:cut])
    counts = recover(str(src), str(dst))
    assert counts["messages"] == sum(n for end, n in chunks if end <= cut)
    assert not os.path.exists(str(dst) + ".tmp")
    with open(dst, "rb") as f:  # a finished, indexed file
        assert make_reader(f).get_summary().statistics.message_count == counts["messages"]


# -- the disk fails under the daemon (issue 10.3) ----------------------------------------------------------------


def test_a_full_disk_stops_the_recording_not_the_robot(tmp_path):
    """/dev/full: every write fails with ENOSPC. The recording stops with an event naming why; the loop goes on
    and the map is saved."""
    ft = FakeTime()
    rec = Recorder("/dev/full", config={}, seed=0)
    d = Daemon(SimBackend("one-room", seed=3, vision=False), rate_hz=20, clock=ft.clock, sleep=ft.sleep,
               recorder=rec, state_dir=str(tmp_path))
    d.start()
    stats = d.run(max_cycles=200)  # 10 s of simulated time: the recorder flushes every (real) second
    assert stats.cycles == 200
    stopped = [e for e in d.events if e["event"] == "recording_stopped"]
    assert len(stopped) == 1 and "No space left" in stopped[0]["reason"]
    assert d.recorder is None and (tmp_path / "model.npz").exists()
    health = d.last_state["diagnostics"]
    assert health["recording"]["level"] == "ERROR" and "No space left" in health["recording"]["message"]
    assert health["storage"]["level"] == "OK" and health["base"]["level"] == "OK"


def test_a_file_size_limit_stops_the_recording_and_what_was_written_recovers(tmp_path):
    """ulimit -f: writes past the limit fail (EFBIG; Python ignores SIGXFSZ). The daemon runs to the end, exits 0,
    says why the recording stopped, saves its map; the recording cut at the limit recovers."""
    import resource

    path, limit = tmp_path / "run.mcap", 120_000

    def limit_fsize():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    r = subprocess.run([sys.executable, "-m", "robotd", "run", "--duration", "12", "--rate", "50", "--landmarks",
                        "abstract", "--record", str(path), "--state-dir", str(tmp_path / "state"), "--no-status",
                        "--zenoh-listen", f"tcp/127.0.0.1:{free_port()}"], capture_output=True, text=True,
                       timeout=120, preexec_fn=limit_fsize, env=dict(os.environ, PYTHONPATH=os.getcwd()))
    assert r.returncode == 0, r.stderr
    assert "recording_stopped" in r.stderr and "File too large" in r.stderr and "Traceback" not in r.stderr
    assert path.stat().st_size <= limit and (tmp_path / "state" / "model.npz").exists()
    counts = recover(str(path), str(tmp_path / "fixed.mcap"))
    assert counts["messages"] > 100


def test_a_failed_map_save_keeps_the_last_map_is_reported_and_retried(tmp_path):
    """A real file-system condition (a directory where the map file goes: os.replace fails, as root too); once
    it is gone the retry saves."""
    ft = FakeTime()
    d = Daemon(SimBackend("one-room", seed=3, vision=False), rate_hz=20, clock=ft.clock, sleep=ft.sleep,
               state_dir=str(tmp_path), save_every_s=2.0)
    d.start()
    blocker = tmp_path / "model.npz"
    blocker.mkdir()
    (blocker / "x").write_text("in the way")

    health = []

    def clear(state):
        health.append(state["diagnostics"]["storage"])
        if state["cycle"] == 150 and blocker.is_dir():
            (blocker / "x").unlink()
            blocker.rmdir()

    d.on_cycle = clear
    d.run(max_cycles=200)
    kinds = [e["event"] for e in d.events]
    failed = [e for e in d.events if e["event"] == "model_save_failed"]
    assert len(failed) >= 3 and failed[0]["retry_in_s"] == 2.0 and failed[-1]["attempt"] >= 3
    assert "model_saved" in kinds[kinds.index("model_save_failed"):]  # retried and saved once the way was clear
    assert blocker.is_file() and d.save_failures == 0
    # the state said so while it lasted, and no longer once the map was saved
    assert any(h["level"] == "ERROR" and "could not be saved" in h["message"] for h in health[:150])
    assert health[-1]["level"] == "OK"
    assert not list(tmp_path.glob(".model-*.tmp"))  # no temporary files left by the failed saves


def test_the_periodic_save_is_written_while_the_loop_waits_and_holds_the_model_of_its_cycle(tmp_path, monkeypatch):
    """The file is written by a thread while the loop sleeps to its next deadline: the write below cannot finish
    until the loop sleeps (it waits for that); the next cycle starts only once it is written, and the file holds
    the model as it was after the cycle it was taken at."""
    import threading

    from robotd.model import persistence

    ft, waiting, overlapped, taken, written = FakeTime(), threading.Event(), [], [], []
    real_write, real_snapshot = persistence.write, persistence.snapshot

    def write(path, header, arrays):
        if threading.current_thread() is not threading.main_thread():  # (the save at shutdown is the loop's own)
            overlapped.append(waiting.wait(timeout=5.0))  # False: the loop did not sleep while this was written
            waiting.clear()
        real_write(path, header, arrays)
        written.append(persistence.read(path)[1]["places/shape"][0])

    def snapshot(agent, extra=None):
        taken.append(int(agent.places.count[0]))
        waiting.clear()  # (the write below must see a wait that comes after this)
        return real_snapshot(agent, extra)

    def sleep(dt):
        waiting.set()
        ft.sleep(dt)

    monkeypatch.setattr(persistence, "write", write)
    monkeypatch.setattr(persistence, "snapshot", snapshot)
    d = Daemon(SimBackend("one-room", seed=3, vision=False), rate_hz=20, clock=ft.clock, sleep=sleep,
               state_dir=str(tmp_path), save_every_s=1.0)
    d.start()
    counts = []
    d.on_cycle = lambda state: counts.append((state["cycle"], d._writing is not None))
    d.run(max_cycles=95)
    # 95 cycles at 20 Hz: periodic saves after 1, 2, 3 and 4 s, each written during a wait, then the shutdown's
    assert len(overlapped) == 4 and all(overlapped)
    assert not any(busy for _, busy in counts)  # no cycle ran with a save being written
    saved = [e for e in d.events if e["event"] == "model_saved"]
    assert len(saved) == 5 and [e["cycle"] for e in saved] == sorted(e["cycle"] for e in saved)
    header, _ = persistence.read(tmp_path / "model.npz")
    assert header["summary"]["place_cells"] == int(d.agent.places.count[0]) == taken[-1]  # the last, at shutdown
    assert written == taken and len(set(taken)) > 1  # each file: the cells of the cycle it was taken after
    assert not list(tmp_path.glob(".model-*.tmp"))


@pytest.mark.parametrize("option", ["--state-dir", "--record"])
def test_an_unwritable_path_is_refused_at_start_in_one_line(tmp_path, option):
    target = "/proc/robotd-nope" if option == "--state-dir" else "/proc/robotd-nope/run.mcap"
    r = subprocess.run([sys.executable, "-m", "robotd", "run", "--duration", "1", option, target, "--no-status",
                        "--zenoh-listen", f"tcp/127.0.0.1:{free_port()}"], capture_output=True, text=True, timeout=60,
                       env=dict(os.environ, PYTHONPATH=os.getcwd()))
    assert r.returncode == 2 and option in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def _recorded_and_replayed(tmp_path, cfg, cycles: int = 200):
    """A vision daemon run as ``cfg`` configures its model (Config.model_params: the daemon's own), recorded,
    and its replay's result."""
    path = tmp_path / "run.mcap"
    ft = FakeTime()
    rec = Recorder(str(path), config=cfg.as_dict(), seed=3)
    d = Daemon(SimBackend("one-room", seed=3, vision=True), rate_hz=20, seed=3, clock=ft.clock, sleep=ft.sleep,
               recorder=rec, params=cfg.model_params())
    assert d.agent.vision is not None
    d.start()
    for _ in range(cycles):
        d.cycle()
    d.shutdown()
    return d, replay(str(path))


def test_a_replay_runs_the_recorded_compass_tolerance(tmp_path):
    """[compass] tolerance_deg reaches the place cells, and a replay runs the one the recording was made with
    (with another, the recorded decisions would not come out: checked by replaying with the default)."""
    from robotd.config import CompassConfig, Config

    d, res = _recorded_and_replayed(tmp_path, dataclasses.replace(Config(), compass=CompassConfig(tolerance_deg=0.0)))
    assert d.agent.places.p.compass_tolerance_deg == 0.0
    assert res["cycles"] == 200 and res["summary"]["place_cells"] == d.agent.summary()["place_cells"]


def test_a_replay_runs_the_recorded_model_table(tmp_path):
    """[model] parameters reach the daemon's model and its replay runs them from the recording's config
    (place.recruit_after = 1 recruits more cells than the default 3: a replay without it counted 4 against 7)."""
    from robotd.config import Config

    d, res = _recorded_and_replayed(tmp_path, Config(model={"place.recruit_after": 1, "motivation.source_cells": True}))
    assert d.agent.params.place.recruit_after == 1 and d.agent.params.motivation.source_cells
    assert res["cycles"] == 200 and res["summary"]["place_cells"] == d.agent.summary()["place_cells"]
    assert res["max_wheel_difference"] == 0.0


def test_a_recording_whose_model_names_a_parameter_this_robotd_lacks_is_refused_by_name(tmp_path):
    """A recording of another robotd version whose [model] holds a parameter this one does not have: a
    RecordingError naming it (not a traceback from deep in the parameters' dataclasses)."""
    from robotd.config import Config

    class KeepingTheTableOnly(Recorder):  # (as robotd wrote recordings before they kept every parameter)
        def run_started(self, landmarks, link_probe_cycles=0, model_params=None):
            super().run_started(landmarks, link_probe_cycles)

    cfg = Config().as_dict()
    cfg["model"] = {"place.rt_of_tomorrow": 0.9}
    path = tmp_path / "other.mcap"
    ft = FakeTime()
    rec = KeepingTheTableOnly(str(path), config=cfg, seed=3)
    d = Daemon(SimBackend("one-room", seed=3), rate_hz=20, seed=3, clock=ft.clock, sleep=ft.sleep, recorder=rec)
    d.start()
    for _ in range(3):
        d.cycle()
    d.shutdown()
    with pytest.raises(RecordingError, match=r"recorded \[model\] place.rt_of_tomorrow: place has no 'rt_of_tomorrow'"):
        replay(str(path))


def test_a_recording_keeps_every_model_parameter_and_one_made_before_runs_the_defaults_of_its_time(tmp_path):
    """The daemon's recording keeps its whole model (a replay runs it after a default changes); a recording that
    keeps only its [model] table (made before 2026-12-25) is replayed with the defaults it ran with then
    (sweep.FORMER_DEFAULTS), under what its table set; a damaged parameter list is refused by name."""
    from robotd.config import Config
    from robotd.model.params import ModelParams
    from robotd.recorder import _metadata_and_attachment, _recorded_model
    from robotd.sweep import FORMER_DEFAULTS, all_params, with_params

    path = tmp_path / "run.mcap"
    d = record_sim(path, 20)
    meta, _ = _metadata_and_attachment(str(path))
    assert __import__("json").loads(meta["model_params"]) == all_params(d.agent.params)
    assert _recorded_model(str(path), meta["config"], meta) == d.agent.params
    assert replay(str(path))["cycles"] == 20
    cfg = Config().as_dict()
    before = _recorded_model("old.mcap", cfg, {})  # (the options on today were off then)
    assert before == with_params(FORMER_DEFAULTS) and before != ModelParams()
    assert not before.motivation.source_cells and before.map.max_jump_m == 0.0
    cfg["model"] = {"motivation.source_cells": True}
    assert _recorded_model("old.mcap", cfg, {}).motivation.source_cells
    with pytest.raises(RecordingError, match=r"old.mcap: the recorded model parameters are not JSON"):
        _recorded_model("old.mcap", cfg, {"model_params": "{cut"})
    with pytest.raises(RecordingError, match=r"the recorded model parameters place.nope: place has no 'nope'"):
        _recorded_model("old.mcap", cfg, {"model_params": '{"place.nope": 1}'})
