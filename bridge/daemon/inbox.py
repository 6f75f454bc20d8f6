"""The loop's inbox: what other threads hand to the loop (the trackball reader's batches, the command
service's tickets and streamed events, the preparer's results), and the wake-up that makes the loop act
on it at once."""

from __future__ import annotations

import threading
from collections import deque

__all__ = ["Inbox"]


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
