"""Service-manager notifications: the interface the loop calls (systemd's is
:class:`bridge.daemon.sdnotify.SystemdNotifier`)."""

from __future__ import annotations

__all__ = ["Notifier"]


class Notifier:
    """Service-manager notifications (systemd ``sd_notify``); this base class does nothing."""

    watchdog_interval: float | None = None

    def ready(self, status: str = "") -> None:
        """The daemon is set up and steering."""

    def watchdog(self) -> None:
        """The loop is alive."""

    def stopping(self) -> None:
        """The daemon is shutting down."""

    def status(self, text: str) -> None:
        """A one-line status."""
