"""Errors of the I/O layer. Decoding errors stay the codecs' ProtocolError."""

from __future__ import annotations


class DriverError(Exception):
    """Base class of driver errors."""


class LinkLost(DriverError):
    """The port is gone (unplugged, closed) or the peer stopped answering.

    The link is in back-off; a later request tries to reconnect. ``retry_in``
    says how many seconds remain before the next attempt.
    """

    def __init__(self, reason: str, retry_in: float = 0.0) -> None:
        self.reason, self.retry_in = reason, retry_in
        super().__init__(f"link lost: {reason} (next attempt in {retry_in:.2f} s)")


class RequestFailed(DriverError):
    """Every attempt of one request failed (corrupt replies, firmware errors, timeouts)."""

    def __init__(self, command: object, attempts: int, last: BaseException | str) -> None:
        self.command, self.attempts, self.last = command, attempts, last
        super().__init__(f"{command} failed after {attempts} attempt(s): {last}")


class BaudMismatch(DriverError):
    """Every reply at start was garbled and none was valid: the base talks at another baud rate."""


class UnsupportedFirmware(DriverError):
    """The base answered the probe, but not as a firmware this driver speaks."""
