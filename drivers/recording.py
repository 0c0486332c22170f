"""MCAP recording of link traffic (and, later, of everything the daemon logs).

:class:`McapLog` owns one MCAP file: JSON-schema channels (so Foxglove opens
it), zstd compression in small chunks, and a flush at least every
``flush_interval_s`` so that a crash (kill -9, power loss) loses at most that
much: the reader of a cut file recovers every completed chunk. :class:`SerialTap`
is what a link's ``recorder`` attribute takes: every TX and RX chunk of one
port, with its monotonic time, in order on one channel per port (one channel,
so the TX/RX order that replay depends on is the message order).

:func:`read_messages` reads a finished file with its index, and a cut one by
streaming its completed chunks (the Python ``mcap`` reader has no recover mode).
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import re
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import CompressionType, Writer

SERIAL_SCHEMA_NAME = "robotd.SerialChunk"
SERIAL_SCHEMA = {
    "type": "object",
    "title": SERIAL_SCHEMA_NAME,
    "description": "One chunk of bytes written to (tx) or read from (rx) a serial/CAN link.",
    "properties": {
        "port": {"type": "string"},
        "direction": {"type": "string", "enum": ["tx", "rx"]},
        "monotonic_ns": {"type": "integer"},
        "data": {"type": "string", "contentEncoding": "base64"},
    },
    "required": ["port", "direction", "monotonic_ns", "data"],
}


def serial_topic(port_name: str) -> str:
    return "/serial/" + re.sub(r"[^A-Za-z0-9_.-]+", "_", port_name).strip("_")


class McapLog:
    def __init__(
        self,
        path: str | os.PathLike,
        *,
        chunk_size: int = 16 * 1024,
        flush_interval_s: float = 1.0,
        profile: str = "robotd",
    ) -> None:
        self.path = os.fspath(path)
        self._file = open(self.path, "wb")  # noqa: SIM115 - owned until close()
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile=profile, library="robotd")
        self._lock = threading.Lock()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self.flush_interval_s = flush_interval_s
        self._last_flush = time.monotonic()
        self.closed = False
        self.messages = 0
        # A write that fails (disk full, file size limit, I/O error) ends the recording, not the caller: the
        # error is kept here for the owner to report, later writes are dropped, and what was flushed stays a
        # valid prefix of an MCAP file (``robotd log recover`` makes it an indexed file again).
        self.error: OSError | None = None

    def _fail(self, e: OSError) -> None:
        self.error, self.closed = e, True
        with contextlib.suppress(OSError):
            self._file.close()

    def channel(self, topic: str, schema_name: str, schema: dict | str, *, schema_encoding: str = "jsonschema",
                message_encoding: str = "json") -> int:
        """A channel (once per topic). ``schema``: a JSON Schema (dict), or the schema's text in
        ``schema_encoding`` (e.g. ``ros2msg`` with ``message_encoding="cdr"``)."""
        with self._lock:
            if topic in self._channels:
                return self._channels[topic]
            sid = self._schemas.get(schema_name)
            if sid is None:
                data = json.dumps(schema).encode() if isinstance(schema, dict) else schema.encode()
                sid = self._writer.register_schema(schema_name, schema_encoding, data)
                self._schemas[schema_name] = sid
            cid = self._writer.register_channel(topic, message_encoding, sid)
            self._channels[topic] = cid
            self._seq[cid] = 0
            return cid

    def write(self, channel_id: int, message: dict | bytes, log_time_ns: int | None = None) -> None:
        """``message``: a dict for a JSON channel, or the encoded bytes for any other."""
        data = message if isinstance(message, bytes) else json.dumps(message, separators=(",", ":")).encode()
        t = time.time_ns() if log_time_ns is None else log_time_ns
        with self._lock:
            if self.closed:
                return
            self._seq[channel_id] += 1
            try:
                self._writer.add_message(channel_id, log_time=t, data=data, publish_time=t,
                                         sequence=self._seq[channel_id])
                self.messages += 1
                now = time.monotonic()
                if now - self._last_flush >= self.flush_interval_s:
                    self._flush_locked(now)
            except OSError as e:
                self._fail(e)

    def _flush_locked(self, now: float) -> None:
        self._writer.flush()  # closes the open chunk and writes it out
        self._file.flush()
        self._last_flush = now

    def flush(self) -> None:
        with self._lock:
            if not self.closed:
                try:
                    self._flush_locked(time.monotonic())
                except OSError as e:
                    self._fail(e)

    def add_metadata(self, name: str, values: dict[str, object]) -> None:
        with self._lock:
            if not self.closed:
                try:
                    self._writer.add_metadata(name, {k: v if isinstance(v, str) else json.dumps(v)
                                                     for k, v in values.items()})
                except OSError as e:
                    self._fail(e)

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        now = time.time_ns()
        with self._lock:
            if not self.closed:
                try:
                    self._writer.add_attachment(now, now, name, media_type, data)
                except OSError as e:
                    self._fail(e)

    def close(self) -> None:
        with self._lock:
            if self.closed:
                return
            try:
                self._writer.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
            except OSError as e:
                self._fail(e)
                return
            self.closed = True
            self._file.close()

    def __enter__(self) -> McapLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class SerialTap:
    """A link recorder: ``link.recorder = SerialTap(log, link.name)``."""

    def __init__(self, log: McapLog, port_name: str) -> None:
        self.log = log
        self.port_name = port_name
        self.topic = serial_topic(port_name)
        self._cid = log.channel(self.topic, SERIAL_SCHEMA_NAME, SERIAL_SCHEMA)

    def record(self, direction: str, data: bytes) -> None:
        self.log.write(self._cid, {
            "port": self.port_name,
            "direction": direction,
            "monotonic_ns": time.monotonic_ns(),
            "data": base64.b64encode(data).decode("ascii"),
        })


def record_link(link, log: McapLog) -> SerialTap:
    tap = SerialTap(log, link.name)
    link.recorder = tap
    return tap


@dataclass(frozen=True)
class LoggedMessage:
    topic: str
    schema: str
    log_time_ns: int
    data: dict


def read_messages(path: str | os.PathLike, topics: Iterable[str] | None = None) -> Iterator[LoggedMessage]:
    """Messages of a finished *or cut* MCAP file, in file order (which is write order here).

    Streaming the records (rather than using the summary index) reads a file that
    was never finished up to its last completed chunk, then stops.
    """
    topics = list(topics) if topics is not None else None
    with open(path, "rb") as f:
        reader = NonSeekingReader(f)
        try:
            for schema, channel, msg in reader.iter_messages(topics=topics, log_time_order=False):
                yield LoggedMessage(channel.topic, schema.name if schema else "", msg.log_time, json.loads(msg.data))
        except (McapError, EOFError):
            return  # a cut file ends inside an unfinished chunk


def read_metadata(path: str | os.PathLike) -> dict[str, dict[str, str]]:
    with open(path, "rb") as f:
        return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}


def serial_records(path: str | os.PathLike, topic: str | None = None) -> list[tuple[str, bytes]]:
    """The (direction, bytes) chunks of one port's channel, in order."""
    msgs = [m for m in read_messages(path) if m.schema == SERIAL_SCHEMA_NAME]
    topics = sorted({m.topic for m in msgs})
    if topic is None:
        if len(topics) != 1:
            raise ValueError(f"{path}: {len(topics)} serial channels ({', '.join(topics) or 'none'}); "
                             "choose one with ?topic=")
        topic = topics[0]
    elif topic not in topics:
        raise ValueError(f"{path}: no serial channel {topic!r}; channels: {', '.join(topics) or 'none'}")
    return [(m.data["direction"], base64.b64decode(m.data["data"])) for m in msgs if m.topic == topic]
