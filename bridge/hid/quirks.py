"""Known devices whose report descriptor does not tell the whole truth, by USB VID:PID.

Each entry says what to change in the pointer layout (see :func:`bridge.hid.layout.parse_pointer_layout`)
or how to treat an interface; the sources are in ``docs/hid-decoding.md`` and the shared HID reference.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

__all__ = ["QUIRKS", "Quirk", "is_vendor_interface", "quirks_for"]

_ELECOM = 0x056E
_KENSINGTON = 0x047D
_LOGITECH = 0x046D


@dataclass(frozen=True)
class Quirk:
    """One quirk for one VID:PID.

    ``vendor_buttons``: vendor usage -> button number. ``padding_buttons``: the device sends buttons up
    to this number in the "constant" bits right after its declared buttons. ``drop_axes``: axes the
    descriptor declares that the device does not have. ``skip_report_ids``: input reports that are not
    pointer reports even if a parser might take them for one (informative: the layout already leaves
    reports outside the mouse collection alone).
    """

    vid: int
    pid: int
    name: str
    description: str
    vendor_buttons: Mapping[int, int] = field(default_factory=dict)
    padding_buttons: int = 0
    drop_axes: tuple[str, ...] = ()
    skip_report_ids: tuple[int, ...] = ()


def _elecom(pid: int, model: str, buttons: int) -> Quirk:
    return Quirk(
        _ELECOM,
        pid,
        "elecom-padding-buttons",
        f"ELECOM {model}: the descriptor declares 5 buttons and calls the next bits padding, but they carry "
        f"buttons 6..{buttons} (Linux hid-elecom mouse_button_fixup)",
        padding_buttons=buttons,
    )


_HIDPP_IDS = (0x10, 0x11, 0x20, 0x21)


def _logitech_receiver(pid: int, model: str) -> Quirk:
    return Quirk(
        _LOGITECH,
        pid,
        "logitech-hidpp",
        f"Logitech {model}: report IDs 0x10/0x11 (HID++ short/long) and 0x20/0x21 (DJ) on the vendor "
        "interface are not pointer reports; read the mouse collection (usage page 0x01, usage 0x02)",
        skip_report_ids=_HIDPP_IDS,
    )


QUIRKS: tuple[Quirk, ...] = (
    Quirk(
        _KENSINGTON,
        0x2041,
        "kensington-slimblade-vendor-buttons",
        "Kensington SlimBlade: the top buttons are vendor usages 0xff000001/0xff000002; Linux "
        "hid-kensington maps them to BTN_MIDDLE (button 3) and BTN_SIDE (button 4)",
        vendor_buttons={0xFF000001: 3, 0xFF000002: 4},
    ),
    _elecom(0x00FB, "EX-G wired", 6),
    _elecom(0x00FC, "EX-G wireless", 6),
    _elecom(0x00FE, "DEFT wired", 8),
    _elecom(0x00FF, "DEFT wireless", 8),
    _elecom(0x010C, "HUGE wired", 8),
    _elecom(0x010D, "HUGE wireless", 8),
    Quirk(
        _ELECOM,
        0x0061,
        "elecom-bm084-no-hwheel",
        "ELECOM BM084 (Bluetooth): the descriptor declares a horizontal wheel the mouse does not have "
        "(Linux hid-elecom)",
        drop_axes=("hwheel",),
    ),
    _logitech_receiver(0xC52B, "Unifying receiver"),
    _logitech_receiver(0xC548, "Bolt receiver"),
    _logitech_receiver(0xC534, "nano receiver"),
    _logitech_receiver(0xC52F, "nano receiver"),
)

_BY_ID: dict[tuple[int, int], tuple[Quirk, ...]] = {}
for _q in QUIRKS:
    _BY_ID[(_q.vid, _q.pid)] = (*_BY_ID.get((_q.vid, _q.pid), ()), _q)


def quirks_for(vid: int, pid: int) -> tuple[Quirk, ...]:
    """The quirks for ``vid:pid`` (empty for a well-behaved device)."""
    return _BY_ID.get((vid, pid), ())


def is_vendor_interface(usage_page: int) -> bool:
    """True for a top-level collection on a vendor page (0xFF00..0xFFFF), e.g. a HID++ interface: skip it."""
    return usage_page >= 0xFF00
