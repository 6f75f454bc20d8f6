"""How the loop waits: for trackball reports, inbox messages or its next deadline, whichever is first.

- :class:`ThreadedInput` (real runs): a reader thread blocks in the HID source's ``wait`` (hidapi's poll,
  which releases the GIL), drains each batch and hands it to the :class:`~bridge.daemon.inbox.Inbox`;
  the loop sleeps on the inbox's wake-up with a precise timeout, so a report, a control message or a
  deadline each wake it at once.
- :class:`DirectInput` (fake-clock tests): the loop itself calls the source's ``wait``/``drain``; with
  the fake HID backend a wait advances the fake clock to the next scripted report or the timeout.

Both turn a batch into control events (:class:`~bridge.daemon.device_input.DeviceEvents`: the device's
identity, a pointer's motion by :func:`events_of`, an axis device's buttons, hat and deflections, and
the re-assertion of a silent, deflected axis device's state every ``REASSERT_S``) and remember each
batch's first read time, so the loop can measure input-to-wire latency.
"""

from __future__ import annotations

import logging
import math
import threading
from typing import Protocol

from bridge.clock import Clock
from bridge.control.events import Event, InputLost, InputResumed, Motion
from bridge.daemon.device_input import DeviceEvents
from bridge.daemon.inbox import Inbox
from bridge.hid.source import InputBatch, InputSource

log = logging.getLogger(__name__)

__all__ = ["DirectInput", "HidBatch", "InputDriver", "ThreadedInput", "events_of"]


class HidBatch:
    """A drained batch on its way to the loop: its events and the read time of its first report."""

    __slots__ = ("events", "t_first")

    def __init__(self, events: list[Event], t_first: float | None) -> None:
        self.events = events
        self.t_first = t_first


def events_of(batch: InputBatch) -> list[Event]:
    """The control events of one drained batch (resumed first, then motion, then lost)."""
    out: list[Event] = []
    if batch.resumed:
        out.append(InputResumed())
    if batch.reports or batch.pressed or batch.released or batch.lost:
        out.append(
            Motion(
                counts=tuple((e.dx, e.dy) for e in batch.events),
                wheel=batch.wheel,
                hwheel=batch.hwheel,
                buttons=batch.buttons,
                pressed=batch.pressed,
                released=batch.released,
            )
        )
    if batch.lost:
        out.append(InputLost())
    return out


class InputDriver(Protocol):
    inbox: Inbox
    #: whether the trackball is there (``None``: no HID source): the state's ``trackball``
    connected: bool | None
    #: what stopped the reader (the loop stops with it), or ``None``
    error: BaseException | None

    def start(self) -> None: ...

    def wait(self, timeout: float) -> None: ...

    def take(self) -> list[object]: ...

    def stop(self, wait: float = 0.0) -> None: ...


class ThreadedInput:
    """A reader thread for the HID source (or none: inbox messages only)."""

    SLICE_S = 0.05  # the reader's longest wait, so that it notices a stop request soon

    def __init__(
        self,
        source: InputSource | None,
        inbox: Inbox | None = None,
        *,
        stop_event: threading.Event | None = None,
        realtime_priority: int = 0,
    ) -> None:
        """``stop_event``: the event that ends the reader (give the same one to the source's
        :class:`~bridge.clock.InterruptibleClock`, so its rescan sleeps end at once too);
        ``realtime_priority``: the reader runs under SCHED_FIFO at it (0: normal scheduling)."""
        self.realtime_priority = realtime_priority
        self.source = source
        self.inbox = inbox if inbox is not None else Inbox()
        self._stop = stop_event if stop_event is not None else threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None
        self.connected: bool | None = None if source is None else source.connected
        self.device_events = DeviceEvents()

    def start(self) -> None:
        if self.source is None or self._thread is not None:
            return
        self.connected = self.source.connected
        opened = self.device_events.opened(self.source.device)
        if opened:
            self.inbox.put(HidBatch(opened, None))
        self._thread = threading.Thread(target=self._run, name="hid-reader", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        src = self.source
        assert src is not None
        if self.realtime_priority:
            from bridge.daemon.realtime import enter_thread

            enter_thread(self.realtime_priority)  # refused: it stays as the loop's thread made it
        dev = self.device_events
        clock = src.clock
        try:
            while not self._stop.is_set():
                timeout = self.SLICE_S
                due = dev.due()
                if due < math.inf:  # an axis device held deflected: re-assert it on time
                    timeout = min(timeout, max(due - clock.monotonic(), 0.0))
                if not src.wait(timeout) and src.connected:
                    now = clock.monotonic()
                    if now >= dev.due():
                        self.inbox.put(HidBatch(dev.reassert(now), None))
                    continue
                batch = src.drain()
                events = dev.batch(batch, src.device, clock.monotonic())
                self.connected = batch.connected
                if events:
                    self.inbox.put(HidBatch(events, batch.t_first))
        except BaseException as exc:  # handed to the loop, which stops with it
            log.exception("the trackball reader stopped")
            self.error = exc
            self.inbox.wake()
        finally:
            src.close()  # only this thread ever touches the device

    def wait(self, timeout: float) -> None:
        self.inbox.wait(timeout)

    def take(self) -> list[object]:
        return self.inbox.drain()

    def stop(self, wait: float = 0.0) -> None:
        """Ask the reader to stop; it closes the device itself within one wait slice. ``wait``: how
        long to wait for that (the daemon does not: its shutdown policy is already applied)."""
        self._stop.set()
        if self._thread is None:
            if self.source is not None:
                self.source.close()
            return
        self._thread.join(timeout=wait)


class DirectInput:
    """The loop reads the source itself (single thread; for the fake clock)."""

    def __init__(self, source: InputSource | None, clock: Clock, inbox: Inbox | None = None) -> None:
        self.source = source
        self.clock = clock
        self.inbox = inbox if inbox is not None else Inbox()
        self.connected: bool | None = None if source is None else source.connected
        self.error: BaseException | None = None
        self.device_events = DeviceEvents()

    def start(self) -> None:
        """Nothing to start: the loop drives the source (the device it opened is announced)."""
        if self.source is not None:
            self.connected = self.source.connected
            opened = self.device_events.opened(self.source.device)
            if opened:
                self.inbox.put(HidBatch(opened, None))

    def wait(self, timeout: float) -> None:
        if len(self.inbox):
            return
        if self.source is None:
            if timeout > 0:
                self.clock.sleep(timeout)
            return
        # hidapi waits in whole milliseconds: wait the whole ones there, sleep the rest on the clock
        whole = math.floor(timeout * 1000.0 + 1e-6) / 1000.0
        start = self.clock.monotonic()
        got = self.source.wait(whole) if whole > 0 else False
        if got or not self.source.connected:
            batch = self.source.drain()
            events = self.device_events.batch(batch, self.source.device, self.clock.monotonic())
            self.connected = batch.connected
            if events:
                self.inbox.put(HidBatch(events, batch.t_first))
                return
        now = self.clock.monotonic()
        if self.source.connected and now >= self.device_events.due():
            self.inbox.put(HidBatch(self.device_events.reassert(now), None))
            return
        rest = timeout - (now - start)
        if rest > 0:
            self.clock.sleep(rest)

    def take(self) -> list[object]:
        return self.inbox.drain()

    def stop(self, wait: float = 0.0) -> None:
        if self.source is not None:
            self.source.close()
