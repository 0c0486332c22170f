"""The K-Team ASCII protocol on CAN: how a line is laid out in frames (sans-IO).

A frame's data is a slice of the same ASCII bytes the serial link carries: a
line is cut into consecutive classic frames of at most 8 bytes, DLC = slice
length, the terminator inside the last one. Nothing else is added: CAN keeps
the order of frames on one ID, and the codec finds the lines exactly as on
serial. IDs up to 0x7FF are standard (11-bit) unless told otherwise.
"""

from __future__ import annotations

MAX_STD_ID = 0x7FF
MAX_EXT_ID = 0x1FFFFFFF
CLASSIC_DLC = 8


def check_id(name: str, value: int) -> int:
    if not 0 <= value <= MAX_EXT_ID:
        raise ValueError(f"CAN {name}=0x{value:X} outside 0..0x{MAX_EXT_ID:X}")
    return value


def is_extended(arbitration_id: int, extended: bool | None = None) -> bool:
    return arbitration_id > MAX_STD_ID if extended is None else extended


def slices(data: bytes) -> list[bytes]:
    """``data`` cut into the payloads of consecutive classic frames."""
    return [data[i : i + CLASSIC_DLC] for i in range(0, len(data), CLASSIC_DLC)]
