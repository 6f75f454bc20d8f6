"""Fuzz the hid-recorder recording reader of the simulated trackball: what ``firmware-sim trackball build
--recording FILE`` replays (a recording made with ``hid-recorder`` or ``bridge hid record``).

Target: :func:`firmware_sim.trackball.recording.parse_recording` (``R:``, ``N:``, ``I:``, ``P:``, ``D:``
and ``E:`` lines) on the file's text (UTF-8, as :func:`load_recording` reads it), and the ``R:`` line of
the same text through the bridge's descriptor-file parser
(:func:`bridge.hid.descriptor_file.parse_descriptor_text`, what ``bridge hid describe --descriptor`` does
with a recording).

Accepted: :class:`firmware_sim.errors.SimInputError` and :class:`bridge.errors.InputError` (one line
naming the file and line), as documented. A finding is any other exception, a multi-line error, or an
accepted recording whose event times are not finite, non-negative and non-decreasing, or whose events
are empty.
"""

from __future__ import annotations

import itertools
import math
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # the harness helpers sit next to this script (not a package)

with atheris.instrument_imports(include=_harness.INSTRUMENT):
    from firmware_sim.errors import SimInputError
    from firmware_sim.trackball.recording import parse_recording

    from bridge.errors import InputError
    from bridge.hid.descriptor_file import parse_descriptor_text

_NAME = "rec.hid"


def TestOneInput(data: bytes) -> None:
    try:
        text = data.decode("utf-8")  # read_text_file: anything else is "not UTF-8 text"
    except UnicodeDecodeError:
        return
    try:
        rec = parse_recording(text, _NAME)
    except SimInputError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(_NAME), str(exc)
    else:
        times = [e.t for e in rec.events]
        assert times and all(math.isfinite(t) and t >= 0 for t in times), times
        assert all(b >= a for a, b in itertools.pairwise(times)), times
        assert all(e.data for e in rec.events)
    if "R:" in text:
        try:
            parse_descriptor_text(text, _NAME)
        except InputError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(_NAME), str(exc)


def seeds() -> list[bytes]:
    out = []
    for path in _harness.descriptor_files()[:6]:
        desc = _harness.descriptor_bytes(path)
        events = "".join(f"E: {k:06d}.{k * 8000:06d} 5 00 0{k} fd 00 00\n" for k in range(4))
        text = f"# {path.name}\nD: 0\nR: {len(desc)} {desc.hex(' ')}\nN: test\nI: 3 047d 2041\nP: usb-1\n"
        out.append((text + events).encode())
    return out


DICTIONARY = (b"R: ", b"N: ", b"I: 3 ", b"P: ", b"D: 0", b"E: 000000.000000 ", b"\n", b"1" + b"0" * 62)


if __name__ == "__main__":
    _harness.main(TestOneInput, seeds, DICTIONARY)
