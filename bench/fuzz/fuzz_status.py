"""Fuzz the bus's Protocol 2.0 status parsers (bridge/servo/protocol2.py): bytes as a servo line sends them.

Targets, each over the same input: :func:`decode_status` (one whole packet), :class:`StatusStream` (the
Sync Read / broadcast ping framer, fed in chunks), :meth:`SyncRead.values` of every framed status, and
:meth:`FastSyncRead.decode` of the three Fast Sync Reads the bus sends (Present Velocity + Position,
Present Position, the housekeeping RAM block) for 1, 2 or 3 servos.

Input: byte 0 selects the group, the IDs, the chunk size and whether the reply's framing is repaired
(header, IDs, CRC made right, so the fuzzer reaches the field unpacking); the rest is the wire bytes.

Accepted: :class:`PacketError` (a ValueError) from the decoders, as documented. Anything else is a
finding, and so is a broken invariant: a framer buffer that outgrows one packet, statuses that depend on
how the bytes were chunked, a decoded reply of the wrong shape.
"""

from __future__ import annotations

import struct
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # the harness helpers sit next to this script (not a package)

with atheris.instrument_imports(include=_harness.INSTRUMENT):
    from bridge.servo import protocol2 as p2
    from bridge.servo.rig_setup import P2_RAM_BLOCK

_IDS = ((1, 2), (1, 2, 3), (1,))
_START, _LENGTH = P2_RAM_BLOCK
#: what bridge/servo/bus.py builds: (address, length, fields) of each per-tick / housekeeping read
_GROUPS = ((128, 8, "ii"), (132, 4, "i"), (_START, _LENGTH, f"{_LENGTH}s"))
_FAST = [[p2.FastSyncRead(a, n, ids, f) for ids in _IDS] for a, n, f in _GROUPS]
_PLAIN = [[p2.SyncRead(a, n, ids, f) for ids in _IDS] for a, n, f in _GROUPS]
_CHUNKS = (1, 2, 3, 7, 13, 64, 512, 1 << 30)
_NFIELDS = tuple(len(struct.unpack("<" + f, bytes(n))) for _, n, f in _GROUPS)


def _repair(fast: p2.FastSyncRead, body: bytes, fix_ids: bool) -> bytes:
    """``body`` made into a reply of the right length, header and CRC (and IDs)."""
    n = fast.reply_length
    packet = bytearray(fast.reply_head + body[: n - 10].ljust(n - 10, b"\x00") + b"\x00\x00")
    if fix_ids:
        stride = fast.length + 4
        for k, servo_id in enumerate(fast.ids):
            packet[9 + k * stride] = servo_id
    crc = p2.crc16(packet[:-2])
    packet[-2:] = struct.pack("<H", crc)
    return bytes(packet)


def _frame_all(data: bytes, chunk: int) -> tuple[list[p2.Status], int]:
    stream = p2.StatusStream()
    out: list[p2.Status] = []
    for i in range(0, len(data), chunk):
        out += stream.feed(data[i : i + chunk])
        if len(stream._buf) >= p2.MAX_PACKET_LEN:
            raise AssertionError(f"StatusStream holds {len(stream._buf)} bytes, more than one packet")
    return out, stream.corrupt


def TestOneInput(data: bytes) -> None:
    if not data:
        return
    sel, body = data[0], data[1:]
    group, ids_k = sel & 3, (sel >> 2) & 3
    if group == 3:
        group = 0
    if ids_k == 3:
        ids_k = 1

    try:
        st = p2.decode_status(body)
    except p2.PacketError:
        pass  # the decoder's documented refusal: the framer below still runs on the same bytes
    else:
        assert st.servo_id == body[4] and 0 <= st.error <= 0xFF and len(st.params) <= len(body) - 11

    chunk = _CHUNKS[sel >> 5]
    framed, corrupt = _frame_all(body, chunk)
    whole, corrupt_whole = _frame_all(body, 1 << 30)
    if framed != whole or corrupt != corrupt_whole:
        raise AssertionError(f"StatusStream frames differently in {chunk}-byte chunks: {framed} vs {whole}")
    plain = _PLAIN[group][ids_k]
    for status in framed:
        try:
            values = plain.values(status)
        except p2.PacketError:
            continue
        assert len(values) == _NFIELDS[group], values

    fast = _FAST[group][ids_k]
    packet = _repair(fast, body, bool(sel & 0x10)) if sel & 0x20 else body
    try:
        errors, fields = fast.decode(packet)
    except p2.PacketError:
        return
    n = len(fast.ids)
    assert len(errors) == n and all(0 <= e <= 0xFF for e in errors), errors
    assert all(len(f) == n for f in fields), fields


def seeds() -> list[bytes]:
    from firmware_sim.dxl.protocol2 import encode_fast_status

    out = []
    statuses = _harness.golden_packets("status")
    for sel in (0x00, 0x25, 0xE4, 0x41):
        out += [bytes((sel,)) + p for p in statuses]
        out.append(bytes((sel,)) + b"".join(statuses))  # a Sync Read's replies back to back
        out.append(bytes((sel,)) + b"\xff\x00\xff\xff" + b"".join(statuses[:2]))  # noise before them
    for group, (_, length, _) in enumerate(_GROUPS):
        for ids_k, ids in enumerate(_IDS):
            blocks = [(i, 0x80 if i == 2 else 0, bytes(range(i, i + length))) for i in ids]
            out.append(bytes((group | ids_k << 2,)) + encode_fast_status(blocks))
    return out


if __name__ == "__main__":
    _harness.main(TestOneInput, seeds)
