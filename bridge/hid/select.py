"""Device selectors: which HID device the bridge reads.

A selector is parsed from one string (``--device``, the config file):

==========================  =====================================================================
``046d:c52b``               vendor and product ID (hex, as ``lsusb`` prints them)
``046d:c52b:SERIAL``        ... and the serial number
``serial:SERIAL``           the serial number alone
``path:/dev/hidraw3``       a hidraw node (any string starting with ``/`` is a path too); the node
                            number changes on replug, so prefer the other forms for a daemon
``name:slimblade``          product string, substring, case-insensitive (a bare word that is
                            none of the other forms is a name too)
``usage:mouse``, ``mouse``  the top-level collection's usage: ``mouse`` = page 0x01 usage 0x02,
``usage:0x01:0x02``         ``pointer`` = 0x01:0x01, ``multi-axis`` = 0x01:0x08 (3Dconnexion
                            SpaceMouse), ``joystick`` = 0x01:0x04, ``gamepad`` = 0x01:0x05; or
                            ``PAGE:USAGE`` (``0x`` hex or decimal)
==========================  =====================================================================

hidraw's enumerate lists one entry per top-level collection, several sharing one path; selection
returns one :class:`DeviceInfo` per path, keeping the pointer collection's entry where there is one,
else a multi-axis, joystick or game pad collection's.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from bridge.errors import InputError
from bridge.hid.kind import DeviceKind, kind_of_usage

USAGE_PAGE_GENERIC_DESKTOP = 0x01
USAGE_POINTER = 0x01
USAGE_MOUSE = 0x02
USAGE_JOYSTICK = 0x04
USAGE_GAMEPAD = 0x05
USAGE_MULTI_AXIS = 0x08

#: hidapi's ``hid_bus_type`` (the ``bus_type`` of enumerate), and the Linux ``BUS_*`` number of each.
HIDAPI_BUS_USB = 1
HIDAPI_BUS_BLUETOOTH = 2
LINUX_BUS_OF_HIDAPI = {HIDAPI_BUS_USB: 0x03, HIDAPI_BUS_BLUETOOTH: 0x05, 3: 0x18, 4: 0x1C}

_USAGE_NAMES: dict[str, tuple[int, int]] = {
    "mouse": (USAGE_PAGE_GENERIC_DESKTOP, USAGE_MOUSE),
    "pointer": (USAGE_PAGE_GENERIC_DESKTOP, USAGE_POINTER),
    "multi-axis": (USAGE_PAGE_GENERIC_DESKTOP, USAGE_MULTI_AXIS),
    "joystick": (USAGE_PAGE_GENERIC_DESKTOP, USAGE_JOYSTICK),
    "gamepad": (USAGE_PAGE_GENERIC_DESKTOP, USAGE_GAMEPAD),
}

_HEX_ID = re.compile(r"[0-9a-fA-F]{1,4}")


def _int_or(value: Any, default: int) -> int:
    return default if value is None else int(value)


@dataclass(frozen=True, slots=True)
class DeviceInfo:
    """One entry of ``hidraw.enumerate()``, typed."""

    path: bytes
    vendor_id: int
    product_id: int
    serial: str
    manufacturer: str
    product: str
    usage_page: int
    usage: int
    interface: int
    bus_type: int = 0
    release: int = 0

    @property
    def path_str(self) -> str:
        return self.path.decode(errors="replace")

    @property
    def vid_pid(self) -> str:
        return f"{self.vendor_id:04x}:{self.product_id:04x}"

    @property
    def is_bluetooth(self) -> bool:
        return self.bus_type == HIDAPI_BUS_BLUETOOTH

    @property
    def linux_bus(self) -> int:
        """The Linux ``BUS_*`` number (3 USB, 5 Bluetooth), as hid-recorder's ``I:`` line writes it."""
        return LINUX_BUS_OF_HIDAPI.get(self.bus_type, 0x03)

    @property
    def is_pointer(self) -> bool:
        """The collection is a mouse or pointer (Generic Desktop 0x01:0x02 or 0x01:0x01)."""
        return self.usage_page == USAGE_PAGE_GENERIC_DESKTOP and self.usage in (USAGE_MOUSE, USAGE_POINTER)

    @property
    def kind(self) -> DeviceKind | None:
        """``pointer``, ``multi-axis``, ``joystick`` or ``gamepad`` by the collection's usage; ``None`` for
        any other collection (keyboard, consumer control, vendor)."""
        return kind_of_usage(self.usage_page, self.usage)

    @property
    def preference(self) -> int:
        """Which of a path's collections to keep: 0 pointer, 1 multi-axis/joystick/game pad, 2 other."""
        kind = self.kind
        return 2 if kind is None else 0 if kind is DeviceKind.POINTER else 1

    def describe(self) -> str:
        name = " ".join(s for s in (self.manufacturer, self.product) if s) or "(no name)"
        return f"{self.path_str} {self.vid_pid} {name}"

    @classmethod
    def from_enumerate(cls, entry: Mapping[str, Any]) -> DeviceInfo:
        """Build from one dict of ``hidraw.enumerate()`` (missing or ``None`` strings become ``""``)."""
        path = entry.get("path", b"")
        return cls(
            path=path if isinstance(path, bytes) else str(path).encode(),
            vendor_id=int(entry.get("vendor_id") or 0),
            product_id=int(entry.get("product_id") or 0),
            serial=str(entry.get("serial_number") or ""),
            manufacturer=str(entry.get("manufacturer_string") or ""),
            product=str(entry.get("product_string") or ""),
            usage_page=int(entry.get("usage_page") or 0),
            usage=int(entry.get("usage") or 0),
            interface=_int_or(entry.get("interface_number"), -1),
            bus_type=int(entry.get("bus_type") or 0),
            release=int(entry.get("release_number") or 0),
        )


