"""``bridge hid describe`` / ``bridge hid decode``: a descriptor file's layout, and reports decoded.

Both read a descriptor FILE (raw binary as in sysfs ``report_descriptor``, or hex text, see
:mod:`bridge.hid.descriptor_file`) and never touch a device. ``--quirks VID:PID`` applies the quirk table
entries for that device (a descriptor file does not say which device it came from). The layout is the
pointer layout of a mouse (or pointer) collection; a descriptor without one, or ``--collection
multi-axis|joystick|gamepad|PAGE:USAGE``, gets the axis layout of its multi-axis controller, joystick
or game pad collection (:mod:`bridge.hid.input_layout`).

``decode`` prints one JSON object per report, one per line. Pointer reports: the keys ``report_id``
(null without report IDs), ``dx``, ``dy``, ``wheel``, ``hwheel`` (raw HID signs: dy > 0 = cursor down)
and ``buttons`` (sorted pressed Button-page usage numbers, 1 = primary). Axis-device reports:
``report_id``, ``axes`` (deflection in [-1, 1] of each axis the report carries, by name), ``raw``
(their values), ``hat`` (``up`` ... ``up-left``, ``centred``; null when the report has no hat) and
``buttons`` (null when the report carries none). Every report is checked before anything is printed; a
report the descriptor does not describe is an error naming it (exit 2).
"""

from __future__ import annotations

import argparse
import json
import re
from typing import TYPE_CHECKING, Any

from bridge.errors import InputError

from ._one_line import add_parser

if TYPE_CHECKING:
    from bridge.hid.axis_decode import AxisEvent
    from bridge.hid.axis_layout import AxisLayout
    from bridge.hid.input_layout import InputLayout

_HEX_SEPARATORS = re.compile(r"[\s,:;\-_.]+")


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = add_parser(
        sub,
        "describe",
        help="the layout parsed from a report descriptor file (mouse, SpaceMouse, joystick, game pad)",
        description="Print the layout of a report descriptor FILE: its kind (pointer, multi-axis, "
        "joystick, gamepad) and, per report ID, each field's usage, bit offset (report ID byte "
        "included), size, signedness and logical range; for a pointer the resolution multiplier, for an "
        "axis device its axes and hat switch; the quirks applied.",
    )
    p.add_argument("--descriptor", required=True, metavar="FILE", help="descriptor file (binary or hex text)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument(
        "--quirks", metavar="VID:PID", help="apply the quirks known for this device (e.g. 047d:2041)"
    )
    _collection_arg(p)
    p.set_defaults(func=_run_describe)

    d = add_parser(
        sub,
        "decode",
        help="decode raw reports with a report descriptor file",
        description="Decode input reports (hex, e.g. '02 00 00 fd 5f 00 00 00', '0200fd', '02:00:fd') with "
        "a descriptor FILE; print one JSON object per report per line.",
    )
    d.add_argument("--descriptor", required=True, metavar="FILE", help="descriptor file (binary or hex text)")
    d.add_argument(
        "--quirks", metavar="VID:PID", help="apply the quirks known for this device (e.g. 047d:2041)"
    )
    _collection_arg(d)
    d.add_argument("reports", nargs="+", metavar="HEX", help="a report as hex bytes, report ID first if any")
    d.set_defaults(func=_run_decode)


def _collection_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--collection",
        metavar="USAGE",
        help="the top-level collection to read: mouse, pointer, multi-axis, joystick, gamepad or PAGE:USAGE "
        "(default: the mouse collection, else the first multi-axis, joystick or game pad one)",
    )


def parse_collection(text: str) -> tuple[int, int]:
    """``multi-axis`` / ``0x01:0x08`` -> ``(1, 8)``; :class:`InputError` naming ``--collection`` otherwise."""
    from bridge.hid.select import UsageSelector, parse_selector

    try:
        sel = parse_selector(text if text.lower().startswith("usage:") else f"usage:{text}")
    except InputError as exc:
        raise InputError(f"--collection {text!r}: {str(exc).split(': ', 1)[-1]}") from None
    assert isinstance(sel, UsageSelector)
    return sel.usage_page, sel.usage


