"""Dynamixel Protocol 2.0 codec for the bus's per-tick path: pure code, no I/O, no clock, no logging.

Layout (e-manual ``protocol2``)::

    instruction: FF FF FD 00 | ID | LEN_L LEN_H | INST | P1..Pn | CRC_L CRC_H
    status:      FF FF FD 00 | ID | LEN_L LEN_H | 0x55 | ERR | P1..Pn | CRC_L CRC_H

``LEN`` counts the bytes after it (instruction, [error,] parameters, CRC) after stuffing; the CRC-16
(polynomial 0x8005, init 0, MSB first, no reflection: CRC-16/BUYPASS) covers every byte from the header
to the last parameter, after stuffing. Stuffing inserts ``FD`` after every ``FF FF FD`` from the
instruction byte to the last parameter. A Fast Sync Read reply is one status packet from ID 0xFE,
not stuffed, with a block ``ERR ID DATA CRC`` per servo whose CRC is the running CRC of the packet so far
(the last one is the packet's).

Why our own codec next to dynamixel-sdk's: the SDK's packet code rebuilds its 256-entry CRC table on
every call and allocates 1024-entry lists per packet, which costs about 130 us of CPU per Sync Write +
Fast Sync Read cycle, and its group reads drop each servo's error byte (the Alert bit). Here the table
is built once, the Sync Write is a prepared buffer whose goal bytes are packed in place, the Fast Sync
Read request is constant bytes, and the reply parser keeps every servo's error byte. The SDK's
PacketHandler stays the implementation of everything else (ping, single reads and writes, reboot,
factory reset); see docs/servo-bus.md.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

from bridge.errors import DeviceError

__all__ = [
    "ALERT_BIT",
    "BROADCAST_ID",
    "ERROR_NUMBERS",
    "HEADER",
    "MAX_ID",
    "MAX_PACKET_LEN",
    "STATUS_INSTRUCTION",
    "FastSyncRead",
    "Instruction",
    "PacketError",
    "Status",
    "StatusStream",
    "SyncRead",
    "SyncWrite",
    "crc16",
    "decode_instruction",
    "decode_status",
    "describe_error",
    "encode_instruction",
    "encode_status",
    "stuff",
    "unstuff",
]

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC
STATUS_INSTRUCTION = 0x55
ALERT_BIT = 0x80
#: The longest packet (header to CRC) either side accepts: the SDK's and the firmware's limit.
MAX_PACKET_LEN = 1024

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
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93
    FAST_BULK_READ = 0x9A


#: Status error numbers (bits 0-6 of the ERR byte; bit 7 is the Alert bit).
ERROR_NUMBERS: Mapping[int, str] = {
    1: "Result Fail",
    2: "Instruction Error",
    3: "CRC Error",
    4: "Data Range Error",
    5: "Data Length Error",
    6: "Data Limit Error",
    7: "Access Error",
}


def describe_error(error: int) -> str:
    """``0x84`` -> ``"Data Range Error (4), Alert"``; ``0`` -> ``"no error"``."""
    number = error & 0x7F
    parts = []
    if number:
        parts.append(f"{ERROR_NUMBERS.get(number, 'unknown error')} ({number})")
    if error & ALERT_BIT:
        parts.append("Alert")
    return ", ".join(parts) if parts else "no error"


class PacketError(DeviceError, ValueError):
    """Bytes that are not the packet expected (the message says why)."""


def _make_crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _make_crc_table()
# Two bytes at a time: the register is 16 bits wide, so after a 16-bit word ``w`` (first byte high) the
# CRC depends only on ``crc ^ w``; 65536 entries, built once at import (about 20 ms).
_CRC_WORDS = tuple(
    ((_CRC_TABLE[x >> 8] << 8) & 0xFF00) ^ _CRC_TABLE[(_CRC_TABLE[x >> 8] >> 8) ^ (x & 0xFF)]
    for x in range(65536)
)
_WORDS = tuple(struct.Struct(f">{n}H") for n in range(MAX_PACKET_LEN // 2 + 1))


def crc16(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """CRC-16/BUYPASS of ``data``, continuing from ``crc`` (0 starts a fresh CRC)."""
    return _crc_span(data, 0, len(data), crc)


def _crc_span(data: bytes | bytearray | memoryview, start: int, end: int, crc: int = 0) -> int:
    """The CRC of ``data[start:end]`` continuing from ``crc``, a 16-bit word per table lookup."""
    n = end - start
    words = _CRC_WORDS
    if n >= 2:
        if n // 2 < len(_WORDS):
            it = _WORDS[n // 2].unpack_from(data, start)
        else:
            it = struct.unpack_from(f">{n // 2}H", data, start)
        for w in it:
            crc = words[crc ^ w]
    if n & 1:
        crc = ((crc << 8) & 0xFF00) ^ _CRC_TABLE[(crc >> 8) ^ data[end - 1]]
    return crc


def stuff(body: bytes) -> bytes:
    """Byte-stuff an instruction..last-parameter span: every ``FF FF FD`` becomes ``FF FF FD FD``."""
    if _STUFF_PATTERN not in body:
        return body
    return body.replace(_STUFF_PATTERN, _STUFFED)


def unstuff(body: bytes) -> bytes:
    """The inverse of :func:`stuff`."""
    if _STUFFED not in body:
        return body
    return body.replace(_STUFFED, _STUFF_PATTERN)


def _frame(servo_id: int, body: bytes) -> bytes:
    length = len(body) + 2
    head = HEADER + bytes((servo_id, length & 0xFF, length >> 8))
    crc = crc16(body, crc16(head))
    packet = head + body + bytes((crc & 0xFF, crc >> 8))
    if len(packet) > MAX_PACKET_LEN:
        raise PacketError(f"packet of {len(packet)} bytes is longer than {MAX_PACKET_LEN}")
    return packet


def _check_id(servo_id: int) -> None:
    if not 0 <= servo_id <= BROADCAST_ID or servo_id == 0xFD:
        raise PacketError(f"packet ID {servo_id} is not 0-252 or 254 (broadcast)")


def encode_instruction(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """The whole instruction packet as it goes on the wire (stuffed, with CRC)."""
    _check_id(servo_id)
    return _frame(servo_id, stuff(bytes((instruction,)) + params))


def encode_status(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """The whole status packet as a servo sends it (stuffed, with CRC)."""
    _check_id(servo_id)
    return _frame(servo_id, stuff(bytes((STATUS_INSTRUCTION, error)) + params))


@dataclass(frozen=True, slots=True)
class Status:
    """One servo's status: its ID, the whole ERR byte (Alert bit included) and the unstuffed params."""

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
        raise PacketError(f"{what}: LEN says {length} but {len(packet) - 7} bytes follow it")
    crc = packet[-2] | packet[-1] << 8
    calc = crc16(packet[:-2])
    if crc != calc:
        raise PacketError(f"{what}: CRC is 0x{crc:04x}, expected 0x{calc:04x}")


