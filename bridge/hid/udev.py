"""udev rules: reading a hidraw node as a user, and keeping the trackball off the desktop cursor.

``/dev/hidrawN`` is root-only by default. The rule :func:`hidraw_rule` writes gives the seated user
(``TAG+="uaccess"``) or a group (``GROUP=``/``MODE=``, for a daemon running as a service user, where
uaccess does nothing) read/write access to one device's hidraw nodes. VID/PID are lowercase hex and the
file must sort before ``73-seat-late.rules`` (hidapi ``udev/69-hid.rules``).

Reading through hidraw does not take the device from the desktop: the kernel hands each report both to
hidraw and to the input layer, so the cursor keeps moving. :func:`ignore_cursor_rule` tells libinput
to ignore the device's event node (``LIBINPUT_IGNORE_DEVICE=1``) while hidraw keeps its reports.
"""

from __future__ import annotations

RULES_FILE = "/etc/udev/rules.d/69-bridge-trackball.rules"
RELOAD_COMMAND = "sudo udevadm control --reload-rules && sudo udevadm trigger"


def _ids(vendor_id: int, product_id: int) -> tuple[str, str]:
    for name, value in (("vendor ID", vendor_id), ("product ID", product_id)):
        if not 0 <= value <= 0xFFFF:
            raise ValueError(f"{name} {value} is outside 0..0xffff")
    return f"{vendor_id:04x}", f"{product_id:04x}"


def hidraw_rule(vendor_id: int, product_id: int, group: str | None = None, bluetooth: bool = False) -> str:
    """One udev rule line that makes the device's hidraw nodes readable.

    Without ``group``: ``TAG+="uaccess"`` (the user at the seat). With ``group``: ``GROUP=..., MODE="0660"``
    (a daemon's service user in that group). Bluetooth devices sit under ``/devices/virtual/misc/uhid``
    with no ``ATTRS{idVendor}``, so for ``bluetooth`` the rule matches ``KERNELS=="0005:VVVV:PPPP.*"``.
    """
    vid, pid = _ids(vendor_id, product_id)
    access = 'TAG+="uaccess"' if group is None else f'GROUP="{group}", MODE="0660"'
    if bluetooth:
        match = f'KERNEL=="hidraw*", KERNELS=="0005:{vid.upper()}:{pid.upper()}.*"'
    else:
        match = f'KERNEL=="hidraw*", ATTRS{{idVendor}}=="{vid}", ATTRS{{idProduct}}=="{pid}"'
    return f"{match}, {access}"


def ignore_cursor_rule(vendor_id: int, product_id: int) -> str:
    """One udev rule line that makes libinput (X11 and Wayland desktops) ignore the device's event nodes."""
    vid, pid = _ids(vendor_id, product_id)
    return (
        f'ACTION=="add|change", SUBSYSTEM=="input", KERNEL=="event*", ATTRS{{idVendor}}=="{vid}", '
        f'ATTRS{{idProduct}}=="{pid}", ENV{{LIBINPUT_IGNORE_DEVICE}}="1"'
    )


def permission_hint(path: str, vendor_id: int, product_id: int, bluetooth: bool = False) -> str:
    """The multi-line message for a node that exists but cannot be opened."""
    return (
        f"{path} exists but cannot be opened for reading and writing (permission denied).\n"
        f"Add this line to {RULES_FILE}:\n"
        f"  {hidraw_rule(vendor_id, product_id, bluetooth=bluetooth)}\n"
        f'(for a daemon running as a service user, use GROUP="<its group>", MODE="0660" instead of '
        f'TAG+="uaccess")\n'
        f"then run: {RELOAD_COMMAND}, and unplug and replug the device."
    )
