"""Protocol 2.0 codec: golden vectors, the e-manual's other examples, stuffing, parser resync."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from firmware_sim.dxl.protocol2 import (
    HEADER,
    InstructionPacket,
    PacketError,
    PacketParser,
    StatusPacket,
    crc16,
    decode_fast_status,
    decode_instruction,
    decode_status,
    encode_fast_status,
    encode_instruction,
    encode_status,
    fast_status_parts,
    stuff,
    unstuff,
)
from hypothesis import given, settings
from hypothesis import strategies as st

GOLDEN = json.loads((Path(__file__).resolve().parents[2] / "data" / "dxl-protocol2-golden.json").read_text())[
    "vectors"
]


def h(text: str) -> bytes:
    return bytes.fromhex(text)


@pytest.mark.parametrize("vec", GOLDEN, ids=[v["name"] for v in GOLDEN])
def test_golden_vector_encodes_and_decodes(vec: dict[str, object]) -> None:
    packet = h(str(vec["packet"]))
    params = h(str(vec["params"]))
    if vec["kind"] == "instruction":
        assert encode_instruction(int(str(vec["id"])), int(str(vec["instruction"])), params) == packet
        assert decode_instruction(packet) == InstructionPacket(
            int(str(vec["id"])), int(str(vec["instruction"])), params
        )
        assert PacketParser().feed(packet) == [
            InstructionPacket(int(str(vec["id"])), int(str(vec["instruction"])), params)
        ]
    else:
        assert encode_status(int(str(vec["id"])), int(str(vec["error"])), params) == packet
        assert decode_status(packet) == StatusPacket(int(str(vec["id"])), int(str(vec["error"])), params)


# Further examples of docs/en/dxl/protocol2.md (ROBOTIS-GIT/emanual) not in the golden file.
EMANUAL_INSTRUCTIONS = [
    (
        "reg write Goal Velocity 200",
        1,
        0x04,
        "68 00 c8 00 00 00",
        "ff ff fd 00 01 09 00 04 68 00 c8 00 00 00 ae 8e",
    ),
    ("action", 1, 0x05, "", "ff ff fd 00 01 03 00 05 02 ce"),
    ("factory reset all but ID", 1, 0x06, "01", "ff ff fd 00 01 04 00 06 01 a1 e6"),
    (
        "bulk read voltage ID1, temperature ID2",
        0xFE,
        0x92,
        "01 90 00 02 00 02 92 00 01 00",
        "ff ff fd 00 fe 0d 00 92 01 90 00 02 00 02 92 00 01 00 1a 05",
    ),
    (
        "bulk write limits",
        0xFE,
        0x93,
        "01 20 00 02 00 a0 00 02 1f 00 01 00 50",
        "ff ff fd 00 fe 10 00 93 01 20 00 02 00 a0 00 02 1f 00 01 00 50 b7 68",
    ),
]
EMANUAL_STATUS = [
    ("sync read ID 2 position 2079", 2, 0, "1f 08 00 00", "ff ff fd 00 02 08 00 55 00 1f 08 00 00 ba be"),
    ("bulk read ID 1 voltage 119", 1, 0, "77 00", "ff ff fd 00 01 06 00 55 00 77 00 c3 69"),
    ("bulk read ID 2 temperature 36", 2, 0, "24", "ff ff fd 00 02 05 00 55 00 24 8b a9"),
]


@pytest.mark.parametrize(("name", "sid", "inst", "params", "packet"), EMANUAL_INSTRUCTIONS)
def test_emanual_instruction_examples(name: str, sid: int, inst: int, params: str, packet: str) -> None:
    assert encode_instruction(sid, inst, h(params)) == h(packet)
    assert decode_instruction(h(packet)) == InstructionPacket(sid, inst, h(params))


@pytest.mark.parametrize(("name", "sid", "err", "params", "packet"), EMANUAL_STATUS)
def test_emanual_status_examples(name: str, sid: int, err: int, params: str, packet: str) -> None:
    assert encode_status(sid, err, h(params)) == h(packet)
    assert decode_status(h(packet)) == StatusPacket(sid, err, h(params))


def test_crc_check_value_and_continuation() -> None:
    assert crc16(b"123456789") == 0xFEE8  # CRC-16/BUYPASS check value
    assert crc16(b"56789", crc16(b"1234")) == 0xFEE8


def test_stuffing_both_ways() -> None:
    assert stuff(h("ff ff fd")) == h("ff ff fd fd")
    assert stuff(h("ff ff fd 00 ff ff fd")) == h("ff ff fd fd 00 ff ff fd fd")
    assert stuff(h("ff ff ff fd")) == h("ff ff ff fd fd")
    assert stuff(h("ff fd ff ff")) == h("ff fd ff ff")
    assert unstuff(h("ff ff fd fd 00 ff ff fd fd")) == h("ff ff fd 00 ff ff fd")
    # a value that already looks stuffed gets one more FD, and comes back intact
    assert stuff(h("ff ff fd fd")) == h("ff ff fd fd fd")
    assert unstuff(h("ff ff fd fd fd")) == h("ff ff fd fd")


def test_status_with_stuffed_params_round_trips() -> None:
    pkt = encode_status(3, 0, h("ff ff fd 7f"))
    assert pkt == HEADER + h("03 09 00") + h("55 00 ff ff fd fd 7f") + pkt[-2:]
    assert crc16(pkt[:-2]) == pkt[-2] | pkt[-1] << 8
    assert decode_status(pkt) == StatusPacket(3, 0, h("ff ff fd 7f"))


@settings(max_examples=150)
@given(st.binary(max_size=40))
def test_stuff_unstuff_inverse_and_no_header_inside(data: bytes) -> None:
    s = stuff(data)
    assert unstuff(s) == data
    pkt = encode_instruction(7, 0x03, data)
    assert pkt.find(HEADER, 1) == -1  # no false header inside a well-formed packet
    assert decode_instruction(pkt) == InstructionPacket(7, 3, data)


def test_decode_errors_name_the_problem() -> None:
    good = h("ff ff fd 00 01 03 00 01 19 4e")
    with pytest.raises(PacketError, match=r"CRC is 0x4e18, expected 0x4e19"):
        decode_instruction(good[:-2] + h("18 4e"))
    with pytest.raises(PacketError, match="LEN field says 3 but 4 bytes follow it"):
        decode_instruction(good + b"\x00")
    with pytest.raises(PacketError, match="header is ff ff fd fd"):
        decode_instruction(h("ff ff fd fd 01 03 00 01 19 4e"))
    with pytest.raises(PacketError, match="instruction byte is 0x02, not 0x55"):
        decode_status(encode_instruction(1, 2, b"\x00"))
    with pytest.raises(PacketError, match="is not 0-252 or 254"):
        encode_instruction(253, 1)


def test_parser_skips_garbage_and_splits_chunks() -> None:
    ping = encode_instruction(1, 1)
    read = encode_instruction(2, 2, h("84 00 04 00"))
    stream = h("00 ff 12 ff ff fd") + ping + h("ff ff") + read
    parser = PacketParser()
    got: list[InstructionPacket] = []
    for i in range(len(stream)):  # one byte at a time
        got += parser.feed(stream[i : i + 1])
    assert got == [InstructionPacket(1, 1, b""), InstructionPacket(2, 2, h("84 00 04 00"))]
    assert parser.pending == 0


def test_parser_reports_bad_crc_and_resyncs_on_the_next_packet() -> None:
    bad = bytearray(encode_instruction(1, 3, h("74 00 00 02 00 00")))
    bad[9] ^= 0x10
    ping = encode_instruction(1, 1)
    got = PacketParser().feed(bytes(bad) + ping)
    assert got == [InstructionPacket(1, 3, bytes(bad[8:-2]), crc_ok=False), InstructionPacket(1, 1, b"")]


def test_parser_corrupt_length_does_not_swallow_the_next_packet() -> None:
    torn = bytearray(encode_instruction(1, 2, h("84 00 04 00")))
    torn[5] = 0x30  # LEN 48: the "packet" would run over the next one
    ping = encode_instruction(2, 1)
    filler = bytes(60)  # enough bytes to complete the bogus length
    got = PacketParser().feed(bytes(torn) + ping + filler)
    assert [p for p in got if p.crc_ok] == [InstructionPacket(2, 1, b"")]
    assert [p.crc_ok for p in got] == [False, True]


def test_parser_rejects_impossible_headers() -> None:
    parser = PacketParser()
    # ID 0xFF, LEN 2 and LEN 4000 are false starts; the real ping after them is found
    stream = h("ff ff fd 00 ff 03 00") + h("ff ff fd 00 01 02 00") + h("ff ff fd 00 01 a0 0f")
    stream += encode_instruction(1, 1)
    assert parser.feed(stream) == [InstructionPacket(1, 1, b"")]


def test_parser_ignores_status_packets_of_other_servos() -> None:
    stream = encode_status(1, 0, h("06 04 26")) + encode_instruction(2, 1)
    assert PacketParser().feed(stream) == [InstructionPacket(2, 1, b"")]


def test_parser_drops_a_torn_packet_after_an_idle_gap() -> None:
    ping = encode_instruction(1, 1)
    parser = PacketParser(idle_timeout_s=0.05)
    assert parser.feed(ping[:6], now=0.0) == []
    assert parser.pending == 6
    # 0.2 s later a fresh packet arrives: the torn start is forgotten, not glued to it
    assert parser.feed(ping, now=0.2) == [InstructionPacket(1, 1, b"")]
    # within the timeout the rest of a packet completes it
    assert parser.feed(ping[:5], now=1.0) == []
    assert parser.feed(ping[5:], now=1.01) == [InstructionPacket(1, 1, b"")]


def test_fast_status_layout_and_running_crcs() -> None:
    blocks = [(1, 0, h("a6 00 00 00")), (2, 0x80, h("1f 08 00 00")), (3, 0, h("ff ff fd 00"))]
    pkt = encode_fast_status(blocks)
    assert pkt[:8] == h("ff ff fd 00 fe 19 00 55")  # LEN 25 = 1 + 3 x (4 + 4), as in the e-manual
    assert len(pkt) == 7 + 25
    # block i: ERR ID DATA CRC, the CRC of everything from the header up to its data; not stuffed
    assert pkt[8:14] == h("00 01 a6 00 00 00")
    assert pkt[14:16] == crc16(pkt[:14]).to_bytes(2, "little")
    assert pkt[16:22] == h("80 02 1f 08 00 00")
    assert pkt[22:24] == crc16(pkt[:22]).to_bytes(2, "little")
    assert pkt[24:30] == h("00 03 ff ff fd 00")
    assert pkt[30:] == crc16(pkt[:30]).to_bytes(2, "little")
    assert decode_fast_status(pkt, [4, 4, 4]) == [StatusPacket(s, e, d) for s, e, d in blocks]
    assert b"".join(fast_status_parts(blocks)) == pkt
    assert [len(p) for p in fast_status_parts(blocks)] == [16, 8, 8]


def test_fast_sync_and_fast_bulk_read_e_manual_examples() -> None:
    # e-manual protocol2.md, Fast Sync Read (0x8A): IDs 3, 7, 4 (XC330-T288), Present Position
    fsr = "ff ff fd 00 fe 0a 00 8a 84 00 04 00 03 07 04 20 f2"
    assert encode_instruction(0xFE, 0x8A, h("84 00 04 00 03 07 04")) == h(fsr)
    assert decode_instruction(h(fsr)) == InstructionPacket(0xFE, 0x8A, h("84 00 04 00 03 07 04"))
    blocks = [(3, 0, h("a6 00 00 00")), (7, 0, h("1f 08 00 00")), (4, 0, h("ff 03 00 00"))]
    reply = h(
        "ff ff fd 00 fe 19 00 55 00 03 a6 00 00 00 84 08 00 07 1f 08 00 00 16 ca 00 04 ff 03 00 00 d1 9e"
    )
    assert encode_fast_status(blocks) == reply
    assert decode_fast_status(reply, [4, 4, 4]) == [StatusPacket(s, e, d) for s, e, d in blocks]
    # Fast Bulk Read (0x9A): ID 3 Present Position 166, ID 7 Present PWM 421, ID 4 Present Temperature 31
    # (the e-manual prints the instruction with the Fast Sync Read's CRC 20 F2; its own bytes give DA 2D)
    params = "03 84 00 04 00 07 7c 00 02 00 04 92 00 01 00"
    assert encode_instruction(0xFE, 0x9A, h(params)) == h(f"ff ff fd 00 fe 12 00 9a {params} da 2d")
    blocks = [(3, 0, h("a6 00 00 00")), (7, 0, h("a5 01")), (4, 0, h("1f"))]
    reply = h("ff ff fd 00 fe 14 00 55 00 03 a6 00 00 00 67 a4 00 07 a5 01 24 74 00 04 1f d9 c1")
    assert encode_fast_status(blocks) == reply
    assert decode_fast_status(reply, [4, 2, 1]) == [StatusPacket(s, e, d) for s, e, d in blocks]


def test_fast_status_bad_block_crc_is_reported() -> None:
    pkt = bytearray(encode_fast_status([(1, 0, h("01 02")), (2, 0, h("03 04"))]))
    pkt[12] ^= 1  # first block's CRC
    fixed = crc16(pkt[:-2])
    pkt[-2:] = fixed.to_bytes(2, "little")
    with pytest.raises(PacketError, match="running CRC of block at byte 8"):
        decode_fast_status(bytes(pkt), [2, 2])


_packets = st.lists(
    st.tuples(
        st.integers(0, 252) | st.just(0xFE), st.sampled_from([1, 2, 3, 0x82, 0x92]), st.binary(max_size=30)
    ),
    min_size=1,
    max_size=6,
)


@settings(max_examples=150)
@given(
    _packets,
    st.lists(st.binary(max_size=8).filter(lambda b: 0xFF not in b), min_size=7, max_size=7),
    st.data(),
)
def test_parser_finds_every_packet_in_any_chunking(
    packets: list[tuple[int, int, bytes]], garbage: list[bytes], data: st.DataObject
) -> None:
    stream = b"".join(garbage[i] + encode_instruction(*p) for i, p in enumerate(packets)) + garbage[-1]
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=8)))
    parser = PacketParser()
    got: list[InstructionPacket] = []
    prev = 0
    for cut in [*cuts, len(stream)]:
        got += parser.feed(stream[prev:cut])
        prev = cut
    assert got == [InstructionPacket(*p) for p in packets]


def test_parser_frames_by_len_so_an_unstuffed_packet_is_taken() -> None:
    # dynamixel-sdk 4.1 (Python) sends packets that need stuffing unstuffed (it drops addStuffing's
    # result); LEN and CRC are consistent, and the receiver frames by LEN, so the packet is taken whole
    params = h("74 00 ff ff fd 00")
    body = h("03") + params
    head = HEADER + h("01 09 00")
    crc = crc16(head + body)
    unstuffed = head + body + crc.to_bytes(2, "little")
    assert PacketParser().feed(unstuffed + encode_instruction(1, 1)) == [
        InstructionPacket(1, 3, params),
        InstructionPacket(1, 1, b""),
    ]
