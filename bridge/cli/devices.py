"""``bridge devices [--json] [--all]``: HID pointing devices and serial ports on this machine.

HID devices come from hidapi's ``hidraw`` backend (one line per hidraw node and top-level collection
that is a pointing device: a mouse or pointer, a multi-axis controller such as a 3Dconnexion SpaceMouse,
a joystick or a game pad; ``--all`` lists every collection), each with its kind; each says whether this
user can open it and, when not, the udev rule that fixes it. A multi-axis controller, joystick or game
pad also lists its axes, their logical ranges and report IDs, its hat and buttons, from the report
descriptor in sysfs (``/sys/class/hidraw/hidrawN/device/report_descriptor``, readable by every user).
Serial ports come from pyserial's ``list_ports``; the ROBOTIS U2D2 (0403:6014) is marked.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Callable, Iterable
from typing import Any

from ._one_line import add_parser

U2D2_VID_PID = (0x0403, 0x6014)


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = add_parser(
        sub,
        "devices",
        help="list HID pointing devices (mice, trackballs, SpaceMice, joysticks, game pads) and serial ports",
    )
    p.add_argument("--json", action="store_true", help="one JSON object: {hid: [...], serial: [...]}")
    p.add_argument("--all", action="store_true", help="every HID collection, not only pointing devices")
    p.set_defaults(func=_run)


def _hid_enumerate() -> list[dict[str, Any]]:
    import hidraw

    entries: list[dict[str, Any]] = hidraw.enumerate()
    return entries


def _comports() -> list[Any]:
    from serial.tools import list_ports

    return list(list_ports.comports())


def _access(path: bytes) -> bool:
    return os.access(path, os.R_OK | os.W_OK)


MAX_DESCRIPTOR_BYTES = 4096  # HID_MAX_DESCRIPTOR_SIZE


def _read_descriptor(path: bytes) -> bytes:
    """The report descriptor of a hidraw node, from sysfs (world-readable, unlike the node itself)."""
    node = os.path.basename(path.decode(errors="replace"))
    with open(f"/sys/class/hidraw/{node}/device/report_descriptor", "rb") as fh:
        return fh.read(MAX_DESCRIPTOR_BYTES + 1)


def _ranges(numbers: Iterable[int]) -> str:
    from .hid_offline import _ranges as ranges

    return ranges(tuple(numbers))


def axes_summary(descriptor: bytes, page: int, usage: int) -> dict[str, Any]:
    """The axes (name, report ID, logical range, relative flag), hat and buttons of an axis device."""
    from bridge.hid.axis_layout import parse_axis_layout

    layout = parse_axis_layout(descriptor, usage=(page << 16) | usage)
    axes = []
    for rid, r in layout.reports.items():
        for a in r.axes:
            axes.append({"name": a.name, "report_id": rid, "logical_min": a.logical_min,
                         "logical_max": a.logical_max, "relative": a.relative})  # fmt: skip
    hat = layout.hat
    return {
        "axes": axes,
        "hat": None
        if hat is None
        else {"report_id": hat.report_id, "logical_min": hat.logical_min, "logical_max": hat.logical_max},
        "buttons": list(layout.button_numbers),
    }


def _axes_text(row: dict[str, Any]) -> str:
    """``x y z -350..350 (report 1), rx ry rz -350..350 (report 2); buttons 1-2``."""
    groups: list[tuple[tuple[Any, int, int], list[str]]] = []
    for a in row["axes"]:
        key = (a["report_id"], a["logical_min"], a["logical_max"])
        if groups and groups[-1][0] == key:
            groups[-1][1].append(a["name"])
        else:
            groups.append((key, [a["name"]]))
    parts = []
    for (rid, lo, hi), names in groups:
        parts.append(f"{' '.join(names)} {lo}..{hi}" + (f" (report {rid})" if rid is not None else ""))
    text = "axes " + (", ".join(parts) or "none")
    if row["hat"] is not None:
        text += f"; hat {row['hat']['logical_min']}..{row['hat']['logical_max']}"
    text += f"; buttons {_ranges(row['buttons']) or 'none'}"
    return text


def hid_rows(
    entries: Iterable[dict[str, Any]],
    access: Callable[[bytes], bool],
    everything: bool = False,
    read_descriptor: Callable[[bytes], bytes] | None = None,
) -> list[dict[str, Any]]:
    from bridge.hid.descriptor import DescriptorError
    from bridge.hid.select import DeviceInfo
    from bridge.hid.udev import hidraw_rule

    read = read_descriptor if read_descriptor is not None else _read_descriptor
    rows: list[dict[str, Any]] = []
    for e in entries:
        d = DeviceInfo.from_enumerate(e)
        kind = d.kind
        if not (everything or kind is not None):
            continue
        readable = access(d.path)
        row: dict[str, Any] = {
            "path": d.path_str,
            "vendor_id": f"{d.vendor_id:04x}",
            "product_id": f"{d.product_id:04x}",
            "manufacturer": d.manufacturer,
            "product": d.product,
            "serial": d.serial,
            "usage_page": d.usage_page,
            "usage": d.usage,
            "interface": d.interface,
            "bus": "bluetooth" if d.is_bluetooth else "usb" if d.bus_type == 1 else str(d.bus_type),
            "readable": readable,
            "kind": None if kind is None else kind.value,
        }
        if kind is not None and kind.has_absolute_axes:
            try:
                row.update(axes_summary(read(d.path), d.usage_page, d.usage))
            except (OSError, DescriptorError) as exc:
                row.update(axes=None, hat=None, buttons=None, descriptor_error=str(exc))
        if not readable:
            row["hint"] = f"udev rule: {hidraw_rule(d.vendor_id, d.product_id, bluetooth=d.is_bluetooth)}"
        rows.append(row)
    return rows


def serial_rows(ports: Iterable[Any]) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for p in sorted(ports, key=lambda p: str(p.device)):
        vid, pid = getattr(p, "vid", None), getattr(p, "pid", None)
        rows.append(
            {
                "device": str(p.device),
                "vendor_id": None if vid is None else f"{vid:04x}",
                "product_id": None if pid is None else f"{pid:04x}",
                "description": str(getattr(p, "description", "") or ""),
                "serial": getattr(p, "serial_number", None),
                "u2d2": (vid, pid) == U2D2_VID_PID,
            }
        )
    return rows


def format_text(hid: list[dict[str, Any]], ports: list[dict[str, Any]], everything: bool) -> str:
    lines = ["HID devices:" if everything else "HID pointing devices:"]
    if not hid:
        lines.append("  (none)")
    for r in hid:
        name = " ".join(s for s in (r["manufacturer"], r["product"]) if s) or "(no name)"
        extra = f"  serial {r['serial']}" if r["serial"] else ""
        kind = f" {r['kind']}" if r["kind"] is not None else ""
        lines.append(
            f"  {r['path']}  {r['vendor_id']}:{r['product_id']}  {name}{extra}  "
            f"usage 0x{r['usage_page']:02x}:0x{r['usage']:02x}{kind}  interface {r['interface']}"
        )
        if "descriptor_error" in r:
            lines.append(f"    axes unknown: cannot read its report descriptor ({r['descriptor_error']})")
        elif r.get("axes") is not None:
            lines.append(f"    {_axes_text(r)}")
        if not r["readable"]:
            lines.append(f"    not readable by this user; {r['hint']}")
    lines.append("Serial ports:")
    if not ports:
        lines.append("  (none)")
    for s in ports:
        ids = f"{s['vendor_id']}:{s['product_id']}" if s["vendor_id"] is not None else "----:----"
        mark = "  <- U2D2 (Dynamixel)" if s["u2d2"] else ""
        lines.append(f"  {s['device']}  {ids}  {s['description']}{mark}")
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:
    hid = hid_rows(_hid_enumerate(), _access, args.all)
    ports = serial_rows(_comports())
    if args.json:
        print(json.dumps({"hid": hid, "serial": ports}, indent=2))
    else:
        print(format_text(hid, ports, args.all))
        if any(not r["readable"] for r in hid):
            from bridge.hid.udev import RELOAD_COMMAND, RULES_FILE

            print(f"(put the udev rule in {RULES_FILE}, then: {RELOAD_COMMAND}; replug the device)")
    return 0
