"""A K-Team firmware emulator, and pseudo-terminals (and a CAN bus) to serve it on.

:class:`KTeamFirmware` is the firmware's behaviour, transport-free: command
lines in, reply bytes out, driven by a body (:class:`~sim_backend.body.WorldBody`:
a simulated robot in a world) whose wheels follow ``D`` speeds and whose
encoders count pulses. It is written on the same codec tables as the host side
(``firmware_protocol.koala``), so both ends agree on what a command is.

:class:`PtyDevice` is a device on a pseudo-terminal (``os.openpty``): the path
of its slave end, or a symlink to it, is the serial port the real driver
opens. It has fault switches for tests: noise bytes before replies, muting
after N seconds (deaf, or "tx broken": commands still act, no reply), closing
the pty after N commands (an unplug) and re-creating it (a replug), and a
slow link (bytes paced at the baud rate, 11 bits per byte for 8N2).
:class:`PtyFirmware` serves a firmware on it; :class:`PtyCompass` streams or
answers compass sentences; :class:`CanFirmware` serves the firmware on a
python-can bus with the frame layout of :mod:`drivers.can_link`.
"""

from __future__ import annotations

import os
import select
import termios
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from firmware_protocol import compass as cp
from firmware_protocol import koala as kp
from firmware_protocol.errors import ProtocolError
from firmware_protocol.framing import LineFramer, Overflow
from firmware_protocol.profiles import KOALA, Profile, SerialSettings

from .body import WorldBody


