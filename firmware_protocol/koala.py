"""The K-Team ASCII protocol (Koala v1 / Koala 2 "silver", Khepera I/II), sans-IO.

A command is an upper-case letter and comma-separated decimal arguments, ended
by CR (or CRLF); the reply starts with the same letter in lower case, e.g.
``D,10,-10`` -> ``d`` and ``H`` -> ``h,1200,-1187``, ended by LF (a CR before it
is stripped). A reply starting with ``z`` is the firmware's error
(``z,Protocol error``).

This module turns bytes into typed replies and typed commands into bytes, and
nothing else: no serial port, no clock. :class:`KTeamCodec` is the host side (a
small state machine in the manner of h11: ``send`` a command, ``receive_data``
bytes, pull ``next_event``); :func:`parse_command` / :func:`encode_reply` are
the firmware side, used by our emulator.

Argument ranges are enforced when a :class:`Command` is built, so an
out-of-range value never reaches the wire. Ranges that the sources give
(``D`` +/-127, ``P`` +/-255, 32-bit counters, LED actions 0..2) are exact; the
others (PID gains, profile speeds) are generous bounds on the field width.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, fields

from .errors import (
    ArgumentError,
    FieldCountError,
    FieldValueError,
    FirmwareError,
    LocalProtocolError,
    NoiseError,
    UnexpectedReply,
)
from .framing import DEFAULT_MAX_LINE, LineFramer

INT32 = (-(2**31), 2**31 - 1)
INT16 = (-(2**15), 2**15 - 1)
UINT16 = (0, 2**16 - 1)


# --- replies ---------------------------------------------------------------


@dataclass(frozen=True)
class Ack:
    """A reply with no fields (``d``, ``g``, ``l``, ...)."""

    letter: str


@dataclass(frozen=True)
class Version:
    os: str
    protocol: str


@dataclass(frozen=True)
class Speed:
    left: int
    right: int


@dataclass(frozen=True)
class Position:
    left: int
    right: int


@dataclass(frozen=True)
class Proximity:
    values: tuple[int, ...]


@dataclass(frozen=True)
class Ambient:
    values: tuple[int, ...]


@dataclass(frozen=True)
class MotorStatus:
    left_on_target: int
    left_mode: int
    left_error: int
    right_on_target: int
    right_mode: int
    right_error: int


@dataclass(frozen=True)
class AnalogInput:
    value: int


@dataclass(frozen=True)
class Management:
    value: int


@dataclass(frozen=True)
class Battery:
    mah: int


@dataclass(frozen=True)
class DigitalInput:
    value: int


Reply = (
    Ack | Version | Speed | Position | Proximity | Ambient | MotorStatus
    | AnalogInput | Management | Battery | DigitalInput
)


# --- the command table -----------------------------------------------------


@dataclass(frozen=True)
class Arg:
    name: str
    lo: int
    hi: int


@dataclass(frozen=True)
class Field:
    name: str
    lo: int
    hi: int


IR = "ir"  # a reply field list of `ir_count` values in 0..ir_max


@dataclass(frozen=True)
class CommandSpec:
    letter: str
    args: tuple[Arg, ...]
    reply: type
    reply_fields: tuple[Field, ...] | str  # a tuple of int fields, IR, or "version"
    doc: str


def _pair(name_l: str, name_r: str, rng: tuple[int, int]) -> tuple[Arg, Arg]:
    return Arg(name_l, *rng), Arg(name_r, *rng)


_PID = (Arg("kp", 0, 32767), Arg("ki", 0, 32767), Arg("kd", 0, 32767))

SPECS: dict[str, CommandSpec] = {
    s.letter: s
    for s in (
        CommandSpec("A", _PID, Ack, (), "speed PID gains"),
        CommandSpec("B", (), Version, "version", "read OS and protocol versions"),
        CommandSpec("C", _pair("left", "right", INT32), Ack, (), "position target, pulses"),
        CommandSpec("D", _pair("left", "right", (-127, 127)), Ack, (), "wheel speeds, pulses/10 ms"),
        CommandSpec("E", (), Speed, (Field("left", *INT16), Field("right", *INT16)), "read wheel speeds"),
        CommandSpec("F", _PID, Ack, (), "position PID gains"),
        CommandSpec("G", _pair("left", "right", INT32), Ack, (), "set position counters"),
        CommandSpec("H", (), Position, (Field("left", *INT32), Field("right", *INT32)), "read position counters"),
        CommandSpec("I", (Arg("channel", 0, 15),), AnalogInput, (Field("value", 0, 1023),), "read A/D channel"),
        CommandSpec(
            "J",
            (Arg("max_speed_left", 0, 127), Arg("accel_left", 0, 255),
             Arg("max_speed_right", 0, 127), Arg("accel_right", 0, 255)),
            Ack, (), "position-mode speed/acceleration profile",
        ),
        CommandSpec(
            "K", (), MotorStatus,
            tuple(Field(f.name, *INT16) for f in fields(MotorStatus)),
            "read motor controller status",
        ),
        CommandSpec("L", (Arg("led", 0, 7), Arg("action", 0, 2)), Ack, (), "LED off/on/toggle"),
        CommandSpec("M", (Arg("index", 0, 5),), Management, (Field("value", *UINT16),), "read management sensor"),
        CommandSpec("N", (), Proximity, IR, "read IR proximity sensors"),
        CommandSpec("O", (), Ambient, IR, "read IR ambient-light sensors"),
        CommandSpec("P", _pair("left", "right", (-255, 255)), Ack, (), "raw PWM"),
        CommandSpec("Q", (Arg("output", 0, 15), Arg("action", 0, 2)), Ack, (), "digital output"),
        CommandSpec("S", (), Battery, (Field("mah", 0, INT32[1]),), "read battery charge"),
        CommandSpec("Y", (Arg("channel", 0, 15),), DigitalInput, (Field("value", 0, 1),), "read digital input"),
    )
}


@dataclass(frozen=True)
class Command:
    """One command, validated against :data:`SPECS` when built."""

    letter: str
    args: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        spec = SPECS.get(self.letter)
        if spec is None:
            raise ValueError(f"unknown command letter {self.letter!r}; known: {''.join(sorted(SPECS))}")
        if len(self.args) != len(spec.args):
            raise ValueError(
                f"command {self.letter!r} takes {len(spec.args)} argument(s) "
                f"({', '.join(a.name for a in spec.args) or 'none'}), got {len(self.args)}"
            )
        for arg, value in zip(spec.args, self.args, strict=True):
            if isinstance(value, bool) or not isinstance(value, int):
                raise ArgumentError(self.letter, arg.name, value, arg.lo, arg.hi)
            if not arg.lo <= value <= arg.hi:
                raise ArgumentError(self.letter, arg.name, value, arg.lo, arg.hi)

    @property
    def spec(self) -> CommandSpec:
        return SPECS[self.letter]

    def encode(self, terminator: bytes = b"\r") -> bytes:
        body = ",".join((self.letter, *map(str, self.args)))
        return body.encode("ascii") + terminator


def command(letter: str, *args: int) -> Command:
    return Command(letter, tuple(args))


# Typed constructors for the commands a base driver uses every cycle.
def set_speed(left: int, right: int) -> Command:
    return Command("D", (left, right))


def set_position_counters(left: int = 0, right: int = 0) -> Command:
    return Command("G", (left, right))


READ_VERSION = Command("B")
READ_SPEED = Command("E")
READ_POSITION = Command("H")
READ_PROXIMITY = Command("N")
READ_AMBIENT = Command("O")
STOP = Command("D", (0, 0))


# --- field parsing ---------------------------------------------------------

_INT = re.compile(rb"\s*[-+]?[0-9]{1,11}\s*\Z")
_VERSION = re.compile(rb"\s*[0-9A-Za-z._-]{1,16}\s*\Z")


def _ints(letter: str, raw: list[bytes], specs: tuple[Field, ...], line: bytes) -> list[int]:
    if len(raw) != len(specs):
        raise FieldCountError(f"reply {letter!r}: expected {len(specs)} field(s), got {len(raw)}", line)
    out = []
    for f, b in zip(specs, raw, strict=True):
        if not _INT.match(b):
            raise FieldValueError(f"reply {letter!r}: field {f.name!r} is not an integer", line)
        v = int(b)
        if not f.lo <= v <= f.hi:
            raise FieldValueError(f"reply {letter!r}: field {f.name!r}={v} outside [{f.lo}, {f.hi}]", line)
        out.append(v)
    return out


def _reply_fields(spec: CommandSpec, ir_count: int, ir_max: int) -> tuple[Field, ...] | str:
    if spec.reply_fields == IR:
        return tuple(Field(f"ir{i}", 0, ir_max) for i in range(ir_count))
    return spec.reply_fields


def decode_reply(spec: CommandSpec, line: bytes, ir_count: int = 16, ir_max: int = 1023) -> Reply:
    """Decode the fields of a reply line whose letter is known to match ``spec``."""
    letter = spec.letter.lower()
    raw = line.split(b",")[1:] if len(line) > 1 else []
    shape = _reply_fields(spec, ir_count, ir_max)
    if shape == "version":
        if len(raw) != 2:
            raise FieldCountError(f"reply {letter!r}: expected 2 field(s), got {len(raw)}", line)
        for b in raw:
            if not _VERSION.match(b):
                raise FieldValueError(f"reply {letter!r}: version field {b!r} is not a version", line)
        return Version(raw[0].strip().decode(), raw[1].strip().decode())
    assert not isinstance(shape, str)  # "version" is the only named shape, handled above
    values = _ints(letter, raw, shape, line)
    if spec.reply is Ack:
        return Ack(letter)
    if spec.reply in (Proximity, Ambient):
        return spec.reply(tuple(values))
    return spec.reply(*values)


def encode_reply(reply: Reply, terminator: bytes = b"\r\n") -> bytes:
    """Firmware side: a reply to bytes (used by the emulator and tests)."""
    if isinstance(reply, Ack):
        body = reply.letter
    elif isinstance(reply, Version):
        body = f"b,{reply.os},{reply.protocol}"
    elif isinstance(reply, Proximity | Ambient):
        letter = "n" if isinstance(reply, Proximity) else "o"
        body = ",".join((letter, *map(str, reply.values)))
    else:
        letter = next(s.letter.lower() for s in SPECS.values() if s.reply is type(reply))
        body = ",".join((letter, *(str(getattr(reply, f.name)) for f in fields(reply))))
    return body.encode("ascii") + terminator


def encode_error(message: str = "Protocol error", terminator: bytes = b"\r\n") -> bytes:
    return f"z,{message}".encode("ascii") + terminator


def parse_command(line: bytes) -> Command:
    """Firmware side: one command line (terminator already removed) to a Command.

    Raises :class:`NoiseError` for a line that is not a command and ``ValueError``
    (:class:`ArgumentError` for a bad value) for a known letter with bad arguments.
    """
    try:
        text = line.decode("ascii").strip()
    except UnicodeDecodeError:
        raise NoiseError("command is not ASCII", line) from None
    if not text or not ("A" <= text[0] <= "Z") or (len(text) > 1 and text[1] != ","):
        raise NoiseError("not a command line", line)
    parts = text.split(",")
    args = []
    for p in parts[1:]:
        if not _INT.match(p.encode()):
            raise FieldValueError(f"command {parts[0]!r}: argument {p!r} is not an integer", line)
        args.append(int(p))
    return Command(parts[0], tuple(args))


# --- the host-side state machine --------------------------------------------


class KTeamCodec:
    """Host side of the link: one command in flight, replies parsed as they arrive.

    ``send(cmd)`` returns the bytes to write and makes ``cmd`` pending;
    ``receive_data(b)`` buffers bytes; ``next_event()`` returns the reply to the
    pending command, ``None`` when more bytes are needed, or raises a
    :class:`~firmware_protocol.errors.ProtocolError` for a bad line. After an
    error the offending line is gone and the next call continues at the next
    line (resynchronisation); the command stays pending until a line decodes as
    its reply (or ``cancel()``), so a reply after a noise line is still taken.
    A reply for another letter (e.g. a late reply to a command that timed out)
    raises :class:`UnexpectedReply`.
    """

    def __init__(
        self,
        ir_count: int = 16,
        ir_max: int = 1023,
        terminator: bytes = b"\r",
        max_line: int = DEFAULT_MAX_LINE,
    ) -> None:
        self.ir_count = ir_count
        self.ir_max = ir_max
        self.terminator = terminator
        self._framer = LineFramer(max_line)
        self.pending: Command | None = None

    @classmethod
    def for_profile(cls, profile, max_line: int = DEFAULT_MAX_LINE) -> KTeamCodec:
        """A codec with the field counts and terminator of a :class:`~.profiles.Profile`."""
        return cls(profile.ir_count, profile.ir_max, profile.terminator, max_line)

    def send(self, cmd: Command) -> bytes:
        if self.pending is not None:
            raise LocalProtocolError(f"command {self.pending.letter!r} is still pending")
        self.pending = cmd
        return cmd.encode(self.terminator)

    def cancel(self) -> None:
        """Forget the pending command (after a timeout); a late reply becomes unexpected."""
        self.pending = None

    def receive_data(self, data: bytes) -> None:
        self._framer.feed(data)

    def discard_buffer(self) -> bytes:
        return self._framer.clear()

    @property
    def buffered(self) -> int:
        return self._framer.buffered

    def next_event(self) -> Reply | None:
        line = self._framer.next_nonblank()
        return None if line is None else self._decode_line(line)

    def _decode_line(self, line: bytes) -> Reply:
        first = line[:1]
        if not (b"a" <= first <= b"z") or any(c > 0x7E or (c < 0x20 and c != 0x09) for c in line):
            raise NoiseError("line does not start with a reply letter", line)
        if len(line) > 1 and line[1:2] != b",":
            raise NoiseError("reply letter not followed by ','", line)
        letter = first.decode()
        if letter == "z":
            # The pending command stays pending: a noise line can look like "z", and the
            # link retries on a firmware error anyway.
            raise FirmwareError(line[2:].decode("ascii", "replace"), line)
        if self.pending is None:
            raise UnexpectedReply(f"reply {letter!r} with no command pending", line)
        expected = self.pending.letter.lower()
        if letter != expected:
            raise UnexpectedReply(f"reply {letter!r} while {expected!r} was expected", line)
        # Stay pending until a line decodes: a noise line may look like the start of a
        # reply ("h"), and the real reply can still follow. The link cancels on timeout.
        reply = decode_reply(self.pending.spec, line, self.ir_count, self.ir_max)
        self.pending = None
        return reply
