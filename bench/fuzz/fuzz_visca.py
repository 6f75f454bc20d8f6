"""Fuzz the VISCA over IP core (bridge/frontends/visca): datagrams as a controller on the network sends
them, through :func:`receive` and :func:`decide`, as the server will run them.

Input: byte 0 selects the form of the rest: a raw datagram (the header too), or a VISCA message put
into a good header (payload type from byte 0: command or inquiry), and whether a move waits for its
completion (what a cancel cancels).

Accepted: nothing is raised; every datagram gets zero or more answers. A finding is any exception, an
answer that is not a well-formed VISCA over IP packet with the request's sequence number, or a goto
outside the joint limits.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # the harness helpers sit next to this script (not a package)

with atheris.instrument_imports(include=_harness.INSTRUMENT):
    from bridge.frontends.steering import Goto, Limits, Pose
    from bridge.frontends.visca.camera import Answer, PeerSequence, decide, receive
    from bridge.frontends.visca.framing import decode_packet, encode_packet
    from bridge.frontends.visca.units import ViscaUnits

_UNITS = (ViscaUnits(), ViscaUnits(pan_positive="left", pan_units_per_deg=20.0))
_LIMITS = Limits.from_degrees((-170.0, 120.0), (-60.0, 85.0))
_POSE = Pose(0.3, -0.1, -0.5, 0.2)


def TestOneInput(data: bytes) -> None:
    if not data:
        return
    mode, body = data[0], data[1:]
    if mode & 1 and 1 <= len(body) <= 16:
        seq = 0x01020304
        body = encode_packet(0x0110 if mode & 2 else 0x0100, seq, body)
    peer = PeerSequence()
    for _ in range(2):  # twice: the second may be a retransmission
        got = receive(body, peer)
        if isinstance(got, Answer):
            for d in got.datagrams:
                decode_packet(d)
            continue
        decision = decide(got.request, _UNITS[mode >> 2 & 1], _LIMITS, _POSE, pending=bool(mode & 8))
        for taken in (True, False):
            for d in decision.datagrams(got.packet.sequence, taken=taken):
                assert decode_packet(d).sequence == got.packet.sequence
        if isinstance(decision.steer, Goto):
            assert _LIMITS.admits(decision.steer.pan, decision.steer.tilt), decision
            assert decision.steer.speed is None or math.isfinite(decision.steer.speed)
        if decision.steer is not None:
            peer.performed(got.packet)


def seeds() -> list[bytes]:
    messages = [
        "81010001FF", "8101060118180103FF", "8101060100000303FF", "81010602180C0F0F070000010200FF",
        "81010603010200000001 0F0F0F0FFF", "81010604FF", "81010605FF", "8101043F0105FF", "8101043F0205FF",
        "81090612FF", "8121FF", "81010407 23FF", "81090447FF",
    ]  # fmt: skip
    out = [bytes((k,)) + bytes.fromhex(m) for k in (1, 3, 9) for m in messages]
    out += [b"\x00" + encode_packet(0x0100, 7, bytes.fromhex(m)) for m in messages]
    out += [b"\x00" + bytes.fromhex(h) for h in ("020000010000000101", "0200000200000003 0F01", "011100")]
    return out


if __name__ == "__main__":
    _harness.main(TestOneInput, seeds, [bytes.fromhex(t) for t in ("81", "FF", "0100", "0110", "0200")])