def parse_vid_pid(text: str) -> tuple[int, int]:
    """``"047d:2041"`` -> ``(0x047D, 0x2041)``; :class:`InputError` naming ``--quirks`` otherwise."""
    m = re.fullmatch(r"(?:0x)?([0-9a-fA-F]{1,4}):(?:0x)?([0-9a-fA-F]{1,4})", text.strip())
    if not m:
        raise InputError(f"--quirks: {text!r} is not VID:PID in hex (e.g. 047d:2041)")
    return int(m.group(1), 16), int(m.group(2), 16)


def parse_hex_report(text: str) -> bytes:
    """A report written as hex: ``01 ff 00``, ``01ff00``, ``01:ff:00``, ``0x01,0xff``; ValueError if not."""
    tokens = [t for t in _HEX_SEPARATORS.split(text.strip()) if t]
    out = bytearray()
    for token in tokens:
        digits = token[2:] if token[:2].lower() == "0x" else token
        if not digits or not re.fullmatch(r"[0-9a-fA-F]+", digits):
            raise ValueError(f"{token!r} is not hex")
        if token[:2].lower() == "0x" and len(digits) <= 2:
            out.append(int(digits, 16))
        elif len(digits) % 2:
            raise ValueError(f"{token!r} has an odd number of hex digits")
        else:
            out.extend(bytes.fromhex(digits))
    if not out:
        raise ValueError("no bytes")
    return bytes(out)


def load_layout(path: str, quirks: str | None, collection: str | None = None) -> InputLayout:
    """Read and parse a descriptor file into its layout (pointer, or axis for a multi-axis controller,
    joystick or game pad); every failure is an :class:`InputError`."""
    from bridge.hid.descriptor import DescriptorError
    from bridge.hid.descriptor_file import load_descriptor_file
    from bridge.hid.input_layout import parse_input_layout

    vid, pid = parse_vid_pid(quirks) if quirks else (None, None)
    usage = parse_collection(collection) if collection is not None else None
    src = load_descriptor_file(path)
    try:
        return parse_input_layout(src.data, vid=vid, pid=pid, collection=usage)
    except DescriptorError as exc:
        where = src.where(exc.offset) if exc.offset is not None else src.name
        raise InputError(f"{where}: {exc}") from exc


def axis_event_dict(ev: AxisEvent) -> dict[str, Any]:
    """The JSON form of one axis-device report (``bridge hid decode`` and ``monitor --json``)."""
    from bridge.hid.axes import HAT_NAMES
    from bridge.hid.decode import button_numbers

    return {
        "report_id": ev.report_id,
        "axes": dict(ev.deflections),
        "raw": dict(ev.raw),
        "hat": None if ev.hat is None else HAT_NAMES[ev.hat],
        "buttons": button_numbers(ev.buttons) if ev.button_mask else None,
    }


def _run_decode(args: argparse.Namespace) -> int:
    from bridge.hid.axis_decode import decode_axes
    from bridge.hid.axis_layout import AxisLayout
    from bridge.hid.decode import ReportError, button_numbers, decode

    layout = load_layout(args.descriptor, args.quirks, args.collection)
    lines: list[str] = []
    for i, text in enumerate(args.reports, start=1):
        try:
            report = parse_hex_report(text)
        except ValueError as exc:
            raise InputError(f"report {i} ({text!r}): not hex bytes: {exc}") from exc
        try:
            if isinstance(layout, AxisLayout):
                lines.append(json.dumps(axis_event_dict(decode_axes(layout, report))))
                continue
            ev = decode(layout, report)
        except ReportError as exc:
            raise InputError(f"report {i} ({report.hex(' ')}): {exc}") from exc
        obj = {
            "report_id": ev.report_id,
            "dx": ev.dx,
            "dy": ev.dy,
            "wheel": ev.wheel,
            "hwheel": ev.hwheel,
            "buttons": button_numbers(ev.buttons),
        }
        lines.append(json.dumps(obj))
    for line in lines:
        print(line)
    return 0


