"""Compass sentences: HMR3000 NMEA, HMR3300 CSV, TCM2."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_protocol import compass as cp
from firmware_protocol.errors import (
    ChecksumError,
    CompassError,
    LineTooLong,
    NullFieldError,
    ProtocolError,
    RangeError,
    UnknownSentence,
)


def test_documented_hmr3000_examples():
    hdt = cp.parse_sentence(b"$HCHDT,86.2,T*15")
    assert (hdt.heading_deg, hdt.true_north, hdt.sentence) == (86.2, True, "HCHDT")
    assert cp.parse_sentence(b"$HCHDG,85.8,0.0,E,0.0,E*77").heading_deg == 85.8
    assert cp.POLL["hmr3000"] == b"$PTNT,HPR*%02X\r\n" % cp.nmea_checksum(b"PTNT,HPR")


def test_hpr_with_status_letters():
    line = cp.encode_hpr(85.9, -0.9, 0.8).strip()
    r = cp.parse_sentence(line)
    assert (r.heading_deg, r.pitch_deg, r.roll_deg, r.status) == (85.9, -0.9, 0.8, "N")


def test_hpr_alarm_nulls_the_field_but_not_the_reading():
    body = b"PTNTHPR,10.0,N,,P,2.0,N"
    line = b"$" + body + b"*%02X" % cp.nmea_checksum(body)
    r = cp.parse_sentence(line)
    assert r.heading_deg == 10.0 and r.pitch_deg is None and r.roll_deg == 2.0


@pytest.mark.parametrize(
    "body,error",
    [
        (b"PTNTHPR,,L,1.0,N,2.0,N", NullFieldError),  # heading null: no reading
        (b"PTNTHPR,10.0,N,,N,2.0,N", NullFieldError),  # null with a normal status
        (b"PTNTHPR,10.0,Q,1.0,N,2.0,N", UnknownSentence),
        (b"HCHDT,361.0,T", RangeError),
        (b"HCHDT,-1.0,T", RangeError),
        (b"PTNTHPR,10.0,N,95.0,N,2.0,N", RangeError),
        (b"HCHDT,,T", NullFieldError),
        (b"HCHDT,abc,T", UnknownSentence),
        (b"GPGGA,1,2", UnknownSentence),
    ],
)
def test_bad_nmea_sentences(body, error):
    line = b"$" + body + b"*%02X" % cp.nmea_checksum(body)
    with pytest.raises(error) as e:
        cp.parse_sentence(line)
    assert e.value.data == line


def test_checksum_is_checked():
    with pytest.raises(ChecksumError, match="computed 15"):
        cp.parse_sentence(b"$HCHDT,86.2,T*16")
    with pytest.raises(ChecksumError, match="no checksum"):
        cp.parse_sentence(b"$HCHDT,86.2,T")
    with pytest.raises(ChecksumError):
        cp.parse_sentence(b"$C328.3P28.4R-12.4*00")


def test_tcm2_full_and_partial_sentences():
    body = b"C328.3P28.4R-12.4X55.11Y12.33Z-18.43T22.3E001"
    r = cp.parse_sentence(b"$" + body + b"*%02X" % cp.nmea_checksum(body))
    assert (r.heading_deg, r.pitch_deg, r.roll_deg, r.error_code) == (328.3, 28.4, -12.4, "001")
    r = cp.parse_sentence(cp.encode_tcm2(255.5).strip())
    assert r.heading_deg == 255.5
    only = b"C12.5"
    assert cp.parse_sentence(b"$" + only + b"*%02X" % cp.nmea_checksum(only)).pitch_deg is None


def test_hmr3300_csv():
    r = cp.parse_sentence(b"123.4, 18.6, -0.5")
    assert (r.heading_deg, r.pitch_deg, r.roll_deg) == (123.4, 18.6, -0.5)
    assert cp.parse_sentence(b"359.9").heading_deg == 359.9
    with pytest.raises(UnknownSentence):
        cp.parse_sentence(b"1.0, 2.0")
    with pytest.raises(UnknownSentence):
        cp.parse_sentence(b"#I")


def test_format_restriction():
    with pytest.raises(UnknownSentence):
        cp.parse_sentence(cp.encode_tcm2(1.0).strip(), "hmr3000")
    with pytest.raises(ValueError, match="compass format"):
        cp.CompassDecoder("kvh")


@given(st.floats(0, 359.9), st.floats(-90, 90), st.floats(-180, 180), st.sampled_from(["hmr3000", "hmr3300", "tcm2"]))
def test_encode_parse_round_trip(h, p, r, fmt):
    dec = cp.CompassDecoder(fmt)
    dec.receive_data(cp.encode(fmt, h, p, r))
    got = dec.next_event()
    assert got.heading_deg == pytest.approx(round(h, 1) % 360.0, abs=0.051)
    assert got.pitch_deg == pytest.approx(p, abs=0.051)
    assert got.roll_deg == pytest.approx(r, abs=0.051)


@given(st.binary(max_size=300))
def test_random_bytes_only_raise_compass_errors(data):
    dec = cp.CompassDecoder(max_line=80)
    dec.receive_data(data)
    for _ in range(len(data) + 2):
        try:
            if dec.next_event() is None:
                break
        except (CompassError, LineTooLong):
            continue


@given(st.binary(max_size=60).filter(lambda b: b"\n" not in b))
def test_decoder_resynchronises_after_noise(noise):
    # a fixed format: in "auto" a noise line like b"0" is a valid HMR3300 heading
    dec = cp.CompassDecoder("hmr3000")
    dec.receive_data(noise + b"\r\n" + cp.encode_hdt(42.0))
    got = None
    for _ in range(3):
        try:
            got = dec.next_event()
        except ProtocolError:
            continue
        if got is not None:
            break
    assert got is not None and got.heading_deg == 42.0
