"""The request/response link over CAN (python-can), for bases or compasses wired on a CAN bus.

Frame layout (documented here, used by both ends):

- The host sends on ``tx_id``, the device answers on ``rx_id`` (11-bit IDs by
  default; 29-bit when an ID exceeds 0x7FF or ``extended=True``). Both come from
  the configuration.
- A frame's data is a slice of the same ASCII bytes the serial link carries
  (``D,10,10\\r``, ``h,120,-118\\r\\n``): a command or reply is cut into
  consecutive classic frames of at most 8 bytes, DLC = slice length, the line
  terminator inside the last one. Nothing else is added: CAN keeps the order of
  frames on one ID, and the codec finds the lines exactly as on serial.

The link is tested on python-can's ``virtual`` interface (same-process buses on
one channel share traffic). Traffic is loggable: ``log_path`` takes any file
``can.Logger`` knows (``.blf``, ``.asc``, ``.csv``, ``.log``...), readable
back with ``can.LogReader``.
"""

from __future__ import annotations

import time
from typing import Any
from urllib.parse import parse_qs, urlsplit

import can

from firmware_protocol.can_framing import MAX_STD_ID, check_id, is_extended, slices

from .link import Link, TransportError

__all__ = ["MAX_STD_ID", "CanLink", "frames"]

def frames(arbitration_id: int, data: bytes, extended: bool | None = None) -> list[can.Message]:
    """``data`` cut into classic CAN frames on ``arbitration_id`` (the layout: :mod:`firmware_protocol.can_framing`)."""
    ext = is_extended(arbitration_id, extended)
    now = time.time()
    return [can.Message(arbitration_id=arbitration_id, data=chunk, is_extended_id=ext, timestamp=now)
            for chunk in slices(data)]


class CanLink(Link):
    def __init__(
        self,
        interface: str,
        channel: str,
        tx_id: int,
        rx_id: int,
        codec=None,
        *,
        extended: bool | None = None,
        bitrate: int | None = None,
        log_path: str | None = None,
        **kwargs,
    ) -> None:
        if codec is None:
            from firmware_protocol.koala import KTeamCodec

            codec = KTeamCodec()
        self.interface, self.channel = interface, channel
        self.tx_id, self.rx_id = check_id("tx_id", tx_id), check_id("rx_id", rx_id)
        self.extended = extended
        self.bitrate = bitrate
        self.log_path = log_path
        self._bus: can.BusABC | None = None
        self._logger: can.Listener | None = None
        self.log_errors = 0
        super().__init__(codec, **kwargs)

    @classmethod
    def from_url(cls, url: str, codec=None, **kwargs) -> CanLink:
        """``can://INTERFACE/CHANNEL?tx=0x100&rx=0x101[&bitrate=500000][&log=traffic.blf]``."""
        parts = urlsplit(url)
        if parts.scheme != "can" or not parts.netloc or not parts.path.strip("/"):
            raise ValueError(f"CAN port {url!r} is not can://INTERFACE/CHANNEL?tx=ID&rx=ID")
        q = {k: v[-1] for k, v in parse_qs(parts.query).items()}
        for key in q:
            if key not in ("tx", "rx", "bitrate", "log", "extended"):
                raise ValueError(f"CAN port {url!r}: unknown option {key!r} (tx, rx, bitrate, log, extended)")
        try:
            tx, rx = int(q["tx"], 0), int(q["rx"], 0)
        except KeyError as e:
            raise ValueError(f"CAN port {url!r}: option {e.args[0]!r} (an ID) is required") from None
        except ValueError:
            raise ValueError(f"CAN port {url!r}: tx/rx must be integers (0x100 or 256)") from None
        return cls(
            parts.netloc, parts.path.strip("/"), tx, rx, codec,
            bitrate=int(q["bitrate"]) if "bitrate" in q else None,
            log_path=q.get("log"),
            extended=(q["extended"] in ("1", "true")) if "extended" in q else None,
            **kwargs,
        )

    @property
    def name(self) -> str:
        return f"can://{self.interface}/{self.channel}?tx=0x{self.tx_id:X}&rx=0x{self.rx_id:X}"

    def _open_transport(self) -> None:
        kw: dict[str, Any] = {"bitrate": self.bitrate} if self.bitrate else {}
        try:
            bus = can.Bus(interface=self.interface, channel=self.channel, **kw)
        except (can.CanError, OSError) as e:
            raise TransportError(str(e)) from e
        ext = self.rx_id > MAX_STD_ID if self.extended is None else self.extended
        bus.set_filters([{"can_id": self.rx_id, "can_mask": 0x1FFFFFFF if ext else MAX_STD_ID, "extended": ext}])
        self._bus = bus
        if self.log_path and self._logger is None:
            self._logger = can.Logger(self.log_path)

    def _close_transport(self) -> None:
        bus, self._bus = self._bus, None
        if bus is not None:
            bus.shutdown()

    def close(self) -> None:
        super().close()
        if self._logger is not None:
            self._logger.stop()
            self._logger = None

    def _log(self, msg: can.Message) -> None:
        """A failing traffic log must never break the link: count it and go on."""
        if self._logger is None:
            return
        try:
            self._logger.on_message_received(msg)
        except Exception:
            self.log_errors += 1

    def _write(self, data: bytes) -> None:
        assert self._bus is not None
        try:
            for msg in frames(self.tx_id, data, self.extended):
                self._bus.send(msg)
                self._log(msg)
        except can.CanError as e:
            raise TransportError(str(e)) from e

    def _read(self, timeout: float) -> bytes:
        assert self._bus is not None
        out = bytearray()
        try:
            msg = self._bus.recv(timeout=max(timeout, 0.0))
            while msg is not None:
                if msg.arbitration_id == self.rx_id and not msg.is_error_frame:
                    out += msg.data
                    self._log(msg)
                msg = self._bus.recv(timeout=0.0)
        except can.CanError as e:
            raise TransportError(str(e)) from e
        return bytes(out)
