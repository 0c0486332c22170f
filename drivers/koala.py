"""K-Team bases (Koala, Labo3, Khepera I/II) on a link and a profile.

Connect: open the link, probe with ``B`` and check the reply, stop (``D,0,0``)
and reset the position counters (``G,0,0``). After a reconnection the
handshake runs again (``B`` is the first command on the new session) but the
counters are left alone, so odometry continues if the firmware kept running.

Encoders: ``read_encoders`` returns counts that never jump. The ROM's 32-bit
counters wrap, and restart at 0 when the base is power-cycled; the driver
accumulates each reading's difference (modulo 2^32), and after a reconnection
a difference larger than the wheels could have turned during the outage, or
counters back within a few millimetres of 0 from elsewhere, is a restarted
counter, not a movement (``base_counters_reset`` is emitted, the count carries on from where
it was).

Safety: a deadman thread sends ``D,0,0`` when no ``set_speed`` came for
``deadman_s`` (the robot stops if its controller hangs, like ros2's
``cmd_vel_timeout``); when the base stops answering the driver writes
``D,0,0`` blind in case only its replies are lost; and ``close()`` always sends
``D,0,0`` first (Player's khepera driver leaves the robot running on shutdown;
this one does not).
"""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Callable

from firmware_protocol import koala as kp
from firmware_protocol.profiles import KHEPERA, KOALA, LABO3, Profile

from .base import Base, BaseStatus
from .errors import BaudMismatch, LinkLost, RequestFailed, UnsupportedFirmware
from .link import Link

# K-Team ROM versions are "major.minor" (e.g. b,5.02,5.01); Koala 2.5 answers
# "b,A-02,..." and speaks another protocol over 115200 8N1.
_KTEAM_VERSION = re.compile(r"[0-9]+(\.[0-9]+)*\Z")

EventListener = Callable[[str, str], None]


