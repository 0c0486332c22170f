"""The driver against a K-Team-style firmware that is not ours.

This fake is written from the command table alone (no firmware_protocol code):
it answers with LF only, pads fields with spaces as some ROMs do, and echoes a
blank line at power-up. If the driver only worked against our own emulator,
this is where it would show.
"""

import os
import select
import signal
import subprocess
import sys
import textwrap
import threading
import tty

import pytest

from drivers import open_base
from tests.conftest import wait_until


class ForeignFirmware:
    def __init__(self, ir_count=16):
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.slave = slave
        self.path = os.ttyname(slave)
        self.ir_count = ir_count
        self.log: list[str] = []
        self.speed = [0, 0]
        self.pos = [0, 0]
        self._stop = False
        self._t = threading.Thread(target=self._run, daemon=True)
        os.write(self.master, b"\n")  # power-up garbage line
        self._t.start()

    def _answer(self, line: str) -> str:
        parts = line.split(",")
        letter = parts[0]
        if letter == "B":
            return "b,5.02,5.01"
        if letter == "D":
            self.speed = [int(parts[1]), int(parts[2])]
            self.pos = [p + 10 * s for p, s in zip(self.pos, self.speed, strict=True)]
            return "d"
        if letter == "G":
            self.pos = [int(parts[1]), int(parts[2])]
            return "g"
        if letter == "H":
            return f"h, {self.pos[0]}, {self.pos[1]}"
        if letter == "N":
            return "n," + ",".join(str(40 + i) for i in range(self.ir_count))
        return "z,Protocol error"

    def _run(self):
        buf = b""
        while not self._stop:
            r, _, _ = select.select([self.master], [], [], 0.05)
            if not r:
                continue
            try:
                buf += os.read(self.master, 1024)
            except OSError:
                return
            while b"\r" in buf:
                raw, buf = buf.split(b"\r", 1)
                line = raw.decode().strip()
                if not line:
                    continue
                self.log.append(line)
                os.write(self.master, self._answer(line).encode() + b"\n")

    def close(self):
        self._stop = True
        self._t.join()
        os.close(self.master)
        os.close(self.slave)


@pytest.fixture
def foreign():
    fw = ForeignFirmware()
    yield fw
    fw.close()


def test_driver_speaks_to_any_kteam_style_firmware(foreign):
    with open_base("koala", foreign.path, deadman_s=None) as base:
        assert base.status().firmware == "5.02/5.01"
        base.set_speed(0.045, -0.045)  # 10 units each way
        assert base.read_encoders() == (100, -100)
        assert base.read_ir() == [40 + i for i in range(16)]
        assert base.status().counters["failures"] == 0
    assert foreign.log[0] == "B"
    assert {"B", "H", "N", "D,10,-10"} <= set(foreign.log)
    assert foreign.log[-1] == "D,0,0" and foreign.speed == [0, 0]


def test_a_firmware_error_is_retried_then_reported(foreign):
    from drivers import RequestFailed
    from firmware_protocol import koala as kp

    with open_base("koala", foreign.path, deadman_s=None, retries=1) as base:
        with pytest.raises(RequestFailed, match="Protocol error"):
            base.request(kp.command("K"))
        assert base.status().counters["firmware_errors"] == 2
        assert base.status().ok  # the base answers: it is not lost
    assert foreign.log[-1] == "D,0,0"


SCRIPT = textwrap.dedent(
    """
    import signal, sys, time
    from drivers import open_base
    signal.signal(signal.SIGTERM, lambda *a: sys.exit(0))  # unwind the with-block on SIGTERM
    with open_base("koala", sys.argv[1], deadman_s=None) as base:
        print("driving", flush=True)
        while True:
            base.set_speed(0.05, 0.05)
            base.read_encoders()
            time.sleep(0.01)
    """
)


def test_sigterm_leaves_the_robot_stopped(foreign):
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, foreign.path], stdout=subprocess.PIPE, env=env)
    assert proc.stdout.readline() == b"driving\n"
    assert wait_until(lambda: foreign.log.count("D,11,11") >= 5)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=5) == 0
    assert foreign.log[-1] == "D,0,0" and foreign.speed == [0, 0]


def test_stop_base_command_sends_the_stop(foreign):
    foreign.speed = [50, 50]
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    out = subprocess.run([sys.executable, "-m", "robotd", "stop-base", "--port", foreign.path],
                         capture_output=True, text=True, env=env, timeout=10)
    assert out.returncode == 0, out.stderr
    assert foreign.log == ["D,0,0"] and foreign.speed == [0, 0]


def test_stop_base_on_a_missing_port_fails_with_its_name(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    port = str(tmp_path / "ttyGONE")
    out = subprocess.run([sys.executable, "-m", "robotd", "stop-base", "--port", port],
                         capture_output=True, text=True, env=env, timeout=10)
    assert out.returncode == 1 and "ttyGONE" in out.stderr
