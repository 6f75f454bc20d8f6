"""A ticket: one request on its way through the command layer, answered exactly once.

States: ``pending`` (parsed, maybe being prepared, maybe waiting in the loop's inbox) -> ``claimed`` (the
loop took it and is applying it) -> ``answered``; or ``pending`` -> ``cancelled`` (the sender gave up:
a timeout, a closed connection, a later command that supersedes it). The loop applies a ticket only if
it can claim it, so a request that was answered "did not answer in time" (cancelled) is never applied
later; and a cancelled ticket's preparation is stopped (``on_cancel``).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from bridge.daemon.commands.registry import CommandSpec
    from bridge.daemon.commands.schema import Command

__all__ = ["Ticket"]

PENDING, CLAIMED, ANSWERED, CANCELLED = range(4)


class Ticket:
    __slots__ = (
        "_done",
        "_lock",
        "_state",
        "client",
        "command",
        "message",
        "on_cancel",
        "on_reply",
        "prepared",
        "reply",
        "spec",
        "t_submit",
    )

    def __init__(
        self,
        message: Any,
        client: str,
        spec: CommandSpec | None = None,
        command: Command | None = None,
        *,
        on_reply: Callable[[dict[str, Any]], None] | None = None,
        t_submit: float | None = None,
    ) -> None:
        self.message = message
        self.client = client
        self.spec = spec
        self.command = command
        self.on_reply = on_reply
        self.on_cancel: Callable[[], None] | None = None
        self.prepared: object = None
        self.reply: dict[str, Any] | None = None
        self.t_submit = t_submit
        self._state = PENDING
        self._lock = threading.Lock()
        self._done = threading.Event()

    @property
    def answered(self) -> bool:
        return self._done.is_set()

    @property
    def pending(self) -> bool:
        return self._state == PENDING

    def claim(self) -> bool:
        """The loop takes the ticket to apply it: ``False`` when it was cancelled (do nothing)."""
        with self._lock:
            if self._state != PENDING:
                return False
            self._state = CLAIMED
            return True

    def answer(self, reply: dict[str, Any]) -> None:
        """The one answer (later ones are dropped)."""
        with self._lock:
            if self._state in (ANSWERED, CANCELLED):
                return
            self._state = ANSWERED
            self.reply = reply
        self._done.set()
        if self.on_reply is not None:
            self.on_reply(reply)

    def cancel(self, error: str) -> bool:
        """Give up on a ticket nobody has claimed yet: it is answered ``error`` and never applied.
        ``False`` when the loop has claimed (or answered) it already: its answer is on its way."""
        with self._lock:
            if self._state != PENDING:
                return False
            self._state = CANCELLED
            self.reply = {"ok": False, "error": error}
        self._done.set()
        hook, self.on_cancel = self.on_cancel, None
        if hook is not None:
            hook()
        if self.on_reply is not None:
            self.on_reply(self.reply)
        return True

    def wait(self, timeout: float) -> dict[str, Any] | None:
        """The answer, or ``None`` after ``timeout`` s (real time)."""
        return self.reply if self._done.wait(timeout) else None
