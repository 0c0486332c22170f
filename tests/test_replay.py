"""Record and replay of serial traffic: the replay:// pyserial URL with the real driver."""

import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest

from drivers import LinkLost, open_base
from drivers.recording import McapLog, read_messages, read_metadata, record_link, serial_records
from sim_backend.replay import ReplayDivergence, ReplayExhausted
from tests.sessions import DATA, avoid_walls


def session_meta(name):
    meta = read_metadata(DATA / f"{name}.mcap")["robotd.session"]
    return {k: json.loads(v) if k != "profile" and k != "port" else v for k, v in meta.items()}


@pytest.mark.parametrize("name", ["koala_session", "labo3_session", "koala_noisy"])
def test_replay_reproduces_a_recorded_session(name):
    meta = session_meta(name)
    base = open_base(meta["profile"], f"replay://{DATA / name}.mcap", deadman_s=None, retries=4)
    with base:
        odometry = avoid_walls(base, meta["cycles"])
    counters = base.status().counters  # after close(), as recorded
    assert [list(o) for o in odometry] == meta["odometry"]
    for key in ("sent", "replies", "corrupt", "retries", "failures"):
        assert counters[key] == meta["counters"][key], key
    if name == "koala_noisy":
        assert counters["corrupt"] > 0


def test_committed_logs_are_small():
    for path in DATA.glob("*.mcap"):
        assert path.stat().st_size < 1_000_000, path


def test_a_different_command_is_a_divergence_naming_the_bytes():
    base = open_base("koala", f"replay://{DATA}/koala_session.mcap", deadman_s=None)
    base.connect()
    base.read_ir()
    with pytest.raises(ReplayDivergence) as e:
        base.set_speed(-0.1, 0.1)  # the recording drove forward here
    assert e.value.expected.startswith(b"D,") and e.value.actual == b"D,-22,22\r"
    assert e.value.index == 8  # B b D d G g N n, then this D
    assert "record 8" in str(e.value)


def test_talking_past_the_end_is_reported():
    meta = session_meta("koala_session")
    base = open_base("koala", f"replay://{DATA}/koala_session.mcap", deadman_s=None)
    base.connect()
    avoid_walls(base, meta["cycles"])
    base.stop()  # the recording's last command (its close)
    with pytest.raises(ReplayExhausted, match="recording has ended"):
        base.read_ir()


def test_bad_replay_urls_name_the_problem(tmp_path):
    with pytest.raises(ValueError, match="no serial channel '/serial/x'"):
        open_base("koala", f"replay://{DATA}/koala_session.mcap?topic=/serial/x").connect()
    with pytest.raises(ValueError, match="unknown option"):
        open_base("koala", f"replay://{DATA}/koala_session.mcap?speed=2").connect()
    with pytest.raises(LinkLost, match="does not exist"):
        open_base("koala", f"replay://{tmp_path}/none.mcap").connect()


def test_recorder_writes_one_channel_per_port_in_tx_rx_order(make_device, tmp_path):
    dev = make_device()
    out = tmp_path / "two.mcap"
    with McapLog(out) as log:
        base = open_base("koala", dev.path, deadman_s=None)
        record_link(base.link, log)
        with base:
            base.read_encoders()
    recs = serial_records(out)
    assert [d for d, _ in recs[:4]] == ["tx", "rx", "tx", "rx"]
    assert recs[0][1] == b"B\r" and recs[-2][1] == b"D,0,0\r"
    msgs = list(read_messages(out))
    assert {m.schema for m in msgs} == {"robotd.SerialChunk"} and msgs[0].topic.startswith("/serial/")


CRASH = textwrap.dedent(
    """
    import os, signal, sys, time
    from drivers.recording import McapLog, SerialTap
    log = McapLog(sys.argv[1], flush_interval_s=0.5)
    tap = SerialTap(log, "ttyFAKE")
    end = time.monotonic() + 2.5
    while time.monotonic() < end:
        tap.record("tx", b"H\\r")
        time.sleep(0.005)
    print(time.monotonic_ns(), flush=True)
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


def test_a_killed_recorder_loses_at_most_about_a_second(tmp_path):
    out = tmp_path / "cut.mcap"
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    proc = subprocess.run([sys.executable, "-c", CRASH, str(out)], capture_output=True, text=True, env=env)
    assert proc.returncode == -signal.SIGKILL
    killed_ns = int(proc.stdout.strip())
    msgs = list(read_messages(out))
    assert len(msgs) > 100
    last_ns = msgs[-1].data["monotonic_ns"]
    assert killed_ns - last_ns < 1_000_000_000  # the flush interval bounds the loss
