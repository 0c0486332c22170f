"""Replay of recorded serial traffic: the CI mock of a real base.

``replay://PATH.mcap[?topic=/serial/NAME]`` is a pyserial URL (the handler is
:mod:`sim_backend.protocol_replay`, found through pyserial's
``protocol_handler_packages``). Opened by the real driver, it answers the
driver's TX bytes with the RX bytes that followed them in the recording. If the
driver writes anything other than what was recorded, :class:`ReplayDivergence`
names the record index and the expected and actual bytes.
"""

from __future__ import annotations


class ReplayDivergence(Exception):
    """The driver wrote bytes the recording does not have at this point.

    Deliberately not a ``SerialException``: a link must not mistake it for an
    unplugged port and retry; it is a failed replay.
    """

    def __init__(self, index: int, expected: bytes, actual: bytes, detail: str = "") -> None:
        self.index, self.expected, self.actual = index, expected, actual
        super().__init__(
            f"replay diverged at record {index}: expected {expected!r}, driver wrote {actual!r}"
            + (f" ({detail})" if detail else "")
        )


class ReplayExhausted(ReplayDivergence):
    """The driver kept talking after the last recorded exchange."""


class ReplayScript:
    """The replay state machine: recorded chunks, a cursor, and the rules of what may be read.

    RX chunks become readable once every TX chunk before them has been written,
    so replies never arrive before the command that caused them.
    """

    def __init__(self, records: list[tuple[str, bytes]]) -> None:
        for i, (direction, _) in enumerate(records):
            if direction not in ("tx", "rx"):
                raise ValueError(f"record {i}: direction {direction!r} is not tx/rx")
        self.records = records
        self.index = 0  # the record the cursor is in
        self.offset = 0  # bytes of it already consumed

    @property
    def finished(self) -> bool:
        return self.index >= len(self.records)

    def _advance(self, n: int) -> None:
        self.offset += n
        if self.offset >= len(self.records[self.index][1]):
            self.index += 1
            self.offset = 0

    def write(self, data: bytes) -> None:
        pos = 0
        while pos < len(data):
            if self.finished:
                raise ReplayExhausted(self.index, b"", data[pos:], "the recording has ended")
            direction, chunk = self.records[self.index]
            if direction == "rx":
                # The driver wrote before reading everything the device had sent: in the
                # recording these bytes were still unread, so skip past them as a drained read would.
                self._advance(len(chunk) - self.offset)
                continue
            want = chunk[self.offset :]
            take = min(len(want), len(data) - pos)
            if data[pos : pos + take] != want[:take]:
                raise ReplayDivergence(self.index, want, data[pos:])
            pos += take
            self._advance(take)

    def available(self) -> int:
        n, i, off = 0, self.index, self.offset
        while i < len(self.records) and self.records[i][0] == "rx":
            n += len(self.records[i][1]) - off
            i, off = i + 1, 0
        return n

    def read(self, size: int) -> bytes:
        """Up to ``size`` bytes of the current RX record (one record per call, as they arrived)."""
        if self.finished or self.records[self.index][0] != "rx" or size <= 0:
            return b""
        chunk = self.records[self.index][1][self.offset : self.offset + size]
        self._advance(len(chunk))
        return chunk
