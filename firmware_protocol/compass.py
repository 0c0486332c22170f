"""Serial compass sentences, sans-IO: Honeywell HMR3000 (NMEA 0183), HMR3300 (CSV), PNI TCM2.

- HMR3000: ``$HCHDT,86.2,T*15`` (true heading), ``$HCHDG,85.8,0.0,E,0.0,E*77``
  (magnetic heading, deviation, variation) and the proprietary
  ``$PTNTHPR,85.9,N,-0.9,N,0.8,N*hh`` (heading, pitch, roll, each with a status
  letter; N = normal, and a field is empty when its status shows an alarm).
- HMR3300: ``heading, pitch, roll`` in plain CSV (no checksum), e.g. ``123.4, 18.6, -0.5``.
  One unit's driver reads the fields as heading, roll, pitch: the order is
  Honeywell's datasheet order; check it on a real unit.
- TCM2: ``$C<hdg>P<pitch>R<roll>X..Y..Z..T<temp>E<err>*cs``; disabled fields are
  left out; the checksum is NMEA's (XOR of the bytes between ``$`` and ``*``).

:class:`CompassDecoder` frames lines and yields :class:`CompassReading`; every
failure is a :class:`~firmware_protocol.errors.CompassError` subclass carrying the
line. The ``encode_*`` functions are the device side, for our emulator.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .errors import ChecksumError, NullFieldError, RangeError, UnknownSentence
from .framing import DEFAULT_MAX_LINE, LineFramer

FORMATS = ("auto", "hmr3000", "hmr3300", "tcm2")
HPR_STATUS = {"L": "low alarm", "M": "low warning", "N": "normal", "O": "high warning",
              "P": "high alarm", "C": "tuning analog circuit"}

# Poll requests (device side answers with one sentence).
POLL = {"hmr3000": b"$PTNT,HPR*78\r\n", "hmr3300": b"*Q\r\n", "tcm2": b"c?\r\n"}

_NUM = re.compile(r"[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)\Z")


@dataclass(frozen=True)
class CompassReading:
    heading_deg: float  # [0, 360), clockwise from north as compasses report it
    pitch_deg: float | None = None
    roll_deg: float | None = None
    sentence: str = ""  # "HCHDT", "HCHDG", "PTNTHPR", "HMR3300", "TCM2"
    true_north: bool = False  # HDT: corrected for declination; others magnetic
    status: str | None = None  # PTNTHPR heading status letter
    error_code: str | None = None  # TCM2 E field


def nmea_checksum(body: bytes) -> int:
    """XOR of the bytes between '$' and '*'."""
    c = 0
    for b in body:
        c ^= b
    return c


def _with_checksum(body: str) -> bytes:
    return f"${body}*{nmea_checksum(body.encode()):02X}\r\n".encode()


def _num(text: str, name: str, line: bytes) -> float:
    if text == "":
        raise NullFieldError(f"field {name!r} is empty", line)
    if not _NUM.match(text):
        raise UnknownSentence(f"field {name!r}={text!r} is not a number", line)
    return float(text)


def _heading(v: float, line: bytes) -> float:
    if not 0.0 <= v <= 360.0:
        raise RangeError(f"heading {v} outside [0, 360]", line)
    return 0.0 if v == 360.0 else v


def _pitch(v: float | None, line: bytes) -> float | None:
    if v is not None and not -90.0 <= v <= 90.0:
        raise RangeError(f"pitch {v} outside [-90, 90]", line)
    return v


def _roll(v: float | None, line: bytes) -> float | None:
    if v is not None and not -180.0 <= v <= 180.0:
        raise RangeError(f"roll {v} outside [-180, 180]", line)
    return v


def _split_checked(line: bytes) -> str:
    """The body between '$' and '*' after checking the checksum."""
    star = line.rfind(b"*")
    if star < 0:
        raise ChecksumError("sentence has no checksum", line)
    body, cs = line[1:star], line[star + 1 :].strip()
    if not re.fullmatch(rb"[0-9A-Fa-f]{2}", cs):
        raise ChecksumError(f"checksum field {cs!r} is not two hex digits", line)
    if int(cs, 16) != nmea_checksum(body):
        raise ChecksumError(f"checksum {cs.decode()} != computed {nmea_checksum(body):02X}", line)
    try:
        return body.decode("ascii")
    except UnicodeDecodeError:
        raise UnknownSentence("sentence is not ASCII", line) from None


def _parse_nmea(line: bytes) -> CompassReading:
    body = _split_checked(line)
    parts = body.split(",")
    kind = parts[0]
    if kind.endswith("HDT") and len(kind) == 5:
        if len(parts) != 3 or parts[2] != "T":
            raise UnknownSentence("HDT needs 'heading,T'", line)
        return CompassReading(_heading(_num(parts[1], "heading", line), line), sentence=kind, true_north=True)
    if kind.endswith("HDG") and len(kind) == 5:
        if len(parts) != 6:
            raise UnknownSentence(f"HDG needs 5 fields, got {len(parts) - 1}", line)
        h = _num(parts[1], "heading", line)
        for value, hemi, name in ((parts[2], parts[3], "deviation"), (parts[4], parts[5], "variation")):
            if value and hemi not in ("E", "W"):
                raise UnknownSentence(f"{name} direction {hemi!r} is not E or W", line)
            if value:
                _num(value, name, line)
        return CompassReading(_heading(h, line), sentence=kind)
    if kind == "PTNTHPR":
        if len(parts) != 7:
            raise UnknownSentence(f"PTNTHPR needs 6 fields, got {len(parts) - 1}", line)
        statuses = parts[2], parts[4], parts[6]
        for s in statuses:
            if s not in HPR_STATUS:
                raise UnknownSentence(f"status letter {s!r} not one of {''.join(HPR_STATUS)}", line)
        h = _num(parts[1], "heading", line)  # the heading must be there, alarm or not
        pitch = _num(parts[3], "pitch", line) if parts[3] or statuses[1] == "N" else None
        roll = _num(parts[5], "roll", line) if parts[5] or statuses[2] == "N" else None
        return CompassReading(_heading(h, line), _pitch(pitch, line), _roll(roll, line),
                              sentence=kind, status=statuses[0])
    raise UnknownSentence(f"unsupported sentence {kind!r}", line)


_TCM2_FIELD = re.compile(r"([CPRXYZTE])([-+0-9.]*)")


def _parse_tcm2(line: bytes) -> CompassReading:
    body = _split_checked(line)
    tokens = _TCM2_FIELD.findall(body)
    if "".join(k + v for k, v in tokens) != body or not tokens or tokens[0][0] != "C":
        raise UnknownSentence("not a TCM2 $C... sentence", line)
    values: dict[str, str] = {}
    for k, v in tokens:
        if k in values:
            raise UnknownSentence(f"TCM2 field {k!r} repeated", line)
        values[k] = v
    h = _num(values["C"], "heading", line)
    pitch = _num(values["P"], "pitch", line) if "P" in values else None
    roll = _num(values["R"], "roll", line) if "R" in values else None
    return CompassReading(_heading(h, line), _pitch(pitch, line), _roll(roll, line),
                          sentence="TCM2", error_code=values.get("E") or None)


def _parse_csv(line: bytes) -> CompassReading:
    try:
        text = line.decode("ascii")
    except UnicodeDecodeError:
        raise UnknownSentence("line is not ASCII", line) from None
    parts = [p.strip() for p in text.split(",")]
    if len(parts) not in (1, 3):
        raise UnknownSentence(f"HMR3300 line needs 1 or 3 fields, got {len(parts)}", line)
    h = _num(parts[0], "heading", line)
    pitch = _num(parts[1], "pitch", line) if len(parts) == 3 else None
    roll = _num(parts[2], "roll", line) if len(parts) == 3 else None
    return CompassReading(_heading(h, line), _pitch(pitch, line), _roll(roll, line), sentence="HMR3300")


def parse_sentence(line: bytes, fmt: str = "auto") -> CompassReading:
    """One line (CR/LF removed) to a reading; raises a CompassError subclass."""
    if fmt not in FORMATS:
        raise ValueError(f"compass format {fmt!r} not one of {FORMATS}")
    line = line.strip()
    is_tcm2 = line.startswith(b"$C")
    is_nmea = line.startswith(b"$") and not is_tcm2
    if is_tcm2 and fmt in ("auto", "tcm2"):
        return _parse_tcm2(line)
    if is_nmea and fmt in ("auto", "hmr3000"):
        return _parse_nmea(line)
    if not line.startswith(b"$") and fmt in ("auto", "hmr3300"):
        if line.startswith(b"#") or line.startswith(b"*"):
            raise UnknownSentence("device reply, not a reading", line)
        return _parse_csv(line)
    raise UnknownSentence(f"not a {fmt} sentence", line)


class CompassDecoder:
    """Bytes in, readings out; resynchronises at the next line after any error."""

    def __init__(self, fmt: str = "auto", max_line: int = DEFAULT_MAX_LINE) -> None:
        if fmt not in FORMATS:
            raise ValueError(f"compass format {fmt!r} not one of {FORMATS}")
        self.format = fmt
        self._framer = LineFramer(max_line)

    def receive_data(self, data: bytes) -> None:
        self._framer.feed(data)

    def next_event(self) -> CompassReading | None:
        line = self._framer.next_nonblank()
        return None if line is None else parse_sentence(line, self.format)


# --- device side ---------------------------------------------------------------


def encode_hdt(heading: float) -> bytes:
    return _with_checksum(f"HCHDT,{heading:.1f},T")


def encode_hdg(heading: float, deviation: float = 0.0, variation: float = 0.0) -> bytes:
    dev = f"{abs(deviation):.1f},{'E' if deviation >= 0 else 'W'}"
    var = f"{abs(variation):.1f},{'E' if variation >= 0 else 'W'}"
    return _with_checksum(f"HCHDG,{heading:.1f},{dev},{var}")


def encode_hpr(heading: float, pitch: float = 0.0, roll: float = 0.0, status: str = "N") -> bytes:
    return _with_checksum(f"PTNTHPR,{heading:.1f},{status},{pitch:.1f},N,{roll:.1f},N")


def encode_hmr3300(heading: float, pitch: float = 0.0, roll: float = 0.0) -> bytes:
    return f"{heading:.1f}, {pitch:.1f}, {roll:.1f}\r\n".encode()


def encode_tcm2(heading: float, pitch: float = 0.0, roll: float = 0.0, error: str = "000") -> bytes:
    return _with_checksum(f"C{heading:.1f}P{pitch:.1f}R{roll:.1f}E{error}")


def encode(fmt: str, heading: float, pitch: float = 0.0, roll: float = 0.0) -> bytes:
    """The device's usual sentence for ``fmt`` (HMR3000: PTNTHPR)."""
    if fmt == "hmr3000":
        return encode_hpr(heading, pitch, roll)
    if fmt == "hmr3300":
        return encode_hmr3300(heading, pitch, roll)
    if fmt == "tcm2":
        return encode_tcm2(heading, pitch, roll)
    raise ValueError(f"compass format {fmt!r} not one of hmr3000, hmr3300, tcm2")
