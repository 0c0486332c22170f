"""The fault suite: each fault of a field test run against the real driver and daemon, one table.

Not a test (the tests reproduce each fault and fail without its fix): a report of how the daemon behaves
under every fault known, with what it says. Hardware faults run the real driver against the firmware
emulator on a pseudo-terminal (with a compass on a second pty, so the model drives); the rest run the
daemon's own code paths (parse, recover, the recorder, the loop).

Columns: fault | daemon up (it ran on / restarted as it should) | motors stopped within (from the fault to
the body's wheels at 0, where the fault should stop them) | data lost | what it said | verdict.

    python bench/faults.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the robotd command runs numpy (robotd/cli.py)

from common import free_port  # noqa: E402

from drivers import BaudMismatch, open_base  # noqa: E402
from drivers.compass import Compass  # noqa: E402
from firmware_protocol import koala as kp  # noqa: E402
from firmware_protocol.errors import ProtocolError  # noqa: E402
from firmware_protocol.profiles import KOALA, SerialSettings  # noqa: E402
from robotd.backends import HardwareBackend, SimBackend  # noqa: E402
from robotd.commands import CommandError, parse  # noqa: E402
from robotd.loop import Daemon  # noqa: E402
from robotd.messages import Command  # noqa: E402
from sim_backend.firmware import Faults, PtyCompass, PtyFirmware  # noqa: E402


@dataclass
class Row:
    fault: str
    up: bool
    stopped_s: float | None  # None: not applicable
    lost: str
    said: str
    ok: bool


def wait(pred, timeout: float) -> float | None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return time.monotonic() - t0
        time.sleep(0.005)
    return None


class Robot:
    """A daemon driving the real KoalaBase on the pty firmware, with a streaming compass on a second pty."""

    def __init__(self, tmp: str, faults: Faults | None = None, joystick_timeout_s: float = 0.5,
                 **backend_kw) -> None:
        self.dev = PtyFirmware(link_path=os.path.join(tmp, "tty"), faults=faults or Faults()).start()
        body = self.dev.firmware.body
        self.compass_dev = PtyCompass("hmr3000", heading=body.compass_heading, rate_hz=20,
                                      link_path=os.path.join(tmp, "cmp")).start()
        compass = Compass(self.compass_dev.path, "hmr3000", settings=SerialSettings(baudrate=19200, stopbits=1))
        backend_kw.setdefault("deadman_s", 0.5)
        self.backend = HardwareBackend("koala", self.dev.path, compass=compass, **backend_kw)
        self.daemon = Daemon(self.backend, rate_hz=20, state_dir=tmp, joystick_timeout_s=joystick_timeout_s)

    def start_driving(self) -> bool:
        """Start the daemon and drive with the joystick until the wheels turn; False if they never did (then
        a row about stopping them would pass without proving anything)."""
        self.daemon.start()
        self.daemon.submit(Command(mode="joystick", heading_deg=90.0))
        return wait(lambda: (self.daemon.cycle(), self.moving())[1], 5.0) is not None

    def moving(self) -> bool:
        return self.dev.firmware.body.speed_units != (0, 0)

    def run(self, seconds: float) -> None:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            self.daemon.cycle()
            time.sleep(0.05)

    def close(self) -> None:
        try:
            self.daemon.shutdown()
        finally:
            self.compass_dev.stop()
            self.dev.stop()


def events(d: Daemon, *kinds: str) -> list[dict]:
    return [e for e in d.events if e["event"] in kinds]


# -- the faults -------------------------------------------------------------------------------------------------


def noise(tmp: str, p: float) -> Row:
    r = Robot(tmp, Faults(noise_probability=p, seed=1), retries=5)
    r.daemon.start()
    r.daemon.submit(Command(mode="explore"))
    r.run(4.0)
    c = r.backend.base.status().counters
    r.close()
    ok = r.dev.received[-1] == b"D,0,0" and c["corrupt"] > 0
    return Row(f"line noise {p:.0%} of replies", True, None, "none",
               f"{c['corrupt']} corrupt replies counted, {c['failures']} requests failed", ok)


def noisy_start(tmp: str) -> Row:
    r = Robot(tmp, Faults(noise_probability=0.3, seed=4))
    try:
        r.daemon.start()
        up, said = True, "started"
    except Exception as e:  # noqa: BLE001 - the report shows what happened
        up, said = False, str(e)
    r.close()
    return Row("30% noise during the start handshake", up, None, "none", said, up)


def hung_base(tmp: str) -> Row:
    r = Robot(tmp)
    moved = r.start_driving()
    r.dev.mute("tx_broken")  # it acts on commands, never answers: the blind stop reaches it
    stopped = wait(lambda: (r.daemon.cycle(), not r.moving())[1], 10.0)
    lost = events(r.daemon, "base_lost")
    r.dev.unmute()
    r.close()
    return Row("hung base (replies stop)", True, stopped, "none", lost[0]["reason"] if lost else "no event",
               moved and stopped is not None and bool(lost))


def unplug(tmp: str, reboot: bool) -> Row:
    r = Robot(tmp, joystick_timeout_s=0)  # (the robot keeps driving through the outage)
    moved = r.start_driving()
    r.run(1.0)
    pose = (r.daemon.odometry.x, r.daemon.odometry.y)
    moved = moved and abs(pose[0]) + abs(pose[1]) > 0.05  # the odometry has counts to lose
    r.dev.unplug()
    r.run(0.5)
    if reboot:
        r.dev.firmware.reboot()
    r.dev.replug()
    back = wait(lambda: (r.daemon.cycle(), "base" not in r.daemon.faults)[1], 10.0)
    jump = ((r.daemon.odometry.x - pose[0]) ** 2 + (r.daemon.odometry.y - pose[1]) ** 2) ** 0.5
    said = ", ".join(sorted({e["event"] for e in events(r.daemon, "base_lost", "base_recovered",
                                                           "base_counters_reset")}))
    r.close()
    most = 0.05 * 1.5  # at most what 1.5 s of outage and joystick could add (m) without a reset
    ok = moved and back is not None and jump < (0.05 if reboot else most + 0.2)
    lost = (f"the outage's motion (pose moved {jump * 100:.1f} cm)" if reboot else
            f"none (pose moved {jump * 100:.1f} cm, driven in the outage)")
    return Row("unplug, power cycle, replug" if reboot else "unplug and replug", back is not None, None, lost,
               said, ok)


def sigkill_and_stop_base(tmp: str) -> Row:
    dev = PtyFirmware(link_path=os.path.join(tmp, "tty"))
    with dev:
        body = dev.firmware.body
        comp = PtyCompass("hmr3000", heading=body.compass_heading, rate_hz=20, link_path=os.path.join(tmp, "c"))
        conf = os.path.join(tmp, "robotd.toml")
        with open(conf, "w") as f:
            f.write(f'[compass]\nport = "{comp.path}"\n[robot]\njoystick_timeout_s = 0\n')
        env = dict(os.environ, PYTHONPATH=os.getcwd())
        with comp:
            port = free_port()
            p = subprocess.Popen([sys.executable, "-m", "robotd", "run", "--config", conf, "--backend", "koala",
                                  "--port", dev.path, "--no-status",
                                  "--zenoh-listen", f"tcp/127.0.0.1:{port}"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
            wait(lambda: body.speed_units != (0, 0), 30.0)
            subprocess.run([sys.executable, "-m", "robotd", "send", "--connect", f"tcp/127.0.0.1:{port}",
                            '{"mode": "joystick", "heading_deg": 90}'], capture_output=True, env=env, timeout=30)
            wait(lambda: body.speed_units != (0, 0), 5.0)
            moving = body.speed_units != (0, 0)
            t0 = time.monotonic()
            p.send_signal(signal.SIGKILL)
            p.wait(5)
            s = subprocess.run([sys.executable, "-m", "robotd", "stop-base", "--port", dev.path],
                               capture_output=True, text=True, env=env, timeout=30)
            stopped = wait(lambda: body.speed_units == (0, 0), 5.0)
            dt = None if stopped is None else time.monotonic() - t0
    return Row("SIGKILL, then ExecStopPost's stop-base", True, dt, "learning since the last map save",
               (s.stderr or s.stdout).strip().splitlines()[-1] if (s.stderr or s.stdout) else "",
               moving and stopped is not None)


def kill_during_saves(tmp: str, n: int) -> Row:
    from robotd.model.agent import Agent, BodyGeometry

    env = dict(os.environ, PYTHONPATH=os.getcwd())
    conf = os.path.join(tmp, "r.toml")
    with open(conf, "w") as f:
        f.write("[robot]\nsave_every_s = 0.05\n")
    bad = 0
    rng = random.Random(3)
    for _ in range(n):
        p = subprocess.Popen([sys.executable, "-m", "robotd", "run", "--config", conf, "--landmarks", "abstract",
                              "--state-dir", tmp, "--no-status", "--zenoh-listen", f"tcp/127.0.0.1:{free_port()}"],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
        p.stdout.readline()  # started
        time.sleep(rng.uniform(0.2, 1.0))
        p.send_signal(signal.SIGKILL)
        p.wait(5)
        try:
            Agent(BodyGeometry.of(KOALA)).load(os.path.join(tmp, "model.npz"))
        except Exception:  # noqa: BLE001 - counted
            bad += 1
    return Row(f"kill -9 during map saves x{n}", True, None, f"{bad} unreadable maps", "the map stays loadable",
               bad == 0)


def disk_full(tmp: str) -> Row:
    from robotd.recorder import Recorder

    d = Daemon(SimBackend("one-room", seed=1), rate_hz=20, recorder=Recorder("/dev/full", config={}, seed=0),
               state_dir=tmp)
    d.start()
    for _ in range(40):
        d.cycle()
        time.sleep(0.03)
    d.shutdown()
    ev = events(d, "recording_stopped")
    saved = os.path.exists(os.path.join(tmp, "model.npz"))
    return Row("disk full under the recording", True, None, "the recording after the failure",
               ev[0]["reason"] if ev else "no event", bool(ev) and saved)


def cut_recordings(tmp: str, n: int) -> Row:
    from robotd.recorder import Recorder, recover

    path = os.path.join(tmp, "full.mcap")
    d = Daemon(SimBackend("one-room", seed=1), rate_hz=20, recorder=Recorder(path, config={}, seed=0))
    d.start()
    for _ in range(200):
        d.cycle()
    d.shutdown()
    with open(path, "rb") as f:
        raw = f.read()
    failed = 0
    rng = random.Random(5)
    for _ in range(n):
        cut = rng.randrange(8, len(raw))
        with open(os.path.join(tmp, "cut.mcap"), "wb") as f:
            f.write(raw[:cut])
        try:
            recover(os.path.join(tmp, "cut.mcap"), os.path.join(tmp, "out.mcap"))
        except Exception:  # noqa: BLE001 - counted
            failed += 1
    return Row(f"log recover of a file cut at {n} random bytes", True, None, "the unfinished chunk",
               f"{n - failed}/{n} recovered", failed == 0)


def codec_fuzz(n: int) -> Row:
    rng = random.Random(7)
    other = 0
    codec = kp.KTeamCodec(ir_count=16)
    alphabet = b"abcdefghnopABCDEGHNO0123456789,-.\r\n \xff\x00"
    for _ in range(n):
        codec.cancel()
        codec.discard_buffer()
        codec.send(kp.READ_POSITION)
        codec.receive_data(bytes(rng.choice(alphabet) for _ in range(rng.randrange(1, 40))))
        for _ in range(4):
            try:
                if codec.next_event() is None:
                    break
            except ProtocolError:
                pass
            except Exception:  # noqa: BLE001 - the number that must stay 0
                other += 1
                break
    return Row(f"codec fuzz x{n}", True, None, "none", f"{other} errors outside ProtocolError", other == 0)


def command_fuzz(n: int) -> Row:
    rng = random.Random(11)
    seeds = [b'{"mode": "joystick", "heading_deg": 90}', b'{"mode": "goal", "goal": "drink"}', b'{"save": true}']
    unanswered, biggest = 0, 0
    for _ in range(n):
        b = bytearray(rng.choice(seeds))
        for _ in range(rng.randrange(1, 6)):
            op = rng.randrange(4)
            i = rng.randrange(len(b) + 1)
            if op == 0:
                b[i:i] = bytes([rng.randrange(256)])
            elif op == 1 and len(b) > 1:
                del b[min(i, len(b) - 1)]
            elif op == 2:
                b[i:i] = rng.choice([b"9" * rng.randrange(300, 5000), b"[" * 3000, b'"' + b"x" * 2000 + b'"'])
            else:
                b[i:i] = b"1e999"
        try:
            parse(bytes(b))
        except CommandError as e:
            biggest = max(biggest, len(json.dumps(e.as_reply())))
        except Exception:  # noqa: BLE001 - the number that must stay 0
            unanswered += 1
    return Row(f"command fuzz x{n}", True, None, "none",
               f"{unanswered} without an answer; largest error reply {biggest} bytes",
               unanswered == 0 and biggest < 400)


def slow_line(tmp: str) -> Row:
    import dataclasses

    slow = dataclasses.replace(KOALA.serial, baudrate=9600)
    with PtyFirmware(link_path=os.path.join(tmp, "tty"), settings=slow, faults=Faults(throttle=True)) as dev:
        d = Daemon(HardwareBackend("koala", dev.path, deadman_s=0, baudrate=9600, timeout_s=0.5), rate_hz=20)
        d.start()
        d.shutdown()
    ev = events(d, "rate_not_held")
    return Row("9,600 baud line at 20 Hz", True, None, "none", ev[0]["why"][:90] if ev else "no event", bool(ev))


def baud_mismatch(tmp: str) -> Row:
    with PtyFirmware(link_path=os.path.join(tmp, "tty"), faults=Faults(baud_check=True)) as dev:
        b = open_base("koala", dev.path, deadman_s=None, baudrate=9600)
        try:
            b.connect(start_timeout_s=1.0)
            said, ok = "connected?!", False
        except BaudMismatch as e:
            said, ok = str(e).split(": ", 1)[1][:90], True
        b.close()
    return Row("base at another baud rate", False, None, "none", said, ok)


def joystick_gone(tmp: str) -> Row:
    r = Robot(tmp)
    moved = r.start_driving()  # ... and then the operator's client is gone: no more commands
    stopped = wait(lambda: (r.daemon.cycle(), time.sleep(0.04), not r.moving())[2], 5.0)
    r.close()
    return Row("teleop client gone", True, stopped, "none",
               "joystick_timeout" if events(r.daemon, "joystick_timeout") else "no event",
               moved and stopped is not None and stopped < 1.0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer fuzz cases and kills")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    q = a.quick
    import logging

    logging.getLogger("robotd").setLevel(logging.ERROR)  # the daemons' own warnings: the table says it all
    rows: list[Row] = []
    with tempfile.TemporaryDirectory() as top:
        def tmp(name: str) -> str:
            path = os.path.join(top, name)
            os.makedirs(path)
            return path

        jobs = [
            lambda: noise(tmp("n5"), 0.05), lambda: noise(tmp("n30"), 0.30), lambda: noisy_start(tmp("ns")),
            lambda: hung_base(tmp("hung")), lambda: unplug(tmp("u"), False), lambda: unplug(tmp("ur"), True),
            lambda: sigkill_and_stop_base(tmp("kill")), lambda: kill_during_saves(tmp("saves"), 5 if q else 100),
            lambda: disk_full(tmp("full")), lambda: cut_recordings(tmp("cut"), 50 if q else 300),
            lambda: codec_fuzz(2000 if q else 50_000), lambda: command_fuzz(1000 if q else 10_000),
            lambda: slow_line(tmp("slow")), lambda: baud_mismatch(tmp("baud")), lambda: joystick_gone(tmp("joy")),
        ]
        for job in jobs:
            rows.append(job())
            if not a.json:
                print(f"  ... {rows[-1].fault}", file=sys.stderr, flush=True)
    if a.json:
        print(json.dumps([r.__dict__ for r in rows]))
        return 0 if all(r.ok for r in rows) else 1
    print(f"{'fault':<46} {'up':<4} {'stopped in':>10}  {'data lost':<34} {'verdict':<7} said")
    for r in rows:
        st = "-" if r.stopped_s is None else f"{1e3 * r.stopped_s:.0f} ms"
        print(f"{r.fault:<46} {'yes' if r.up else 'no':<4} {st:>10}  {r.lost:<34} {'pass' if r.ok else 'FAIL':<7} "
              f"{r.said}")
    return 0 if all(r.ok for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