def decode_instruction(packet: bytes) -> tuple[int, int, bytes]:
    """``(id, instruction, unstuffed params)`` of one whole instruction packet; PacketError if not one."""
    _check_frame(packet, "instruction packet")
    if packet[7] == STATUS_INSTRUCTION:
        raise PacketError("instruction packet: instruction byte is 0x55 (a status packet)")
    return packet[4], packet[7], unstuff(packet[8:-2])


def decode_status(packet: bytes) -> Status:
    """One whole (stuffed) status packet; PacketError if it is not one."""
    _check_frame(packet, "status packet")
    if len(packet) < 11:
        raise PacketError("status packet: no error byte")
    if packet[7] != STATUS_INSTRUCTION:
        raise PacketError(f"status packet: instruction byte is 0x{packet[7]:02x}, not 0x55")
    body = unstuff(packet[7:-2])  # stuffing runs from the instruction byte on: it can span ERR
    return Status(packet[4], body[1], body[2:])


class StatusStream:
    """Frames status packets out of a byte stream (Sync Read replies, broadcast ping replies).

    Bytes before a header are skipped; a header with an impossible ID or LEN is a false start; a packet
    whose CRC does not match is counted in ``corrupt`` and the search resumes one byte after its header
    (stuffing guarantees no header inside a well-formed packet); instruction packets (an echo on a
    shared line) are skipped.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.corrupt = 0

    def feed(self, data: bytes) -> list[Status]:
        buf = self._buf
        buf += data
        out: list[Status] = []
        pos = 0
        n = len(buf)
        while True:
            start = buf.find(HEADER, pos)
            if start < 0:
                keep = next((k for k in (3, 2, 1) if n - pos >= k and buf[n - k :] == HEADER[:k]), 0)
                del buf[: n - keep]
                return out
            if n - start < 7:
                del buf[:start]
                return out
            servo_id = buf[start + 4]
            length = buf[start + 5] | buf[start + 6] << 8
            total = length + 7
            if servo_id in (0xFD, 0xFF) or length < 4 or total > MAX_PACKET_LEN:
                pos = start + 1
                continue
            if n - start < total:
                del buf[:start]
                return out
            end = start + total
            if crc16(memoryview(buf)[start : end - 2]) != buf[end - 2] | buf[end - 1] << 8:
                self.corrupt += 1
                pos = start + 1
                continue
            if buf[start + 7] == STATUS_INSTRUCTION:
                body = unstuff(bytes(buf[start + 7 : end - 2]))  # stuffing can span the error byte
                out.append(Status(servo_id, body[1], body[2:]))
            pos = end


_SIZES = {1: "b", 2: "h", 4: "i"}


class SyncWrite:
    """A prepared Sync Write of one ``size``-byte item (1, 2 or 4, signed little-endian) to ``ids``.

    :meth:`encode` packs the values into a buffer built once and computes the CRC from the state after
    the constant prefix; a value whose bytes need stuffing takes the general encoder.
    """

    def __init__(self, address: int, size: int, ids: Sequence[int]) -> None:
        if size not in _SIZES:
            raise ValueError(f"item size {size} is not 1, 2 or 4")
        if not ids:
            raise ValueError("a Sync Write needs at least one ID")
        for i in ids:
            if not 0 <= i <= MAX_ID:
                raise PacketError(f"servo ID {i} is not 0-252")
        self.address = address
        self.size = size
        self.ids = tuple(ids)
        n = len(self.ids)
        length = 3 + 4 + n * (size + 1)  # instruction, address, size, blocks, CRC
        head = (
            HEADER
            + bytes((BROADCAST_ID, length & 0xFF, length >> 8, Instruction.SYNC_WRITE))
            + struct.pack("<HH", address, size)
        )
        self._buf = bytearray(head + b"\x00" * (n * (size + 1)) + b"\x00\x00")
        self._offsets = tuple(len(head) + k * (size + 1) + 1 for k in range(n))
        for k, i in enumerate(self.ids):
            self._buf[self._offsets[k] - 1] = i
        self._body_start = len(head)
        self._crc_end = len(self._buf) - 2
        # the CRC after the header, address and size (constant)
        self._crc_prefix = crc16(self._buf[: self._body_start])
        self._item = struct.Struct("<" + _SIZES[size])
        self._n = n
        span = self._crc_end - self._body_start
        self._words = struct.Struct(f">{span // 2}H")  # the variable span as CRC words
        self._odd = bool(span & 1)

    @property
    def packet_length(self) -> int:
        """Bytes of the packet when nothing needs stuffing."""
        return len(self._buf)

    def encode(self, values: Sequence[int]) -> bytes:
        """The packet setting each ID's item to its value (in ``ids`` order)."""
        if len(values) != self._n:
            raise ValueError(f"expected {self._n} values, got {len(values)}")
        buf = self._buf
        pack = self._item.pack_into
        for off, v in zip(self._offsets, values):  # noqa: B905 (lengths checked above)
            pack(buf, off, v)
        end = self._crc_end
        start = self._body_start
        if buf.find(_STUFF_PATTERN, start, end) >= 0:
            return encode_instruction(BROADCAST_ID, Instruction.SYNC_WRITE, bytes(buf[8:end]))
        crc = self._crc_prefix
        table = _CRC_WORDS
        for w in self._words.unpack_from(buf, start):
            crc = table[crc ^ w]
        if self._odd:
            crc = ((crc << 8) & 0xFF00) ^ _CRC_TABLE[(crc >> 8) ^ buf[end - 1]]
        buf[end] = crc & 0xFF
        buf[end + 1] = crc >> 8
        return bytes(buf)


