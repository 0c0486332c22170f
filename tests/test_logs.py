"""Logging: journald levels under systemd, and a throttle against floods."""

import json
import logging
import os
import subprocess
import sys

from robotd.logs import Throttle, to_journal


def test_lines_carry_syslog_levels_when_stderr_is_the_journal(tmp_path):
    """systemd sets JOURNAL_STREAM to stderr's device:inode; journald then reads a "<4>" prefix as the level."""
    out = tmp_path / "stderr"
    code = ("import logging, robotd.logs as L; L.setup(); "
            "logging.getLogger('robotd.t').warning('disk full'); logging.getLogger('robotd.t').error('gone')")
    with open(out, "w") as f:
        st = os.fstat(f.fileno())
        env = dict(os.environ, JOURNAL_STREAM=f"{st.st_dev}:{st.st_ino}")
        subprocess.run([sys.executable, "-c", code], stderr=f, env=env, check=True)
    assert out.read_text().splitlines() == ["<4>robotd.t: disk full", "<3>robotd.t: gone"]
    with open(out, "w") as f:  # on a terminal (or a file that is not the journal): the level as a word
        subprocess.run([sys.executable, "-c", code], stderr=f, env=dict(os.environ, JOURNAL_STREAM="1:2"), check=True)
    assert out.read_text().splitlines()[0] == "WARNING robotd.t: disk full"
    with open(os.devnull) as devnull:
        assert not to_journal(devnull)


def test_robotd_run_logs_json_lines_when_asked(tmp_path):
    """--log-format json: every stderr line is one JSON object; the daemon's events are among them."""
    from tests.test_daemon import free_port

    r = subprocess.run([sys.executable, "-m", "robotd", "run", "--log-format", "json", "--landmarks", "abstract",
                        "--duration", "2", "--no-status", "--zenoh-listen", f"tcp/127.0.0.1:{free_port()}"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    lines = [json.loads(line) for line in r.stderr.splitlines()]
    assert lines and all({"t", "level", "logger", "message"} <= set(x) for x in lines)
    assert any(x["logger"] == "robotd.loop" and x["level"] == "info" for x in lines)


def test_throttle_logs_once_per_kind_per_period_and_counts_what_it_held(caplog):
    now = [0.0]
    t = Throttle(logging.getLogger("robotd.test"), period_s=60.0, clock=lambda: now[0])
    with caplog.at_level("WARNING", logger="robotd.test"):
        assert t.warning("mode", "bad %s", 1)
        assert not any(t.warning("mode", "bad %s", i) for i in range(5))
        assert t.warning("goal", "bad goal")  # another kind is not held
        now[0] = 61.0
        assert t.warning("mode", "bad %s", 7)
    msgs = [r.getMessage() for r in caplog.records]
    assert msgs == ["bad 1", "bad goal", "bad 7 (5 more like it in the last 60 s not logged)"]
