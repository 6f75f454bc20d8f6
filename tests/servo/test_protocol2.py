"""The Protocol 2.0 codec against the golden vectors, the e-manual's examples, the SDK's own CRC table and
stuffing, and hypothesis properties."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import dynamixel_sdk
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bridge.servo.protocol2 import (
    ALERT_BIT,
    BROADCAST_ID,
    HEADER,
    FastSyncRead,
    Instruction,
    PacketError,
    Status,
    StatusStream,
    SyncRead,
    SyncWrite,
    crc16,
    decode_instruction,
    decode_status,
    describe_error,
    encode_instruction,
    encode_status,
    stuff,
    unstuff,
)

GOLDEN = json.loads((Path(__file__).parents[1] / "data" / "dxl-protocol2-golden.json").read_text())["vectors"]
SDK = dynamixel_sdk.PacketHandler(2.0)


@pytest.mark.parametrize("vector", GOLDEN, ids=[v["name"] for v in GOLDEN])
def test_golden_vectors_encode_and_decode(vector: dict[str, object]) -> None:
    packet = bytes.fromhex(str(vector["packet"]))
    params = bytes.fromhex(str(vector["params"]))
    if vector["kind"] == "instruction":
        assert encode_instruction(int(str(vector["id"])), int(str(vector["instruction"])), params) == packet
        assert decode_instruction(packet) == (vector["id"], vector["instruction"], params)
    else:
        assert encode_status(int(str(vector["id"])), int(str(vector["error"])), params) == packet
        assert decode_status(packet) == Status(int(str(vector["id"])), int(str(vector["error"])), params)


def test_crc_check_value_and_emanual_crcs() -> None:
    assert crc16(b"123456789") == 0xFEE8  # CRC-16/BUYPASS
    # e-manual: broadcast ping, reboot, clear, sync read of IDs 1 and 2
    assert encode_instruction(BROADCAST_ID, Instruction.PING)[-2:] == bytes.fromhex("31 42")
    assert encode_instruction(1, Instruction.REBOOT)[-2:] == bytes.fromhex("2f 4e")
    assert encode_instruction(1, Instruction.CLEAR, bytes.fromhex("01 44 58 4c 22"))[-2:] == bytes.fromhex(
        "b1 dc"
    )


def test_emanual_fast_sync_read_example() -> None:
    """e-manual protocol2.md, Fast Sync Read (0x8A): IDs 3, 7, 4 (XC330-T288), Present Position."""
    fast = FastSyncRead(132, 4, (3, 7, 4), "i")
    assert fast.request == bytes.fromhex("ff ff fd 00 fe 0a 00 8a 84 00 04 00 03 07 04 20 f2")
    reply = bytes.fromhex(
        "ff ff fd 00 fe 19 00 55 00 03 a6 00 00 00 84 08 00 07 1f 08 00 00 16 ca 00 04 ff 03 00 00 d1 9e"
    )
    assert fast.reply_head == reply[:8]
    assert fast.reply_length == len(reply) == 32
    assert fast.decode(reply) == ((0, 0, 0), ((166, 2079, 1023),))


def reference_fast_reply(blocks: list[tuple[int, int, bytes]]) -> bytes:
    """A Fast Sync Read reply built straight from the e-manual: running CRC after every block."""
    length = 1 + sum(len(d) + 4 for _, _, d in blocks)
    out = bytearray(HEADER + bytes((0xFE, length & 0xFF, length >> 8, 0x55)))
    for servo_id, error, data in blocks:
        out += bytes((error, servo_id)) + data
        crc = crc16(out)
        out += bytes((crc & 0xFF, crc >> 8))
    return bytes(out)


def test_fast_reply_keeps_every_error_byte_with_the_alert_bit() -> None:
    fast = FastSyncRead(128, 8, (1, 2), "ii")
    reply = reference_fast_reply(
        [(1, ALERT_BIT, struct.pack("<ii", -5, 2048)), (2, 0x84, struct.pack("<ii", 7, 1_000_000))]
    )
    errors, fields = fast.decode(reply)
    assert errors == (0x80, 0x84)
    assert fields == ((-5, 7), (2048, 1_000_000))


def test_fast_reply_refused_when_corrupt_reordered_or_short() -> None:
    fast = FastSyncRead(132, 4, (1, 2), "i")
    good = reference_fast_reply([(1, 0, struct.pack("<i", 100)), (2, 0, struct.pack("<i", 200))])
    assert fast.decode(good) == ((0, 0), ((100, 200),))
    flipped = bytearray(good)
    flipped[10] ^= 0x40
    with pytest.raises(PacketError, match="CRC"):
        fast.decode(bytes(flipped))
    swapped = reference_fast_reply([(2, 0, struct.pack("<i", 200)), (1, 0, struct.pack("<i", 100))])
    with pytest.raises(PacketError, match="IDs"):
        fast.decode(swapped)
    with pytest.raises(PacketError, match="bytes"):
        fast.decode(good[:-1])


def test_sync_write_is_the_emanual_example_and_matches_the_general_encoder() -> None:
    sw = SyncWrite(116, 4, (1, 2))
    golden = next(v for v in GOLDEN if v["name"].startswith("sync write"))
    assert sw.encode([150, 170]) == bytes.fromhex(str(golden["packet"]))
    assert sw.packet_length == 24


@given(st.lists(st.integers(-1_048_575, 1_048_575), min_size=1, max_size=8))
def test_sync_write_equals_encode_instruction(values: list[int]) -> None:
    ids = list(range(1, len(values) + 1))
    sw = SyncWrite(116, 4, ids)
    params = struct.pack("<HH", 116, 4) + b"".join(
        bytes((i,)) + struct.pack("<i", v) for i, v in zip(ids, values, strict=True)
    )
    assert sw.encode(values) == encode_instruction(BROADCAST_ID, Instruction.SYNC_WRITE, params)


def test_sync_write_of_a_value_that_needs_stuffing() -> None:
    sw = SyncWrite(116, 4, (1,))
    packet = sw.encode([-131073])  # ff ff fd ff: a goal in extended position mode
    assert packet == encode_instruction(
        BROADCAST_ID, Instruction.SYNC_WRITE, bytes.fromhex("74 00 04 00 01 ff ff fd ff")
    )
    assert b"\xff\xff\xfd\xfd" in packet
    _, _, params = decode_instruction(packet)
    assert params[5:] == struct.pack("<i", -131073)


@given(st.binary(max_size=300))
def test_crc_equals_the_sdk_table(data: bytes) -> None:
    assert crc16(data) == SDK.updateCRC(0, list(data), len(data))


@given(st.binary(max_size=200), st.integers(0, 0xFFFF))
def test_crc_continues(data: bytes, split: int) -> None:
    k = split % (len(data) + 1)
    assert crc16(data[k:], crc16(data[:k])) == crc16(data)


bodies = st.lists(st.sampled_from([0x00, 0xFD, 0xFF, 0x12]), max_size=60).map(bytes)


@given(bodies)
def test_stuffing_round_trip_and_no_header_left(body: bytes) -> None:
    stuffed = stuff(body)
    assert unstuff(stuffed) == body
    # after stuffing, every FF FF FD is followed by FD: no header can start inside the body
    i = stuffed.find(b"\xff\xff\xfd")
    while i >= 0:
        assert stuffed[i + 3 : i + 4] == b"\xfd"
        i = stuffed.find(b"\xff\xff\xfd", i + 4)


@given(bodies)
def test_stuffing_agrees_with_the_sdk(params: bytes) -> None:
    packet = [*HEADER, 1, 0, 0, Instruction.WRITE, *params, 0, 0]
    length = len(params) + 3
    packet[5], packet[6] = length & 0xFF, length >> 8
    sdk_packet = SDK.addStuffing(packet)
    ours = encode_instruction(1, Instruction.WRITE, params)
    assert bytes(sdk_packet[:-2]) == ours[:-2]


@given(st.integers(0, 252), st.sampled_from(list(Instruction)), bodies)
def test_instruction_round_trip(servo_id: int, instruction: Instruction, params: bytes) -> None:
    assert decode_instruction(encode_instruction(servo_id, instruction, params)) == (
        servo_id,
        instruction,
        params,
    )


@given(st.integers(0, 252), st.integers(0, 255), bodies)
def test_status_round_trip(servo_id: int, error: int, params: bytes) -> None:
    assert decode_status(encode_status(servo_id, error, params)) == Status(servo_id, error, params)


@given(
    st.lists(st.tuples(st.integers(0, 252), st.integers(0, 255), bodies), max_size=5),
    st.binary(max_size=20),
    st.integers(1, 7),
)
def test_status_stream_frames_packets_after_noise_in_any_chunks(
    statuses: list[tuple[int, int, bytes]], noise: bytes, chunk: int
) -> None:
    wire = noise.replace(b"\xff\xff\xfd", b"") + b"".join(encode_status(*s) for s in statuses)
    stream = StatusStream()
    got: list[Status] = []
    for i in range(0, len(wire), chunk):
        got += stream.feed(wire[i : i + chunk])
    assert got == [Status(*s) for s in statuses]


def test_status_stream_skips_a_corrupt_packet_and_keeps_the_next() -> None:
    bad = bytearray(encode_status(1, 0, b"\x01\x02"))
    bad[9] ^= 0x01
    good = encode_status(2, 0, b"\x03")
    stream = StatusStream()
    assert stream.feed(bytes(bad) + good) == [Status(2, 0, b"\x03")]
    assert stream.corrupt == 1


def test_sync_read_values_and_length_check() -> None:
    sr = SyncRead(132, 4, (1, 2), "i")
    golden = next(v for v in GOLDEN if v["name"].startswith("sync read"))
    assert sr.request == bytes.fromhex(str(golden["packet"]))
    assert sr.values(Status(1, 0, struct.pack("<i", -7))) == (-7,)
    with pytest.raises(PacketError, match="3 data bytes"):
        sr.values(Status(1, 0, b"\x00\x00\x00"))


def test_bad_ids_and_error_descriptions() -> None:
    with pytest.raises(PacketError, match="253"):
        encode_instruction(0xFD, Instruction.PING)
    with pytest.raises(PacketError, match="not 0-252"):
        SyncWrite(116, 4, (253,))
    assert describe_error(0x84) == "Data Range Error (4), Alert"
    assert describe_error(0x80) == "Alert"
    assert describe_error(0) == "no error"
    with pytest.raises(PacketError, match="CRC"):
        decode_status(encode_status(1, 0)[:-1] + b"\x00")


def test_stuffing_that_spans_the_error_byte_is_removed() -> None:
    # ERR 0xFF then params FF FD: "FF FF FD" starts at ERR, so the sender stuffs an FD after it
    packet = encode_status(3, 0xFF, b"\xff\xfd")
    assert b"\xff\xff\xfd\xfd" in packet[7:]
    assert decode_status(packet) == Status(3, 0xFF, b"\xff\xfd")
    assert StatusStream().feed(packet) == [Status(3, 0xFF, b"\xff\xfd")]
