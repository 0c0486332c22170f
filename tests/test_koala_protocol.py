"""The K-Team codec: encoding, decoding, errors and resynchronisation."""

from dataclasses import fields

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_protocol import koala as kp
from firmware_protocol.errors import (
    ArgumentError,
    FieldCountError,
    FieldValueError,
    FirmwareError,
    LineTooLong,
    LocalProtocolError,
    NoiseError,
    ProtocolError,
    UnexpectedReply,
)
from firmware_protocol.profiles import KHEPERA, KOALA, LABO3


def decode(cmd, data: bytes, codec=None):
    codec = codec or kp.KTeamCodec()
    codec.send(cmd)
    codec.receive_data(data)
    return codec.next_event()


def test_encode_uses_letter_comma_decimal_and_terminator():
    assert kp.set_speed(10, -10).encode() == b"D,10,-10\r"
    assert kp.READ_POSITION.encode(b"\r\n") == b"H\r\n"
    assert kp.command("L", 1, 2).encode() == b"L,1,2\r"


@pytest.mark.parametrize(
    "letter,args,arg_name",
    [("D", (128, 0), "left"), ("D", (0, -128), "right"), ("P", (256, 0), "left"),
     ("L", (0, 3), "action"), ("M", (6,), "index"), ("G", (2**31, 0), "left")],
)
def test_out_of_range_argument_is_rejected_with_its_name_and_range(letter, args, arg_name):
    with pytest.raises(ArgumentError) as e:
        kp.Command(letter, args)
    assert e.value.argument == arg_name
    assert arg_name in str(e.value) and f"[{e.value.lo}, {e.value.hi}]" in str(e.value)


def test_wrong_argument_count_and_unknown_letter_are_rejected():
    with pytest.raises(ValueError, match="takes 2 argument"):
        kp.Command("D", (1,))
    with pytest.raises(ValueError, match="unknown command letter 'X'"):
        kp.Command("X")
    with pytest.raises(ArgumentError):
        kp.Command("D", (1.5, 0))


def test_replies_decode_to_typed_values():
    assert decode(kp.READ_VERSION, b"b,5.02,5.01\r\n") == kp.Version("5.02", "5.01")
    assert decode(kp.set_speed(1, 1), b"d\r\n") == kp.Ack("d")
    assert decode(kp.READ_POSITION, b"h,-2147483648,2147483647\n") == kp.Position(-(2**31), 2**31 - 1)
    assert decode(kp.READ_SPEED, b"e,12,-3\r\n") == kp.Speed(12, -3)
    assert decode(kp.command("M", 0), b"m,612\r\n") == kp.Management(612)
    ir = ",".join(str(i * 60) for i in range(16)).encode()
    assert decode(kp.READ_PROXIMITY, b"n," + ir + b"\r\n") == kp.Proximity(tuple(i * 60 for i in range(16)))
    assert decode(kp.command("K"), b"k,1,0,-4,0,1,7\r\n") == kp.MotorStatus(1, 0, -4, 0, 1, 7)


def test_ir_field_count_follows_the_profile():
    twelve = b"n," + b",".join([b"5"] * 12) + b"\r\n"
    assert decode(kp.READ_PROXIMITY, twelve, kp.KTeamCodec.for_profile(LABO3)).values == (5,) * 12
    with pytest.raises(FieldCountError):
        decode(kp.READ_PROXIMITY, twelve, kp.KTeamCodec.for_profile(KOALA))
    eight = b"o," + b",".join([b"1023"] * 8) + b"\n"
    assert decode(kp.READ_AMBIENT, eight, kp.KTeamCodec.for_profile(KHEPERA)).values == (1023,) * 8


@pytest.mark.parametrize(
    "cmd,data,error",
    [
        (kp.READ_POSITION, b"h,1\r\n", FieldCountError),
        (kp.READ_POSITION, b"h,1,2,3\r\n", FieldCountError),
        (kp.READ_POSITION, b"h,1,x2\r\n", FieldValueError),
        (kp.READ_POSITION, b"h,1,2147483648\r\n", FieldValueError),
        (kp.READ_PROXIMITY, b"n," + b",".join([b"1024"] * 16) + b"\r\n", FieldValueError),
        (kp.set_speed(0, 0), b"d,5\r\n", FieldCountError),
        (kp.READ_POSITION, b"e,1,2\r\n", UnexpectedReply),
        (kp.READ_POSITION, b"\x00\xffh,1,2\r\n", NoiseError),
        (kp.READ_POSITION, b"H,1,2\r\n", NoiseError),
        (kp.READ_POSITION, b"hh,1,2\r\n", NoiseError),
        (kp.READ_POSITION, b"z,Protocol error\r\n", FirmwareError),
    ],
)
def test_bad_replies_raise_typed_errors_carrying_the_bytes(cmd, data, error):
    with pytest.raises(error) as e:
        decode(cmd, data)
    assert isinstance(e.value, ProtocolError)
    assert e.value.data == data.rstrip(b"\r\n")


def test_firmware_error_message_is_kept():
    with pytest.raises(FirmwareError) as e:
        decode(kp.set_speed(1, 1), b"z,Protocol error\r\n")
    assert e.value.firmware_message == "Protocol error"


