"""Fuzz the simulator's instruction parsers: host bytes as they reach ``firmware-sim dxl``.

Targets (firmware-sim/firmware_sim/dxl/): the Protocol 2.0 streaming receiver
:class:`protocol2.PacketParser` (fed in chunks, with the byte-to-byte idle timeout on and off), the
strict decoders :func:`protocol2.decode_instruction`, :func:`protocol2.decode_status` and
:func:`protocol2.decode_fast_status` (block lengths from the input), and Protocol 1.0's
:class:`protocol1.Protocol1Parser`, :func:`protocol1.decode_instruction` and :func:`protocol1.decode_status`.

Input: byte 0 selects the chunk size and the fast-status block lengths; the rest is the wire bytes.

Accepted: :class:`protocol2.PacketError` (a ValueError) from the strict decoders, as documented; the
streaming parsers raise nothing. A finding is any other exception, a parser buffer that outgrows one
packet, or packets that depend on how the bytes were chunked.
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # the harness helpers sit next to this script (not a package)

with atheris.instrument_imports(include=_harness.INSTRUMENT):
    from firmware_sim.dxl import protocol1 as p1
    from firmware_sim.dxl import protocol2 as p2

_CHUNKS = (1, 2, 5, 11, 64, 1 << 30)
_BLOCKS = ((4,), (4, 4), (8, 8), (35, 35, 35), (0,), (8,), (2, 4, 1), (1,))


def _feed2(data: bytes, chunk: int, idle: bool) -> list[p2.InstructionPacket]:
    parser = p2.PacketParser(idle_timeout_s=p2.BYTE_TO_BYTE_TIMEOUT_S if idle else None)
    out: list[p2.InstructionPacket] = []
    for k, i in enumerate(range(0, len(data), chunk)):
        # every 4th chunk arrives after a pause longer than the byte-to-byte time
        now = k * 0.0005 + (k // 4) * 0.002
        out += parser.feed(data[i : i + chunk], now)
        if parser.pending >= p2.MAX_PACKET_LEN:
            raise AssertionError(f"PacketParser holds {parser.pending} bytes, more than one packet")
    return out


def _feed1(data: bytes, chunk: int) -> list[p2.InstructionPacket]:
    parser = p1.Protocol1Parser(idle_timeout_s=None)
    out: list[p2.InstructionPacket] = []
    for i in range(0, len(data), chunk):
        out += parser.feed(data[i : i + chunk])
        if len(parser._buf) >= 4 + 256:
            raise AssertionError(f"Protocol1Parser holds {len(parser._buf)} bytes, more than one packet")
    return out


def TestOneInput(data: bytes) -> None:
    if not data:
        return
    sel, body = data[0], data[1:]
    chunk = _CHUNKS[(sel & 7) % len(_CHUNKS)]

    got = _feed2(body, chunk, idle=False)
    if got != _feed2(body, 1 << 30, idle=False):
        raise AssertionError(f"PacketParser frames differently in {chunk}-byte chunks")
    for pkt in got:
        assert 0 <= pkt.servo_id <= 0xFE and pkt.servo_id != 0xFD and pkt.instruction != p2.STATUS_INSTRUCTION
    _feed2(body, chunk, idle=True)

    for decode in (p2.decode_instruction, p2.decode_status):
        with contextlib.suppress(p2.PacketError):
            decode(body)
    try:
        blocks = p2.decode_fast_status(body, _BLOCKS[sel >> 5])
    except p2.PacketError:
        pass  # the strict decoder's documented refusal: nothing more to check
    else:
        assert [len(b.params) for b in blocks] == list(_BLOCKS[sel >> 5])

    got1 = _feed1(body, chunk)
    if got1 != _feed1(body, 1 << 30):
        raise AssertionError(f"Protocol1Parser frames differently in {chunk}-byte chunks")
    for decode1 in (p1.decode_instruction, p1.decode_status):
        with contextlib.suppress(p2.PacketError):
            decode1(body)


def seeds() -> list[bytes]:
    out = []
    packets = _harness.golden_packets()
    p1_packets = [
        p1.encode_instruction(1, p1.PING),
        p1.encode_instruction(1, p1.READ, bytes((36, 4))),
        p1.encode_instruction(0xFE, p1.SYNC_WRITE, bytes((30, 2, 1, 0, 2, 2, 0, 1))),
        p1.encode_status(1, 0, bytes((0, 2))),
    ]
    fast = p2.encode_fast_status([(1, 0, bytes(4)), (2, 0x80, b"\x01\x02\x03\x04")])
    for sel in (0x00, 0x21, 0x43, 0x05):
        out += [bytes((sel,)) + p for p in packets + p1_packets]
        out.append(bytes((sel,)) + b"\xff\xfd\x00" + b"".join(packets) + b"".join(p1_packets))
        out.append(bytes((sel,)) + fast)
    return out


if __name__ == "__main__":
    _harness.main(TestOneInput, seeds)
