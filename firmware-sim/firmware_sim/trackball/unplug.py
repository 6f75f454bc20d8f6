"""Unplug a simulated device from INSIDE an umockdev testbed (``umockdev-run``), for tests.

umockdev cannot script an unplug. What the kernel does when a hidraw device goes away is: every open
file of the node reports ``POLLHUP | POLLERR`` (``hidraw_poll`` once the device no longer exists), a
read fails, and the node leaves sysfs, so enumeration no longer lists it. :func:`unplug_in_testbed`
does the same within the program under test: each of the process's open files on the node's emulated
device is replaced (``dup2``) by a socket whose peer is closed, so hidapi's ``poll`` sees ``POLLHUP`` and
its read fails with "read error", exactly the path a real unplug takes; and the node's sysfs class
entry is removed from the testbed, so ``hidraw.enumerate()`` no longer finds it.

Only for a process running under ``umockdev-run`` (``UMOCKDEV_DIR`` set).
"""

from __future__ import annotations

import os
import socket

from firmware_sim.errors import SimInputError

__all__ = ["unplug_in_testbed"]


def unplug_in_testbed(node: str) -> int:
    """Unplug ``node`` (``/dev/hidraw0``) in this process's testbed; returns the open files it hung up."""
    root = os.environ.get("UMOCKDEV_DIR")
    if not root:
        raise SimInputError("unplug_in_testbed: not running under umockdev-run (UMOCKDEV_DIR is not set)")
    name = os.path.basename(node)
    emulated = os.path.join(root, "dev", name)
    target = os.path.realpath(os.readlink(emulated) if os.path.islink(emulated) else emulated)
    hung = 0
    for fd_name in os.listdir("/proc/self/fd"):
        try:
            opened = os.path.realpath(os.readlink(f"/proc/self/fd/{fd_name}"))
        except OSError:
            continue  # the directory's own descriptor, closed by now
        if opened != target:
            continue
        ours, peer = socket.socketpair()
        peer.close()  # the device end is gone: POLLHUP on ours, reads return nothing
        os.dup2(ours.fileno(), int(fd_name))
        ours.close()
        hung += 1
    entry = os.path.join(root, "sys", "class", "hidraw", name)
    if os.path.lexists(entry):
        os.remove(entry)
    return hung
