"""VISCA messages: the pan-tilt subset parsed into typed requests, and every reply the rig sends.

A message is ``81 ... FF``: address byte 81 (controller 0 to camera 1), then ``01`` for a command or
``09`` for an inquiry (``2z``: cancel the command in socket z), and the terminator FF. Replies come
from address 9 (``90``); the rig has one command socket, 1.

Commands (Sony's numbering; VV/WW pan/tilt speed 01-18h, a speed above 18h counts as 18h;
``0Y0Y0Y0Y`` a signed 16-bit value, one nibble per byte):

======================  ================================  ==========================================
IF_Clear                ``81 01 00 01 FF``                 ``90 50 FF``, no ACK
Pan-tiltDrive           ``81 01 06 01 VV WW PP TT FF``     PP 01 left, 02 right, 03 stop;
                                                           TT 01 up, 02 down, 03 stop
AbsolutePosition        ``81 01 06 02 VV WW 0Y0Y0Y0Y       pan Y, tilt Z
                        0Z0Z0Z0Z FF``
RelativePosition        ``81 01 06 03 VV WW ...`` (same)   from the current target
Home / Reset            ``81 01 06 04 FF`` / ``06 05``     to the home pose
Memory                  ``81 01 04 3F 0p pp FF``           p 0 reset, 1 set, 2 recall; pp preset 0-FFh
Command cancel          ``81 2z FF``                       ``90 6z 04 FF`` or ``90 6z 05 FF``
Pan-tiltPosInq          ``81 09 06 12 FF``                 ``90 50 0w0w0w0w 0z0z0z0z FF``, no ACK
======================  ================================  ==========================================

Errors (Sony's list): message length error ``90 60 01 FF``, syntax error ``90 60 02 FF`` (a command
this rig does not have -- zoom, focus, ... -- or one with a wrong form or illegal parameters), command
buffer full ``90 60 03 FF``, command canceled ``90 6z 04 FF``, no socket ``90 6z 05 FF``, command not
executable ``90 6z 41 FF`` (z: the socket, 1 for a command, 0 for an inquiry).

Pure: :func:`parse_message` never raises; it answers every message with a request or the error to send.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

__all__ = [
    "ACK",
    "BUFFER_FULL",
    "COMPLETION",
    "IF_CLEAR_COMPLETION",
    "LENGTH_ERROR",
    "MAX_SPEED",
    "SYNTAX_ERROR",
    "AbsolutePosition",
    "Cancel",
    "Home",
    "IfClear",
    "Malformed",
    "Memory",
    "MemoryAction",
    "PanDirection",
    "PanTiltDrive",
    "PanTiltPosInquiry",
    "RelativePosition",
    "Request",
    "Reset",
    "TiltDirection",
    "Unsupported",
    "canceled",
    "decode_nibbles",
    "encode_nibbles",
    "no_socket",
    "not_executable",
    "parse_message",
    "position_reply",
]

#: The highest pan/tilt speed (VV, WW); a higher one counts as this.
MAX_SPEED = 0x18

ACK = bytes.fromhex("9041FF")
COMPLETION = bytes.fromhex("9051FF")
IF_CLEAR_COMPLETION = bytes.fromhex("9050FF")
LENGTH_ERROR = bytes.fromhex("906001FF")
SYNTAX_ERROR = bytes.fromhex("906002FF")
BUFFER_FULL = bytes.fromhex("906003FF")


def not_executable(socket: int = 1) -> bytes:
    """``90 6z 41 FF``: outside the joint limits, a preset never set, the lease held elsewhere
    (``socket`` 1 for a command, 0 for an inquiry)."""
    return bytes((0x90, 0x60 | socket & 0x0F, 0x41, 0xFF))


def canceled(socket: int = 1) -> bytes:
    """``90 6z 04 FF``: the command in socket z was canceled (it sends no completion)."""
    return bytes((0x90, 0x60 | socket & 0x0F, 0x04, 0xFF))


def no_socket(socket: int) -> bytes:
    """``90 6z 05 FF``: no command runs in socket z (a cancel with nothing to cancel)."""
    return bytes((0x90, 0x60 | socket & 0x0F, 0x05, 0xFF))


def encode_nibbles(value: int, count: int = 4) -> bytes:
    """A signed value as ``count`` bytes of one nibble each, most significant first (two's complement
    in ``4 * count`` bits): 4 nibbles hold -32768..32767. ``ValueError`` beyond."""
    bits = 4 * count
    if not -(1 << (bits - 1)) <= value < 1 << (bits - 1):
        raise ValueError(f"{value} does not fit {count} nibbles")
    v = value & ((1 << bits) - 1)
    return bytes((v >> (4 * (count - 1 - k))) & 0x0F for k in range(count))


def decode_nibbles(data: bytes) -> int | None:
    """The signed value of nibble bytes (``None`` when a byte has its high nibble set)."""
    if any(b & 0xF0 for b in data):
        return None
    v = 0
    for b in data:
        v = v << 4 | b
    bits = 4 * len(data)
    return v - (1 << bits) if v >> (bits - 1) else v


def position_reply(pan: int, tilt: int) -> bytes:
    """Pan-tiltPosInq's answer ``90 50 0w0w0w0w 0z0z0z0z FF`` (signed 16-bit VISCA units)."""
    return b"\x90\x50" + encode_nibbles(pan) + encode_nibbles(tilt) + b"\xff"


