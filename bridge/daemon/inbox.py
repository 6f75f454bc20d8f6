"""The loop's inbox: what other threads (the trackball reader, the control socket, remote links, the web
console) hand to the loop, and the wake-up that makes the loop act on it at once."""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Inbox", "Request", "Steer"]


@dataclass
class Request:
    """A message that needs the loop (its state, or a change only the loop may make) and an answer.

    The loop calls ``answer(reply)`` once; the sender waits for it with :meth:`wait`.
    """

    message: Any  # a decoded JSON value (parse_message refuses what is not an object)
    client: str = "local"
    _done: threading.Event = field(default_factory=threading.Event, repr=False)
    reply: dict[str, Any] | None = None
    on_reply: Callable[[dict[str, Any]], None] | None = None

    def answer(self, reply: dict[str, Any]) -> None:
        self.reply = reply
        self._done.set()
        if self.on_reply is not None:
            self.on_reply(reply)

    def wait(self, timeout: float) -> dict[str, Any] | None:
        return self.reply if self._done.wait(timeout) else None


@dataclass
class Steer:
    """Control events from a remote client (an operator over Zenoh, a web page): applied only while
    ``client`` may steer (the lease, :mod:`bridge.daemon.lease`); ``t_first`` is when the client's input
    was read, for latency figures."""

    client: str
    events: list[Any]
    t_first: float | None = None


class Inbox:
    """A thread-safe queue with a wake-up event. ``put`` from any thread; ``wait``/``drain`` from the loop."""

    def __init__(self, maxlen: int = 10_000) -> None:
        self._items: deque[object] = deque(maxlen=maxlen)
        self._lock = threading.Lock()
        self._wake = threading.Event()

    def put(self, item: object) -> None:
        with self._lock:
            self._items.append(item)
        self._wake.set()

    def put_many(self, items: list[object]) -> None:
        if not items:
            return
        with self._lock:
            self._items.extend(items)
        self._wake.set()

    def wake(self) -> None:
        """Wake the loop without an item (e.g. to notice a stop request)."""
        self._wake.set()

    def wait(self, timeout: float) -> bool:
        """Block until something was put (True) or ``timeout`` s pass (False). Real time only."""
        if timeout <= 0:
            return bool(self._items)
        woke = self._wake.wait(timeout)
        return woke

    def drain(self) -> list[object]:
        with self._lock:
            items = list(self._items)
            self._items.clear()
            self._wake.clear()
        return items

    def __len__(self) -> int:
        return len(self._items)
