"""robotd's I/O layer: serial and CAN links, K-Team bases, compass, camera.

For scripting a robot::

    from drivers import open_base
    with open_base("koala", "/dev/ttyUSB0") as base:   # connect() ... close() sends D,0,0
        base.set_speed(0.1, 0.1)                        # m/s per wheel
        print(base.read_encoders(), base.read_ir())

``port`` is a device path, any pyserial URL (``socket://``, ``rfc2217://``,
``spy://``, ``replay://log.mcap``), or ``can://INTERFACE/CHANNEL?tx=ID&rx=ID``.
"""

from __future__ import annotations

from dataclasses import replace

from firmware_protocol.koala import KTeamCodec
from firmware_protocol.profiles import get_profile

from .base import Base, BaseStatus
from .errors import BaudMismatch, DriverError, LinkLost, RequestFailed, UnsupportedFirmware
from .koala import BASES, KheperaBase, KoalaBase, KTeamBase, Labo3Base

_LINK_OPTIONS = ("timeout", "retries", "backoff_min", "backoff_max")
_SERIAL_OPTIONS = ("baudrate", "bytesize", "parity", "stopbits", "xonxoff", "rtscts")


def open_link(profile, port: str, **options):
    """A serial or CAN link for ``profile`` on ``port`` (not opened yet)."""
    from .can_link import CanLink
    from .serial_link import SerialLink

    codec = KTeamCodec.for_profile(profile)
    link_kw = {k: options.pop(k) for k in _LINK_OPTIONS if k in options}
    serial_kw = {k: options.pop(k) for k in _SERIAL_OPTIONS if k in options}
    exclusive = options.pop("exclusive", True)
    if options:
        raise TypeError(f"unknown option(s) {sorted(options)}; known: {sorted(_LINK_OPTIONS + _SERIAL_OPTIONS)}")
    if port.startswith("can://"):
        if serial_kw:
            raise TypeError(f"serial option(s) {sorted(serial_kw)} do not apply to a CAN port")
        return CanLink.from_url(port, codec, **link_kw)
    settings = replace(profile.serial, **serial_kw)
    return SerialLink(port, settings, codec, exclusive=exclusive, **link_kw)


def open_base(profile: str, port: str, **options) -> KTeamBase:
    """A base for ``profile`` ("koala", "labo3", "khepera") on ``port``; call ``connect()``
    or use it as a context manager.

    Options: ``deadman_s`` (default 0.5; None disables), ``listener`` (events),
    link options ``timeout``, ``retries``, ``backoff_min``, ``backoff_max``, and
    serial settings ``baudrate``, ``bytesize``, ``parity``, ``stopbits``,
    ``xonxoff``, ``rtscts`` overriding the profile's.
    """
    prof = get_profile(profile)
    base_kw = {k: options.pop(k) for k in ("deadman_s", "listener") if k in options}
    link = open_link(prof, port, **options)
    return BASES[prof.name](link, prof, **base_kw)


__all__ = [
    "Base", "BaseStatus", "DriverError", "KTeamBase", "KheperaBase", "KoalaBase", "Labo3Base",
    "BaudMismatch", "LinkLost", "RequestFailed", "UnsupportedFirmware", "open_base", "open_link",
]
