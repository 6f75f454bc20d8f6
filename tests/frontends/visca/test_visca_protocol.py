"""VISCA over IP: the framing, every request of the subset, every reply, and the malformed packets --
hand-made bytes, exact answers."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bridge.frontends.steering import (
    ClearPreset,
    Goto,
    Home,
    Limits,
    Pose,
    Rate,
    RecallPreset,
    Stop,
    StorePreset,
)
from bridge.frontends.visca import messages as m
from bridge.frontends.visca.camera import Answer, Incoming, PeerSequence, decide, receive
from bridge.frontends.visca.framing import FrameError, PayloadType, decode_packet, encode_packet, reply_packet
from bridge.frontends.visca.units import ViscaUnits

H = bytes.fromhex
UNITS = ViscaUnits()
LIMITS = Limits.from_degrees((-170.0, 170.0), (-60.0, 85.0))
POSE = Pose(math.radians(20.0), math.radians(-5.0), math.radians(-10.0), math.radians(5.0))


def packet(payload_type: int, seq: int, payload: str) -> bytes:
    return encode_packet(payload_type, seq, H(payload))


def cmd(seq: int, payload: str) -> bytes:
    return packet(0x0100, seq, payload)


# --- framing -------------------------------------------------------------------------------------------


def test_the_header() -> None:
    assert cmd(0x01020304, "81 01 06 04 FF") == H("0100 0005 01020304 81010604FF")
    p = decode_packet(H("0110 0005 FFFFFFFF 81090612FF"))
    assert (p.payload_type, p.sequence, p.payload) == (PayloadType.INQUIRY, 0xFFFFFFFF, H("81090612FF"))
    assert reply_packet(7, m.ACK) == H("0111 0003 00000007 9041FF")
    with pytest.raises(ValueError):
        encode_packet(0x0100, 1, b"")
    with pytest.raises(ValueError):
        encode_packet(0x0100, 2**32, b"\x01")


@pytest.mark.parametrize("data", [b"", b"\x01\x00\x00\x05\x00\x00\x00"])
def test_shorter_than_a_header_is_dropped(data: bytes) -> None:
    with pytest.raises(FrameError) as info:
        decode_packet(data)
    assert info.value.sequence is None
    assert receive(data, PeerSequence()) == Answer((), str(info.value))


@pytest.mark.parametrize("data", ["0100 0006 00000009 81010604FF", "0100 0004 00000009 81010604FF",
                                  "0100 0000 00000009", "0100 0011 00000009" + "00" * 17])  # fmt: skip
def test_a_wrong_length_field_is_a_message_length_error(data: str) -> None:
    got = receive(H(data), PeerSequence())
    assert isinstance(got, Answer)
    assert got.datagrams == (H("0111 0004 00000009 906001FF"),)


# --- payload types and control -------------------------------------------------------------------------


def test_control_reset_is_acknowledged_on_the_control_reply_type() -> None:
    peer = PeerSequence((5, H("81010604FF")))
    got = receive(H("0200 0001 00000000 01"), peer)
    assert got == Answer((H("0201 0001 00000000 01"),), "control RESET")
    assert peer.last is None


@pytest.mark.parametrize("data", ["0200 0002 00000003 0F01", "0111 0003 00000003 9041FF",
                                  "0201 0001 00000003 01", "0300 0001 00000003 01"])  # fmt: skip
def test_what_a_camera_does_not_take_is_an_abnormal_message(data: str) -> None:
    got = receive(H(data), PeerSequence())
    assert isinstance(got, Answer) and got.datagrams == (H("0200 0002 00000003 0F02"),)


def test_a_device_setting_command_is_a_syntax_error() -> None:
    got = receive(H("0120 0005 00000003 0201FF"[:0] + "0120 0004 00000003 02010AFF"), PeerSequence())
    assert isinstance(got, Answer) and got.datagrams == (H("0111 0004 00000003 906002FF"),)


def test_a_retransmitted_command_is_not_performed_again() -> None:
    peer = PeerSequence()
    first = receive(cmd(9, "81 01 06 03 18 18 00 00 00 01 00 00 00 00 FF"), peer)
    assert isinstance(first, Incoming)
    peer.performed(first.packet)
    again = receive(cmd(9, "81 01 06 03 18 18 00 00 00 01 00 00 00 00 FF"), peer)
    assert again == Answer((H("0200 0002 00000009 0F01"),), "retransmission of a performed command")
    assert isinstance(receive(cmd(10, "81 01 06 03 18 18 00 00 00 01 00 00 00 00 FF"), peer), Incoming)
    assert isinstance(receive(cmd(9, "81 01 06 04 FF"), peer), Incoming)  # same number, other bytes
    inquiry = packet(0x0110, 11, "81 09 06 12 FF")
    peer.performed(decode_packet(inquiry))
    assert isinstance(receive(inquiry, peer), Incoming)  # inquiries are always answered


def test_both_payload_types_carry_commands_and_inquiries() -> None:
    for ptype in (0x0100, 0x0110):
        for payload, kind in (("81 09 06 12 FF", m.PanTiltPosInquiry), ("81 01 06 04 FF", m.Home)):
            got = receive(packet(ptype, 1, payload), PeerSequence())
            assert isinstance(got, Incoming) and isinstance(got.request, kind)


# --- the messages --------------------------------------------------------------------------------------


def parse(text: str) -> m.Request:
    return m.parse_message(H(text))


def test_every_request_of_the_subset() -> None:
    assert parse("81 01 00 01 FF") == m.IfClear()
    assert parse("81 01 06 01 05 07 01 02 FF") == m.PanTiltDrive(
        5, 7, m.PanDirection.LEFT, m.TiltDirection.DOWN
    )
    fast = m.PanTiltDrive(0x18, 0x18, m.PanDirection.RIGHT, m.TiltDirection.UP)
    assert parse("81 01 06 01 1F 30 02 01 FF") == fast
    assert parse("81 01 06 01 00 00 03 03 FF") == m.PanTiltDrive(
        0, 0, m.PanDirection.STOP, m.TiltDirection.STOP
    )
    assert parse("81 01 06 02 18 14 0F 0F 07 00 00 01 02 00 FF") == m.AbsolutePosition(0x18, 0x14, -144, 288)
    assert parse("81 01 06 03 01 02 00 00 00 01 0F 0F 0F 0F FF") == m.RelativePosition(1, 2, 1, -1)
    assert parse("81 01 06 02 18 18 07 0F 0F 0F 08 00 00 00 FF") == m.AbsolutePosition(24, 24, 32767, -32768)
    assert parse("81 01 06 04 FF") == m.Home()
    assert parse("81 01 06 05 FF") == m.Reset()
    assert parse("81 01 04 3F 00 07 FF") == m.Memory(m.MemoryAction.RESET, 7)
    assert isinstance(parse("81 01 04 3F 01 FF FF"), m.Malformed)  # FF is the terminator, not a preset
    assert parse("81 01 04 3F 01 FE FF") == m.Memory(m.MemoryAction.SET, 254)
    assert parse("81 01 04 3F 02 00 FF") == m.Memory(m.MemoryAction.RECALL, 0)
    assert parse("81 09 06 12 FF") == m.PanTiltPosInquiry()
    assert parse("81 21 FF") == m.Cancel(1)
    assert parse("81 22 FF") == m.Cancel(2)


@pytest.mark.parametrize(
    "text",
    ["81 01 04 07 23 FF", "81 01 04 00 02 FF", "81 01 04 47 00 00 00 00 FF", "81 01 06 06 02 FF",
     "81 01 7E 01 18 02 FF", "81 09 04 47 FF", "81 09 00 02 FF", "81 09 06 12 00 FF"],
)  # fmt: skip
def test_unsupported_commands_and_inquiries_answer_syntax_error(text: str) -> None:
    r = parse(text)
    assert isinstance(r, m.Unsupported) and r.error == H("906002FF")
    assert decide(r, UNITS, LIMITS, POSE).accepted == (H("906002FF"),)


@pytest.mark.parametrize(
    "text",
    [
        *("", "81", "81 FF", "81 01 FF FF", "90 41 FF", "82 01 06 04 FF", "81 01 06 04", "81 01 06 04 00"),
        *("81 05 06 04 FF", "81 01 06 01 05 05 04 03 FF", "81 01 06 01 05 05 01 00 FF"),
        *("81 01 06 01 00 05 01 03 FF", "81 01 06 01 05 00 03 02 FF", "81 01 06 01 05 05 01 FF"),
        *("81 01 06 02 00 18 00 00 00 00 00 00 00 00 FF", "81 01 06 02 18 18 10 00 00 00 00 00 00 00 FF"),
        *("81 01 06 02 18 18 00 00 00 00 00 00 00 FF", "81 01 06 02 18 18 00 00 00 00 00 00 00 00 00 FF"),
        *("81 01 06 04 00 FF", "81 01 04 3F 03 01 FF", "81 01 04 3F 01 FF", "81 23 00 FF"),
    ],
)
def test_malformed_messages_answer_syntax_error(text: str) -> None:
    r = parse(text)
    assert isinstance(r, m.Malformed) and r.error == H("906002FF"), r
    d = decide(r, UNITS, LIMITS, POSE)
    assert (d.steer, d.accepted) == (None, (H("906002FF"),))


def test_a_message_longer_than_16_bytes_is_a_length_error() -> None:
    r = m.parse_message(H("81 01") + bytes(15) + H("FF"))
    assert isinstance(r, m.Malformed) and r.error == H("906001FF")


def test_the_replies() -> None:
    assert [H("9041FF"), H("9051FF"), H("9050FF")] == [m.ACK, m.COMPLETION, m.IF_CLEAR_COMPLETION]
    assert [H("906001FF"), H("906002FF"), H("906003FF")] == [m.LENGTH_ERROR, m.SYNTAX_ERROR, m.BUFFER_FULL]
    assert (m.not_executable(), m.not_executable(0)) == (H("906141FF"), H("906041FF"))
    assert (m.canceled(1), m.no_socket(2)) == (H("906104FF"), H("906205FF"))
    assert m.position_reply(-144, 288) == H("9050 0F0F0700 00010200 FF")
    assert m.position_reply(32767, -32768) == H("9050 070F0F0F 08000000 FF")
    with pytest.raises(ValueError):
        m.encode_nibbles(32768)


@given(st.integers(-32768, 32767))
def test_nibbles_round_trip(v: int) -> None:
    assert m.decode_nibbles(m.encode_nibbles(v)) == v


# --- units ---------------------------------------------------------------------------------------------


def test_units_and_signs() -> None:
    assert math.degrees(UNITS.pan_rad(144)) == pytest.approx(-10.0)  # Sony: positive pan is right
    assert math.degrees(ViscaUnits(pan_positive="left").pan_rad(144)) == pytest.approx(10.0)
    assert math.degrees(UNITS.tilt_rad(-144)) == pytest.approx(-10.0)
    assert UNITS.pan_units(math.radians(10.0)) == -144
    assert ViscaUnits(pan_units_per_deg=20.0).pan_units(math.radians(-1.0)) == 20
    assert UNITS.pan_units(math.radians(3000.0)) is None  # beyond 16 bits
    assert UNITS.speed_rad_s(0x18) == pytest.approx(math.radians(60.0))
    assert UNITS.speed_rad_s(0x0C) == pytest.approx(math.radians(30.0))
    assert UNITS.speed_rad_s(0x7F) == UNITS.speed_rad_s(0x18)
    drive = m.PanTiltDrive(0x18, 0x06, m.PanDirection.RIGHT, m.TiltDirection.UP)
    assert UNITS.drive_rates(drive) == pytest.approx((-math.radians(60.0), math.radians(15.0)))


@given(st.floats(-math.radians(150.0), math.radians(150.0)), st.sampled_from(["right", "left"]))
def test_units_round_trip_within_half_a_unit(pan: float, sign: str) -> None:
    units = ViscaUnits(pan_positive=sign)  # type: ignore[arg-type]
    n = units.pan_units(pan)
    assert n is not None
    assert abs(units.pan_rad(n) - pan) <= math.radians(0.5 / 14.4) + 1e-12


# --- decisions -----------------------------------------------------------------------------------------


def test_drive_acks_and_completes_at_once_and_has_no_deadman() -> None:
    d = decide(parse("81 01 06 01 0C 18 01 02 FF"), UNITS, LIMITS, POSE)
    assert d.steer == Rate(math.radians(30.0), -math.radians(60.0), deadman=False)
    assert d.datagrams(4) == (H("0111 0003 00000004 9041FF"), H("0111 0003 00000004 9051FF"))
    assert d.datagrams(4, taken=False) == (H("0111 0004 00000004 906141FF"),)
    assert decide(parse("81 01 06 01 00 00 03 03 FF"), UNITS, LIMITS, POSE).steer == Stop()


def test_positions_glide_and_complete_on_arrival() -> None:
    d = decide(parse("81 01 06 02 18 0C 0F 0F 07 00 00 01 02 00 FF"), UNITS, LIMITS, POSE)
    assert isinstance(d.steer, Goto) and d.complete_on_arrival and d.accepted == (m.ACK,)
    assert (math.degrees(d.steer.pan), math.degrees(d.steer.tilt)) == pytest.approx((10.0, 20.0))
    assert d.steer.speed == pytest.approx(math.radians(60.0))  # the faster of the two speeds
    rel = decide(parse("81 01 06 03 0C 0C 00 00 00 00 00 00 09 00 FF"), UNITS, LIMITS, POSE)
    assert isinstance(rel.steer, Goto)  # from the target (20, -5), not the present position
    assert (math.degrees(rel.steer.pan), math.degrees(rel.steer.tilt)) == pytest.approx((20.0, 5.0))


@pytest.mark.parametrize("text", [
    "81 01 06 02 18 18 00 09 0C 01 00 00 00 00 FF",  # pan 2497 units right: -173.4 deg
    "81 01 06 02 18 18 00 00 00 00 0F 0C 09 0F FF",  # tilt -865: -60.07 deg
    "81 01 06 03 18 18 0F 05 07 04 00 00 00 00 FF",  # relative: 2700 units left from 20 deg: 207.5
])  # fmt: skip
def test_beyond_the_joint_limits_is_not_executable(text: str) -> None:
    d = decide(parse(text), UNITS, LIMITS, POSE)
    assert (d.steer, d.accepted) == (None, (H("906141FF"),))


def test_home_presets_cancel_clear_inquiry() -> None:
    assert decide(parse("81 01 06 04 FF"), UNITS, LIMITS, POSE).steer == Home()
    assert decide(parse("81 01 06 05 FF"), UNITS, LIMITS, POSE).steer == Home()
    store = decide(parse("81 01 04 3F 01 05 FF"), UNITS, LIMITS, POSE)
    assert (store.steer, store.accepted) == (StorePreset("5"), (m.ACK, m.COMPLETION))
    assert decide(parse("81 01 04 3F 00 05 FF"), UNITS, LIMITS, POSE).steer == ClearPreset("5")
    recall = decide(parse("81 01 04 3F 02 05 FF"), UNITS, LIMITS, POSE)
    assert (recall.steer, recall.complete_on_arrival) == (RecallPreset("5"), True)
    assert recall.refused == (H("906141FF"),)
    clear = decide(m.IfClear(), UNITS, LIMITS, POSE)
    assert (clear.steer, clear.accepted, clear.clear) == (None, (H("9050FF"),), True)
    assert decide(m.Cancel(1), UNITS, LIMITS, POSE).accepted == (H("906105FF"),)
    cancel = decide(m.Cancel(1), UNITS, LIMITS, POSE, pending=True)
    assert (cancel.steer, cancel.accepted) == (Stop(), (H("906104FF"),))
    assert decide(m.Cancel(2), UNITS, LIMITS, POSE, pending=True).accepted == (H("906205FF"),)
    inq = decide(m.PanTiltPosInquiry(), UNITS, LIMITS, POSE)  # the present position, not the target
    assert (inq.steer, inq.accepted) == (None, (H("9050 00000900 00000408 FF"),))
    assert decide(m.PanTiltPosInquiry(), UNITS, LIMITS, None).accepted == (H("906041FF"),)
    far = Pose(0.0, 0.0, math.radians(3000.0), 0.0)
    assert decide(m.PanTiltPosInquiry(), UNITS, LIMITS, far).accepted == (H("906041FF"),)


@given(st.binary(max_size=40))
def test_any_datagram_is_answered_without_a_crash(data: bytes) -> None:
    got = receive(data, PeerSequence())
    if isinstance(got, Incoming):
        d = decide(got.request, UNITS, LIMITS, POSE, pending=True)
        for datagram in d.datagrams(got.packet.sequence) + d.datagrams(got.packet.sequence, taken=False):
            assert decode_packet(datagram).payload_type == PayloadType.REPLY
        if isinstance(d.steer, Goto):
            assert LIMITS.admits(d.steer.pan, d.steer.tilt)


@given(st.binary(min_size=1, max_size=14).map(lambda b: b"\x81" + b + b"\xff"), st.integers(0, 2**32 - 1))
def test_any_message_in_a_good_header_gets_one_reply(payload: bytes, seq: int) -> None:
    got = receive(encode_packet(0x0100, seq, payload), PeerSequence())
    assert isinstance(got, (Incoming, Answer))
    if isinstance(got, Incoming):
        assert got.packet.sequence == seq
        assert decide(got.request, UNITS, LIMITS, POSE).accepted