class FastSyncRead:
    """A prepared Fast Sync Read of ``length`` bytes at ``address`` from ``ids``, and its reply parser.

    ``fields`` is the struct format of one servo's data (little-endian; ``"ii"`` for Present Velocity
    and Present Position, 128..135). :meth:`decode` takes exactly :attr:`reply_length` bytes starting
    at the header, unpacks the whole reply in one call, checks the IDs and the packet CRC, and returns
    each servo's whole error byte (Alert bit kept) and each field's values across the servos.
    """

    def __init__(self, address: int, length: int, ids: Sequence[int], fields: str) -> None:
        self.address = address
        self.length = length
        self.ids = tuple(ids)
        one = struct.Struct("<" + fields)
        if one.size != length:
            raise ValueError(f"fields {fields!r} are {one.size} bytes, not {length}")
        self._nfields = len(one.unpack(bytes(length)))
        self._stride = self._nfields + 3  # error, ID, fields..., CRC
        self._field_slices = tuple(slice(3 + k, None, self._stride) for k in range(self._nfields))
        self._layout = struct.Struct("<8s" + ("BB" + fields + "H") * len(self.ids))
        params = struct.pack("<HH", address, length) + bytes(self.ids)
        self.request = encode_instruction(BROADCAST_ID, Instruction.FAST_SYNC_READ, params)
        body = 1 + len(self.ids) * (length + 4)
        self.reply_head = HEADER + bytes((BROADCAST_ID, body & 0xFF, body >> 8, STATUS_INSTRUCTION))
        self.reply_length = 7 + body
        self._crc_head = crc16(self.reply_head)  # the CRC state after the constant header
        span = self.reply_length - 10  # after the header, before the packet CRC
        self._words = struct.Struct(f">{span // 2}H")
        self._odd = bool(span & 1)

    def decode(self, packet: bytes) -> tuple[tuple[int, ...], tuple[tuple[Any, ...], ...]]:
        """``(errors, fields)``: every servo's error byte, and per field the servos' values (ints, or
        bytes for an ``"Ns"`` field), in ``ids`` order; PacketError for a reply that is not this one's."""
        n = self.reply_length
        if len(packet) != n:
            raise PacketError(f"fast sync read reply: {len(packet)} bytes, expected {n}")
        flat = self._layout.unpack(packet)
        if flat[0] != self.reply_head:
            raise PacketError("fast sync read reply: wrong header, ID or length")
        st = self._stride
        if flat[2::st] != self.ids:
            raise PacketError(f"fast sync read reply: IDs {flat[2::st]}, expected {self.ids}")
        crc = self._crc_head
        table = _CRC_WORDS
        for w in self._words.unpack_from(packet, 8):
            crc = table[crc ^ w]
        if self._odd:
            crc = ((crc << 8) & 0xFF00) ^ _CRC_TABLE[(crc >> 8) ^ packet[n - 3]]
        if crc != flat[-1]:
            raise PacketError("fast sync read reply: CRC does not match")
        return flat[1::st], tuple([flat[k] for k in self._field_slices])


class SyncRead:
    """A prepared (plain) Sync Read: one normal status packet per servo, framed by :class:`StatusStream`."""

    def __init__(self, address: int, length: int, ids: Sequence[int], fields: str) -> None:
        self.address = address
        self.length = length
        self.ids = tuple(ids)
        self._struct = struct.Struct("<" + fields)
        if self._struct.size != length:
            raise ValueError(f"fields {fields!r} are {self._struct.size} bytes, not {length}")
        params = struct.pack("<HH", address, length) + bytes(self.ids)
        self.request = encode_instruction(BROADCAST_ID, Instruction.SYNC_READ, params)
        #: reply bytes when nothing needs stuffing
        self.reply_length = len(self.ids) * (11 + length)

    def values(self, status: Status) -> tuple[Any, ...]:
        if len(status.params) != self.length:
            raise PacketError(
                f"sync read reply of ID {status.servo_id}: {len(status.params)} data bytes, "
                f"expected {self.length}"
            )
        return self._struct.unpack(status.params)
