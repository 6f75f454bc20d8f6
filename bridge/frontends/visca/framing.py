"""VISCA over IP framing: Sony's 8-byte header before each VISCA message, one message per UDP datagram.

Header (big-endian): payload type (2 bytes), payload length (2 bytes, 1 to 16), sequence number
(4 bytes). Payload types: VISCA command 01 00, VISCA inquiry 01 10, VISCA reply 01 11, VISCA device
setting command 01 20, control command 02 00, control reply 02 01. A reply carries the sequence number
of the message it answers. Control commands: RESET ``01`` (the peer's sequence numbering starts again;
answered on 02 01 with ``01``); ERROR ``0F 01`` (abnormality in the sequence number: a retransmission
of a message already performed) and ``0F 02`` (abnormality in the message: a payload type the
device does not take), which the device sends on 02 00.

Pure: bytes in, bytes out.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

__all__ = [
    "HEADER_SIZE",
    "MAX_PAYLOAD",
    "SEQUENCE_MAX",
    "FrameError",
    "Packet",
    "PayloadType",
    "control_error",
    "control_reset_ack",
    "decode_packet",
    "encode_packet",
    "reply_packet",
]

HEADER_SIZE = 8
MAX_PAYLOAD = 16
SEQUENCE_MAX = 0xFFFF_FFFF
_HEADER = struct.Struct(">HHI")


class PayloadType(IntEnum):
    COMMAND = 0x0100
    INQUIRY = 0x0110
    REPLY = 0x0111
    DEVICE_SETTING = 0x0120
    CONTROL = 0x0200
    CONTROL_REPLY = 0x0201


#: Control command payloads.
CONTROL_RESET = b"\x01"
CONTROL_ERROR_SEQUENCE = b"\x0f\x01"
CONTROL_ERROR_MESSAGE = b"\x0f\x02"


@dataclass(frozen=True)
class Packet:
    """One VISCA over IP datagram: its payload type (an int: unknown types are kept), sequence number
    and payload (the VISCA message)."""

    payload_type: int
    sequence: int
    payload: bytes


class FrameError(ValueError):
    """A datagram that is not a VISCA over IP packet. ``sequence`` is the header's when there is one
    (the answer goes back with it), ``length_error``: the length field disagrees with the payload."""

    def __init__(self, text: str, *, sequence: int | None = None, payload_type: int | None = None) -> None:
        super().__init__(text)
        self.sequence = sequence
        self.payload_type = payload_type


def encode_packet(payload_type: int, sequence: int, payload: bytes) -> bytes:
    """The datagram: header then ``payload`` (1 to 16 bytes)."""
    if not 1 <= len(payload) <= MAX_PAYLOAD:
        raise ValueError(f"a VISCA over IP payload is 1 to {MAX_PAYLOAD} bytes, got {len(payload)}")
    if not 0 <= sequence <= SEQUENCE_MAX:
        raise ValueError(f"sequence number {sequence} is not a 32-bit unsigned number")
    return _HEADER.pack(payload_type, len(payload), sequence) + payload


def decode_packet(data: bytes) -> Packet:
    """The packet in ``data``; :class:`FrameError` when shorter than a header (no sequence number to
    answer with) or when the length field is not the payload's length, 1 to 16 (with the sequence)."""
    if len(data) < HEADER_SIZE:
        raise FrameError(f"{len(data)} bytes: shorter than the {HEADER_SIZE}-byte header")
    payload_type, length, sequence = _HEADER.unpack_from(data)
    payload = data[HEADER_SIZE:]
    if length != len(payload) or not 1 <= length <= MAX_PAYLOAD:
        raise FrameError(
            f"payload length field {length}, {len(payload)} bytes follow (1 to {MAX_PAYLOAD})",
            sequence=sequence,
            payload_type=payload_type,
        )
    return Packet(payload_type, sequence, payload)


def reply_packet(sequence: int, message: bytes) -> bytes:
    """A VISCA reply (01 11) carrying ``message`` with the request's ``sequence``."""
    return encode_packet(PayloadType.REPLY, sequence, message)


def control_reset_ack(sequence: int) -> bytes:
    """The answer to RESET: control reply (02 01) ``01``."""
    return encode_packet(PayloadType.CONTROL_REPLY, sequence, CONTROL_RESET)


def control_error(sequence: int, *, in_sequence: bool) -> bytes:
    """Control command ERROR (02 00): ``0F 01`` for an abnormal sequence number (``in_sequence``),
    else ``0F 02`` for an abnormal message (type)."""
    return encode_packet(
        PayloadType.CONTROL, sequence, CONTROL_ERROR_SEQUENCE if in_sequence else CONTROL_ERROR_MESSAGE
    )