def _button_entry(f: Any) -> dict[str, Any]:
    from bridge.hid.layout import usage_name

    return {
        "role": f.role,
        "usage": f"0x{f.usage:08x}",
        "name": usage_name(f.usage),
        "bit_offset": f.bit_offset,
        "size": f.size,
        "signed": f.signed,
        "logical_min": f.logical_min,
        "logical_max": f.logical_max,
        "relative": f.relative,
        "button": f.button,
        "repeated_usage": f.alias,
        "array": f.array,
    }


def axis_describe_dict(layout: AxisLayout, descriptor: str) -> dict[str, Any]:
    """The JSON form of ``bridge hid describe`` for a multi-axis controller, joystick or game pad."""
    from bridge.hid.axis_layout import axis_usage_name

    reports = []
    for rid, r in layout.reports.items():
        hat = r.hat
        reports.append(
            {
                "report_id": rid,
                "length": r.length,
                "buttons": list(r.button_numbers),
                "axes": [
                    {
                        "name": a.name,
                        "usage": f"0x{a.usage:08x}",
                        "usage_name": axis_usage_name(a.usage),
                        "bit_offset": a.bit_offset,
                        "size": a.size,
                        "signed": a.signed,
                        "logical_min": a.logical_min,
                        "logical_max": a.logical_max,
                        "physical_min": a.physical_min,
                        "physical_max": a.physical_max,
                        "relative": a.relative,
                        "null_state": a.null_state,
                    }
                    for a in r.axes
                ],
                "hat": None
                if hat is None
                else {
                    "bit_offset": hat.bit_offset,
                    "size": hat.size,
                    "logical_min": hat.logical_min,
                    "logical_max": hat.logical_max,
                    "physical_min": hat.physical_min,
                    "physical_max": hat.physical_max,
                    "positions": hat.positions,
                    "null_state": hat.null_state,
                },
                "fields": [_button_entry(f) for f in r.button_fields],
                "padding": [{"bit_offset": o, "size": s} for o, s in r.padding],
                "ignored": [{"usage": f"0x{u:08x}", "bit_offset": o, "size": s} for u, o, s in r.ignored],
            }
        )
    return {
        "descriptor": descriptor,
        "descriptor_size": layout.descriptor_size,
        "report_ids": layout.numbered,
        "application": f"0x{layout.application_usage:08x}",
        "kind": layout.kind.value,
        "axes": list(layout.axis_names),
        "reports": reports,
        "other_input_reports": [{"report_id": rid, "length": n} for rid, n in layout.other_reports.items()],
        "quirks": list(layout.quirks),
    }


