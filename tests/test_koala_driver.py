"""The real KoalaBase driver against the firmware emulator on a pseudo-terminal."""

import math
import time

import pytest

from drivers import LinkLost, UnsupportedFirmware, open_base
from firmware_protocol import koala as kp
from firmware_protocol.errors import ArgumentError
from firmware_protocol.profiles import KOALA, LABO3
from sim_backend.firmware import Faults
from tests.conftest import wait_until


def commands(dev):
    return [line.decode() for line in dev.received]


def test_connect_probes_stops_and_resets_counters(make_device):
    dev = make_device()
    with open_base("koala", dev.path, deadman_s=None) as base:
        assert commands(dev)[:3] == ["B", "D,0,0", "G,0,0"]
        st = base.status()
        assert st.ok and st.firmware == "6.01/5.02"
    assert commands(dev)[-1] == "D,0,0"


def test_encoders_count_the_commanded_speed_over_time(make_device, clock):
    dev = make_device(clock=clock)
    with open_base("koala", dev.path, deadman_s=None) as base:
        assert base.read_encoders() == (0, 0)
        base.set_speed(0.1, 0.05)
        left_units, right_units = KOALA.mps_to_units(0.1), KOALA.mps_to_units(0.05)
        assert commands(dev)[-1] == f"D,{left_units},{right_units}"
        clock.advance(2.0)
        left, right = base.read_encoders()
        # one D unit = one pulse per 10 ms, so 2 s = 200 periods
        assert (left, right) == (left_units * 200, right_units * 200)
        assert KOALA.pulses_to_m(left) == pytest.approx(0.1 * 2, rel=0.02)
        assert base.read_speed() == (left_units, right_units)
        base.stop()
        clock.advance(1.0)
        assert base.read_encoders() == (left, right)


def test_ir_rises_as_the_robot_nears_a_wall(make_device, clock):
    dev = make_device(clock=clock, pose=(2.0, 1.5, 0.0))  # facing +x, the wall at x = 3
    front = KOALA.ir_angles_deg.index(5.0)
    with open_base("koala", dev.path, deadman_s=None) as base:
        readings = []
        base.set_speed(0.2, 0.2)
        for _ in range(6):
            readings.append(base.read_ir())
            clock.advance(1.0)
        fronts = [r[front] for r in readings]
        assert fronts == sorted(fronts) and fronts[-1] > 500 > fronts[0]
        assert len(readings[0]) == 16 and all(0 <= v <= 1023 for r in readings for v in r)


def test_labo3_reads_twelve_ir_values(make_device):
    dev = make_device(LABO3)
    with open_base("labo3", dev.path, deadman_s=None) as base:
        assert len(base.read_ir()) == 12 and len(base.read_ambient()) == 12


def test_set_speed_rejects_non_finite_and_scales_over_the_limit(make_device):
    dev = make_device()
    with open_base("koala", dev.path, deadman_s=None) as base:
        with pytest.raises(ValueError, match="left_mps=nan"):
            base.set_speed(math.nan, 0.0)
        base.set_speed(2 * KOALA.max_speed_mps, KOALA.max_speed_mps)  # curvature kept: 2:1
        assert commands(dev)[-1] == "D,127,64"
        assert base.status().counters["clamped"] == 1
        with pytest.raises(ArgumentError, match="'led'=9"):
            base.request(kp.command("L", 9, 1))


def test_deadman_stops_a_base_left_without_commands(make_device, clock):
    dev = make_device(clock=clock)
    with open_base("koala", dev.path, deadman_s=0.2) as base:
        base.set_speed(0.1, 0.1)
        assert wait_until(lambda: commands(dev)[-1] == "D,0,0", timeout=3.0)
        assert dev.firmware.body.speed_units == (0, 0)
        # (counted once the firmware's reply is read: the emulator logs the command before it answers, so a loaded
        # machine can show "D,0,0" here a moment before the count; 2026-12-25, tests run two at a time)
        assert wait_until(lambda: base.status().counters["deadman_stops"] == 1, timeout=3.0)
        # and it keeps quiet while the robot stands still
        n = len(dev.received)
        time.sleep(0.5)
        assert len(dev.received) == n


def test_deadman_does_not_fire_while_commands_keep_coming(make_device):
    dev = make_device()
    with open_base("koala", dev.path, deadman_s=1.0) as base:  # 20x the gap between commands
        for _ in range(12):
            base.set_speed(0.05, 0.05)
            time.sleep(0.05)
        assert "D,0,0" not in commands(dev)[3:]
        assert base.status().counters["deadman_stops"] == 0