class KTeamFirmware:
    """What the robot's ROM does with each command line."""

    def __init__(
        self,
        profile: Profile = KOALA,
        body: WorldBody | None = None,
        version: tuple[str, str] = ("6.01", "5.02"),
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.profile = profile
        self.body = body or WorldBody.in_rectangle(profile)
        self.version = version
        self._clock = clock
        self._t = clock()
        self._offset = np.zeros(2)  # G sets counters: reported = pulses - offset
        self.leds = [0] * 8
        self.outputs = [0] * 16
        self.speed_pid: tuple[int, ...] = (1000, 800, 100)
        self.position_pid: tuple[int, ...] = (400, 4, 400)
        self.profile_j: tuple[int, ...] = (20, 64, 20, 64)
        self.lock = threading.Lock()
        self.received: list[bytes] = []  # every command line, in order
        self.errors = 0

    def advance(self) -> None:
        now = self._clock()
        self.body.advance(now - self._t)
        self._t = now

    def counters(self) -> tuple[int, int]:
        """The 32-bit signed position counters (they wrap, as the ROM's do)."""
        c = np.trunc(self.body.pulses - self._offset).astype(np.int64)
        c = (c + 2**31) % 2**32 - 2**31
        return int(c[0]), int(c[1])

    def reboot(self) -> None:
        """Power cycled: the motors stop and the counters restart at 0 (the body stays where it is)."""
        with self.lock:
            self.advance()
            self.body.set_speed_units(0, 0)
            self._offset = self.body.pulses.copy()

    def handle_line(self, line: bytes, terminator: bytes = b"\r\n") -> bytes:
        with self.lock:
            self.received.append(line)
            self.advance()
            try:
                cmd = kp.parse_command(line)
            except (ProtocolError, ValueError):
                self.errors += 1
                return kp.encode_error("Protocol error", terminator)
            return kp.encode_reply(self._execute(cmd), terminator)

    def _execute(self, cmd: kp.Command) -> kp.Reply:
        a, body = cmd.args, self.body
        match cmd.letter:
            case "B":
                return kp.Version(*self.version)
            case "D":
                body.set_speed_units(a[0], a[1])
            case "P":  # raw PWM: roughly half the PWM value in speed units
                body.set_speed_units(a[0] // 2, a[1] // 2)
            case "E":
                return kp.Speed(*body.speed_units)
            case "G":
                self._offset = body.pulses - np.array(a, dtype=float)
            case "H":
                return kp.Position(*self.counters())
            case "C":  # position mode is not modelled: stop, as if the target were reached
                body.set_speed_units(0, 0)
            case "N":
                return kp.Proximity(tuple(body.proximity()))
            case "O":
                return kp.Ambient(tuple(body.ambient()))
            case "K":
                on_target = int(body.speed_units == (0, 0))
                return kp.MotorStatus(on_target, 0, 0, on_target, 0, 0)
            case "L":
                self.leds[a[0]] = (1 - self.leds[a[0]]) if a[1] == 2 else a[1]
            case "Q":
                self.outputs[a[0]] = (1 - self.outputs[a[0]]) if a[1] == 2 else a[1]
            case "M":  # 0: battery 20 mV units, 1: current 8 mA, 2: temperature 0.1 C, 3/4: motors, 5: batt T
                return kp.Management((600, 50, 250, 20, 20, 240)[a[0]])
            case "I":
                return kp.AnalogInput(512)
            case "Y":
                return kp.DigitalInput(0)
            case "S":
                return kp.Battery(2000)
            case "A":
                self.speed_pid = a
            case "F":
                self.position_pid = a
            case "J":
                self.profile_j = a
        return kp.Ack(cmd.letter.lower())


@dataclass
class Faults:
    """Fault switches; tests may change them while the device runs."""

    noise_probability: float = 0.0  # chance of noise bytes before a reply
    noise: bytes | None = None  # fixed noise bytes (else 1..8 random non-LF bytes)
    mute_after_s: float | None = None  # stop answering this long after start()
    mute_mode: str = "deaf"  # "deaf": ignore commands; "tx_broken": act on them, never reply
    close_after_commands: int | None = None  # answer this many commands, then unplug on the next
    throttle: bool = False  # pace bytes at the serial settings' baud rate
    latency_s: float = 0.0  # firmware think time per command
    baud_check: bool = False  # garble every reply while the host's port is not at this device's baud rate
    seed: int = 0

    def __post_init__(self) -> None:
        if self.mute_mode not in ("deaf", "tx_broken"):
            raise ValueError(f"mute_mode={self.mute_mode!r} must be 'deaf' or 'tx_broken'")


class PtyDevice:
    """A device at the far end of a pseudo-terminal, run by a thread."""

    def __init__(
        self,
        *,
        link_path: str | None = None,
        faults: Faults | None = None,
        settings: SerialSettings | None = None,
        terminator: bytes = b"\r\n",
    ) -> None:
        self.link_path = link_path
        self.faults = faults or Faults()
        self.settings = settings or SerialSettings()
        self.terminator = terminator
        self._rng = np.random.default_rng(self.faults.seed)
        self._master: int | None = None
        self._slave: int | None = None
        self._tty = ""
        self._thread: threading.Thread | None = None
        self._running = False
        self._wake_r, self._wake_w = os.pipe()
        self._framer = LineFramer(256, terminators=b"\r\n")
        self._wire_free = 0.0
        self.started_at = 0.0
        self.commands = 0
        self.muted = False
        self.unplugs = 0
        self.plugged = threading.Event()
        self._calls: list[tuple[Callable[[], None], threading.Event]] = []
        self._calls_lock = threading.Lock()

    # -- pty life -----------------------------------------------------------------
    @property
    def path(self) -> str:
        return self.link_path or self._tty

    @property
    def tty_name(self) -> str:
        return self._tty

    def _make_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no CR/LF translation: a plain byte pipe like a UART
        self._master, self._slave = master, slave
        self._tty = os.ttyname(slave)
        self._framer.clear()
        if self.link_path:
            tmp = f"{self.link_path}.tmp{os.getpid()}"
            if os.path.lexists(tmp):
                os.unlink(tmp)
            os.symlink(self._tty, tmp)
            os.replace(tmp, self.link_path)
        self.plugged.set()

    def _close_pty(self) -> None:
        self.plugged.clear()
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = None

    def start(self) -> PtyDevice:
        self._make_pty()
        self._running = True
        self.started_at = time.monotonic()
        self._thread = threading.Thread(target=self._run, name=f"pty-{type(self).__name__}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._running = False
        os.write(self._wake_w, b"x")
        if self._thread:
            self._thread.join(timeout=2.0)
        self._close_pty()
        if self.link_path and os.path.islink(self.link_path):
            os.unlink(self.link_path)
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> PtyDevice:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _in_thread(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` on the device thread: it owns the fds (closing one under its select is a race)."""
        t = self._thread
        if t is None or not t.is_alive() or threading.current_thread() is t:
            fn()
            return
        done = threading.Event()
        with self._calls_lock:
            self._calls.append((fn, done))
        os.write(self._wake_w, b"x")
        if not done.wait(5.0):
            raise RuntimeError(f"{type(self).__name__} thread did not run {fn.__name__}")

    def unplug(self) -> None:
        """Close the pty, as when the USB adapter is pulled out."""

        def do_unplug() -> None:
            self.unplugs += 1
            self._close_pty()

        self._in_thread(do_unplug)

    def replug(self) -> None:
        """A new pty (a new /dev/pts number, as after re-enumeration); the symlink follows it."""

        def do_replug() -> None:
            if self._master is None:
                self._make_pty()

        self._in_thread(do_replug)

    def mute(self, mode: str | None = None) -> None:
        if mode:
            self.faults.mute_mode = mode
        self.muted = True

    def unmute(self) -> None:
        self.muted = False
        self.faults.mute_after_s = None

    # -- I/O ----------------------------------------------------------------------
    def _is_muted(self) -> bool:
        f = self.faults
        if f.mute_after_s is not None and time.monotonic() - self.started_at >= f.mute_after_s:
            self.muted = True
        return self.muted

    def _host_baud_matches(self) -> bool:
        """The baud rate the host set on its end of the pty (the slave's termios, read on the master)."""
        if self._master is None:
            return True
        speed = termios.tcgetattr(self._master)[4]
        return speed == getattr(termios, f"B{self.settings.baudrate}", None)

    def _byte_time(self) -> float:
        return self.settings.bits_per_byte / self.settings.baudrate

    def write(self, data: bytes, after: float | None = None) -> None:
        """Write bytes to the host, paced at the baud rate when throttled."""
        if self._master is None or not data:
            return
        f = self.faults
        if f.noise_probability and self._rng.random() < f.noise_probability:
            noise = f.noise or bytes(self._rng.choice([b for b in range(256) if b not in (10, 13)],
                                                      size=int(self._rng.integers(1, 9))).tolist())
            data = noise + data
        if f.throttle:
            start = max(time.monotonic() if after is None else after, self._wire_free)
            done = start + len(data) * self._byte_time()
            self._wire_free = done
            _sleep_until(done)
        try:
            os.write(self._master, data)
        except OSError:
            pass

    def _run(self) -> None:
        while self._running:
            master = self._master
            fds = [self._wake_r] + ([master] if master is not None else [])
            timeout = self.tick_interval()
            try:
                ready, _, _ = select.select(fds, [], [], timeout)
            except OSError:
                continue
            if self._wake_r in ready:
                os.read(self._wake_r, 64)
                with self._calls_lock:
                    calls, self._calls = self._calls, []
                for fn, done in calls:
                    try:
                        fn()
                    finally:
                        done.set()
                continue
            if master is not None and master in ready and self._master == master:
                try:
                    data = os.read(master, 4096)
                except OSError:
                    continue
                arrived = time.monotonic()
                self._framer.feed(data)
                while (item := self._framer.next_line()) is not None:
                    if isinstance(item, Overflow) or not item.data.strip():
                        continue
                    self._on_line(item.data, arrived)
            if self._master is not None:
                self.on_tick(time.monotonic())

    def _on_line(self, line: bytes, arrived: float) -> None:
        f = self.faults
        muted = self._is_muted()
        if muted and f.mute_mode == "deaf":
            return
        if f.close_after_commands is not None and self.commands >= f.close_after_commands:
            # The command after the N-th finds the port gone (deterministic: the N-th reply was read).
            f.close_after_commands = None
            self.unplug()
            return
        self.commands += 1
        if f.baud_check and not self._host_baud_matches():
            # A UART at another rate reads other bytes: the command is not understood, and what comes back
            # is no reply the host can decode (the same length of other bytes, never a line's end early).
            self.write(bytes(self._rng.choice([b for b in range(256) if b not in (10, 13)],
                                              size=len(line) + 4).tolist()) + self.terminator)
            return
        t_done = arrived
        if f.throttle:  # the command's own bytes had to cross the wire first
            t_done = max(arrived, self._wire_free) + (len(line) + 1) * self._byte_time()
            self._wire_free = t_done
        if f.latency_s:
            t_done += f.latency_s
        reply = self.on_line(line)
        if not muted and reply:
            if not f.throttle:
                _sleep_until(t_done)
            self.write(reply, after=t_done)

    # -- what the device does -----------------------------------------------------
    def on_line(self, line: bytes) -> bytes:
        return b""

    def tick_interval(self) -> float:
        return 0.2

    def on_tick(self, now: float) -> None:
        pass


def _sleep_until(t: float) -> None:
    delay = t - time.monotonic()
    if delay > 0:
        time.sleep(delay)


class PtyFirmware(PtyDevice):
    """The K-Team firmware on a pty: the real driver opens :attr:`path`."""

    def __init__(self, firmware: KTeamFirmware | None = None, **kwargs) -> None:
        self.firmware = firmware or KTeamFirmware()
        kwargs.setdefault("settings", self.firmware.profile.serial)
        super().__init__(**kwargs)

    def on_line(self, line: bytes) -> bytes:
        return self.firmware.handle_line(line, self.terminator)

    @property
    def received(self) -> list[bytes]:
        with self.firmware.lock:
            return list(self.firmware.received)


class PtyCompass(PtyDevice):
    """A serial compass: streams ``fmt`` sentences at ``rate_hz`` or answers polls."""

    def __init__(
        self,
        fmt: str = "hmr3000",
        heading: Callable[[], float] = lambda: 0.0,
        rate_hz: float | None = 10.0,
        **kwargs,
    ) -> None:
        if fmt not in cp.POLL:
            raise ValueError(f"compass format {fmt!r} not one of {sorted(cp.POLL)}")
        kwargs.setdefault("settings", SerialSettings(baudrate=19200, stopbits=1))
        super().__init__(**kwargs)
        self.format = fmt
        self.heading = heading
        self.rate_hz = rate_hz
        self.corrupt_next = 0  # send this many sentences with a wrong checksum
        self._next = 0.0
        self.sent = 0

    def sentence(self) -> bytes:
        s = cp.encode(self.format, self.heading() % 360.0)
        if self.corrupt_next > 0 and self.format != "hmr3300":
            self.corrupt_next -= 1
            star = s.rindex(b"*")
            bad = (int(s[star + 1 : star + 3], 16) ^ 0x5A) & 0xFF
            s = s[: star + 1] + f"{bad:02X}".encode() + s[star + 3 :]
        self.sent += 1
        return s

    def on_line(self, line: bytes) -> bytes:
        if line.strip() + b"\r\n" == cp.POLL[self.format] or line.strip() == cp.POLL[self.format].strip():
            return self.sentence()
        return b""

    def tick_interval(self) -> float:
        return 0.2 if not self.rate_hz else max(0.001, min(0.2, self._next - time.monotonic()))

    def on_tick(self, now: float) -> None:
        if not self.rate_hz or self._is_muted():
            return
        if now >= self._next:
            self._next = max(self._next + 1.0 / self.rate_hz, now)
            self.write(self.sentence())


class CanFirmware:
    """The firmware on a python-can bus: commands on ``host_id``, replies on ``device_id``."""

    def __init__(self, bus, host_id: int, device_id: int, firmware: KTeamFirmware | None = None) -> None:
        from drivers.can_link import frames  # the frame layout lives with the link; one definition

        self._frames = frames
        self.bus = bus
        self.host_id, self.device_id = host_id, device_id
        self.firmware = firmware or KTeamFirmware()
        self._framer = LineFramer(256, terminators=b"\r\n")
        self._running = False
        self._thread: threading.Thread | None = None
        self.muted = False

    def start(self) -> CanFirmware:
        self._running = True
        self._thread = threading.Thread(target=self._run, name="can-firmware", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._running = False
        if self._thread:
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        while self._running:
            msg = self.bus.recv(timeout=0.05)
            if msg is None or msg.arbitration_id != self.host_id:
                continue
            self._framer.feed(bytes(msg.data))
            while (item := self._framer.next_line()) is not None:
                if isinstance(item, Overflow) or not item.data.strip():
                    continue
                reply = self.firmware.handle_line(item.data)
                if not self.muted:
                    for m in self._frames(self.device_id, reply):
                        self.bus.send(m)


def _advanced(firmware: KTeamFirmware, body) -> float:
    """The compass reads the body after the firmware has moved it to now."""
    firmware.advance()
    return body.compass_heading()


def main(argv: list[str] | None = None) -> int:
    """Serve a simulated robot on pseudo-terminals, for scripts and robotd without hardware::

        python -m sim_backend.firmware [--world one-room] [--profile koala] [--link /tmp/ttyKoala]
                                       [--compass hmr3000 --compass-link /tmp/ttyCompass]
    """
    import argparse
    import signal

    from firmware_protocol.profiles import PROFILES, get_profile

    from .world import World, WorldError

    ap = argparse.ArgumentParser(prog="python -m sim_backend.firmware", description="K-Team firmware emulator on a pty")
    ap.add_argument("--world", default="one-room", help="preset name or world file")
    ap.add_argument("--profile", default="koala", choices=sorted(PROFILES))
    ap.add_argument("--link", default=None, help="symlink to create for the base's pty")
    ap.add_argument("--compass", default=None, choices=sorted(cp.POLL), help="also serve a compass")
    ap.add_argument("--compass-link", default=None)
    ap.add_argument("--noise", type=float, default=0.0, help="probability of noise bytes before a reply")
    a = ap.parse_args(argv)
    try:
        world = World.load(a.world)
    except WorldError as e:
        print(f"firmware: {e}")
        return 2
    profile = get_profile(a.profile)
    body = WorldBody.in_world(profile, world)
    # the handler before the "ready" line: a caller may stop us as soon as it reads it (a loaded machine ran the
    # test's whole session between that line and a handler installed after it, and SIGTERM killed us uncleanly)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    dev = PtyFirmware(KTeamFirmware(profile, body), link_path=a.link, faults=Faults(noise_probability=a.noise))
    devices: list[PtyDevice] = [dev.start()]
    print(f"{profile.name} in {world.name}: {dev.path}", flush=True)
    if a.compass:
        comp = PtyCompass(a.compass, heading=lambda: _advanced(dev.firmware, body),
                          link_path=a.compass_link)
        devices.append(comp.start())
        print(f"{a.compass} compass: {comp.path}", flush=True)
    try:
        stop.wait()
    except KeyboardInterrupt:
        pass
    for d in devices:
        d.stop()
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
