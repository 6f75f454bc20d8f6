"""``bridge devices [--json] [--all]``: HID pointer devices and serial ports on this machine.

HID devices come from hidapi's ``hidraw`` backend (one line per hidraw node and top-level collection
that is a mouse or pointer; ``--all`` lists every collection); each says whether this user can open
it and, when not, the udev rule that fixes it. Serial ports come from pyserial's ``list_ports``; the
ROBOTIS U2D2 (0403:6014) is marked.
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
    p = add_parser(sub, "devices", help="list HID pointer devices and serial ports (the U2D2 is marked)")
    p.add_argument("--json", action="store_true", help="one JSON object: {hid: [...], serial: [...]}")
    p.add_argument("--all", action="store_true", help="every HID collection, not only mice and pointers")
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


def hid_rows(
    entries: Iterable[dict[str, Any]], access: Callable[[bytes], bool], everything: bool = False
) -> list[dict[str, Any]]:
    from bridge.hid.select import DeviceInfo
    from bridge.hid.udev import hidraw_rule

    rows: list[dict[str, Any]] = []
    for e in entries:
        d = DeviceInfo.from_enumerate(e)
        if not (everything or d.is_pointer):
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
        }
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
    lines = ["HID devices:" if everything else "HID pointer devices:"]
    if not hid:
        lines.append("  (none)")
    for r in hid:
        name = " ".join(s for s in (r["manufacturer"], r["product"]) if s) or "(no name)"
        extra = f"  serial {r['serial']}" if r["serial"] else ""
        lines.append(
            f"  {r['path']}  {r['vendor_id']}:{r['product_id']}  {name}{extra}  "
            f"usage 0x{r['usage_page']:02x}:0x{r['usage']:02x}  interface {r['interface']}"
        )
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