class PanDirection(IntEnum):
    LEFT = 1
    RIGHT = 2
    STOP = 3


class TiltDirection(IntEnum):
    UP = 1
    DOWN = 2
    STOP = 3


class MemoryAction(IntEnum):
    RESET = 0
    SET = 1
    RECALL = 2


@dataclass(frozen=True)
class PanTiltDrive:
    """Pan-tiltDrive: turn each axis its way at its speed (1-18h) until another command or a limit."""

    pan_speed: int
    tilt_speed: int
    pan: PanDirection
    tilt: TiltDirection


@dataclass(frozen=True)
class AbsolutePosition:
    """AbsolutePosition: go to ``pan`` / ``tilt`` (signed VISCA units) at the speeds (1-18h)."""

    pan_speed: int
    tilt_speed: int
    pan: int
    tilt: int


@dataclass(frozen=True)
class RelativePosition:
    """RelativePosition: move by ``pan`` / ``tilt`` (signed VISCA units) from the current target."""

    pan_speed: int
    tilt_speed: int
    pan: int
    tilt: int


@dataclass(frozen=True)
class Home:
    """Home (``06 04``)."""


@dataclass(frozen=True)
class Reset:
    """Pan-tilt Reset (``06 05``): this rig goes to the home pose (there is nothing to recalibrate)."""


@dataclass(frozen=True)
class Memory:
    """Memory reset / set / recall of preset ``number`` (0-255)."""

    action: MemoryAction
    number: int


@dataclass(frozen=True)
class IfClear:
    """IF_Clear: clear the command socket (a pending completion is dropped); answered ``90 50 FF``."""


@dataclass(frozen=True)
class Cancel:
    """Command cancel of socket ``socket`` (``81 2z FF``)."""

    socket: int


@dataclass(frozen=True)
class PanTiltPosInquiry:
    """Pan-tiltPosInq: where the servos are."""


@dataclass(frozen=True)
class Unsupported:
    """A well-formed command or inquiry this rig does not have (zoom, focus, power, ...)."""

    message: bytes
    inquiry: bool

    @property
    def error(self) -> bytes:
        return SYNTAX_ERROR


@dataclass(frozen=True)
class Malformed:
    """A message that is not VISCA, or has the wrong form or an illegal parameter; ``error`` is the
    reply (syntax error or message length error) and ``why`` says what is wrong."""

    message: bytes
    why: str
    error: bytes = SYNTAX_ERROR


