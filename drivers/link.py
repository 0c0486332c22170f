"""The request/response engine shared by the serial and CAN links.

One request is in flight at a time (a lock serialises callers, e.g. the
control loop and the deadman thread). Each attempt writes the command, then
reads and frames bytes itself until a reply, a protocol error or the
per-request deadline; a failed attempt is retried. Counters in the manner of
kobuki_core / libcreate say what happened.

Loss: a transport error (``SerialException`` on unplug, a CAN error) or a
request whose every attempt timed out with no byte received declares the link
*lost*. While lost, requests fail at once with :class:`LinkLost` until the
back-off delay has passed (0.1 s doubling to ``backoff_max``); the next request
after that reopens the port if needed and tries again. Nothing here loops
without blocking.
"""

from __future__ import annotations

import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import asdict, dataclass

from firmware_protocol.codec import Codec
from firmware_protocol.errors import FirmwareError, ProtocolError, UnexpectedReply

from .errors import LinkLost, RequestFailed


class TransportError(Exception):
    """Raised by transports for an I/O failure that means the port is gone."""


@dataclass
class LinkCounters:
    sent: int = 0  # command writes (every attempt)
    replies: int = 0  # valid replies
    timeouts: int = 0  # attempts that reached their deadline
    corrupt: int = 0  # lines that failed to decode (noise, bad fields, over-long)
    stale: int = 0  # well-formed lines that answered nothing pending (late replies)
    firmware_errors: int = 0  # z,... replies
    retries: int = 0
    failures: int = 0  # requests that failed after all attempts
    lost: int = 0  # times the link was declared lost
    reconnects: int = 0  # successful recoveries after a loss
    bytes_tx: int = 0
    bytes_rx: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


# Event names given to the listener: ("lost", reason) and ("recovered", "").
Listener = Callable[[str, str], None]


