"""The compass driver on a pty served by the compass emulator."""

import pytest

from drivers.compass import Compass
from firmware_protocol.profiles import SerialSettings
from sim_backend.firmware import PtyCompass
from tests.conftest import wait_until


@pytest.fixture
def pty_compass(tmp_path):
    made = []

    def make(fmt="hmr3000", heading=lambda: 123.4, rate_hz=20.0):
        dev = PtyCompass(fmt, heading, rate_hz, link_path=str(tmp_path / f"compass{len(made)}")).start()
        made.append(dev)
        return dev

    yield make
    for d in made:
        d.stop()


@pytest.mark.parametrize("fmt", ["hmr3000", "hmr3300", "tcm2"])
def test_streaming_compass_in_every_format(pty_compass, fmt):
    dev = pty_compass(fmt)
    with Compass(dev.path, fmt) as compass:
        sample = compass.read(timeout=2.0)
        assert sample is not None and sample.reading.heading_deg == pytest.approx(123.4)
        assert wait_until(lambda: compass.status().ok)


def test_auto_format_detection(pty_compass):
    dev = pty_compass("tcm2")
    with Compass(dev.path, "auto") as compass:
        assert compass.read(timeout=2.0).reading.sentence == "TCM2"


def test_polled_compass_answers_each_poll(pty_compass):
    heading = iter(range(10, 3600, 10))
    dev = pty_compass("hmr3000", heading=lambda: float(next(heading)), rate_hz=None)
    with Compass(dev.path, "hmr3000", mode="poll") as compass:
        assert wait_until(lambda: compass._writer is not None)
        got = [compass.read(timeout=1.0).reading.heading_deg for _ in range(3)]
        assert got == [10.0, 20.0, 30.0]
        assert compass.counters.polls == 3


def test_bad_checksums_are_counted_not_raised(pty_compass):
    dev = pty_compass("hmr3000")
    with Compass(dev.path, "hmr3000") as compass:
        assert wait_until(lambda: compass.counters.sentences >= 1)  # connected: nothing is lost from here
        dev.corrupt_next = 5
        assert wait_until(lambda: dev.corrupt_next == 0)
        good = compass.counters.sentences
        assert wait_until(lambda: compass.counters.sentences >= good + 2)
        assert compass.counters.checksum_errors == 5


def test_unplugged_compass_is_reported_and_reconnects(pty_compass):
    dev = pty_compass("hmr3300")
    with Compass(dev.path, "hmr3300", stale_s=0.5) as compass:
        assert wait_until(lambda: compass.status().ok)
        dev.unplug()
        assert wait_until(lambda: not compass.status().ok)
        assert compass.counters.lost == 1
        dev.replug()
        assert wait_until(lambda: compass.status().ok and compass.counters.reconnects == 1, timeout=5.0)


def test_silent_compass_goes_stale(pty_compass):
    dev = pty_compass("hmr3000")
    with Compass(dev.path, "hmr3000", stale_s=0.3) as compass:
        assert wait_until(lambda: compass.status().ok)
        dev.mute()
        assert wait_until(lambda: "no valid sentence" in compass.status().reason)


def test_bad_options_are_named():
    with pytest.raises(ValueError, match="'kvh'"):
        Compass("/dev/null", "kvh")
    with pytest.raises(ValueError, match="mode 'poll' needs a format"):
        Compass("/dev/null", "auto", mode="poll")
    with pytest.raises(ValueError, match="serial.parity"):
        SerialSettings(parity="X")


def test_compass_on_can(tmp_path):
    import uuid

    import can

    from drivers.can_link import frames
    from firmware_protocol import compass as cp

    channel = f"compass-{uuid.uuid4().hex[:8]}"
    device = can.Bus(interface="virtual", channel=channel)
    try:
        with Compass(f"can://virtual/{channel}?tx=0x300&rx=0x301", "hmr3000") as compass:
            assert wait_until(lambda: compass._writer is not None)
            for m in frames(0x301, cp.encode_hdt(271.5)):
                device.send(m)
            assert wait_until(lambda: compass.latest() is not None)
            assert compass.latest().reading.heading_deg == 271.5
    finally:
        device.shutdown()