def test_noise_is_survived_and_counted(make_device):
    dev = make_device(faults=Faults(noise_probability=0.3, seed=7))
    with open_base("koala", dev.path, deadman_s=None, retries=5) as base:
        for _ in range(100):
            base.set_speed(0.05, 0.05)
            assert len(base.read_ir()) == 16
        c = base.status().counters
    assert c["corrupt"] > 10 and c["failures"] == 0
    assert c["retries"] >= c["corrupt"]


def test_a_hung_base_is_declared_lost_and_stopped_blind(make_device):
    dev = make_device()
    events = []
    with open_base("koala", dev.path, deadman_s=None, listener=lambda e, d: events.append(e)) as base:
        base.set_speed(0.1, 0.1)
        dev.mute("tx_broken")  # the base still hears us, but its replies are lost
        # The loss is declared by the request that meets silence, after at most (retries + 1) per-request
        # deadlines, which the link enforces: within the 0.5 s the issue allows.
        assert base.link.timeout * (base.link.retries + 1) <= 0.5
        t0 = time.monotonic()
        with pytest.raises(LinkLost):
            base.read_encoders()
        assert time.monotonic() - t0 < 3.0  # only a guard against a hang
        # ... and the same request wrote D,0,0 blind before raising
        assert wait_until(lambda: dev.firmware.body.speed_units == (0, 0))
        assert commands(dev)[-1] == "D,0,0" and base.status().counters["blind_stops"] == 1
        assert "base_lost" in events and not base.status().ok
        # during back-off nothing is written: no busy loop against a dead base
        sent = base.status().counters["sent"]
        with pytest.raises(LinkLost):
            base.read_encoders()
        assert base.status().counters["sent"] == sent
        dev.unmute()
        assert wait_until(lambda: _try(base.read_encoders), timeout=3.0)
        assert base.status().ok and base.status().counters["reconnects"] == 1
        assert "base_recovered" in events
        assert "B" in commands(dev)[-6:]  # the handshake ran again


def _try(fn):
    try:
        fn()
        return True
    except LinkLost:
        return False


def test_unplug_and_replug_reconnects_by_path(make_device):
    dev = make_device()
    with open_base("koala", dev.path, deadman_s=None) as base:
        base.set_speed(0.05, 0.05)
        dev.unplug()
        with pytest.raises(LinkLost, match="failed"):
            base.read_encoders()
        assert not base.status().ok
        with pytest.raises(LinkLost, match="next attempt"):
            base.read_encoders()
        dev.replug()
        assert wait_until(lambda: _try(base.read_encoders), timeout=5.0)
        st = base.status()
        assert st.ok and st.counters["reconnects"] == 1 and st.counters["lost"] == 1
        # after a reconnection the handshake stops the motors before anything else moves them
        after = commands(dev)
        assert after[after.index("B"):][:2] == ["B", "D,0,0"]
    assert commands(dev)[-1] == "D,0,0"


def test_close_after_n_commands_fault_is_an_unplug(make_device):
    dev = make_device(faults=Faults(close_after_commands=6))
    with open_base("koala", dev.path, deadman_s=None) as base:
        base.read_encoders()
        base.read_encoders()
        base.read_encoders()  # the 6th command: answered, then the pty closes
        with pytest.raises(LinkLost):
            base.read_ir()
        assert dev.unplugs == 1


def test_a_koala_2_5_is_refused_with_its_reply(make_device):
    dev = make_device(version=("A-02", "1.0"))
    base = open_base("koala", dev.path, deadman_s=None)
    with pytest.raises(UnsupportedFirmware, match="A-02"):
        base.connect()
    base.close()


def test_missing_port_is_lost_not_a_crash(tmp_path):
    base = open_base("koala", str(tmp_path / "nope"), deadman_s=None)
    with pytest.raises(LinkLost, match="cannot open"):
        base.connect()
    base.close()


def test_unknown_url_scheme_is_a_clear_error():
    base = open_base("koala", "nosuch://x", deadman_s=None)
    with pytest.raises(ValueError, match="nosuch"):
        base.connect()


def test_spy_url_wraps_the_port(make_device, tmp_path):
    dev = make_device()
    log = tmp_path / "spy.txt"
    with open_base("koala", f"spy://{dev.tty_name}?file={log}", deadman_s=None) as base:
        base.read_encoders()
    tx = [line for line in log.read_text().splitlines() if " TX " in line]
    assert tx[0].split()[3:5] == ["42", "0D"]  # B\r: the spy saw the probe go out
    assert tx[-1].split()[3:9] == ["44", "2C", "30", "2C", "30", "0D"]  # and D,0,0\r last


