"""Fuzz the HID report decoder over the layouts of the real trackball and mouse descriptors: the input
reports a (malicious or broken) device sends.

Targets: :func:`bridge.hid.decode.decode` (whole, short, padded and zero-filled reports, as the live
source decodes them) and :func:`bridge.hid.source.split_reports` (a umockdev read holding several
reports), over the layout of each descriptor in tests/data/hid-descriptors/, with the quirks its VID:PID
(from the file name) or its bytes select.

Input: byte 0 selects the descriptor and the quirks, byte 1 whether short reports are zero-filled; the
rest is what one read returned.

Accepted: :class:`ReportError` (unknown report ID, a report too short, a report that is not a pointer
report), as :mod:`bridge.hid.decode` documents. A finding is any other exception, a decoded value
outside its field's range, or a split that loses or invents bytes.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # the harness helpers sit next to this script (not a package)

with atheris.instrument_imports(include=_harness.INSTRUMENT):
    from bridge.hid.decode import PointerEvent, ReportError, decode
    from bridge.hid.layout import PointerLayout, parse_pointer_layout
    from bridge.hid.source import split_reports

_VID_PID = re.compile(r"_([0-9a-f]{4})_([0-9a-f]{4})\.txt$")


def _layouts() -> list[PointerLayout]:
    out = []
    for path in _harness.descriptor_files():
        desc = _harness.descriptor_bytes(path)
        out.append(parse_pointer_layout(desc))
        m = _VID_PID.search(path.name)
        if m:
            out.append(parse_pointer_layout(desc, vid=int(m.group(1), 16), pid=int(m.group(2), 16)))
    return out


LAYOUTS = _layouts()


def _check(ev: PointerEvent, layout: PointerLayout) -> None:
    rl = layout.reports[ev.report_id if layout.numbered else None]
    for role, value in (("x", ev.dx), ("y", ev.dy), ("wheel", ev.wheel), ("hwheel", ev.hwheel)):
        f = rl.axis(role)
        if f is None:
            assert value == 0, (role, value)
            continue
        lo, hi = (-(1 << (f.size - 1)), (1 << (f.size - 1)) - 1) if f.signed else (0, (1 << f.size) - 1)
        assert lo <= value <= hi, (role, value, f)
    assert ev.buttons >= 0 and ev.buttons & ~rl.button_mask == 0, (ev.buttons, rl.button_mask)


def TestOneInput(data: bytes) -> None:
    if len(data) < 2:
        return
    layout = LAYOUTS[data[0] % len(LAYOUTS)]
    pad = bool(data[1] & 1)
    report = data[2:]
    try:
        ev = decode(layout, report, pad_short=pad)
    except ReportError:
        pass  # the decoder's documented refusal: nothing more to check
    else:
        _check(ev, layout)
    chunks = split_reports(layout, report)
    if b"".join(chunks) != report:
        raise AssertionError(f"split_reports lost or invented bytes: {report.hex()} -> {chunks}")
    for chunk in chunks:
        try:
            ev = decode(layout, chunk, pad_short=True)
        except ReportError:
            continue
        _check(ev, layout)


def seeds() -> list[bytes]:
    out = []
    for k, layout in enumerate(LAYOUTS):
        for rid, rl in layout.reports.items():
            head = bytes((rid,)) if rid is not None else b""
            body = bytes((3, 0xFD, 0x01, 0x80) * 16)[: rl.length - len(head)]
            out.append(bytes((k, 0)) + head + body)
            out.append(bytes((k, 1)) + (head + body) * 2)
        for rid, length in layout.other_reports.items():
            out.append(bytes((k, 0, rid)) + bytes(length - 1))
    return out


if __name__ == "__main__":
    _harness.main(TestOneInput, seeds)
