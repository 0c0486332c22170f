"""Sans-IO codecs for robotd: bytes in, typed replies or typed errors out.

Nothing here opens a port or reads a clock (no pyserial import), so every
codec is tested with plain byte strings. Floors above: ``drivers`` (I/O),
``sim_backend`` (emulators), ``robotd`` (the daemon).
"""

from .errors import (
    ArgumentError,
    ChecksumError,
    CompassError,
    FieldCountError,
    FieldValueError,
    FirmwareError,
    LineTooLong,
    LocalProtocolError,
    NoiseError,
    NullFieldError,
    ProtocolError,
    RangeError,
    UnexpectedReply,
    UnknownSentence,
)
from .profiles import KHEPERA, KOALA, LABO3, PROFILES, Profile, SerialSettings, get_profile

__all__ = [
    "ArgumentError", "ChecksumError", "CompassError", "FieldCountError", "FieldValueError",
    "FirmwareError", "LineTooLong", "LocalProtocolError", "NoiseError", "NullFieldError",
    "ProtocolError", "RangeError", "UnexpectedReply", "UnknownSentence",
    "KHEPERA", "KOALA", "LABO3", "PROFILES", "Profile", "SerialSettings", "get_profile",
]