Request = (
    PanTiltDrive
    | AbsolutePosition
    | RelativePosition
    | Home
    | Reset
    | Memory
    | IfClear
    | Cancel
    | PanTiltPosInquiry
    | Unsupported
    | Malformed
)


def _speed(v: int) -> int:
    return min(v, MAX_SPEED)


def _position(msg: bytes, relative: bool) -> Request:
    if len(msg) != 15:
        return Malformed(msg, f"a position command is 15 bytes, got {len(msg)}")
    vv, ww = msg[4], msg[5]
    if vv == 0 or ww == 0:
        return Malformed(msg, "speed 00 (speeds are 01 to 18h)")
    pan, tilt = decode_nibbles(msg[6:10]), decode_nibbles(msg[10:14])
    if pan is None or tilt is None:
        return Malformed(msg, "a position byte has its high nibble set")
    cls = RelativePosition if relative else AbsolutePosition
    return cls(_speed(vv), _speed(ww), pan, tilt)


def _drive(msg: bytes) -> Request:
    if len(msg) != 9:
        return Malformed(msg, f"Pan-tiltDrive is 9 bytes, got {len(msg)}")
    vv, ww, pp, tt = msg[4:8]
    if pp not in (1, 2, 3) or tt not in (1, 2, 3):
        return Malformed(msg, f"direction {pp:02X} {tt:02X} (pan 01-03, tilt 01-03)")
    if (vv == 0 and pp != 3) or (ww == 0 and tt != 3):
        return Malformed(msg, "speed 00 on a moving axis (speeds are 01 to 18h)")
    return PanTiltDrive(_speed(vv), _speed(ww), PanDirection(pp), TiltDirection(tt))


def _command(msg: bytes) -> Request:
    body = msg[2:-1]
    if body == b"\x00\x01":
        return IfClear()
    if body[:1] == b"\x06":
        sub = body[1:2]
        if sub == b"\x01":
            return _drive(msg)
        if sub in (b"\x02", b"\x03"):
            return _position(msg, relative=sub == b"\x03")
        if sub in (b"\x04", b"\x05") and len(body) == 2:
            return Home() if sub == b"\x04" else Reset()
        if sub in (b"\x04", b"\x05"):
            return Malformed(msg, f"Home/Reset is 5 bytes, got {len(msg)}")
        return Unsupported(msg, inquiry=False)
    if body[:2] == b"\x04\x3f":
        if len(body) != 4:
            return Malformed(msg, f"Memory is 7 bytes, got {len(msg)}")
        action = body[2]
        if action not in (0, 1, 2):
            return Malformed(msg, f"Memory action {action:02X} (00 reset, 01 set, 02 recall)")
        return Memory(MemoryAction(action), body[3])
    return Unsupported(msg, inquiry=False)


def parse_message(msg: bytes) -> Request:
    """The request in one VISCA message (the payload of a VISCA over IP packet); never raises."""
    if len(msg) > 16:
        return Malformed(msg, f"{len(msg)} bytes: longer than 16", LENGTH_ERROR)
    if len(msg) < 3 or msg[-1] != 0xFF or 0xFF in msg[:-1]:
        return Malformed(msg, "not one VISCA message (81 ... FF, FF only at the end)")
    if msg[0] != 0x81:
        return Malformed(msg, f"address byte {msg[0]:02X} (a controller sends 81)")
    kind = msg[1]
    if kind == 0x01:
        return _command(msg)
    if kind == 0x09:
        if msg[2:-1] == b"\x06\x12":
            return PanTiltPosInquiry()
        return Unsupported(msg, inquiry=True)
    if kind & 0xF0 == 0x20 and len(msg) == 3:
        return Cancel(kind & 0x0F)
    return Malformed(msg, f"message kind {kind:02X} (01 command, 09 inquiry, 2z cancel)")
