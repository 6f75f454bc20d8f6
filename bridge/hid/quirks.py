"""Known devices whose report descriptor does not tell the whole truth, by USB VID:PID.

Each entry says what to change in the pointer layout (see :func:`bridge.hid.layout.parse_pointer_layout`)
or how to treat an interface; the sources are in ``docs/hid-decoding.md`` and the shared HID reference.

A quirk applies to a device by VID:PID. A descriptor FILE does not say which device it came from, so
a quirk that records the device's exact descriptor (``descriptor_sha256``) also applies, without a
VID:PID, to a descriptor that is byte-for-byte that one (hid-remapper's quirks match VID:PID and the
descriptor bytes the same way).
"""

from __future__ import annotations

import hashlib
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
    descriptor_sha256: str = ""  # the device's own descriptor, to recognise a descriptor file


# SHA-256 of descriptors in tests/data/hid-descriptors (sources there): hid-remapper quirks.cc's
# kensington_slimblade_descriptor[] and elecom_huge_descriptor[].
_SLIMBLADE_SHA256 = "51928002606a2ae3ae6f14b2580d264de1dec98c9a4e954d37c5f5d126a19c76"
_ELECOM_HUGE_SHA256 = "f52142f9b9a8fcad5688f14aaa1f45c07bd4391ef5dd3e24d15808994ad8801c"


def _elecom(pid: int, model: str, buttons: int, sha256: str = "") -> Quirk:
    return Quirk(
        _ELECOM,
        pid,
        "elecom-padding-buttons",
        f"ELECOM {model}: the descriptor declares fewer buttons and calls the next bits padding, but they "
        f"carry buttons up to {buttons} (Linux hid-elecom mouse_button_fixup; a no-op on the descriptor "
        "Linux has already fixed)",
        padding_buttons=buttons,
        descriptor_sha256=sha256,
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
        descriptor_sha256=_SLIMBLADE_SHA256,
    ),
    # PIDs and button counts: torvalds/linux drivers/hid/hid-elecom.c elecom_report_fixup().
    _elecom(0x00E6, "M-XGL20DLBK", 8),
    _elecom(0x00FB, "EX-G M-XT3URBK wired", 6),
    _elecom(0x00FC, "EX-G M-XT3DRBK wireless", 6),
    _elecom(0x00FD, "EX-G M-XT4DRBK wireless", 6),
    _elecom(0x00FE, "DEFT M-DT1URBK wired", 8),
    _elecom(0x00FF, "DEFT M-DT1DRBK wireless", 8),
    _elecom(0x010C, "HUGE M-HT1URBK wired", 8, _ELECOM_HUGE_SHA256),
    _elecom(0x010D, "HUGE M-HT1DRBK wireless", 8),
    _elecom(0x011C, "HUGE M-HT1DRBK wireless (011c)", 8),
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


def quirks_for(vid: int | None, pid: int | None, descriptor: bytes | None = None) -> tuple[Quirk, ...]:
    """The quirks for ``vid:pid`` (empty for a well-behaved device).

    Without ``vid``/``pid``: the quirks recorded for exactly ``descriptor`` (the first device's, when
    several models share one descriptor).
    """
    if vid is not None and pid is not None:
        return _BY_ID.get((vid, pid), ())
    if descriptor is None:
        return ()
    digest = hashlib.sha256(descriptor).hexdigest()
    return tuple(q for q in QUIRKS if q.descriptor_sha256 == digest)


def is_vendor_interface(usage_page: int) -> bool:
    """True for a top-level collection on a vendor page (0xFF00..0xFFFF), e.g. a HID++ interface: skip it."""
    return usage_page >= 0xFF00
