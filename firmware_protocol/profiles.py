"""Robot profiles: the numbers that differ between K-Team-style bases, as data.

A profile is everything the codec and the drivers need to know about one kind
of base: how many IR sensors it reports (the field count of ``n``/``o``), where
they look, how far one encoder pulse goes, the wheel base, what one unit of the
``D`` speed command means, its limit, and the serial settings.

Sources (see ``../shared/reference/protocols.md``): Koala geometry from
K-Team's libkorebot and two open drivers (0.045 mm/pulse, 1 speed unit =
4.5 mm/s, wheel base 0.30 m, 38400 baud 8N2); Khepera I/II from RoadNarrows'
driver (0.08 mm/pulse, 8 mm/s per unit, 52.6 mm wheel base, 8 IR sensors).
The Labo3 has no public specification; its profile is an assumption (the
paper's 12 IR sensors, a Koala-like drive) to be calibrated on the real robot.
IR angles other than the Khepera's are approximate layouts, not datasheet
values; override them with :func:`dataclasses.replace` or the config file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

PARITIES = ("N", "E", "O", "M", "S")


@dataclass(frozen=True)
class SerialSettings:
    baudrate: int = 38400
    bytesize: int = 8
    parity: str = "N"
    stopbits: float = 2
    xonxoff: bool = False
    rtscts: bool = False

    def __post_init__(self) -> None:
        if self.baudrate <= 0:
            raise ValueError(f"serial.baudrate={self.baudrate} must be positive")
        if self.bytesize not in (5, 6, 7, 8):
            raise ValueError(f"serial.bytesize={self.bytesize} must be 5, 6, 7 or 8")
        if self.parity not in PARITIES:
            raise ValueError(f"serial.parity={self.parity!r} must be one of {PARITIES}")
        if self.stopbits not in (1, 1.5, 2):
            raise ValueError(f"serial.stopbits={self.stopbits} must be 1, 1.5 or 2")

    @property
    def bits_per_byte(self) -> float:
        """Bits on the wire per byte: start bit + data + parity + stop (8N2 = 11)."""
        return 1 + self.bytesize + (0 if self.parity == "N" else 1) + self.stopbits

    def wire_seconds(self, nbytes: int) -> float:
        return nbytes * self.bits_per_byte / self.baudrate


@dataclass(frozen=True)
class Profile:
    name: str
    ir_count: int
    ir_angles_deg: tuple[float, ...]  # sensor directions, CCW from the robot's front
    mm_per_pulse: float
    wheel_base_m: float
    body_radius_m: float
    speed_unit_mps: float  # what one unit of the D command means
    speed_limit: int  # |D argument| limit, in speed units
    ir_max: int = 1023  # 10-bit A/D
    serial: SerialSettings = field(default_factory=SerialSettings)
    terminator: bytes = b"\r"  # CR; some firmwares want CRLF (K-Team's libkorebot sends it)

    def __post_init__(self) -> None:
        if len(self.ir_angles_deg) != self.ir_count:
            raise ValueError(
                f"profile {self.name!r}: ir_angles_deg has {len(self.ir_angles_deg)} entries, "
                f"ir_count is {self.ir_count}"
            )
        for key in ("mm_per_pulse", "wheel_base_m", "body_radius_m", "speed_unit_mps"):
            if not getattr(self, key) > 0:
                raise ValueError(f"profile {self.name!r}: {key}={getattr(self, key)} must be positive")
        if not 0 < self.speed_limit <= 32767:
            raise ValueError(f"profile {self.name!r}: speed_limit={self.speed_limit} outside 1..32767")
        if self.terminator not in (b"\r", b"\n", b"\r\n"):
            raise ValueError(f"profile {self.name!r}: terminator={self.terminator!r} must be CR, LF or CRLF")

    @property
    def max_speed_mps(self) -> float:
        return self.speed_limit * self.speed_unit_mps

    def mps_to_units(self, v: float) -> int:
        """Wheel speed in m/s to D units (rounded; the caller enforces the limit)."""
        return int(round(v / self.speed_unit_mps))

    def wheel_units(self, left_mps: float, right_mps: float) -> tuple[int, int, bool]:
        """Wheel speeds in m/s to D units within the limit, and whether they had to be scaled.

        Over the limit both wheels are scaled by one factor, so the curvature of the
        path is kept (clipping each wheel alone would change the turn).
        """
        for name, v in (("left_mps", left_mps), ("right_mps", right_mps)):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"set_speed: {name}={v!r} is not a finite number")
        peak = max(abs(left_mps), abs(right_mps))
        scaled = peak > self.max_speed_mps
        if scaled:
            k = self.max_speed_mps / peak
            left_mps, right_mps = left_mps * k, right_mps * k
        lim = self.speed_limit
        return (max(-lim, min(lim, self.mps_to_units(left_mps))),
                max(-lim, min(lim, self.mps_to_units(right_mps))), scaled)

    def units_to_mps(self, units: int) -> float:
        return units * self.speed_unit_mps

    def pulses_to_m(self, pulses: int | float) -> float:
        return pulses * self.mm_per_pulse / 1000.0

    def m_to_pulses(self, metres: float) -> float:
        return metres * 1000.0 / self.mm_per_pulse

    def with_(self, **changes) -> Profile:
        return replace(self, **changes)


def _even(n: int, start: float = 0.0) -> tuple[float, ...]:
    return tuple(((start + 360.0 * i / n + 180.0) % 360.0) - 180.0 for i in range(n))


# Koala: 16 sensors, denser at the front; this layout is approximate.
_KOALA_IR = (90.0, 67.5, 45.0, 30.0, 15.0, 5.0, -5.0, -15.0, -30.0, -45.0, -67.5, -90.0,
             -135.0, -170.0, 170.0, 135.0)

KOALA = Profile(
    name="koala",
    ir_count=16,
    ir_angles_deg=_KOALA_IR,
    mm_per_pulse=0.045,
    wheel_base_m=0.30,
    body_radius_m=0.16,
    speed_unit_mps=0.0045,  # 1 pulse / 10 ms = 0.045 mm / 10 ms
    speed_limit=127,
    serial=SerialSettings(baudrate=38400, stopbits=2),
)

# Labo3: assumed K-Team command family; 12 IR sensors evenly around the body as
# in the paper (section 8: "Obstacles are detected by 12 infra-red sensors").
LABO3 = Profile(
    name="labo3",
    ir_count=12,
    ir_angles_deg=_even(12),
    mm_per_pulse=0.045,
    wheel_base_m=0.26,
    body_radius_m=0.15,
    speed_unit_mps=0.0045,
    speed_limit=127,
    serial=SerialSettings(baudrate=38400, stopbits=2),
)

# Khepera I/II: sensor layout of the Khepera user manual (0 = left ... 5 = right, 6/7 rear).
KHEPERA = Profile(
    name="khepera",
    ir_count=8,
    ir_angles_deg=(90.0, 45.0, 10.0, -10.0, -45.0, -90.0, -170.0, 170.0),
    mm_per_pulse=0.08,
    wheel_base_m=0.0526,
    body_radius_m=0.035,
    speed_unit_mps=0.008,
    speed_limit=127,
    serial=SerialSettings(baudrate=38400, stopbits=2),
)

PROFILES: dict[str, Profile] = {p.name: p for p in (KOALA, LABO3, KHEPERA)}


def get_profile(name: str) -> Profile:
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(f"unknown profile {name!r}; known: {', '.join(sorted(PROFILES))}") from None


def ir_angles_rad(profile: Profile) -> tuple[float, ...]:
    return tuple(math.radians(a) for a in profile.ir_angles_deg)