def describe_dict(layout: InputLayout, descriptor: str) -> dict[str, Any]:
    """The JSON form of ``bridge hid describe``."""
    from bridge.hid.axis_layout import AxisLayout
    from bridge.hid.layout import usage_name

    if isinstance(layout, AxisLayout):
        return axis_describe_dict(layout, descriptor)
    reports = []
    for rid, r in layout.reports.items():
        fields = []
        for f in r.fields:
            entry: dict[str, Any] = {
                "role": f.role,
                "usage": f"0x{f.usage:08x}",
                "name": usage_name(f.usage),
                "bit_offset": f.bit_offset,
                "size": f.size,
                "signed": f.signed,
                "logical_min": f.logical_min,
                "logical_max": f.logical_max,
                "relative": f.relative,
            }
            if f.role == "button":
                entry["button"] = f.button
                entry["repeated_usage"] = f.alias
                entry["array"] = f.array
            fields.append(entry)
        reports.append(
            {
                "report_id": rid,
                "length": r.length,
                "buttons": list(r.button_numbers),
                "fields": fields,
                "padding": [{"bit_offset": o, "size": s} for o, s in r.padding],
                "ignored": [{"usage": f"0x{u:08x}", "bit_offset": o, "size": s} for u, o, s in r.ignored],
            }
        )
    return {
        "descriptor": descriptor,
        "descriptor_size": layout.descriptor_size,
        "report_ids": layout.numbered,
        "application": f"0x{layout.application_usage:08x}",
        "kind": "pointer",
        "reports": reports,
        "other_input_reports": [{"report_id": rid, "length": n} for rid, n in layout.other_reports.items()],
        "resolution_multipliers": [
            {
                "report_id": m.report_id,
                "bit_offset": m.bit_offset,
                "size": m.size,
                "logical_min": m.logical_min,
                "logical_max": m.logical_max,
                "physical_min": m.physical_min,
                "physical_max": m.physical_max,
                "max_multiplier": m.max_multiplier,
                "applies_to": list(m.applies_to),
            }
            for m in layout.resolution_multipliers
        ],
        "wheel_multiplier": layout.wheel_multiplier,
        "hwheel_multiplier": layout.hwheel_multiplier,
        "quirks": list(layout.quirks),
    }


def _rid(rid: int | None) -> str:
    return "none" if rid is None else f"0x{rid:02x}"


def axis_describe_text(layout: AxisLayout, descriptor: str) -> str:
    """The text form of ``bridge hid describe`` for an axis device: one line per field."""
    from bridge.hid.axis_layout import axis_usage_name
    from bridge.hid.kind import COLLECTION_NAMES
    from bridge.hid.layout import usage_name

    usage = layout.application_usage
    app = COLLECTION_NAMES.get(usage, f"0x{usage:08x}")
    out = [
        f"{descriptor}: {layout.descriptor_size} bytes, application {app} (0x{usage:08x}), "
        f"kind {layout.kind.value}, report IDs: {'yes' if layout.numbered else 'no'}"
    ]
    for rid, r in layout.reports.items():
        out.append(
            f"input report {_rid(rid)}: {r.length} bytes, buttons {_ranges(r.button_numbers) or 'none'}"
        )
        rows: list[tuple[int, str]] = []
        for a in r.axes:
            kind = ("signed" if a.signed else "unsigned") + (" relative" if a.relative else " absolute")
            note = " (read as a deflection)" if a.relative else ""
            note += " null state" if a.null_state else ""
            rows.append(
                (
                    a.bit_offset,
                    f"  {'axis ' + a.name:<12} {axis_usage_name(a.usage):<12} bit {a.bit_offset:>3} "
                    f"size {a.size:>2} {kind:<17} logical {a.logical_min}..{a.logical_max}{note}",
                )
            )
        if r.hat is not None:
            h = r.hat
            rows.append(
                (
                    h.bit_offset,
                    f"  {'hat':<12} {'Hat Switch':<12} bit {h.bit_offset:>3} size {h.size:>2} "
                    f"{'':<17} logical {h.logical_min}..{h.logical_max}, {h.positions} positions clockwise "
                    f"from up{', null state centred' if h.null_state else ''}",
                )
            )
        for f in r.button_fields:
            label = f"button {f.button}" if f.button else "button"
            extra = " (repeats the last usage)" if f.alias else " (array)" if f.array else ""
            rows.append(
                (
                    f.bit_offset,
                    f"  {label:<12} {usage_name(f.usage):<12} bit {f.bit_offset:>3} size {f.size:>2}{extra}",
                )
            )
        for off, size in r.padding:
            rows.append((off, f"  {'padding':<12} {'constant':<12} bit {off:>3} size {size:>2}"))
        for u, off, size in r.ignored:
            rows.append((off, f"  {'ignored':<12} {axis_usage_name(u):<12} bit {off:>3} size {size:>2}"))
        out.extend(text for _off, text in sorted(rows, key=lambda row: row[0]))
    for rid, n in layout.other_reports.items():
        out.append(f"input report {_rid(rid)}: {n} bytes, outside the {layout.kind} collection (ignored)")
    out.append(f"axes: {' '.join(layout.axis_names) or 'none'}")
    out.append(f"quirks: {', '.join(layout.quirks) or 'none'}")
    return "\n".join(out)


