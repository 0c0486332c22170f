"""The one interface every base backend implements (cf. python-can's ``BusABC``).

Backends: :class:`drivers.koala.KoalaBase`, :class:`~drivers.koala.Labo3Base`
and :class:`~drivers.koala.KheperaBase` on a serial or CAN link; the simulator
and replay backends of ``sim_backend`` serve the same interface. Speeds are
metres per second at the wheel; encoders are pulses as the firmware counts them.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

from firmware_protocol.profiles import Profile


@dataclass(frozen=True)
class BaseStatus:
    ok: bool  # connected and answering
    reason: str = ""  # why not ok
    firmware: str = ""  # "os/protocol" from the B reply
    counters: dict[str, int] = field(default_factory=dict)


class Base(ABC):
    profile: Profile

    @abstractmethod
    def connect(self, start_timeout_s: float = 20.0, on_retry=None) -> None:
        """Open the link, check the firmware, stop the motors, reset counters; a garbled handshake is tried
        again until ``start_timeout_s`` (``on_retry(attempt, seconds_left, error)`` before each try)."""

    @abstractmethod
    def set_speed(self, left_mps: float, right_mps: float) -> None: ...

    @abstractmethod
    def read_encoders(self) -> tuple[int, int]: ...

    @abstractmethod
    def read_ir(self) -> list[int]: ...

    @abstractmethod
    def stop(self) -> None: ...

    @abstractmethod
    def close(self) -> None:
        """Stop the motors (always first), then release the link."""

    @abstractmethod
    def status(self) -> BaseStatus: ...

    def __enter__(self) -> Base:
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()