class KTeamBase(Base):
    PROFILE: Profile = KOALA
    RESTART_BAND = 100  # pulses (4.5 mm on a Koala): counters this near 0 after an outage have restarted

    def __init__(
        self,
        link: Link,
        profile: Profile | None = None,
        *,
        deadman_s: float | None = 0.5,
        listener: EventListener | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.profile = profile or self.PROFILE
        codec = link.codec
        if not isinstance(codec, kp.KTeamCodec):
            raise TypeError(f"a K-Team base needs a KTeamCodec on its link, not {type(codec).__name__}")
        if codec.ir_count != self.profile.ir_count:
            codec.ir_count = self.profile.ir_count
        self.link = link
        self.deadman_s = deadman_s
        self.listener = listener
        self._user_link_listener = link.listener
        link.listener = self._on_link_event
        self._clock = clock
        self.firmware = ""
        self._epoch = -1
        self._last_speed_t = clock()
        self._moving = False  # last command sent to the wheels was non-zero
        self.clamped = 0  # set_speed calls scaled down to the speed limit
        self.deadman_stops = 0
        self.blind_stops = 0
        self._raw: tuple[int, int] | None = None  # the last counters read
        self._total = [0, 0]  # what read_encoders returns: the counts accumulated, never jumping
        self._lost_at: float | None = None  # when the link was lost (the outage bounds a real movement)
        self._deadman_wake = threading.Event()
        self._deadman: threading.Thread | None = None
        self._closing = False

    # -- events --------------------------------------------------------------
    def _emit(self, event: str, detail: str) -> None:
        if self.listener:
            try:
                self.listener(event, detail)
            except Exception:
                pass

    def _on_link_event(self, event: str, detail: str) -> None:
        if event == "lost":
            # Motors first: maybe only the replies are lost and the base still listens.
            self._lost_at = self._clock()
            self._moving = False
            if self.link.send_blind(kp.STOP):
                self.blind_stops += 1
            self._emit("base_lost", detail)
        elif event == "recovered":
            self._emit("base_recovered", detail)
        if self._user_link_listener:
            self._user_link_listener(event, detail)

    # -- lifecycle -------------------------------------------------------------
    def connect(self, start_timeout_s: float = 20.0,
                on_retry: Callable[[int, float, BaseException], None] | None = None) -> None:
        """Open the link and shake hands (``B`` then ``D,0,0``, then zero the counters).

        Line noise garbles replies (each request already retries a few times); at start-up the handshake
        is tried again until ``start_timeout_s`` has passed, so a noisy line delays the start instead of
        failing it. ``on_retry(attempt, seconds_left, error)`` is called before each new try (the daemon
        tells systemd to extend its start timeout, and logs it). A port that cannot be opened, a base that
        answers nothing, and a version reply that is the same non-K-Team string twice fail at once."""
        self._closing = False
        self.link.open()
        t0 = self._clock()
        deadline = t0 + start_timeout_s
        c0 = dict(self.link.counters.__dict__)
        attempt, last_version = 0, None
        while True:
            attempt += 1
            try:
                self._handshake(reset_counters=True)
                break
            except (RequestFailed, UnsupportedFirmware) as e:
                left = deadline - self._clock()
                if isinstance(e, UnsupportedFirmware):
                    if str(e) == last_version:  # the same answer twice: that really is the firmware
                        raise
                    last_version = str(e)
                if left <= 0:
                    self._raise_if_baud_mismatch(c0, self._clock() - t0)
                    raise
                if on_retry is not None:
                    on_retry(attempt, left, e)
                time.sleep(min(0.05, left))
        if self.deadman_s and self._deadman is None:
            self._deadman = threading.Thread(target=self._deadman_loop, name="robotd-deadman", daemon=True)
            self._deadman.start()

    def time_cycle_requests(self, cycles: int = 3) -> float | None:
        """Median seconds of a control cycle's requests (encoders, IR, wheels stopped), over ``cycles`` tries;
        None if none got through. A slow line (a low baud rate) shows here before the loop overruns."""
        times = []
        for _ in range(cycles):
            t = self._clock()
            try:
                self.read_encoders()
                self.read_ir()
                self.set_speed(0.0, 0.0)
            except (LinkLost, RequestFailed):  # a noisy line: that try is not timed
                continue
            times.append(self._clock() - t)
        return sorted(times)[len(times) // 2] if times else None

    def _raise_if_baud_mismatch(self, before: dict, seconds: float) -> None:
        """Bytes came back, but not one valid reply in the whole start: a wrong baud rate, not noise (noise
        garbles some replies; at the wrong rate a UART turns every byte into others)."""
        c = self.link.counters
        corrupt = c.corrupt - before.get("corrupt", 0)
        if c.replies == before.get("replies", 0) and corrupt >= 10:  # (a few garbled replies prove nothing)
            settings = getattr(self.link, "settings", None)
            at = f" at {settings.baudrate} baud" if settings is not None else ""
            raise BaudMismatch(
                f"{self.link.name}{at}: all {corrupt} replies in {seconds:.1f} s were garbled, none valid: the base "
                f"is probably set to another baud rate ({self.profile.name}'s default is "
                f"{self.profile.serial.baudrate}; set [base] baudrate to the base's)")

    def _handshake(self, reset_counters: bool) -> None:
        version = self.link.request(kp.READ_VERSION)
        if not isinstance(version, kp.Version) or not (
            _KTEAM_VERSION.match(version.os) and _KTEAM_VERSION.match(version.protocol)
        ):
            raise UnsupportedFirmware(
                f"{self.link.name}: B reply {version!r} is not a K-Team ROM version "
                "(a Koala 2.5 speaks another protocol at 115200 8N1)"
            )
        self.firmware = f"{version.os}/{version.protocol}"
        self._epoch = self.link.epoch  # set before the next requests so they do not re-enter
        self.link.request(kp.STOP)
        self._moving = False
        if reset_counters:
            self.link.request(kp.set_position_counters(0, 0))
            self._raw, self._lost_at = None, None  # counting starts again from what was set
        self._emit("base_ready", self.firmware)

    def _call(self, cmd: kp.Command):
        if self._epoch >= 0 and (self._epoch != self.link.epoch or self.link.is_lost):
            # A lost link is tried again with the handshake itself: B is the new session's first command.
            self._handshake(reset_counters=False)
        reply = self.link.request(cmd)
        if self._epoch != self.link.epoch:
            # This request recovered a lost link: stop and re-check the firmware before
            # anything else, then send the caller's command again on the fresh session.
            self._handshake(reset_counters=False)
            reply = self.link.request(cmd)
        return reply

    def close(self) -> None:
        """Stop the motors (retried, then blind), stop the deadman, release the link."""
        self._closing = True
        self._deadman_wake.set()
        try:
            self.link.request(kp.STOP)
        except (LinkLost, RequestFailed):
            self.link.send_blind(kp.STOP)
        self._moving = False
        if self._deadman is not None:
            self._deadman.join(timeout=2.0)
            self._deadman = None
        self._deadman_wake.clear()
        self.link.close()

    # -- motion ----------------------------------------------------------------
    def wheel_units(self, left_mps: float, right_mps: float) -> tuple[int, int]:
        left, right, scaled = self.profile.wheel_units(left_mps, right_mps)
        self.clamped += scaled
        return left, right

    def set_speed(self, left_mps: float, right_mps: float) -> None:
        left, right = self.wheel_units(left_mps, right_mps)
        self._last_speed_t = self._clock()
        self._call(kp.set_speed(left, right))
        self._moving = bool(left or right)

    def stop(self) -> None:
        self._last_speed_t = self._clock()
        self._call(kp.STOP)
        self._moving = False

    def _deadman_loop(self) -> None:
        assert self.deadman_s
        while not self._closing:
            due = self._last_speed_t + self.deadman_s
            wait = due - self._clock()
            if wait > 0:
                self._deadman_wake.wait(wait)
                continue
            if self._moving:
                try:
                    self.link.request(kp.STOP)
                    self._moving = False
                    self.deadman_stops += 1
                    self._emit("deadman_stop", f"no set_speed for {self.deadman_s} s")
                except (LinkLost, RequestFailed):
                    pass
            # Sleep a whole period; a new set_speed moves the deadline on.
            self._deadman_wake.wait(self.deadman_s)

    # -- sensors ---------------------------------------------------------------
    def read_encoders(self) -> tuple[int, int]:
        r = self._call(kp.READ_POSITION)
        raw = (int(r.left), int(r.right))
        if self._raw is None:
            self._total = list(raw)
        else:
            d = [(a - b + 2**31) % 2**32 - 2**31 for a, b in zip(raw, self._raw, strict=True)]  # wraps
            if self._lost_at is not None:  # the first reading after an outage
                outage = self._clock() - self._lost_at
                most = self.profile.max_speed_mps * 1.5 * (outage + 1.0) / (self.profile.mm_per_pulse / 1000.0)
                # restarted: a jump no wheel could make in the outage, or counters back at ~0 from elsewhere (a
                # rebooted base starts at 0 and stands still until told to move: within RESTART_BAND of 0)
                near_zero = max(abs(x) for x in raw) <= self.RESTART_BAND < max(abs(x) for x in d)
                if max(abs(x) for x in d) > most or near_zero:
                    self._emit("base_counters_reset", f"counters read {raw} after {self._raw}; "
                                                      f"{outage:.1f} s outage: the count carries on")
                    d = [0, 0]
            self._total = [t + x for t, x in zip(self._total, d, strict=True)]
        self._raw, self._lost_at = raw, None
        return self._total[0], self._total[1]

    def read_speed(self) -> tuple[int, int]:
        r = self._call(kp.READ_SPEED)
        return r.left, r.right

    def read_ir(self) -> list[int]:
        return list(self._call(kp.READ_PROXIMITY).values)

    def read_ambient(self) -> list[int]:
        return list(self._call(kp.READ_AMBIENT).values)

    def reset_encoders(self, left: int = 0, right: int = 0) -> None:
        self._call(kp.set_position_counters(left, right))
        self._raw = None

    def set_led(self, led: int, action: int) -> None:
        self._call(kp.command("L", led, action))

    def read_management(self, index: int) -> int:
        return self._call(kp.command("M", index)).value

    def request(self, cmd: kp.Command):
        """Any command of the table, for scripts (``base.request(kp.command('K'))``)."""
        return self._call(cmd)

    def status(self) -> BaseStatus:
        counters = self.link.counters.as_dict()
        counters.update(clamped=self.clamped, deadman_stops=self.deadman_stops, blind_stops=self.blind_stops)
        lost = self.link.lost_reason
        ok = lost is None and self._epoch >= 0 and not self._closing
        reason = lost or ("not connected" if self._epoch < 0 else ("closed" if self._closing else ""))
        return BaseStatus(ok=ok, reason=reason, firmware=self.firmware, counters=counters)


class KoalaBase(KTeamBase):
    PROFILE = KOALA


class Labo3Base(KTeamBase):
    """The Labo3 on the assumed K-Team command family (see firmware_protocol.labo3)."""

    PROFILE = LABO3


class KheperaBase(KTeamBase):
    PROFILE = KHEPERA


BASES: dict[str, type[KTeamBase]] = {"koala": KoalaBase, "labo3": Labo3Base, "khepera": KheperaBase}
