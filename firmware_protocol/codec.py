"""The seam between a sans-IO codec and the link that moves its bytes (h11's shape).

:class:`drivers.link.Link` drives any object of this shape; :class:`firmware_protocol.koala.KTeamCodec`
is the one we ship. Bytes in (``receive_data``), typed replies out (``next_event``), bytes to write
from ``send``; nothing here touches a port or a clock.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Codec(Protocol):
    terminator: bytes

    def send(self, cmd: Any) -> bytes:
        """The bytes of ``cmd``; it becomes the pending command."""

    def cancel(self) -> None:
        """Forget the pending command (a timeout): a late reply to it is not taken for the next one."""

    def receive_data(self, data: bytes) -> None:
        """Bytes read from the transport."""

    def discard_buffer(self) -> bytes:
        """Drop (and return) what is buffered: resynchronise after a reconnect."""

    def next_event(self) -> Any | None:
        """The reply to the pending command, ``None`` when more bytes are needed; raises a
        :class:`firmware_protocol.errors.ProtocolError` for a bad line."""
