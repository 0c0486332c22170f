"""Scripted driver sessions, recorded into tests/data/ and replayed by the tests.

The script reacts to what it reads (a Braitenberg-style wall avoider), so its
TX bytes depend on how the driver decoded the RX bytes: a replay that matches
byte for byte shows the decoding is unchanged too.
"""

from __future__ import annotations

import os
from pathlib import Path

DATA = Path(__file__).parent / "data"


def avoid_walls(base, cycles: int = 40, advance=None) -> list[tuple[int, int]]:
    """Drive forward, turning away from the stronger IR side; returns the encoder readings."""
    angles = base.profile.ir_angles_deg
    odometry = []
    for _ in range(cycles):
        ir = base.read_ir()
        left_side = sum(v for v, a in zip(ir, angles, strict=True) if 0 < a < 90)
        right_side = sum(v for v, a in zip(ir, angles, strict=True) if -90 < a < 0)
        turn = max(-0.15, min(0.15, (left_side - right_side) / 4000.0))
        ahead = 0.2 if max(ir) < 600 else 0.0
        base.set_speed(ahead + turn - (0.1 if ahead == 0 else 0), ahead - turn + (0.1 if ahead == 0 else 0))
        odometry.append(base.read_encoders())
        if advance:
            advance(0.1)
    return odometry


def record(name: str, profile: str = "koala", faults=None, cycles: int = 40, pose=(2.2, 1.2, 0.4)) -> Path:
    """Record one session against the emulator (run this module to refresh tests/data)."""
    import tempfile

    from drivers import open_base
    from drivers.recording import McapLog, record_link
    from firmware_protocol.profiles import get_profile
    from sim_backend.body import WorldBody
    from sim_backend.firmware import KTeamFirmware, PtyFirmware
    from tests.conftest import ManualClock

    prof = get_profile(profile)
    clock = ManualClock()
    fw = KTeamFirmware(prof, WorldBody.in_rectangle(prof, pose=pose), clock=clock)
    out = DATA / f"{name}.mcap"
    with tempfile.TemporaryDirectory() as tmp, PtyFirmware(fw, link_path=os.path.join(tmp, "tty"),
                                                           faults=faults) as dev:
        base = open_base(profile, dev.path, deadman_s=None, retries=4)
        log = McapLog(out)
        record_link(base.link, log)
        with base:
            odometry = avoid_walls(base, cycles, clock.advance)
        log.add_metadata("robotd.session", {
            "profile": profile, "cycles": cycles, "odometry": odometry,
            "counters": base.status().counters, "port": "koala",
        })
        log.close()
    return out


if __name__ == "__main__":
    from sim_backend.firmware import Faults

    for path in (
        record("koala_session"),
        record("labo3_session", profile="labo3"),
        record("koala_noisy", faults=Faults(noise_probability=0.25, seed=3)),
    ):
        print(path, path.stat().st_size, "bytes")
