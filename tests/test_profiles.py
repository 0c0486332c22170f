import pytest

from firmware_protocol.profiles import KHEPERA, KOALA, LABO3, SerialSettings, get_profile


def test_koala_profile_matches_the_references():
    assert KOALA.ir_count == 16 and KOALA.mm_per_pulse == 0.045
    assert (KOALA.serial.baudrate, KOALA.serial.bytesize, KOALA.serial.parity, KOALA.serial.stopbits) == (
        38400, 8, "N", 2)
    assert KOALA.serial.bits_per_byte == 11
    # One D unit is one pulse per 10 ms.
    assert KOALA.speed_unit_mps == pytest.approx(KOALA.mm_per_pulse / 1000 / 0.01)


def test_labo3_and_khepera_differ_as_data():
    assert LABO3.ir_count == 12 and len(LABO3.ir_angles_deg) == 12
    assert KHEPERA.ir_count == 8 and KHEPERA.speed_unit_mps == pytest.approx(KHEPERA.mm_per_pulse / 10)


def test_unit_conversions_round_trip():
    assert KOALA.mps_to_units(0.1) == 22
    assert KOALA.pulses_to_m(KOALA.m_to_pulses(1.25)) == pytest.approx(1.25)


def test_bad_profile_data_is_named():
    with pytest.raises(ValueError, match="ir_angles_deg has 3 entries"):
        KOALA.with_(ir_angles_deg=(0.0, 1.0, 2.0))
    with pytest.raises(ValueError, match="wheel_base_m"):
        KOALA.with_(wheel_base_m=0)
    with pytest.raises(ValueError, match="serial.stopbits"):
        SerialSettings(stopbits=3)
    with pytest.raises(ValueError, match="unknown profile 'roomba'"):
        get_profile("roomba")
