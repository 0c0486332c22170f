"""pyserial handler for ``replay://PATH.mcap[?topic=/serial/NAME]`` (see :mod:`sim_backend.replay`).

pyserial imports ``<package>.protocol_<scheme>`` for every package in
``serial.protocol_handler_packages``; importing :mod:`sim_backend` appends ours.
"""

from __future__ import annotations

import os
import threading
import time
from urllib.parse import parse_qs

import serial
from serial.serialutil import PortNotOpenError, SerialBase

from drivers.recording import serial_records

from .replay import ReplayDivergence, ReplayExhausted, ReplayScript

__all__ = ["ReplayDivergence", "ReplayExhausted", "Serial"]


def parse_url(url: str) -> tuple[str, str | None]:
    if not url.lower().startswith("replay://"):
        raise serial.SerialException(f"expected a replay:// URL, got {url!r}")
    rest = url[len("replay://") :]
    path, _, query = rest.partition("?")
    opts = {k: v[-1] for k, v in parse_qs(query).items()}
    unknown = set(opts) - {"topic"}
    if unknown:
        raise ValueError(f"replay URL {url!r}: unknown option(s) {sorted(unknown)} (known: topic)")
    if not path:
        raise ValueError(f"replay URL {url!r} names no file")
    return path, opts.get("topic")


class Serial(SerialBase):
    """A serial port whose far end is a recording."""

    def open(self) -> None:
        if self._port is None:
            raise serial.SerialException("Port must be configured before it can be used.")
        if self.is_open:  # type: ignore[has-type]  # set by SerialBase.__init__
            raise serial.SerialException("Port is already open.")
        path, topic = parse_url(self._port)
        if not os.path.exists(path):
            raise serial.SerialException(f"replay file {path!r} does not exist")
        self.script = ReplayScript(serial_records(path, topic))
        self._lock = threading.Lock()
        self.is_open = True

    def close(self) -> None:
        self.is_open = False

    def _reconfigure_port(self) -> None:
        pass  # baud rate and framing mean nothing to a recording

    @property
    def in_waiting(self) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        with self._lock:
            return self.script.available()

    def read(self, size: int = 1) -> bytes:
        if not self.is_open:
            raise PortNotOpenError()
        with self._lock:
            data = self.script.read(size)
        if not data and self._timeout:
            # Nothing was recorded here until the driver writes again: wait as a real
            # port would (the original driver timed out at this point too).
            time.sleep(self._timeout)
        return data

    def write(self, data: bytes) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        with self._lock:
            self.script.write(bytes(data))
        return len(data)

    def reset_input_buffer(self) -> None:
        pass  # in the recording, what the reset dropped was never read, so it is not there

    def reset_output_buffer(self) -> None:
        pass

    def flush(self) -> None:
        pass
