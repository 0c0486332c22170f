"""Line framing shared by the K-Team and compass codecs.

Both protocols are ASCII lines ending in LF (CR before it is optional and
stripped). The framer never raises while buffering; a line longer than
``max_line`` is cut, reported once, and everything up to the next LF is
dropped so that the stream resynchronises there (the idea of h11's
``DEFAULT_MAX_INCOMPLETE_EVENT_SIZE``: never buffer without bound).
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import LineTooLong

DEFAULT_MAX_LINE = 256  # a Koala `n` reply with 16 values is < 90 bytes


@dataclass(frozen=True)
class Line:
    data: bytes  # without CR/LF


@dataclass(frozen=True)
class Overflow:
    data: bytes  # the first max_line bytes of the over-long line


class LineFramer:
    def __init__(self, max_line: int = DEFAULT_MAX_LINE, terminators: bytes = b"\n") -> None:
        if max_line < 8:
            raise ValueError(f"max_line={max_line} is too small to hold a reply")
        self.max_line = max_line
        self._terminators = terminators
        self._buf = bytearray()
        self._discarding = False  # inside an over-long line: drop until the next terminator

    @property
    def buffered(self) -> int:
        return len(self._buf)

    def feed(self, data: bytes) -> None:
        self._buf += data

    def clear(self) -> bytes:
        """Drop whatever is buffered (returns it, e.g. to count it as corrupt)."""
        rest = bytes(self._buf)
        self._buf.clear()
        return rest

    def _find_terminator(self) -> int:
        positions = [p for p in (self._buf.find(t) for t in self._terminators) if p >= 0]
        return min(positions) if positions else -1

    def next_line(self) -> Line | Overflow | None:
        """The next complete line, an Overflow report, or None if more bytes are needed."""
        while True:
            end = self._find_terminator()
            if self._discarding:
                if end < 0:
                    self._buf.clear()
                    return None
                del self._buf[: end + 1]
                self._discarding = False
                continue
            if end < 0:
                if len(self._buf) > self.max_line:
                    cut = bytes(self._buf[: self.max_line])
                    self._buf.clear()
                    self._discarding = True
                    return Overflow(cut)
                return None
            raw = bytes(self._buf[:end])
            del self._buf[: end + 1]
            if len(raw) > self.max_line:
                return Overflow(raw[: self.max_line])
            return Line(raw.rstrip(b"\r").lstrip(b"\r"))

    def next_nonblank(self) -> bytes | None:
        """The next line that holds something; raises LineTooLong for an over-long one.

        Blank lines are skipped: firmwares echo CRLF, and the terminator may be CRLF.
        """
        while True:
            item = self.next_line()
            if item is None:
                return None
            if isinstance(item, Overflow):
                raise LineTooLong(f"line longer than {self.max_line} bytes", item.data)
            if item.data.strip():
                return item.data
