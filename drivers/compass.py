"""Compass driver: HMR3000 / HMR3300 / TCM2 on a serial port (or CAN), streaming or polled.

Serial bytes are read by pyserial's ``serial.threaded.ReaderThread`` and fed to
the sans-IO :class:`~firmware_protocol.compass.CompassDecoder`; a CAN compass
(``can://IFACE/CH?tx=ID&rx=ID``, frame layout of :mod:`drivers.can_link`) is
read by a ``can.Notifier``. A supervisor thread reopens a lost port with
back-off. Bad sentences are counted, never raised to the caller: the loop asks
for the latest reading and the status (a compass that stopped talking for
``stale_s`` is reported as lost; the model then holds its heading).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import serial
import serial.threaded

from firmware_protocol import compass as cp
from firmware_protocol.errors import ChecksumError, ProtocolError
from firmware_protocol.profiles import SerialSettings

from .link import TransportError
from .serial_link import open_serial

DEFAULT_SETTINGS = SerialSettings(baudrate=19200, stopbits=1)  # HMR3000/3300 factory setting: 19200 8N1
STALE = "no valid sentence for more than"  # how status() says the port answers but sends nothing usable


@dataclass(frozen=True)
class CompassSample:
    reading: cp.CompassReading
    t: float  # monotonic time the sentence was complete


@dataclass
class CompassCounters:
    sentences: int = 0
    checksum_errors: int = 0
    bad_sentences: int = 0
    polls: int = 0
    lost: int = 0
    reconnects: int = 0


@dataclass(frozen=True)
class CompassStatus:
    ok: bool
    reason: str = ""
    counters: dict[str, int] = field(default_factory=dict)


class _SerialProtocol(serial.threaded.Protocol):
    def __init__(self, owner: Compass) -> None:
        self.owner = owner

    def data_received(self, data: bytes) -> None:
        self.owner._feed(data)

    def connection_lost(self, exc) -> None:
        self.owner._connection_lost(exc)


class Compass:
    def __init__(
        self,
        port: str,
        fmt: str = "hmr3000",
        *,
        mode: str = "stream",
        settings: SerialSettings | None = None,
        stale_s: float = 1.0,
        backoff_min: float = 0.1,
        backoff_max: float = 2.0,
    ) -> None:
        if fmt not in cp.FORMATS:
            raise ValueError(f"compass format {fmt!r} not one of {cp.FORMATS}")
        if mode not in ("stream", "poll"):
            raise ValueError(f"compass mode {mode!r} must be 'stream' or 'poll'")
        if mode == "poll" and fmt == "auto":
            raise ValueError("compass mode 'poll' needs a format (the poll request differs per device)")
        self.port, self.format, self.mode = port, fmt, mode
        self.settings = settings or DEFAULT_SETTINGS
        self.stale_s = stale_s
        self.backoff_min, self.backoff_max = backoff_min, backoff_max
        self.counters = CompassCounters()
        self._decoder = cp.CompassDecoder(fmt)
        self._cond = threading.Condition()
        self._latest: CompassSample | None = None
        self._closed = threading.Event()
        self._connected = threading.Event()
        self._lost_reason: str | None = "not started"
        self._writer = None  # callable(bytes) while connected
        self._supervisor: threading.Thread | None = None
        self._ever_connected = False

    # -- lifecycle -------------------------------------------------------------------
    def start(self) -> Compass:
        self._supervisor = threading.Thread(target=self._supervise, name="robotd-compass", daemon=True)
        self._supervisor.start()
        return self

    def close(self) -> None:
        self._closed.set()
        self._connected.clear()
        with self._cond:
            self._cond.notify_all()
        if self._supervisor:
            self._supervisor.join(timeout=3.0)

    def __enter__(self) -> Compass:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def _supervise(self) -> None:
        backoff = self.backoff_min
        while not self._closed.is_set():
            try:
                stop = self._connect()
            except (TransportError, OSError) as e:
                self._set_lost(f"cannot open {self.port}: {e}")
                self._closed.wait(backoff)
                backoff = min(backoff * 2, self.backoff_max)
                continue
            backoff = self.backoff_min
            if self._ever_connected:
                self.counters.reconnects += 1
            self._ever_connected = True
            self._lost_reason = None
            self._connected.set()
            while self._connected.is_set() and not self._closed.is_set():
                self._closed.wait(0.05)
            stop()
            self._writer = None
            if not self._closed.is_set():
                self._closed.wait(backoff)

    def _connect(self):
        if self.port.startswith("can://"):
            return self._connect_can()
        ser = open_serial(self.port, self.settings)
        reader = serial.threaded.ReaderThread(ser, lambda: _SerialProtocol(self))
        reader.start()
        reader.connect()
        self._writer = reader.write

        def stop() -> None:
            try:
                reader.close()
            except Exception:
                ser.close()

        return stop

    def _connect_can(self):
        import can

        from .can_link import CanLink, frames

        spec = CanLink.from_url(self.port)  # parses and validates the URL; its link is not used
        try:
            bus = can.Bus(interface=spec.interface, channel=spec.channel)
        except (can.CanError, OSError) as e:
            raise TransportError(str(e)) from e

        def on_message(msg: can.Message) -> None:
            if msg.arbitration_id == spec.rx_id:
                self._feed(bytes(msg.data))

        notifier = can.Notifier(bus, [on_message], timeout=0.05)

        def write(data: bytes) -> None:
            for m in frames(spec.tx_id, data):
                bus.send(m)

        self._writer = write

        def stop() -> None:
            notifier.stop()
            bus.shutdown()

        return stop

    def _set_lost(self, reason: str) -> None:
        if self._lost_reason is None:
            self.counters.lost += 1
        self._lost_reason = reason

    def _connection_lost(self, exc) -> None:
        if not self._closed.is_set():
            self._set_lost(f"{self.port}: {exc or 'closed'}")
        self._connected.clear()

    # -- data ---------------------------------------------------------------------------
    def _feed(self, data: bytes) -> None:
        self._decoder.receive_data(data)
        while True:
            try:
                reading = self._decoder.next_event()
            except ChecksumError:
                self.counters.checksum_errors += 1
                continue
            except ProtocolError:
                self.counters.bad_sentences += 1
                continue
            if reading is None:
                return
            with self._cond:
                self.counters.sentences += 1
                self._latest = CompassSample(reading, time.monotonic())
                self._cond.notify_all()

    def latest(self) -> CompassSample | None:
        return self._latest

    def read(self, timeout: float = 0.5) -> CompassSample | None:
        """The next reading after now (polling the device in poll mode); None on timeout."""
        with self._cond:
            before = self._latest
            if self.mode == "poll":
                writer = self._writer
                if writer is None:
                    return None
                try:
                    writer(cp.POLL[self.format])
                    self.counters.polls += 1
                except (serial.SerialException, OSError):
                    return None
            self._cond.wait_for(lambda: self._latest is not before or self._closed.is_set(), timeout)
            return self._latest if self._latest is not before else None

    def status(self) -> CompassStatus:
        counters = dict(vars(self.counters))
        if self._lost_reason is not None:
            return CompassStatus(False, self._lost_reason, counters)
        latest = self._latest
        if self.mode == "stream":
            age = time.monotonic() - latest.t if latest else None
            if latest is None or age is None or age > self.stale_s:
                return CompassStatus(False, f"{STALE} {self.stale_s} s", counters)
        return CompassStatus(True, "", counters)