@dataclass(frozen=True, slots=True)
class VidPidSelector:
    vendor_id: int
    product_id: int
    serial: str | None = None

    def matches(self, dev: DeviceInfo) -> bool:
        return (
            dev.vendor_id == self.vendor_id
            and dev.product_id == self.product_id
            and (self.serial is None or dev.serial == self.serial)
        )

    def __str__(self) -> str:
        base = f"{self.vendor_id:04x}:{self.product_id:04x}"
        return base if self.serial is None else f"{base}:{self.serial}"


@dataclass(frozen=True, slots=True)
class SerialSelector:
    serial: str

    def matches(self, dev: DeviceInfo) -> bool:
        return dev.serial == self.serial

    def __str__(self) -> str:
        return f"serial:{self.serial}"


@dataclass(frozen=True, slots=True)
class PathSelector:
    path: str

    def matches(self, dev: DeviceInfo) -> bool:
        return dev.path_str == self.path

    def __str__(self) -> str:
        return f"path:{self.path}"


@dataclass(frozen=True, slots=True)
class NameSelector:
    """Substring of the product string, case-insensitive."""

    text: str

    def matches(self, dev: DeviceInfo) -> bool:
        return self.text.casefold() in dev.product.casefold()

    def __str__(self) -> str:
        return f"name:{self.text}"


@dataclass(frozen=True, slots=True)
class UsageSelector:
    usage_page: int
    usage: int

    def matches(self, dev: DeviceInfo) -> bool:
        return dev.usage_page == self.usage_page and dev.usage == self.usage

    def __str__(self) -> str:
        return f"usage:0x{self.usage_page:02x}:0x{self.usage:02x}"


Selector = VidPidSelector | SerialSelector | PathSelector | NameSelector | UsageSelector

#: What the bridge reads when no selector is given: the first mouse collection.
DEFAULT_SELECTOR: Selector = UsageSelector(USAGE_PAGE_GENERIC_DESKTOP, USAGE_MOUSE)


