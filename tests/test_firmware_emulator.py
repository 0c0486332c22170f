"""The emulator itself: command semantics and fault switches, seen from a raw serial port."""

import socket
import threading
import time

import pytest
import serial

from drivers import LinkLost, open_base
from firmware_protocol.profiles import KOALA
from sim_backend.firmware import Faults, KTeamFirmware
from tests.conftest import wait_until


def raw(dev):
    return serial.Serial(dev.tty_name, 38400, stopbits=2, timeout=0.5)


def test_firmware_answers_the_command_table(make_device, clock):
    dev = make_device(clock=clock)
    with raw(dev) as ser:
        def ask(cmd):
            ser.write(cmd + b"\r")
            return ser.read_until(b"\n")

        assert ask(b"B") == b"b,6.01,5.02\r\n"
        assert ask(b"D,10,-10") == b"d\r\n"
        clock.advance(0.5)
        assert ask(b"H") == b"h,500,-500\r\n"
        assert ask(b"G,7,8") == b"g\r\n" and ask(b"H") == b"h,7,8\r\n"
        assert ask(b"E") == b"e,10,-10\r\n"
        assert ask(b"L,1,2") == b"l\r\n" and dev.firmware.leds[1] == 1
        assert ask(b"M,0").startswith(b"m,")
        assert ask(b"D,200,0") == b"z,Protocol error\r\n"  # out of range on the firmware side too
        assert ask(b"X") == b"z,Protocol error\r\n"
        assert len(ask(b"N").split(b",")) == 17


def test_mute_after_seconds(make_device):
    dev = make_device(faults=Faults(mute_after_s=0.3))
    with raw(dev) as ser:
        ser.write(b"B\r")
        assert ser.read_until(b"\n") == b"b,6.01,5.02\r\n"
        assert wait_until(lambda: dev._is_muted())
        ser.write(b"B\r")
        assert ser.read_until(b"\n") == b""


def test_fixed_noise_precedes_replies(make_device):
    dev = make_device(faults=Faults(noise_probability=1.0, noise=b"\x00\xfe"))
    with raw(dev) as ser:
        ser.write(b"B\r")
        assert ser.read_until(b"\n") == b"\x00\xfeb,6.01,5.02\r\n"


def test_throttled_link_is_never_faster_than_the_wire(make_device):
    """A lower bound only: a slow machine makes it slower, never faster."""
    dev = make_device(faults=Faults(throttle=True))
    n = 20
    with raw(dev) as ser:
        t0 = time.monotonic()
        total = 0
        for _ in range(n):
            ser.write(b"N\r")
            total += 2 + len(ser.read_until(b"\n"))
        elapsed = time.monotonic() - t0
    assert elapsed >= KOALA.serial.wire_seconds(total) * 0.99


def test_driver_over_a_tcp_socket_url():
    """socket://host:port: e.g. a ser2net bridge in front of the robot's serial port."""
    fw = KTeamFirmware()
    srv = socket.create_server(("127.0.0.1", 0))
    port = srv.getsockname()[1]

    def serve():
        conn, _ = srv.accept()
        buf = b""
        with conn:
            while data := conn.recv(1024):
                buf += data
                while b"\r" in buf:
                    line, buf = buf.split(b"\r", 1)
                    conn.sendall(fw.handle_line(line))

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        with open_base("koala", f"socket://127.0.0.1:{port}", deadman_s=None) as base:
            assert len(base.read_ir()) == 16
        assert fw.received[-1] == b"D,0,0"
    finally:
        srv.close()


def test_unplug_without_replug_keeps_failing_without_spinning(make_device):
    dev = make_device()
    with open_base("koala", dev.path, deadman_s=None, backoff_max=0.4) as base:
        dev.unplug()
        failures = 0
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            try:
                base.read_encoders()
            except LinkLost:
                failures += 1
            time.sleep(0.01)
        st = base.status()
        assert not st.ok and st.counters["lost"] == 1 and st.counters["reconnects"] == 0
        # attempts were spaced by the back-off, not made on every call
        assert st.counters["sent"] < 10 < failures


@pytest.mark.parametrize("mode", ["bogus"])
def test_bad_fault_mode_is_named(mode):
    with pytest.raises(ValueError, match="mute_mode"):
        Faults(mute_mode=mode)
