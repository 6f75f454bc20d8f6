"""Dynamixel Protocol 2.0 codec: CRC-16, byte stuffing, packet encode/decode and a streaming parser.

Pure code, no I/O. Layout (e-manual ``protocol2``)::

    instruction: FF FF FD 00 | ID | LEN_L LEN_H | INST | P1..Pn | CRC_L CRC_H
    status:      FF FF FD 00 | ID | LEN_L LEN_H | 0x55 | ERR | P1..Pn | CRC_L CRC_H

``LEN`` counts the bytes after it (instruction, [error,] parameters, CRC) *after* stuffing; the CRC
(polynomial 0x8005, init 0, MSB first, no reflection) covers every byte from the header to the last
parameter, also after stuffing. Stuffing inserts ``FD`` after every ``FF FF FD`` found from the
instruction byte to the last parameter. Fast Sync/Bulk Read replies are *not* stuffed and carry a
running CRC after every servo's block (see :func:`encode_fast_status`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import IntEnum

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC
STATUS_INSTRUCTION = 0x55
ALERT_BIT = 0x80
# Longest packet the simulated firmware accepts (whole packet, header to CRC); the SDK's own limit.
MAX_PACKET_LEN = 1024
_MIN_LENGTH_FIELD = 3  # instruction + CRC
#: e-manual "Byte to Byte Time": more than 1.5 ms between bytes of an instruction packet is a
#: communication problem; the servo waits for the next header.
BYTE_TO_BYTE_TIMEOUT_S = 0.0015

_STUFF_PATTERN = b"\xff\xff\xfd"
_STUFFED = b"\xff\xff\xfd\xfd"


class Instruction(IntEnum):
    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    CONTROL_TABLE_BACKUP = 0x20
    STATUS = 0x55
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93
    FAST_BULK_READ = 0x9A


class ErrorNumber(IntEnum):
    """Status packet error numbers (bits 0-6 of the ERR byte); bit 7 is :data:`ALERT_BIT`."""

    NONE = 0
    RESULT_FAIL = 1
    INSTRUCTION = 2
    CRC = 3
    DATA_RANGE = 4
    DATA_LENGTH = 5
    DATA_LIMIT = 6
    ACCESS = 7


class PacketError(ValueError):
    """A byte string that is not a well-formed Protocol 2.0 packet (message says why)."""


def _make_crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _make_crc_table()


def crc16(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """CRC-16/BUYPASS (poly 0x8005) of ``data``, continuing from ``crc`` (0 for a fresh CRC)."""
    table = _CRC_TABLE
    for byte in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[((crc >> 8) ^ byte) & 0xFF]
    return crc


def stuff(payload: bytes) -> bytes:
    """Byte-stuff an instruction..last-parameter span: every ``FF FF FD`` becomes ``FF FF FD FD``."""
    if _STUFF_PATTERN not in payload:
        return payload
    return payload.replace(_STUFF_PATTERN, _STUFFED)


def unstuff(payload: bytes) -> bytes:
    """Inverse of :func:`stuff`: every ``FF FF FD FD`` becomes ``FF FF FD``."""
    if _STUFFED not in payload:
        return payload
    return payload.replace(_STUFFED, _STUFF_PATTERN)


def _frame(servo_id: int, body: bytes) -> bytes:
    """Header, ID, LEN and CRC around an already stuffed body (instruction .. last parameter)."""
    length = len(body) + 2
    head = HEADER + bytes((servo_id, length & 0xFF, length >> 8))
    crc = crc16(body, crc16(head))
    return head + body + bytes((crc & 0xFF, crc >> 8))


def encode_instruction(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """The whole instruction packet as it goes on the wire (stuffed, with CRC)."""
    if not 0 <= servo_id <= BROADCAST_ID or servo_id == 0xFD:
        raise PacketError(f"packet ID {servo_id} is not 0-252 or 254")
    return _frame(servo_id, stuff(bytes((instruction,)) + params))


def encode_status(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """The whole status packet as it goes on the wire (stuffed, with CRC)."""
    if not 0 <= servo_id <= BROADCAST_ID or servo_id == 0xFD:
        raise PacketError(f"packet ID {servo_id} is not 0-252 or 254")
    return _frame(servo_id, stuff(bytes((STATUS_INSTRUCTION, error)) + params))


@dataclass(frozen=True, slots=True)
class InstructionPacket:
    """An instruction packet as received. ``params`` are unstuffed.

    ``crc_ok`` is False when the packet was framed correctly but its CRC did not match; its
    instruction and parameters are then as received and must not be executed.
    """

    servo_id: int
    instruction: int
    params: bytes
    crc_ok: bool = True


@dataclass(frozen=True, slots=True)
class StatusPacket:
    servo_id: int
    error: int
    params: bytes

    @property
    def alert(self) -> bool:
        return bool(self.error & ALERT_BIT)

    @property
    def error_number(self) -> int:
        return self.error & 0x7F


def _check_frame(packet: bytes, what: str) -> None:
    if len(packet) < 10:
        raise PacketError(f"{what}: {len(packet)} bytes, shorter than the 10-byte minimum")
    if packet[:4] != HEADER:
        raise PacketError(f"{what}: header is {packet[:4].hex(' ')}, not ff ff fd 00")
    length = packet[5] | packet[6] << 8
    if length + 7 != len(packet):
        raise PacketError(f"{what}: LEN field says {length} but {len(packet) - 7} bytes follow it")
    crc = packet[-2] | packet[-1] << 8
    calc = crc16(packet[:-2])
    if crc != calc:
        raise PacketError(f"{what}: CRC is 0x{crc:04x}, expected 0x{calc:04x}")


def decode_instruction(packet: bytes) -> InstructionPacket:
    """Decode one whole instruction packet (strict: exact length, valid CRC); raises PacketError."""
    _check_frame(packet, "instruction packet")
    if packet[7] == STATUS_INSTRUCTION:
        raise PacketError("instruction packet: instruction byte is 0x55 (a status packet)")
    return InstructionPacket(packet[4], packet[7], unstuff(packet[8:-2]))


def decode_status(packet: bytes) -> StatusPacket:
    """Decode one whole (stuffed) status packet; raises PacketError."""
    _check_frame(packet, "status packet")
    if len(packet) < 11:
        raise PacketError("status packet: no error byte")
    if packet[7] != STATUS_INSTRUCTION:
        raise PacketError(f"status packet: instruction byte is 0x{packet[7]:02x}, not 0x55")
    return StatusPacket(packet[4], packet[8], unstuff(packet[9:-2]))


def encode_fast_status(blocks: Sequence[tuple[int, int, bytes]]) -> bytes:
    """The single status packet answering a Fast Sync Read / Fast Bulk Read.

    ``blocks`` are ``(servo_id, error, data)`` in the order the servos answer. Layout::

        FF FF FD 00 FE LEN 55 | ERR1 ID1 DATA1 CRC1 | ERR2 ID2 DATA2 CRC2 | ... | ERRn IDn DATAn CRC

    Each ``CRCi`` is the CRC of every byte from the header to the end of ``DATAi`` (a running CRC: each
    servo continues the CRC of what it heard on the bus); the last one is the packet CRC. Not stuffed.
    """
    if not blocks:
        raise PacketError("fast status packet needs at least one block")
    length = 1 + sum(len(data) + 4 for _, _, data in blocks)
    out = bytearray(HEADER)
    out += bytes((BROADCAST_ID, length & 0xFF, length >> 8, STATUS_INSTRUCTION))
    crc = crc16(out)
    for servo_id, error, data in blocks:
        part = bytes((error, servo_id)) + data
        crc = crc16(part, crc)
        out += part
        out += bytes((crc & 0xFF, crc >> 8))
        crc = crc16(out[-2:], crc)
    return bytes(out)


def fast_status_parts(blocks: Sequence[tuple[int, int, bytes]]) -> list[bytes]:
    """:func:`encode_fast_status` cut where each servo's contribution starts (for per-servo timing).

    The first part is the header plus servo 1's block; every later part is one servo's block. Joined,
    they are exactly the packet.
    """
    packet = encode_fast_status(blocks)
    parts = []
    start = 0
    pos = 8
    for _, _, data in blocks:
        pos += len(data) + 4
        parts.append(packet[start:pos])
        start = pos
    return parts


def decode_fast_status(packet: bytes, lengths: Iterable[int]) -> list[StatusPacket]:
    """Decode a Fast Sync/Bulk Read reply whose blocks carry ``lengths`` data bytes each.

    Checks the packet CRC and every running block CRC; raises PacketError.
    """
    _check_frame(packet, "fast status packet")
    if packet[4] != BROADCAST_ID or packet[7] != STATUS_INSTRUCTION:
        raise PacketError("fast status packet: not ID 0xFE with instruction 0x55")
    out = []
    pos = 8
    for n in lengths:
        end = pos + 2 + n
        if end + 2 > len(packet):
            raise PacketError(f"fast status packet: block at byte {pos} runs past the end")
        crc = packet[end] | packet[end + 1] << 8
        if crc != crc16(packet[:end]):
            raise PacketError(f"fast status packet: running CRC of block at byte {pos} does not match")
        out.append(StatusPacket(packet[pos + 1], packet[pos], bytes(packet[pos + 2 : end])))
        pos = end + 2
    if pos != len(packet):
        raise PacketError(f"fast status packet: {len(packet) - pos} bytes after the last block")
    return out


class PacketParser:
    """Streaming receiver: feed arbitrary chunks, get complete instruction packets back.

    - Bytes before a header ``FF FF FD 00`` are skipped (line noise, echoes, a torn packet).
    - A header whose ID is 0xFD/0xFF or whose LEN is < 3 or makes the packet longer than
      :data:`MAX_PACKET_LEN` is a false start: the parser resumes the search one byte later.
    - A packet whose CRC does not match is returned with ``crc_ok=False`` and the search resumes one
      byte after its header (stuffing guarantees no header inside a well-formed packet, so a corrupt
      LEN cannot swallow the packet that follows).
    - Status packets (instruction 0x55, other servos talking on a shared bus) are skipped.
    - ``idle_timeout_s``: when a new chunk arrives more than this after the previous one, a partially
      received packet is dropped (the e-manual's 1.5 ms byte-to-byte time), so a torn packet does not
      glue itself to the next; :meth:`expire` drops it without waiting for the next chunk.

    Counters (the simulator's ``state`` reports them): :attr:`torn` packets dropped part-way (a header
    was received, the rest never came within the byte-to-byte time), :attr:`skipped` bytes that were no
    part of a whole packet (noise, false starts, the bytes of packets whose CRC failed, a header prefix
    that timed out), :attr:`crc_errors` instruction packets framed with a bad CRC. A host that sends
    only whole packets leaves all three at 0.
    """

    def __init__(self, idle_timeout_s: float | None = BYTE_TO_BYTE_TIMEOUT_S) -> None:
        self._buf = bytearray()
        self._idle = idle_timeout_s
        self._last: float | None = None
        self.torn = 0
        self.skipped = 0
        self.crc_errors = 0

    @property
    def pending(self) -> int:
        """Bytes held waiting for the rest of a packet."""
        return len(self._buf)

    def reset(self) -> None:
        self._buf.clear()

    def expire(self, now: float) -> bool:
        """Drop what is held of a packet whose next byte is overdue (more than ``idle_timeout_s`` since
        the last chunk), counting it; True when something was dropped. :meth:`feed` does this itself
        when the next chunk comes; a caller with a timer calls this so a packet torn at the very end
        (the host stopped mid-way, and nothing followed) is counted too."""
        buf = self._buf
        if not buf or self._idle is None or self._last is None or now - self._last <= self._idle:
            return False
        if buf.startswith(HEADER):
            self.torn += 1
        else:  # a header prefix (FF, FF FF, FF FF FD) that never became a packet
            self.skipped += len(buf)
        buf.clear()
        return True

    def feed(self, data: bytes, now: float | None = None) -> list[InstructionPacket]:
        if now is not None:
            self.expire(now)
            self._last = now
        buf = self._buf
        buf += data
        out: list[InstructionPacket] = []
        pos = 0
        mark = 0  # the bytes before this index are accounted for (a whole packet, or counted as skipped)
        n = len(buf)
        while True:
            start = buf.find(HEADER, pos)
            if start < 0:
                # keep a possible header prefix at the end (up to 3 bytes)
                keep = 0
                for k in (3, 2, 1):
                    if n - pos >= k and buf[n - k : n] == HEADER[:k]:
                        keep = k
                        break
                self.skipped += n - keep - mark
                del buf[: n - keep]
                return out
            if n - start < 7:
                self.skipped += start - mark
                del buf[:start]
                return out
            servo_id = buf[start + 4]
            length = buf[start + 5] | buf[start + 6] << 8
            total = length + 7
            if servo_id in (0xFD, 0xFF) or length < _MIN_LENGTH_FIELD or total > MAX_PACKET_LEN:
                pos = start + 1
                continue
            if n - start < total:
                self.skipped += start - mark
                del buf[:start]
                return out
            end = start + total
            crc = buf[end - 2] | buf[end - 1] << 8
            inst = buf[start + 7]
            if crc16(buf[start : end - 2]) != crc:
                if inst != STATUS_INSTRUCTION:
                    self.crc_errors += 1
                    out.append(InstructionPacket(servo_id, inst, bytes(buf[start + 8 : end - 2]), False))
                pos = start + 1
                continue
            if inst != STATUS_INSTRUCTION:
                out.append(InstructionPacket(servo_id, inst, unstuff(bytes(buf[start + 8 : end - 2]))))
            self.skipped += start - mark
            mark = pos = end
