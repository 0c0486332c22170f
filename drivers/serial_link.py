"""The request/response link over pyserial.

Ports are opened with ``serial.serial_for_url``, so a device path and any
pyserial URL work the same: ``/dev/ttyUSB0``, ``spy:///dev/ttyUSB0?file=x.txt``,
``socket://host:port``, ``rfc2217://host:port``, and our ``replay://log.mcap``
(served by :mod:`sim_backend.protocol_replay`, which registers itself with
pyserial when ``sim_backend`` is imported; nothing here knows of it).

Framing is ours: pyserial's ``inter_byte_timeout`` is ignored on POSIX
(pyserial issue #88), so reads take what has arrived (``in_waiting``, at
least one byte) with a short blocking slice, and the codec finds the lines.
"""

from __future__ import annotations

import serial

from firmware_protocol.profiles import SerialSettings

from .link import Link, TransportError

_STOPBITS = {1: serial.STOPBITS_ONE, 1.5: serial.STOPBITS_ONE_POINT_FIVE, 2: serial.STOPBITS_TWO}
_READ_SLICE = 0.02  # seconds a read blocks at most before the deadline is checked again


def is_url(port: str) -> bool:
    return "://" in port


def open_serial(port: str, settings: SerialSettings, *, exclusive: bool = True) -> serial.SerialBase:
    """Open ``port`` (path or URL) with ``settings``; raises TransportError naming the port."""
    kwargs = dict(
        baudrate=settings.baudrate,
        bytesize=settings.bytesize,
        parity=settings.parity,
        stopbits=_STOPBITS[settings.stopbits],
        xonxoff=settings.xonxoff,
        rtscts=settings.rtscts,
        timeout=_READ_SLICE,
        write_timeout=1.0,
    )
    if exclusive and not is_url(port):
        kwargs["exclusive"] = True  # flock: a second daemon on the same port fails loudly
    try:
        ser = serial.serial_for_url(port, **kwargs)
    except (serial.SerialException, OSError) as e:
        raise TransportError(f"{port}: {e}") from e
    except ValueError as e:  # an unknown URL scheme or a bad setting: a configuration error
        raise ValueError(f"cannot open serial port {port!r}: {e}") from e
    try:
        ser.reset_input_buffer()
    except (serial.SerialException, OSError):
        pass
    return ser


class SerialLink(Link):
    def __init__(self, port: str, settings: SerialSettings | None = None, codec=None, **kwargs) -> None:
        if codec is None:
            from firmware_protocol.koala import KTeamCodec

            codec = KTeamCodec()
        self.port = port
        self.settings = settings or SerialSettings()
        self.exclusive = kwargs.pop("exclusive", True)
        self._ser: serial.SerialBase | None = None
        super().__init__(codec, **kwargs)

    @property
    def name(self) -> str:
        return self.port

    @property
    def serial(self) -> serial.SerialBase | None:
        return self._ser

    def _open_transport(self) -> None:
        self._ser = open_serial(self.port, self.settings, exclusive=self.exclusive)

    def _close_transport(self) -> None:
        ser, self._ser = self._ser, None
        if ser is not None:
            ser.close()

    def _write(self, data: bytes) -> None:
        assert self._ser is not None
        try:
            self._ser.write(data)
        except (serial.SerialException, OSError) as e:
            raise TransportError(str(e)) from e

    def _read(self, timeout: float) -> bytes:
        ser = self._ser
        assert ser is not None
        try:
            waiting = ser.in_waiting
            if waiting or timeout <= 0:
                return ser.read(waiting) if waiting else b""
            # Block for the first byte for at most one slice; the caller loops to its deadline.
            if timeout < _READ_SLICE:
                ser.timeout = timeout
                try:
                    first = ser.read(1)
                finally:
                    ser.timeout = _READ_SLICE
            else:
                first = ser.read(1)
            if not first:
                return b""
            more = ser.in_waiting
            return first + ser.read(more) if more else first
        except (serial.SerialException, OSError) as e:
            raise TransportError(str(e)) from e
