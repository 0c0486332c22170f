"""Serial control-cycle rate: D + H + N through the firmware emulator on a pty.

Figures (medians over --repeats runs of --seconds each):
- throttled: cycles/s with the emulator pacing bytes at 38400 baud 8N2 (11 bits
  a byte), against the bound the bytes on the wire allow: baud / (11 x bytes
  per cycle, TX + RX, counted by the link). Goal: >= 90 % of the bound.
- unthrottled: requests/s through our driver, and the peer figure measured in
  the same run: bare pyserial (write, read_until LF) against the same emulator,
  i.e. what our framing, validation and counters cost.

    python bench/serial_loop.py [--seconds 2] [--repeats 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import serial  # noqa: E402

from drivers import open_base  # noqa: E402
from firmware_protocol.profiles import KOALA  # noqa: E402
from sim_backend.firmware import Faults, KTeamFirmware, PtyFirmware  # noqa: E402


def driver_cycles(dev: PtyFirmware, seconds: float) -> tuple[float, float]:
    """(cycles/s, bytes per cycle) for D+H+N through KoalaBase."""
    with open_base("koala", dev.path, deadman_s=None, timeout=0.5) as base:
        for _ in range(5):  # warm-up
            base.set_speed(0.05, 0.05), base.read_encoders(), base.read_ir()
        c0 = base.status().counters
        n, t0 = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - t0) < seconds:
            base.set_speed(0.05, 0.05)
            base.read_encoders()
            base.read_ir()
            n += 1
        c1 = base.status().counters
    per_cycle = (c1["bytes_tx"] + c1["bytes_rx"] - c0["bytes_tx"] - c0["bytes_rx"]) / n
    return n / elapsed, per_cycle


def bare_pyserial_cycles(dev: PtyFirmware, seconds: float) -> float:
    """The peer: the same three requests with plain pyserial, no codec, no checks."""
    s = KOALA.serial
    with serial.Serial(dev.tty_name, s.baudrate, stopbits=serial.STOPBITS_TWO, timeout=0.5) as ser:
        n, t0 = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - t0) < seconds:
            for cmd in (b"D,11,11\r", b"H\r", b"N\r"):
                ser.write(cmd)
                ser.read_until(b"\n")
            n += 1
    return n / elapsed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args()

    throttled, bounds, per_cycle, fast, peer = [], [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.repeats):
            with PtyFirmware(KTeamFirmware(), link_path=f"{tmp}/slow{i}", faults=Faults(throttle=True)) as dev:
                rate, bpc = driver_cycles(dev, a.seconds)
            throttled.append(rate)
            per_cycle.append(bpc)
            bounds.append(KOALA.serial.baudrate / (KOALA.serial.bits_per_byte * bpc))
            with PtyFirmware(KTeamFirmware(), link_path=f"{tmp}/fast{i}") as dev:
                fast.append(driver_cycles(dev, a.seconds)[0])
                peer.append(bare_pyserial_cycles(dev, a.seconds))

    med = statistics.median
    result = {
        "machine": f"{platform.machine()} {os.cpu_count()} cpu, Python {platform.python_version()}",
        "repeats": a.repeats,
        "seconds_per_run": a.seconds,
        "bytes_per_cycle": round(med(per_cycle), 1),
        "throttled_cycles_per_s": round(med(throttled), 2),
        "wire_bound_cycles_per_s": round(med(bounds), 2),
        "throttled_fraction_of_bound": round(med(t / b for t, b in zip(throttled, bounds, strict=True)), 4),
        "unthrottled_requests_per_s": round(3 * med(fast)),
        "peer_bare_pyserial_requests_per_s": round(3 * med(peer)),
        "driver_over_peer": round(med(fast) / med(peer), 3),
    }
    if a.json:
        print(json.dumps(result))
        return 0
    print(f"serial control cycle D+H+N, Koala profile, {result['machine']}")
    print(f"medians of {a.repeats} runs x {a.seconds} s")
    rows = [
        ("bytes on the wire per cycle (TX+RX)", f"{result['bytes_per_cycle']}"),
        ("throttled 38400 8N2: cycles/s", f"{result['throttled_cycles_per_s']}"),
        ("  bound from bytes on the wire", f"{result['wire_bound_cycles_per_s']}"),
        ("  fraction of bound (goal >= 0.90)", f"{result['throttled_fraction_of_bound']:.3f}"),
        ("unthrottled: requests/s (robotd driver)", f"{result['unthrottled_requests_per_s']}"),
        ("  peer: bare pyserial requests/s", f"{result['peer_bare_pyserial_requests_per_s']}"),
        ("  driver / peer", f"{result['driver_over_peer']:.3f}"),
    ]
    width = max(len(r[0]) for r in rows)
    for k, v in rows:
        print(f"  {k:<{width}}  {v:>10}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
