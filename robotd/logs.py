"""Logging for the daemon: ``logging`` on stderr, readable by journald with its levels.

Under systemd (``JOURNAL_STREAM`` set, stderr connected to the journal) each line starts with the
syslog priority in angle brackets (``<4>`` warning, ...), which journald reads as the entry's level
(``SyslogLevelPrefix=yes`` is its default); on a terminal the level is written as a word.

:class:`Throttle` keeps a log from flooding: one line per kind per ``period_s``, and the count of what
it held back (anyone who can reach the command port could otherwise fill the journal).
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from collections.abc import Callable

_PRIORITY = {logging.CRITICAL: 2, logging.ERROR: 3, logging.WARNING: 4, logging.INFO: 6, logging.DEBUG: 7}


class _JsonFormatter(logging.Formatter):
    """One JSON object a line (for log shippers): wall-clock time, level, logger, message."""

    def format(self, record: logging.LogRecord) -> str:
        out = {"t": round(record.created, 3), "level": record.levelname.lower(), "logger": record.name,
               "message": record.getMessage()}
        if record.exc_info:
            out["exception"] = self.formatException(record.exc_info)
        return json.dumps(out)


class _JournalFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        prio = _PRIORITY.get(record.levelno, 6)
        return f"<{prio}>{record.name}: {record.getMessage()}"


def to_journal(stream=None) -> bool:
    """True when ``stream`` (stderr by default) is the journal's stream (systemd sets JOURNAL_STREAM to its
    device:inode)."""
    js = os.environ.get("JOURNAL_STREAM", "")
    stream = stream or sys.stderr
    try:
        st = os.fstat(stream.fileno())
    except (OSError, ValueError, AttributeError):
        return False
    return js == f"{st.st_dev}:{st.st_ino}"


class _Stderr(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is when a record comes (not the one at setup)."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, _value) -> None:
        pass


FORMATS = ("auto", "text", "json", "journal")


def setup(level: int = logging.INFO, fmt: str = "auto") -> None:
    """The ``robotd`` loggers to stderr, once (records still propagate: a host application's handlers
    see them too). ``fmt``: "journal" (``<N>`` priority prefixes), "text" (the level as a word), "json"
    (one object a line), or "auto": journal when stderr is the journal's stream, text otherwise."""
    if fmt not in FORMATS:
        raise ValueError(f"log format {fmt!r} is not one of {FORMATS}")
    log = logging.getLogger("robotd")
    h = next((h for h in log.handlers if isinstance(h, _Stderr)), None)
    if h is None:
        h = _Stderr()
        log.addHandler(h)
    if fmt == "auto":
        fmt = "journal" if to_journal() else "text"
    h.setFormatter({"journal": _JournalFormatter(), "json": _JsonFormatter()}.get(
        fmt, logging.Formatter("%(levelname)s %(name)s: %(message)s")))
    log.setLevel(level)


class Throttle:
    """At most one log line per kind per ``period_s``; the next line says how many were held back."""

    def __init__(self, log: logging.Logger, period_s: float = 60.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.log, self.period_s, self.clock = log, period_s, clock
        self._last: dict[str, float] = {}
        self._held: dict[str, int] = {}

    def warning(self, kind: str, msg: str, *args) -> bool:
        """Log ``msg % args`` unless ``kind`` was logged less than ``period_s`` ago; True if logged."""
        now = self.clock()
        last = self._last.get(kind)
        if last is not None and now - last < self.period_s:
            self._held[kind] = self._held.get(kind, 0) + 1
            return False
        held = self._held.pop(kind, 0)
        self._last[kind] = now
        self.log.warning(msg + (f" ({held} more like it in the last {self.period_s:g} s not logged)" if held else ""),
                         *args)
        return True


def event_level(kind: str) -> int:
    """The log level of an event: faults are warnings, failures to keep data are errors."""
    if kind.endswith("_failed") or kind in ("recording_stopped", "model_unreadable"):
        return logging.ERROR
    if kind.endswith("_lost"):
        return logging.WARNING
    return logging.DEBUG if kind in ("model", "mode") else logging.INFO
