"""Fuzz the rotctld core (bridge/frontends/rotctld): bytes as a hamlib client sends them on one TCP
connection, through :class:`CommandReader` (in chunks) and :func:`handle`, as the server will run them.

Input: byte 0 selects the chunk size and the rig (north offset); the rest is the stream.

Accepted: nothing is raised. A finding is any exception, commands that depend on how the bytes were
chunked, an answer that does not end with a newline, or a goto outside the joint limits.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # the harness helpers sit next to this script (not a package)

with atheris.instrument_imports(include=_harness.INSTRUMENT):
    from bridge.frontends.rotctld.protocol import CommandReader, Request
    from bridge.frontends.rotctld.rotator import RotatorRig, handle
    from bridge.frontends.steering import Goto, Limits, Pose

_LIMITS = Limits.from_degrees((-170.0, 120.0), (-60.0, 85.0))
_RIGS = (RotatorRig(_LIMITS), RotatorRig(_LIMITS, north_pan=math.radians(-33.0)))
_POSE = Pose(0.3, -0.1, -0.5, 0.2)
_CHUNKS = (1, 2, 3, 7, 64, 1 << 30)


def TestOneInput(data: bytes) -> None:
    if not data:
        return
    mode, stream = data[0], data[1:]
    size = _CHUNKS[mode % len(_CHUNKS)]
    reader = CommandReader()
    events = []
    for k in range(0, len(stream), size):
        events += reader.feed(stream[k : k + size])
    assert events == CommandReader().feed(stream)
    for event in events:
        if isinstance(event, Request):
            h = handle(event, _RIGS[mode >> 4 & 1], _POSE)
            assert h.reply().endswith(b"\n") and h.reply(accepted=False).endswith(b"\n")
            if isinstance(h.steer, Goto):
                assert _LIMITS.admits(h.steer.pan, h.steer.tilt)


def seeds() -> list[bytes]:
    sessions = [
        b"\\dump_state\nP 30.000000 10.000000\nq\n", b"p\n+p\n;p\n|\\get_pos\n", b"S\nK\nM 8 50\nM UP -1\n",
        b"_\n+_\n#c\nP 10\n20\n", b"P abc 1\nZ\n\\foo\nR 1\nw hi\n", b"+;\\set_pos 1,5 2,5\n\\move 256 100\n",
    ]  # fmt: skip
    return [bytes((k,)) + s for k in (0, 1, 17) for s in sessions]


if __name__ == "__main__":
    tokens = [b"\\dump_state", b"\\set_pos", b"\\get_pos", b"\\move", b"RPRT", b"+", b";", b"nan", b"1e39"]
    _harness.main(TestOneInput, seeds, tokens)
