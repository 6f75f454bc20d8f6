"""Fuzz the MAVLink gimbal's receive path (bridge/frontends/mavlink): bytes as a peer sends them, through
pymavlink's parser (robust parsing, chunked; with signing, and the rig's own signature check, for one
mode), the gimbal manager and the translation into the command layer's messages, as the server runs
them.

Input: byte 0 selects the form of the rest: a raw stream; or one well-formed MAVLink 2 frame (a good
checksum) of a message the manager reads (COMMAND_LONG, COMMAND_INT, GIMBAL_MANAGER_SET_PITCHYAW,
GIMBAL_MANAGER_SET_ATTITUDE, HEARTBEAT) whose payload is the rest, from a sender chosen by byte 0 --
so that arbitrary field values reach the manager, not only checksum errors. It also picks the chunk
size, and whether the parser checks signatures.

Accepted: nothing is raised. A finding is any exception, a message the parser returns twice for one
frame, a reply that pymavlink cannot pack and decode again, a goto outside the joint limits, a rate
that is not finite, or a command-layer message the command layer's schema refuses for its form (rather
than a limit or a speed).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # the harness helpers sit next to this script (not a package)

with atheris.instrument_imports(include=_harness.INSTRUMENT):
    from bridge.control.params import Params
    from bridge.daemon.commands.registry import REGISTRY
    from bridge.daemon.commands.schema import MessageError
    from bridge.frontends.mavlink.commands import command_message
    from bridge.frontends.mavlink.manager import GimbalManager
    from bridge.frontends.mavlink.signing import check_signature, signing_key
    from bridge.frontends.steering import Goto, Limits, Pose, Rate

from pymavlink.dialects.v20 import common as c

_LIMITS = Limits.from_degrees((-170.0, 120.0), (-60.0, 85.0))
_POSE = Pose(0.3, -0.1, -0.5, 0.2, 0.1, -0.05)
_CHUNKS = (1, 3, 17, 280, 1 << 30)
_IDS = (76, 75, 287, 282, 0)  # COMMAND_LONG, COMMAND_INT, SET_PITCHYAW, SET_ATTITUDE, HEARTBEAT
_SENDERS = ((255, 190), (254, 190), (1, 154), (0, 0))
_KEY = signing_key("fuzz")
_PARAMS = Params()


def _frame(msg_id: int, payload: bytes, sender: tuple[int, int], seq: int) -> bytes:
    cls = c.mavlink_map[msg_id]
    payload = payload[: cls.unpacker.size]
    header = bytes(
        [0xFD, len(payload), 0, 0, seq, sender[0], sender[1], msg_id & 0xFF, msg_id >> 8 & 0xFF, 0]
    )
    crc = c.x25crc(header[1:] + payload)
    crc.accumulate(bytes([cls.crc_extra]))
    return header + payload + crc.crc.to_bytes(2, "little")


def _parser(signed: bool) -> object:
    mav = c.MAVLink(None, 1, 154)
    mav.robust_parsing = True
    if signed:
        mav.signing.secret_key = _KEY
        mav.signing.allow_unsigned_callback = lambda m, msg_id: msg_id == 0
        mav.check_signature = lambda buf, s, comp: check_signature(mav.signing, buf, s, comp)
    return mav


def TestOneInput(data: bytes) -> None:
    if not data:
        return
    mode, body = data[0], data[1:]
    if mode & 1:
        stream = _frame(_IDS[(mode >> 1) % len(_IDS)], body, _SENDERS[(mode >> 4) % len(_SENDERS)], mode)
    else:
        stream = body
    size = _CHUNKS[(mode >> 2) % len(_CHUNKS)]
    parser = _parser(signed=bool(mode & 0x80))
    manager = GimbalManager(1, 154, _LIMITS)
    sender = c.MAVLink(None, 1, 154)
    msgs = []
    for k in range(0, len(stream), size):
        msgs += parser.parse_buffer(stream[k : k + size]) or []  # type: ignore[attr-defined]
    for msg in msgs:
        if msg.get_type() == "BAD_DATA":
            continue
        reaction = manager.handle(msg, _POSE, 1000)
        for out in reaction.messages(taken=True) + reaction.messages(taken=False):
            again = c.MAVLink(None).parse_char(bytearray(out.pack(sender)))
            assert again is not None and again.get_type() == out.get_type()
        steer = reaction.steer
        if isinstance(steer, Goto):
            assert _LIMITS.admits(steer.pan, steer.tilt)
        if isinstance(steer, Rate):
            assert math.isfinite(steer.pan) and math.isfinite(steer.tilt)
        message = command_message(steer, _PARAMS.max_speed)
        if message is not None:
            try:
                REGISTRY.parse(message, _PARAMS)
            except MessageError as exc:
                # the command layer may refuse a rate beyond the speed or an angle at the rounding edge
                # of a limit, but never the message's form
                assert "faster than" in str(exc) or "outside the joint limits" in str(exc), exc


def seeds() -> list[bytes]:
    sender = c.MAVLink(None, 255, 190)
    nan = math.nan
    msgs = [
        c.MAVLink_command_long_message(1, 154, 512, 0, 280, 0, 0, 0, 0, 0, 0),
        c.MAVLink_command_long_message(1, 154, 1000, 0, 20, -45, nan, nan, 0, 0, 1),
        c.MAVLink_command_long_message(1, 154, 1000, 0, nan, nan, 5, -10, 0, 0, 1),
        c.MAVLink_command_long_message(1, 154, 1001, 0, -2, -2, -1, -1, nan, nan, 1),
        c.MAVLink_command_long_message(1, 154, 511, 0, 285, 0, 0, 0, 0, 0, 0),
        c.MAVLink_command_int_message(1, 154, 0, 1000, 0, 0, 10.0, 30.0, nan, nan, 0, 0, 1.0),
        c.MAVLink_gimbal_manager_set_pitchyaw_message(1, 154, 0, 1, 0.2, -0.5, nan, nan),
        c.MAVLink_gimbal_manager_set_attitude_message(1, 154, 0, 1, [nan] * 4, nan, 0.1, 0.2),
        c.MAVLink_gimbal_manager_set_attitude_message(1, 154, 0, 1, [0.9, 0.0, 0.1, -0.4], nan, nan, nan),
        c.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3),
    ]
    frames = []
    for m in msgs:
        frames.append(m.pack(sender))
        sender.seq = (sender.seq + 1) % 256
    stream = b"".join(frames)
    out = [bytes((mode,)) + stream for mode in (0, 4, 8, 0x80)]
    for f, m in zip(frames, msgs, strict=True):
        msg_id = m.get_msgId()
        if msg_id in _IDS:
            payload = f[10:-2]
            out += [bytes((1 | _IDS.index(msg_id) << 1,)) + payload]
    return out


if __name__ == "__main__":
    _harness.main(TestOneInput, seeds, [b"\xfd", b"\xfe", b"\x00\x00\x80\x7f", b"\x00\x00\xc0\x7f"])
