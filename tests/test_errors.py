"""The error family: known errors are one line and an exit code; anything else is a bug with its traceback."""

import sys

import pytest

from robotd import cli
from robotd.config import ConfigError
from robotd.errors import RecordingError, RobotdError, UsageError
from robotd.model.persistence import ModelFileError


def test_the_family_tree():
    assert issubclass(ConfigError, UsageError) and issubclass(UsageError, RobotdError)
    assert issubclass(RecordingError, RobotdError) and issubclass(ModelFileError, RobotdError)
    assert UsageError.exit_code == 2 and RecordingError.exit_code == 2 and ModelFileError.exit_code == 1


def test_a_bad_config_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nrate_hz = -1\n")
    assert cli.main(["config", "check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "rate_hz" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_a_bug_is_not_reported_as_a_bad_option(monkeypatch, tmp_path):
    def broken(args):
        raise ValueError("a numpy-style bug deep in a run")

    monkeypatch.setattr(cli, "cmd_config_check", broken)
    with pytest.raises(ValueError, match="numpy-style bug"):
        cli.main(["config", "check", str(tmp_path / "x.toml")])


def test_a_broken_pipe_of_our_own_keeps_its_traceback(monkeypatch):
    """Only a reader of our output going away is quiet (below): a pipe of our own that breaks while stdout,
    a real pipe here, is still read is an error, not exit 141."""
    import os

    def broken(args):
        raise BrokenPipeError("a worker's pipe")

    r, w = os.pipe()
    with os.fdopen(w, "w") as out:
        monkeypatch.setattr(sys, "stdout", out)
        monkeypatch.setattr(cli, "cmd_messages", broken)
        with pytest.raises(BrokenPipeError, match="worker's pipe"):
            cli.main(["messages"])
    os.close(r)


def test_an_unknown_message_schema_is_a_usage_error(capsys):
    assert cli.main(["messages", "--schema", "robotd.Nope"]) == 2
    assert cli.main(["messages", "--schema", "robotd.State"]) == 0


def test_landmark_mode_config_and_the_old_vision_key():
    from robotd.config import from_dict

    assert from_dict({}).camera.landmarks == "vision"  # the paper's system is the default
    assert from_dict({"camera": {"vision": False}}).camera.landmarks == "abstract"  # robotd 0.1's key still read
    with pytest.raises(ConfigError, match=r"\[camera\] landmarks"):
        from_dict({"robot": {"backend": "koala", "port": "/dev/ttyUSB0"}, "camera": {"landmarks": "abstract"}})
    with pytest.raises(ConfigError, match=r"\[camera\] landmarks"):
        from_dict({"camera": {"landmarks": "sonar"}})
    with pytest.raises(ConfigError, match=r"\[camera\] abstract_miss"):
        from_dict({"camera": {"abstract_miss": 1.5}})


@pytest.mark.parametrize("noise,says", [("miss=lots", "not a number"), ("gain=5", "outside"),
                                        ("blur=1", "unknown key")])
def test_bad_noise_options_are_named(noise, says, capsys):
    assert cli.main(["experiment", "recognition", "--landmarks", "abstract", "--cycles", "10", "--noise", noise]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err


@pytest.mark.parametrize("landmarks,noise,says", [("abstract", "exposure_ms=20", "exposure_ms with abstract"),
                                                   ("abstract", "miss=0.1,struts=3,lamp=0.4", "lamp, struts with"),
                                                   ("vision", "azimuth_deg=2", "azimuth_deg with vision")])
def test_noise_a_mode_does_not_simulate_is_refused_not_ignored(landmarks, noise, says, capsys):
    # ignored, it would report a growth over the clean run of about 1: robust to what was never simulated
    assert cli.main(["experiment", "recognition", "--landmarks", landmarks, "--cycles", "10", "--noise", noise]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err


def test_a_recognition_run_needs_cycles_and_poses(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["experiment", "recognition", "--cycles", "0"])
    assert e.value.code == 2 and "less than 2" in capsys.readouterr().err


@pytest.mark.parametrize("argv,says", [
    (["stop-base", "--port", "loop://", "--retries", "-1"], "--retries: -1 is less than 0"),
    (["stop-base", "--port", "loop://", "--baudrate", "0"], "--baudrate: 0 is less than 1"),
    (["stop-base", "--port", "loop://", "--timeout", "-1"], "--timeout: -1 must be"),
    (["foxglove", "--port", "99999"], "--port: 99999 is not a TCP port"),
    (["send", "{}", "--timeout", "-3"], "--timeout: -3 must be"),
    (["run", "--seed", "-1"], "--seed: -1 is less than 0"),
    (["experiment", "table1", "--animats", "0"], "--animats: 0 is less than 1"),
    (["experiment", "goals", "--cycles", "-5"], "--cycles: -5 is less than 0"),
    (["experiment", "figures", "--out", "x", "--cycles", "0"], "--cycles: 0 is less than 1")])
def test_numbers_out_of_range_are_refused_by_name(argv, says, capsys):
    """Each once reached the code below it: a traceback from the link or the WebSocket server (stop-base runs as
    the unit's ExecStopPost), numpy's seed error, or a table of zeros and NaNs."""
    with pytest.raises(SystemExit) as e:
        cli.main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2 and says in err and "Traceback" not in err


# -- newcomer mistakes (issue 10.10): one line naming the option, exit 2 --------------------------------------------


def _run(*argv, timeout=60):
    import os
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "robotd", *argv], capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ, PYTHONPATH=os.getcwd()))


def test_a_second_robotd_on_a_taken_port_is_one_line_with_the_way_out():
    import socket

    from tests.test_daemon import free_port

    port = free_port()
    with socket.socket() as s:  # anyone holding the port: another robotd, or anything else
        s.bind(("127.0.0.1", port))
        s.listen()
        r = _run("run", "--duration", "1", "--no-status", "--landmarks", "abstract", "--zenoh-listen",
                 f"tcp/127.0.0.1:{port}")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "in use" in r.stderr and f"--zenoh-listen tcp/127.0.0.1:{port + 1}" in r.stderr


@pytest.mark.parametrize("argv,option", [
    (["--zenoh-listen", "tcpx/nowhere"], "--zenoh-listen"),
    (["--zenoh-config", "/nonexistent/zenoh.json5"], "--zenoh-config"),
    (["--duration", "-3"], "--duration"),
])
def test_bad_run_options_are_one_line_naming_the_option(argv, option):
    r = _run("run", "--no-status", "--landmarks", "abstract", *argv)
    assert r.returncode == 2 and option in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_watch_once_without_a_robot_gives_up_with_a_line():
    from tests.test_daemon import free_port

    r = _run("watch", "--once", "--timeout", "1", "--connect", f"tcp/127.0.0.1:{free_port()}", timeout=30)
    assert r.returncode == 1 and "no state from robot/robot" in r.stderr


def test_config_check_rejects_the_world_run_would_reject(tmp_path):
    bad = tmp_path / "robotd.toml"
    bad.write_text('[robot]\nworld = "atlantis"\n')
    assert cli.main(["config", "check", str(bad)]) == 2


def test_a_save_killed_half_way_leaves_no_temporary_file_behind(tmp_path):
    from robotd.backends import SimBackend
    from robotd.loop import Daemon

    (tmp_path / ".model-abc123.npz.tmp").write_bytes(b"half a map")
    d = Daemon(SimBackend("one-room"), state_dir=str(tmp_path))
    d.start()
    assert not list(tmp_path.glob(".model-*.tmp"))
    assert any(e["event"] == "stale_temporary_removed" for e in d.events)
    d.shutdown()


def test_the_status_line_fits_the_terminal():
    line = "cycle 12 explore " + "x" * 300
    for cols in (40, 80, 132):
        out = cli.fitted(line, cols)
        assert len(out) == cols - 1 and "\n" not in out
    assert cli.fitted("short", 80) == "short".ljust(79)


def test_the_mirror_is_configured_and_checked():
    from robotd.config import from_dict

    koala = {"backend": "koala", "port": "/dev/ttyUSB0"}
    keys = {"mirror_width": 1280, "mirror_height": 960, "mirror_cx": 641.5, "mirror_cy": 478.0,
            "mirror_r_inner": 80, "mirror_r_outer": 470}
    m = from_dict({"robot": koala, "camera": keys}).camera.mirror()
    assert (m.width, m.height, m.cx, m.cy, m.r_inner, m.r_outer) == (1280, 960, 641.5, 478.0, 80.0, 470.0)
    with pytest.raises(ConfigError, match=r"\[camera\] mirror_r_inner"):
        from_dict({"robot": koala, "camera": {"mirror_r_inner": 300}})
    with pytest.raises(ConfigError, match=r"\[camera\] mirror_cx"):
        from_dict({"robot": koala, "camera": {"mirror_cx": 700}})
    with pytest.raises(ConfigError, match=r"\[camera\] mirror_\* .*'mirror_cx': 330.0.* sim backend"):
        from_dict({"camera": {"mirror_cx": 330}})  # the simulator's camera is fixed


def test_output_read_by_a_reader_that_went_away_is_no_traceback():
    """`robotd ... | head`: the pipe's reader closes early. The writer stops quietly with the status a shell
    gives a writer stopped by SIGPIPE, not a traceback (which reads as a bug of ours)."""
    import os
    import subprocess
    import sys

    r, w = os.pipe()
    os.close(r)  # the reader gone before the first write: every write fails, deterministically
    try:
        p = subprocess.run([sys.executable, "-m", "robotd", "messages"], stdout=w, stderr=subprocess.PIPE,
                           text=True, timeout=60, env=dict(os.environ, PYTHONPATH=os.getcwd()))
    finally:
        os.close(w)
    assert p.returncode == 141, p.stderr
    assert "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr
