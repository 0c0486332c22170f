"""The same K-Team commands over CAN, on python-can's virtual bus."""

import uuid

import can
import pytest

from drivers import LinkLost, open_base
from drivers.can_link import CanLink, frames
from sim_backend.firmware import CanFirmware, KTeamFirmware
from tests.conftest import wait_until


def _answers(base) -> bool:
    try:
        base.read_encoders()
        return True
    except LinkLost:
        return False


@pytest.fixture
def channel():
    # A private virtual bus per test. Letters only: BLF stores the digits of a channel name as a 16-bit number.
    return "robotd-" + "".join(chr(ord("a") + int(c, 16)) for c in uuid.uuid4().hex[:8])


@pytest.fixture
def can_firmware(channel, clock):
    bus = can.Bus(interface="virtual", channel=channel)
    fw = CanFirmware(bus, host_id=0x120, device_id=0x121, firmware=KTeamFirmware(clock=clock)).start()
    yield fw
    fw.stop()
    bus.shutdown()


def test_frames_cut_ascii_into_eight_byte_slices():
    msgs = frames(0x120, b"n,1,2,3,4,5,6,7,8\r\n")
    assert [bytes(m.data) for m in msgs] == [b"n,1,2,3,", b"4,5,6,7,", b"8\r\n"]
    assert all(m.arbitration_id == 0x120 and not m.is_extended_id for m in msgs)
    assert frames(0x18FF0001, b"B\r")[0].is_extended_id


def test_koala_over_can_drives_and_reads(can_firmware, channel, clock, tmp_path):
    log = tmp_path / "traffic.blf"
    url = f"can://virtual/{channel}?tx=0x120&rx=0x121&log={log}"
    with open_base("koala", url, deadman_s=None) as base:
        base.set_speed(0.045, 0.09)
        clock.advance(1.0)
        assert base.read_encoders() == (1000, 2000)
        assert len(base.read_ir()) == 16
        assert base.status().counters["failures"] == 0
        assert base.link.log_errors == 0
    assert can_firmware.firmware.received[-1] == b"D,0,0"
    # the traffic log is a real BLF file that python-can reads back
    ids = [m.arbitration_id for m in can.LogReader(str(log))]
    assert 0x120 in ids and 0x121 in ids
    tx = b"".join(bytes(m.data) for m in can.LogReader(str(log)) if m.arbitration_id == 0x120)
    assert tx.startswith(b"B\rD,0,0\rG,0,0\r") and tx.endswith(b"D,0,0\r")


def test_silent_can_device_is_lost_and_recovers(can_firmware, channel):
    with open_base("koala", f"can://virtual/{channel}?tx=0x120&rx=0x121", deadman_s=None) as base:
        can_firmware.muted = True
        with pytest.raises(LinkLost, match="does not answer"):
            base.read_encoders()
        can_firmware.muted = False
        assert wait_until(lambda: _answers(base), timeout=3.0)
        assert base.status().ok and base.status().counters["reconnects"] == 1


@pytest.mark.parametrize(
    "url,match",
    [
        ("can://virtual/x?rx=0x121", "'tx'"),
        ("can://virtual/x?tx=zz&rx=1", "integers"),
        ("can://virtual?tx=1&rx=2", "INTERFACE/CHANNEL"),
        ("can://virtual/x?tx=1&rx=2&speed=3", "unknown option 'speed'"),
        ("can://virtual/x?tx=0x40000000&rx=2", "tx_id"),
    ],
)
def test_bad_can_urls_name_the_problem(url, match):
    with pytest.raises(ValueError, match=match):
        CanLink.from_url(url)
