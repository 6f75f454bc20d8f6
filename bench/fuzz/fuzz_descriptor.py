"""Fuzz the HID report descriptor parser and the pointer layout built from it: a malicious device's
descriptor, or a descriptor file's bytes.

Targets: :func:`bridge.hid.descriptor.parse_descriptor` (items, globals, Push/Pop, collections, fields)
and :func:`bridge.hid.layout.parse_pointer_layout` (the mouse collection, axes, buttons, Resolution
Multipliers, the quirks by VID:PID or by the descriptor's bytes); on a layout, every pointer report is
then decoded (:func:`bridge.hid.decode.decode`, whole, short and padded) and every Resolution
Multiplier read out of a feature report; the decoded events then steer the control step
(:func:`bridge.control.step.step`, in one of the four mappings) as the daemon's loop would, since a
device that declares a 256-bit X field sends counts no trackball does.

Input: byte 0 selects the VID:PID passed (none, or one of the quirk table's) and which bytes fill the
reports; the rest is the descriptor.

Accepted: :class:`DescriptorError` (and its :class:`NoPointerCollectionError`) from the parsers,
:class:`ReportError` from the decoder and :class:`ValueError` from
:meth:`ResolutionMultiplier.value_in` on a short feature report, as each documents. A finding is any
other exception, a layout that decodes a report of its own length into values outside its fields'
ranges, or a step that then commands outside the joint limits, not finite, or takes longer than
libFuzzer's ``-timeout``.
"""

from __future__ import annotations

import contextlib
import math
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # the harness helpers sit next to this script (not a package)

with atheris.instrument_imports(include=_harness.INSTRUMENT):
    from bridge.config import Config
    from bridge.control.events import Motion, Present, SetMapping
    from bridge.control.params import params_from_config
    from bridge.control.step import initial_state, step
    from bridge.hid.decode import PointerEvent, ReportError, decode
    from bridge.hid.descriptor import DescriptorError, parse_descriptor
    from bridge.hid.layout import PointerLayout, parse_pointer_layout
    from bridge.hid.quirks import QUIRKS

_VID_PIDS: tuple[tuple[int | None, int | None], ...] = (
    (None, None),
    *sorted({(q.vid, q.pid) for q in QUIRKS}),
)


_PARAMS = params_from_config(Config())
_MODES = ("arcball", "trackball", "rate", "euler")


def _steer(events: list[PointerEvent], mode: str) -> None:
    """The events through the control step, one report per tick, as the loop feeds a batch."""
    state, _ = step(initial_state(_PARAMS), [Present((0.1, 0.05)), SetMapping(mode)], 0.0, _PARAMS)
    buttons = 0
    for k, ev in enumerate(events[:8]):
        motion = Motion(
            ((ev.dx, ev.dy),), ev.wheel, ev.hwheel, ev.buttons, ev.buttons & ~buttons, buttons & ~ev.buttons
        )
        buttons = ev.buttons
        state, cmd = step(state, [motion], 0.005 * (k + 1), _PARAMS)
        assert cmd.goals is not None and all(math.isfinite(g) for g in cmd.goals), (cmd, ev)
        assert _PARAMS.limits.contains(state.target), (state.target, ev)


def _fill(body: bytes, n: int, k: int) -> bytes:
    if not body:
        return bytes(n)
    reps = body[k % len(body) :] + body * (n // len(body) + 1)
    return reps[:n]


def _check_event(ev: PointerEvent, layout: PointerLayout) -> None:
    rl = layout.reports[ev.report_id if layout.numbered else None]
    for role, value in (("x", ev.dx), ("y", ev.dy), ("wheel", ev.wheel), ("hwheel", ev.hwheel)):
        f = rl.axis(role)
        if f is None:
            continue
        lo, hi = (-(1 << (f.size - 1)), (1 << (f.size - 1)) - 1) if f.signed else (0, (1 << f.size) - 1)
        assert lo <= value <= hi, (role, value, f)
    assert ev.buttons >= 0 and ev.buttons & ~rl.button_mask == 0, (ev.buttons, rl.button_mask)


def _decode_all(layout: PointerLayout, body: bytes, k: int) -> list[PointerEvent]:
    events = []
    for rid, rl in layout.reports.items():
        head = bytes((rid,)) if rid is not None else b""
        full = head + _fill(body, rl.length - len(head), k)
        for report, pad in ((full, False), (full[:-1], True), (full[:-1], False), (full + b"\x00", False)):
            try:
                ev = decode(layout, report, pad_short=pad)
            except ReportError:
                continue
            _check_event(ev, layout)
            events.append(ev)
    for rm in layout.resolution_multipliers:
        feature = _fill(body, rm.report_length, k)
        for report in (feature, feature[:-1]):
            with contextlib.suppress(ValueError):
                rm.multiplier(rm.value_in(report))
    return events


def TestOneInput(data: bytes) -> None:
    if not data:
        return
    sel, body = data[0], data[1:]
    vid, pid = _VID_PIDS[sel % len(_VID_PIDS)]
    with contextlib.suppress(DescriptorError):
        parse_descriptor(body)
    try:
        layout = parse_pointer_layout(body, vid=vid, pid=pid)
    except DescriptorError:
        return
    _steer(_decode_all(layout, body, sel >> 4), _MODES[(sel >> 2) & 3])


def seeds() -> list[bytes]:
    out = []
    for path in _harness.descriptor_files():
        desc = _harness.descriptor_bytes(path)
        out += [bytes((k,)) + desc for k in range(len(_VID_PIDS)) if k == 0 or k % 3 == 1]
    return out


if __name__ == "__main__":
    _harness.main(TestOneInput, seeds)
