"""Fuzz the keyframe loader: a tour file (CSV or JSON Lines), as ``bridge replay FILE`` and the control
socket's ``replay`` read it, and what is done with the keyframes before anything moves.

Target: :func:`bridge.keyframes.parse_keyframes` on the file's text (decoded as :func:`load_keyframes`
does: UTF-8, a BOM skipped), the format chosen by the name (``.csv``, ``.jsonl``, or sniffed for other
names); then, on keyframes, the reachability check of a live replay
(:func:`bridge.daemon.replay.check_tour`), the live replay's :class:`bridge.tour.Tour` (slerp, nlerp,
squad) at the keys and between them, and the dry run's :func:`bridge.tour.sample` at a rate that keeps
it small.

Input: byte 0 selects the file name and the interpolation; the rest is the file.

Accepted: :class:`bridge.errors.InputError` (one line, ``FILE:LINE:`` or ``FILE:``) from the loader and
``check_tour``, and :class:`bridge.tour.TooManySamplesError`, as documented. A finding is any other
exception, keyframes whose times are not finite and strictly increasing or whose duration is not a
finite float, quaternions that are not finite unit quaternions, or a tour that evaluates to one.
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
    from bridge.config import Config
    from bridge.control.params import params_from_config
    from bridge.daemon.replay import check_tour
    from bridge.errors import InputError
    from bridge.keyframes import Keyframes, parse_keyframes
    from bridge.tour import Interp, TooManySamplesError, Tour, sample

_NAMES = ("tour.csv", "tour.jsonl", "tour.txt", "tour.ndjson")
_INTERPS: tuple[Interp, ...] = ("slerp", "nlerp", "squad")
_PARAMS = params_from_config(Config())


def _check_quat(q: tuple[float, ...] | list[float], what: str) -> None:
    assert len(q) == 4 and all(math.isfinite(c) for c in q), (what, q)
    assert abs(math.fsum(c * c for c in q) - 1.0) < 1e-9, (what, q)


def _check(kf: Keyframes, interp: Interp) -> None:
    times = kf.times
    assert len(times) == len(kf.quats) >= 1
    assert all(math.isfinite(t) for t in times) and math.isfinite(times[-1] - times[0]), times
    assert all(b > a for a, b in itertools.pairwise(times)), times
    for q in kf.quats:
        _check_quat(q, "keyframe")
    tour = Tour(kf, interp)
    probes = list(times[:8])
    probes += [a + (b - a) * f for a, b in itertools.pairwise(times[:9]) for f in (0.25, 0.5)]
    for t in probes:
        _check_quat(tour.at(t), f"Tour.at({t!r})")
    span = times[-1] - times[0]
    rate = 200.0 / span if span > 0 else 50.0
    if not (rate > 0.0 and math.isfinite(rate)):
        return
    try:
        samples = sample(kf, min(rate, 1e6), interp)
    except TooManySamplesError:
        return
    for row in samples.q[:: max(1, len(samples.q) // 50)].tolist():
        _check_quat(row, "sample")


def TestOneInput(data: bytes) -> None:
    if not data:
        return
    name = _NAMES[data[0] % len(_NAMES)]
    interp = _INTERPS[(data[0] >> 2) % len(_INTERPS)]
    try:
        text = data[1:].decode("utf-8-sig")  # load_keyframes: anything else is an InputError
    except UnicodeDecodeError:
        return
    try:
        kf = parse_keyframes(text, name)
    except InputError as exc:
        message = str(exc)
        assert "\n" not in message and message.startswith(name + ":"), message
        return
    _check(kf, interp)
    try:
        check_tour(kf, _PARAMS)
    except InputError as exc:
        assert "\n" not in str(exc), str(exc)


def seeds() -> list[bytes]:
    out = []
    tours = _harness.CONFIGS / "tours"
    for k, path in enumerate(sorted(tours.iterdir())):
        sel = 0 if path.suffix == ".csv" else 1
        out += [bytes((sel | i << 2,)) + path.read_bytes() for i in range(3)]
        out.append(bytes((2 + k % 2,)) + path.read_bytes())  # sniffed by the first character
    out.append(b"\x00t,qw,qx,qy,qz\n# a comment\n0,1,0,0,0\n0.5,0.7071,0,0,0.7071\n1,0,0,0,1\n")
    out.append(b'\x01{"t": 0, "q": [1, 0, 0, 0]}\n{"t": 1e-3, "pan_deg": 10, "tilt_deg": -5}\n')
    return out


def dictionary() -> list[bytes]:
    columns = [b"t", b"qw", b"qx", b"qy", b"qz", b"pan_deg", b"tilt_deg", b"QW", b'"q"', b'"t"', b'"pan_deg"']
    numbers = [b"nan", b"inf", b"-inf", b"1e309", b"0x10", b"1_0", b"\xd9\xa1", b"\xef\xbb\xbf"]
    return [*_harness.JSON_TOKENS, *columns, *numbers, b"t,qw,qx,qy,qz\n", b"t,pan_deg,tilt_deg\n", b"#"]


if __name__ == "__main__":
    _harness.main(TestOneInput, seeds, dictionary())
