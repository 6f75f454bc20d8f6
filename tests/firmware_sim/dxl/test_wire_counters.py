"""The simulator's receiver counters (torn packets, skipped bytes, CRC errors, pending bytes) and the
``peek`` control command: pure parser cases with exact counts, then the same counters and ``peek``
through ``firmware-sim dxl`` over its real pty and control socket."""

from __future__ import annotations

import time

import serial
from firmware_sim.dxl.protocol2 import (
    BYTE_TO_BYTE_TIMEOUT_S,
    InstructionPacket,
    PacketParser,
    encode_instruction,
    encode_status,
)

from tests.servo.conftest import Sim

PING1 = encode_instruction(1, 1)
READ2 = encode_instruction(2, 2, bytes.fromhex("84 00 04 00"))


def counts(p: PacketParser) -> tuple[int, int, int, int]:
    return p.torn, p.skipped, p.crc_errors, p.pending


def test_whole_packets_in_any_chunks_count_nothing() -> None:
    stream = PING1 + READ2 + encode_status(3, 0, b"\x01") + PING1
    p = PacketParser()
    got: list[InstructionPacket] = []
    for i in range(len(stream)):
        got += p.feed(stream[i : i + 1], now=i * 1e-5)
    assert len(got) == 3
    assert counts(p) == (0, 0, 0, 0)
    assert p.expire(1.0) is False


def test_noise_between_packets_is_counted_byte_for_byte() -> None:
    p = PacketParser()
    got = p.feed(bytes.fromhex("00 12 ff") + PING1 + bytes.fromhex("ff ff 7e") + READ2 + b"\x55")
    assert got == [InstructionPacket(1, 1, b""), InstructionPacket(2, 2, bytes.fromhex("84 00 04 00"))]
    assert counts(p) == (0, 7, 0, 0)


def test_a_false_start_is_skipped_bytes() -> None:
    p = PacketParser()
    assert p.feed(bytes.fromhex("ff ff fd 00 ff 03 00") + PING1) == [InstructionPacket(1, 1, b"")]
    assert counts(p) == (0, 7, 0, 0)


def test_a_bad_crc_is_a_crc_error_and_its_bytes_are_skipped() -> None:
    bad = bytearray(encode_instruction(1, 3, bytes.fromhex("74 00 00 02 00 00")))
    bad[9] ^= 0x10
    p = PacketParser()
    got = p.feed(bytes(bad) + PING1)
    assert [g.crc_ok for g in got] == [False, True]
    assert counts(p) == (0, len(bad), 1, 0)


def test_a_packet_torn_at_the_end_is_counted_by_expire() -> None:
    p = PacketParser()
    assert p.feed(READ2[:9], now=0.0) == []
    assert counts(p) == (0, 0, 0, 9)
    assert p.expire(BYTE_TO_BYTE_TIMEOUT_S / 2) is False  # the rest may still come
    assert p.expire(0.002) is True
    assert counts(p) == (1, 0, 0, 0)


def test_a_torn_packet_dropped_when_the_next_one_comes_late() -> None:
    p = PacketParser()
    p.feed(READ2[:9], now=0.0)
    assert p.feed(PING1, now=0.01) == [InstructionPacket(1, 1, b"")]
    assert counts(p) == (1, 0, 0, 0)


def test_a_torn_packet_glued_to_the_next_within_the_byte_time() -> None:
    # the torn start claims LEN bytes that the next packet fills: a CRC error, then the ping is found
    # inside; the torn bytes and the ten zeros after the ping are skipped
    p = PacketParser()
    p.feed(READ2[:9], now=0.0)
    got = p.feed(PING1 + bytes(10), now=0.001)
    assert got[-1] == InstructionPacket(1, 1, b"")
    assert [g.crc_ok for g in got] == [False, True]
    assert counts(p) == (0, 9 + 10, 1, 0)
    assert p.expire(1.0) is False  # the trailing zeros were skipped: nothing held


def test_a_header_prefix_that_times_out_is_skipped_bytes() -> None:
    p = PacketParser()
    p.feed(b"\x00\xff\xff", now=0.0)
    assert counts(p) == (0, 1, 0, 2)
    assert p.expire(0.01) is True
    assert counts(p) == (0, 3, 0, 0)


def _stats(sim: Sim) -> dict[str, int]:
    stats: dict[str, int] = sim.ctl(cmd="state")["stats"]
    return {k: stats[k] for k in ("torn_packets", "skipped_bytes", "crc_errors", "pending_bytes")}


def test_the_simulator_reports_torn_packets_and_noise(sim: Sim) -> None:
    zero = {"torn_packets": 0, "skipped_bytes": 0, "crc_errors": 0, "pending_bytes": 0}
    with serial.Serial(str(sim.path), 1_000_000, timeout=2.0) as host:
        host.write(PING1)
        assert len(host.read(14)) == 14  # the ping's status: the packet was whole
        assert _stats(sim) == zero
        host.write(READ2[:9])  # the host stops mid-packet, and nothing follows
        host.flush()
        deadline = time.monotonic() + 5.0
        while (got := _stats(sim))["torn_packets"] == 0:
            assert time.monotonic() < deadline, got
        assert got == {**zero, "torn_packets": 1}
        host.write(b"\x00\x01\x02" + PING1)
        assert len(host.read(14)) == 14
        assert _stats(sim) == {**zero, "torn_packets": 1, "skipped_bytes": 3}
    assert sim.ctl(cmd="reset_stats") == {"ok": True}
    assert _stats(sim) == zero


def test_peek_reads_the_control_table_without_a_packet(sim: Sim) -> None:
    from firmware_sim.dxl.control import ControlClient

    before = sim.ctl(cmd="state")["stats"]["bytes_in"]
    assert sim.ctl(cmd="peek", id=1, address=64) == {
        "ok": True, "id": 1, "address": 64, "length": 1, "hex": "00", "value": 0,
    }  # fmt: skip
    assert sim.ctl(cmd="peek", id=2, address=132, length=4)["value"] == 2048  # Present Position
    assert sim.ctl(cmd="peek", id=1, address=0, length=2)["value"] == 1060  # Model Number
    assert sim.ctl(cmd="state")["stats"]["bytes_in"] == before

    with ControlClient(sim.control_path) as c:
        assert c.send({"cmd": "peek", "id": 9, "address": 64}) == {
            "ok": False,
            "error": "peek: no servo with id 9 (ids: [1, 2])",
        }
        assert c.send({"cmd": "peek", "id": 1, "address": 660, "length": 4}) == {
            "ok": False,
            "error": "peek: field 'length' must be in [1, 2], got 4",  # the table ends at 661
        }