class Link(ABC):
    def __init__(
        self,
        codec: Codec,
        *,
        timeout: float = 0.1,
        retries: int = 2,
        backoff_min: float = 0.1,
        backoff_max: float = 2.0,
        listener: Listener | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if timeout <= 0:
            raise ValueError(f"timeout={timeout} must be positive")
        if retries < 0:
            raise ValueError(f"retries={retries} must be >= 0")
        self.codec = codec
        self.timeout = timeout
        self.retries = retries
        self.backoff_min, self.backoff_max = backoff_min, backoff_max
        self.listener = listener
        self.counters = LinkCounters()
        self._clock = clock
        self._lock = threading.RLock()
        self._open = False  # transport open
        self._lost_reason: str | None = None
        self._next_attempt = 0.0
        self._backoff = backoff_min
        self._closed = True
        self.epoch = 0  # +1 on every (re)connection: a base re-runs its handshake when it changes
        self.recorder = None  # optional: .record(direction, data) for every TX/RX chunk

    # -- transport hooks -----------------------------------------------------
    @abstractmethod
    def _open_transport(self) -> None: ...

    @abstractmethod
    def _close_transport(self) -> None: ...

    @abstractmethod
    def _write(self, data: bytes) -> None: ...

    @abstractmethod
    def _read(self, timeout: float) -> bytes:
        """Up to what is available, blocking at most ``timeout`` s for the first byte."""

    def _read_nowait(self) -> bytes:
        return self._read(0.0)

    @property
    @abstractmethod
    def name(self) -> str: ...

    # -- state ---------------------------------------------------------------
    @property
    def is_lost(self) -> bool:
        return self._lost_reason is not None

    @property
    def lost_reason(self) -> str | None:
        return self._lost_reason

    def open(self) -> None:
        """Open the transport; raises LinkLost (and enters back-off) if it cannot."""
        with self._lock:
            self._closed = False
            self._ensure_open(force=True)

    def close(self) -> None:
        with self._lock:
            self._closed = True
            if self._open:
                self._open = False
                try:
                    self._close_transport()
                except Exception:
                    pass

    def _declare_lost(self, reason: str, transport_gone: bool) -> LinkLost:
        first = self._lost_reason is None
        if transport_gone and self._open:
            self._open = False
            try:
                self._close_transport()
            except Exception:
                pass
        now = self._clock()
        if first:
            self.counters.lost += 1
            self._backoff = self.backoff_min
        else:
            self._backoff = min(self._backoff * 2, self.backoff_max)
        self._lost_reason = reason
        self._next_attempt = now + self._backoff
        self.codec.cancel()
        if first and self.listener:
            self.listener("lost", reason)
        return LinkLost(reason, self._backoff)

    def _ensure_open(self, force: bool = False) -> None:
        if self._closed:
            raise LinkLost("link is closed")
        now = self._clock()
        if self._lost_reason is not None and not force and now < self._next_attempt:
            raise LinkLost(self._lost_reason, self._next_attempt - now)
        if not self._open:
            try:
                self._open_transport()
            except TransportError as e:
                raise self._declare_lost(f"cannot open {self.name}: {e}", transport_gone=True) from e
            self._open = True
            self.codec.discard_buffer()
            if self._lost_reason is None:
                self.epoch += 1

    def _recovered(self) -> None:
        if self._lost_reason is not None:
            self._lost_reason = None
            self._backoff = self.backoff_min
            self.counters.reconnects += 1
            self.epoch += 1
            if self.listener:
                self.listener("recovered", "")

    # -- I/O -----------------------------------------------------------------
    def _tx(self, data: bytes) -> None:
        try:
            self._write(data)
        except TransportError as e:
            raise self._declare_lost(f"write to {self.name} failed: {e}", transport_gone=True) from e
        self.counters.bytes_tx += len(data)
        if self.recorder is not None:
            self.recorder.record("tx", data)

    def _rx(self, timeout: float) -> bytes:
        try:
            data = self._read(timeout)
        except TransportError as e:
            raise self._declare_lost(f"read from {self.name} failed: {e}", transport_gone=True) from e
        if data:
            self.counters.bytes_rx += len(data)
            if self.recorder is not None:
                self.recorder.record("rx", data)
        return data

    def _drain(self) -> None:
        """Whatever arrived between requests is stale: count it, then drop it."""
        data = self._rx(0.0)
        if not data:
            return
        self.codec.receive_data(data)
        while True:
            try:
                if self.codec.next_event() is None:
                    break
            except UnexpectedReply:
                self.counters.stale += 1
            except ProtocolError:
                self.counters.corrupt += 1
        self.codec.discard_buffer()

    def request(self, cmd, *, timeout: float | None = None, retries: int | None = None):
        """Send one command and return its decoded reply.

        Raises LinkLost (port gone, or no answer at all) or RequestFailed.
        """
        timeout = self.timeout if timeout is None else timeout
        retries = self.retries if retries is None else retries
        with self._lock:
            self._ensure_open()
            self._drain()
            last: BaseException | str = "no attempt"
            heard_anything = False
            for attempt in range(retries + 1):
                if attempt:
                    self.counters.retries += 1
                self.codec.cancel()
                self._tx(self.codec.send(cmd))
                self.counters.sent += 1
                deadline = self._clock() + timeout
                while True:
                    try:
                        reply = self.codec.next_event()
                    except UnexpectedReply as e:
                        self.counters.stale += 1
                        heard_anything = True
                        last = e
                        continue
                    except FirmwareError as e:
                        self.counters.firmware_errors += 1
                        heard_anything = True
                        last = e
                        break
                    except ProtocolError as e:
                        self.counters.corrupt += 1
                        heard_anything = True
                        last = e
                        break
                    if reply is not None:
                        self.counters.replies += 1
                        self._recovered()
                        return reply
                    remaining = deadline - self._clock()
                    if remaining <= 0:
                        self.counters.timeouts += 1
                        last = f"no reply within {timeout:.3f} s"
                        break
                    chunk = self._rx(remaining)
                    if chunk:
                        heard_anything = True
                        self.codec.receive_data(chunk)
            self.codec.cancel()
            self.counters.failures += 1
            if not heard_anything:
                raise self._declare_lost(f"{self.name} does not answer {cmd.letter!r}", transport_gone=False)
            raise RequestFailed(cmd, retries + 1, last)

    def send_blind(self, cmd) -> bool:
        """Write a command without waiting for its reply (used to stop a base that stopped answering).

        Returns whether the bytes were written. Never raises.
        """
        with self._lock:
            if self._closed or not self._open:
                return False
            try:
                self._tx(cmd.encode(self.codec.terminator))
            except LinkLost:
                return False
            self.counters.sent += 1
            return True
