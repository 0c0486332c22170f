"""Typed errors of the sans-IO codecs.

Every error raised while *decoding* bytes is a :class:`ProtocolError` and carries
the offending bytes, so a driver can count it, log it and carry on; the codec
has already resynchronised at the next line when the error reaches the caller.
Errors raised while *encoding* (a bad argument from our own code) are
:class:`ArgumentError`, which is also a ``ValueError``: nothing reached the wire.
"""

from __future__ import annotations


class ArgumentError(ValueError):
    """A command argument outside its range; raised before anything is encoded."""

    def __init__(self, command: str, argument: str, value: object, lo: int, hi: int) -> None:
        self.command, self.argument, self.value, self.lo, self.hi = command, argument, value, lo, hi
        super().__init__(f"command {command!r}: argument {argument!r}={value!r} is outside [{lo}, {hi}]")


class LocalProtocolError(RuntimeError):
    """We used the codec wrongly (e.g. a second request while one is pending)."""


class ProtocolError(Exception):
    """Bytes from the peer that do not form a valid reply/sentence."""

    def __init__(self, message: str, data: bytes = b"") -> None:
        self.data = bytes(data)
        super().__init__(f"{message}: {self.data!r}" if data else message)


class LineTooLong(ProtocolError):
    """More than ``max_line`` bytes without a line terminator."""


class NoiseError(ProtocolError):
    """A line that does not start like a reply (leading noise, non-ASCII bytes)."""


class UnexpectedReply(ProtocolError):
    """A well-formed reply to a command other than the pending one (or to none)."""


class FieldCountError(ProtocolError):
    """A reply with the wrong number of comma-separated fields."""


class FieldValueError(ProtocolError):
    """A field that is not an integer, or an integer outside its documented range."""


class FirmwareError(ProtocolError):
    """The firmware answered ``z,...``: it rejected the command."""

    def __init__(self, message: str, data: bytes = b"") -> None:
        self.firmware_message = message
        super().__init__(f"firmware error {message!r}", data)


# --- compasses -------------------------------------------------------------


class CompassError(ProtocolError):
    """Base class of compass sentence errors."""


class ChecksumError(CompassError):
    """The ``*hh`` checksum does not match the sentence."""


class NullFieldError(CompassError):
    """A field that must carry a value is empty (the sensor flagged an alarm)."""


class RangeError(CompassError):
    """A heading/pitch/roll outside its physical range."""


class UnknownSentence(CompassError):
    """A line that is not one of the supported compass sentences."""