def describe_text(layout: InputLayout, descriptor: str) -> str:
    """The text form of ``bridge hid describe``: one line per field."""
    from bridge.hid.axis_layout import AxisLayout
    from bridge.hid.layout import usage_name

    if isinstance(layout, AxisLayout):
        return axis_describe_text(layout, descriptor)
    out = [
        f"{descriptor}: {layout.descriptor_size} bytes, application {usage_name(layout.application_usage)} "
        f"(0x{layout.application_usage:08x}), report IDs: {'yes' if layout.numbered else 'no'}"
    ]
    for rid, r in layout.reports.items():
        out.append(
            f"input report {_rid(rid)}: {r.length} bytes, buttons {_ranges(r.button_numbers) or 'none'}"
        )
        rows: list[tuple[int, str]] = []
        for f in r.fields:
            kind = ("signed" if f.signed else "unsigned") + (" relative" if f.relative else " absolute")
            label = f"button {f.button}" if f.role == "button" else f.role
            extra = " (repeats the last usage)" if f.alias else " (array)" if f.array else ""
            rows.append(
                (
                    f.bit_offset,
                    f"  {label:<10} {usage_name(f.usage):<12} bit {f.bit_offset:>3} size {f.size:>2} "
                    f"{kind:<17} logical {f.logical_min}..{f.logical_max}{extra}",
                )
            )
        for off, size in r.padding:
            rows.append((off, f"  {'padding':<10} {'constant':<12} bit {off:>3} size {size:>2}"))
        for u, off, size in r.ignored:
            rows.append((off, f"  {'ignored':<10} {usage_name(u):<12} bit {off:>3} size {size:>2}"))
        out.extend(text for _off, text in sorted(rows, key=lambda row: row[0]))
    for rid, n in layout.other_reports.items():
        out.append(f"input report {_rid(rid)}: {n} bytes, not a pointer report (ignored)")
    if layout.resolution_multipliers:
        for m in layout.resolution_multipliers:
            out.append(
                f"resolution multiplier: feature report {_rid(m.report_id)} bit {m.bit_offset} "
                f"size {m.size}, "
                f"logical {m.logical_min}..{m.logical_max} -> physical {m.physical_min}..{m.physical_max}, "
                f"max {m.max_multiplier}, applies to {', '.join(m.applies_to) or 'nothing'}"
            )
    else:
        out.append("resolution multiplier: none")
    out.append(f"wheel counts per detent at maximum resolution: wheel {layout.wheel_multiplier}, "
               f"hwheel {layout.hwheel_multiplier}")  # fmt: skip
    out.append(f"quirks: {', '.join(layout.quirks) or 'none'}")
    return "\n".join(out)


def _ranges(numbers: tuple[int, ...]) -> str:
    parts: list[str] = []
    start = prev = None
    for n in numbers:
        if prev is not None and n == prev + 1:
            prev = n
            continue
        if start is not None:
            parts.append(str(start) if start == prev else f"{start}-{prev}")
        start = prev = n
    if start is not None:
        parts.append(str(start) if start == prev else f"{start}-{prev}")
    return ", ".join(parts)


def _run_describe(args: argparse.Namespace) -> int:
    layout = load_layout(args.descriptor, args.quirks, args.collection)
    if args.json:
        print(json.dumps(describe_dict(layout, args.descriptor), indent=2))
    else:
        print(describe_text(layout, args.descriptor))
    return 0