def _fail(text: str, why: str) -> InputError:
    return InputError(f"device selector {text!r}: {why}")


def _hex_id(text: str, part: str, what: str) -> int:
    if not _HEX_ID.fullmatch(part):
        raise _fail(text, f"{what} {part!r} is not 1-4 hex digits")
    return int(part, 16)


def _usage_number(text: str, part: str, what: str) -> int:
    try:
        value = int(part, 0)
    except ValueError:
        raise _fail(text, f"{what} {part!r} is not a number (0x01 or 1)") from None
    if not 0 <= value <= 0xFFFF:
        raise _fail(text, f"{what} {part!r} is outside 0..0xffff")
    return value


def _parse_usage(text: str, body: str) -> UsageSelector:
    named = _USAGE_NAMES.get(body.strip().lower())
    if named is not None:
        return UsageSelector(*named)
    parts = body.split(":")
    if len(parts) != 2:
        names = ", ".join(_USAGE_NAMES)
        raise _fail(text, f"usage must be {names} or PAGE:USAGE (e.g. 0x01:0x08)")
    return UsageSelector(_usage_number(text, parts[0], "usage page"), _usage_number(text, parts[1], "usage"))


def _parse_vid_pid(text: str, body: str) -> VidPidSelector:
    parts = body.split(":", 2)
    if len(parts) < 2:
        raise _fail(text, "expected VID:PID (e.g. 046d:c52b)")
    vid = _hex_id(text, parts[0], "vendor ID")
    pid = _hex_id(text, parts[1], "product ID")
    serial = parts[2] if len(parts) == 3 else None
    if serial == "":
        raise _fail(text, "empty serial after VID:PID:")
    return VidPidSelector(vid, pid, serial)


def parse_selector(text: str) -> Selector:
    """Parse a selector string; raises :class:`InputError` naming the selector when it is malformed."""
    raw = text.strip()
    if not raw:
        raise _fail(text, "empty selector")
    kind, sep, body = raw.partition(":")
    kind_l = kind.lower()
    if sep and kind_l in ("serial", "path", "name", "product", "usage", "vidpid"):
        if not body:
            raise _fail(text, f"nothing after {kind}:")
        if kind_l == "serial":
            return SerialSelector(body)
        if kind_l == "path":
            return PathSelector(body)
        if kind_l in ("name", "product"):
            return NameSelector(body)
        if kind_l == "usage":
            return _parse_usage(text, body)
        return _parse_vid_pid(text, body)
    if raw.startswith("/"):
        return PathSelector(raw)
    if raw.lower() in _USAGE_NAMES:
        return UsageSelector(*_USAGE_NAMES[raw.lower()])
    if raw.lower().startswith("0x") and ":" in raw:
        return _parse_usage(text, raw)
    if sep and _HEX_ID.fullmatch(kind):
        return _parse_vid_pid(text, raw)
    if sep:
        raise _fail(text, f"unknown selector kind {kind!r} (vid:pid, serial:, path:, name:, usage:)")
    return NameSelector(raw)


def devices_from_enumerate(entries: Iterable[Mapping[str, Any]]) -> list[DeviceInfo]:
    return [DeviceInfo.from_enumerate(e) for e in entries]


def select_devices(devices: Iterable[DeviceInfo], selector: Selector) -> list[DeviceInfo]:
    """The devices the selector matches, one per path, in enumeration order.

    A path listed several times (one entry per top-level collection) is kept once: the pointer
    collection's entry where one matches, else a multi-axis, joystick or game pad collection's,
    otherwise the first matching entry.
    """
    chosen: dict[bytes, DeviceInfo] = {}
    for dev in devices:
        if not selector.matches(dev):
            continue
        have = chosen.get(dev.path)
        if have is None or dev.preference < have.preference:
            chosen[dev.path] = dev
    return list(chosen.values())