def test_a_handshake_garbled_by_line_noise_is_tried_again_until_the_start_deadline(make_device):
    """Issue 10.5: with noise before most replies, each request's own retries are not enough at start-up
    (``D,0,0 failed after 3 attempt(s)``); the handshake is tried again until the start timeout."""
    from drivers import RequestFailed

    dev = make_device(faults=Faults(noise_probability=0.8, seed=3))
    failed_at_once = 0
    for _ in range(3):  # the control: no time to try again -> the start fails, as it did
        base = open_base("koala", dev.path, deadman_s=None)
        try:
            base.connect(start_timeout_s=0.0)
        except RequestFailed:
            failed_at_once += 1
        base.close()
    assert failed_at_once >= 2
    for _ in range(3):
        retries: list[tuple[int, float]] = []
        base = open_base("koala", dev.path, deadman_s=None)
        base.connect(start_timeout_s=30.0, on_retry=lambda n, left, e, r=retries: r.append((n, left)))
        assert base.firmware == "6.01/5.02" and base.status().ok
        assert all(0 < left <= 30.0 for _, left in retries)
        base.close()
    assert commands(dev).count("G,0,0") >= 3  # every start ended with its counters zeroed


def test_after_a_replug_the_handshake_is_the_first_thing_sent(make_device):
    """Issue 10.7: the new session starts with B then D,0,0 (it used to start with the caller's H)."""
    dev = make_device()
    with open_base("koala", dev.path, deadman_s=None) as base:
        base.set_speed(0.05, 0.05)
        dev.unplug()
        with pytest.raises(LinkLost):
            base.read_encoders()
        n = len(dev.received)
        dev.replug()
        assert wait_until(lambda: _try(base.read_encoders), timeout=5.0)
        assert commands(dev)[n:][:2] == ["B", "D,0,0"]


def test_counters_restarted_by_a_power_cycle_do_not_move_the_robot(make_device):
    """Issue 10.7: unplug, the base reboots (counters back to 0), replug: the count carries on."""
    events = []
    dev = make_device(room=(20.0, 20.0))
    with open_base("koala", dev.path, deadman_s=None, listener=lambda e, d: events.append(e)) as base:
        base.set_speed(0.2, 0.2)
        time.sleep(1.0)
        base.set_speed(0.0, 0.0)
        before = base.read_encoders()
        assert before[0] > 1000  # it moved (0.045 mm a pulse)
        dev.unplug()
        with pytest.raises(LinkLost):
            base.read_encoders()
        dev.firmware.reboot()
        dev.replug()
        assert wait_until(lambda: _try(base.read_encoders), timeout=5.0)
        after = base.read_encoders()
        assert abs(after[0] - before[0]) < 200 and "base_counters_reset" in events
        base.set_speed(0.1, 0.1)
        time.sleep(0.3)
        assert base.read_encoders()[0] > after[0] + 100  # and counting goes on from there


def test_encoder_counters_wrapping_at_32_bits_keep_counting(make_device):
    dev = make_device(room=(20.0, 20.0))
    with open_base("koala", dev.path, deadman_s=None) as base:
        base.reset_encoders(2**31 - 3000, 2**31 - 3000)
        start = base.read_encoders()
        base.set_speed(0.2, 0.2)
        seen = [start[0]]
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            seen.append(base.read_encoders()[0])
        base.set_speed(0.0, 0.0)
        assert dev.firmware.counters()[0] < 0  # the ROM's counter wrapped ...
        assert seen[-1] > 2**31 and all(b >= a for a, b in zip(seen, seen[1:], strict=False))  # ... ours did not


def test_a_robot_that_drove_through_count_zero_in_an_outage_is_not_taken_for_a_reset(make_device):
    """Counters that kept counting and crossed 0 during the outage are a movement, not a restart."""
    events = []
    dev = make_device(room=(20.0, 20.0))
    with open_base("koala", dev.path, deadman_s=None, listener=lambda e, d: events.append(e)) as base:
        base.reset_encoders(-3000, -3000)
        before = base.read_encoders()
        base.set_speed(0.2, 0.2)  # ~4,400 pulses a second: through 0 and well past it while unplugged
        dev.unplug()
        with pytest.raises(LinkLost):
            base.read_encoders()
        time.sleep(1.0)
        dev.replug()
        assert wait_until(lambda: _try(base.read_encoders), timeout=5.0)
        after = base.read_encoders()
        base.set_speed(0.0, 0.0)
    assert after[0] - before[0] > 3000 and "base_counters_reset" not in events