def test_over_long_line_is_cut_and_the_codec_resynchronises_at_the_next_line():
    codec = kp.KTeamCodec(max_line=64)
    codec.send(kp.READ_POSITION)
    codec.receive_data(b"h," + b"9" * 100)
    with pytest.raises(LineTooLong) as e:
        codec.next_event()
    assert len(e.value.data) == 64
    codec.receive_data(b"99999,still the same line\r\nh,4,5\r\n")
    assert codec.next_event() == kp.Position(4, 5)


def test_late_reply_is_unexpected_and_leaves_the_pending_command_pending():
    codec = kp.KTeamCodec()
    codec.send(kp.READ_POSITION)
    codec.receive_data(b"d\r\nh,1,2\r\n")
    with pytest.raises(UnexpectedReply):
        codec.next_event()
    assert codec.next_event() == kp.Position(1, 2)
    assert codec.pending is None


def test_unsolicited_reply_and_double_send():
    codec = kp.KTeamCodec()
    codec.receive_data(b"d\r\n")
    with pytest.raises(UnexpectedReply):
        codec.next_event()
    codec.send(kp.STOP)
    with pytest.raises(LocalProtocolError):
        codec.send(kp.STOP)


def test_need_data_until_the_line_feed_and_blank_lines_are_skipped():
    codec = kp.KTeamCodec()
    codec.send(kp.READ_POSITION)
    for chunk in (b"\r\n", b"h,", b"12,", b"-3\r"):
        codec.receive_data(chunk)
        assert codec.next_event() is None
    codec.receive_data(b"\n")
    assert codec.next_event() == kp.Position(12, -3)


def test_firmware_side_parses_commands_and_rejects_noise():
    assert kp.parse_command(b"D,-5,7") == kp.set_speed(-5, 7)
    assert kp.parse_command(b"B") == kp.READ_VERSION
    for bad in (b"d,1,1", b"D;1;1", b"\xff", b"DX"):
        with pytest.raises(ProtocolError):
            kp.parse_command(bad)
    with pytest.raises(ArgumentError):
        kp.parse_command(b"D,300,0")


# --- properties -----------------------------------------------------------------


@st.composite
def commands(draw):
    spec = draw(st.sampled_from(sorted(kp.SPECS.values(), key=lambda s: s.letter)))
    return kp.Command(spec.letter, tuple(draw(st.integers(a.lo, a.hi)) for a in spec.args))


def _field_values(draw, reply_type, ir_count):
    if reply_type is kp.Version:
        ver = st.from_regex(r"[0-9]{1,2}\.[0-9]{2}", fullmatch=True)
        return reply_type(draw(ver), draw(ver))
    if reply_type in (kp.Proximity, kp.Ambient):
        return reply_type(tuple(draw(st.lists(st.integers(0, 1023), min_size=ir_count, max_size=ir_count))))
    spec = next(s for s in kp.SPECS.values() if s.reply is reply_type)
    return reply_type(*(draw(st.integers(f.lo, f.hi)) for f in spec.reply_fields))


@st.composite
def exchanges(draw):
    cmd = draw(commands())
    ir_count = draw(st.sampled_from([8, 12, 16]))
    reply = kp.Ack(cmd.letter.lower()) if cmd.spec.reply is kp.Ack else _field_values(draw, cmd.spec.reply, ir_count)
    return cmd, reply, ir_count


@given(commands(), st.sampled_from([b"\r", b"\r\n"]))
def test_every_command_round_trips_through_the_firmware_parser(cmd, term):
    data = cmd.encode(term)
    assert data.endswith(term)
    assert kp.parse_command(data.rstrip(b"\r\n")) == cmd


@given(exchanges(), st.sampled_from([b"\n", b"\r\n"]), st.integers(1, 7))
def test_every_reply_round_trips_in_any_chunking(exchange, term, chunk):
    cmd, reply, ir_count = exchange
    codec = kp.KTeamCodec(ir_count=ir_count)
    codec.send(cmd)
    data = kp.encode_reply(reply, term)
    got = None
    for i in range(0, len(data), chunk):
        codec.receive_data(data[i : i + chunk])
        got = codec.next_event() or got
    assert got == reply
    assert {f.name for f in fields(got)} == {f.name for f in fields(reply)}


@settings(max_examples=300)
@given(st.binary(max_size=400), commands())
def test_random_bytes_never_raise_anything_but_protocol_error(data, cmd):
    codec = kp.KTeamCodec(max_line=64)
    codec.send(cmd)
    codec.receive_data(data)
    for _ in range(len(data) + 2):
        try:
            if codec.next_event() is None:
                break
        except ProtocolError:
            continue
        except Exception as e:  # pragma: no cover - the property under test
            pytest.fail(f"{type(e).__name__}: {e}")


@settings(max_examples=200)
@given(st.binary(max_size=100).filter(lambda b: b"\n" not in b), st.integers(0, 2**31 - 1))
def test_resynchronises_after_noise(noise, value):
    """Whatever noise precedes it, a reply on its own line is decoded."""
    codec = kp.KTeamCodec(max_line=64)
    codec.send(kp.READ_POSITION)
    codec.receive_data(noise + b"\r\n" + f"h,{value},-{value}\r\n".encode())
    result = None
    for _ in range(4):
        try:
            result = codec.next_event()
        except ProtocolError:
            continue
        if result is not None:
            break
    assert result == kp.Position(value, -value)
