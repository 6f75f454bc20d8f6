"""systemd's service notifications (``Type=notify``): READY=1 after setup, WATCHDOG=1 from the loop.

Speaks the ``sd_notify`` datagram protocol to ``$NOTIFY_SOCKET`` directly (no library needed); without
that variable (not started by systemd) it does nothing. ``$WATCHDOG_USEC`` sets the ping interval (half
of it, as systemd recommends).
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket

from bridge.daemon.notify import Notifier

log = logging.getLogger(__name__)

__all__ = ["SystemdNotifier", "notifier_from_env"]


class SystemdNotifier(Notifier):
    def __init__(self, address: str, watchdog_usec: int | None = None) -> None:
        self.address = "\0" + address[1:] if address.startswith("@") else address
        self.watchdog_interval = None if not watchdog_usec else watchdog_usec / 2e6
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._sock.setblocking(False)

    def _send(self, text: str) -> None:
        try:
            self._sock.sendto(text.encode(), self.address)
        except OSError as exc:
            log.debug("sd_notify %r: %s", text, exc)

    def ready(self, status: str = "") -> None:
        self._send("READY=1" + (f"\nSTATUS={status}" if status else ""))

    def watchdog(self) -> None:
        self._send("WATCHDOG=1")

    def stopping(self) -> None:
        self._send("STOPPING=1")
        with contextlib.suppress(OSError):
            self._sock.close()

    def status(self, text: str) -> None:
        self._send(f"STATUS={text}")


def notifier_from_env(environ: dict[str, str] | None = None) -> Notifier:
    env = os.environ if environ is None else environ
    address = env.get("NOTIFY_SOCKET")
    if not address:
        return Notifier()
    usec = env.get("WATCHDOG_USEC")
    pid = env.get("WATCHDOG_PID")
    watchdog = int(usec) if usec and usec.isdigit() and (not pid or pid == str(os.getpid())) else None
    return SystemdNotifier(address, watchdog)
