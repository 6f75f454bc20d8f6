"""The simulator's event loop: host bytes from the pty into the bus, its replies back onto the pty.

One thread does everything (pty, control socket, timers), so the bus and the fault settings are only
touched from that thread. Waiting is ``select`` with a timeout (no busy-waiting while idle); the one
exception is the last few hundred microseconds before a timed reply under ``wire_timing``, which are
spun so the reply leaves within a few microseconds of its deadline.

Wire model (``wire_timing=True``), with ``t_byte = 10 / baud`` and ``baud`` the rate the host set on the
terminal (the configured rate when it cannot be read):

- bytes the host writes occupy the wire from the moment they are read (or from the end of the transfer
  before them, if the wire is still busy) for ``len * t_byte``; that end is "the instruction's last byte";
- each reply starts its servo's Return Delay Time after the end of the previous transfer (the instruction,
  or the reply before it in a Sync/Bulk Read) and lasts ``len * t_byte``;
- a reply is handed to the host in one write at the moment its last byte would have arrived, so the host
  measures ``instruction + RDT + reply`` per transaction, the figure a real bus gives.

Wire faults are applied per reply, in this order: drop (the servo stays silent and takes no wire time),
corrupt (one byte after the header is flipped, so the CRC fails), pending garbage prepended, delay added.
"""

from __future__ import annotations

import contextlib
import heapq
import itertools
import logging
import os
import random
import selectors
import statistics
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from firmware_sim.dxl.pty_link import PtyLink

log = logging.getLogger(__name__)

#: How long before a timed reply's deadline the loop stops sleeping and spins: a wake-up from select can
#: come several hundred microseconds late on a loaded machine; the spin costs CPU only while a timed
#: reply is due.
SPIN_MARGIN_S = 0.001
#: Bytes held for a host that does not read (the pty itself buffers a few kB) before new ones are lost.
OUTBUF_LIMIT = 1 << 20
#: Status packets are at least this long; corruption flips a byte at or after this index (the ERR byte).
_FIRST_CORRUPTIBLE = 8


class ReplyLike(Protocol):
    """What the bus hands back for each status packet (``firmware_sim.dxl.bus.Reply``)."""

    @property
    def servo_id(self) -> int: ...
    @property
    def data(self) -> bytes: ...
    @property
    def return_delay_s(self) -> float: ...


class BusLike(Protocol):
    """The part of ``firmware_sim.dxl.bus.Bus`` the server drives."""

    def feed(self, data: bytes, now: float, host_baud: int | None = None) -> Sequence[ReplyLike]: ...
    def advance(self, now: float) -> None: ...


@dataclass
class WireFaults:
    """Transport faults, changeable while the server runs (from its own thread)."""

    drop_rate: float = 0.0
    corrupt_rate: float = 0.0
    delay_s: float = 0.0


@dataclass
class WireStats:
    replies: int = 0
    dropped: int = 0
    corrupted: int = 0
    delayed: int = 0
    garbage_bytes: int = 0
    overrun_bytes: int = 0
    bytes_in: int = 0
    bytes_out: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


def clock_from_zero() -> Callable[[], float]:
    """A monotonic clock reading 0.0 now: servos created at t=0 then boot when the simulator starts."""
    start = time.monotonic()
    return lambda: time.monotonic() - start


def corrupt_reply(data: bytes, rng: random.Random) -> bytes:
    """Flip bits of one byte after the header, ID and length (so the host still frames it, and its CRC
    fails: CRC-16 catches every error within one byte)."""
    index = len(data) - 1 if len(data) <= _FIRST_CORRUPTIBLE else rng.randrange(_FIRST_CORRUPTIBLE, len(data))
    out = bytearray(data)
    out[index] ^= rng.randrange(1, 256)
    return bytes(out)


class BusServer:
    """Serve ``bus`` on ``link`` until ``stop()``.

    ``run()`` opens the link if needed, sets ``ready`` once it answers packets, and returns after
    ``stop()`` (callable from any thread or a signal handler) with the link closed.
    """

    def __init__(
        self,
        bus: BusLike,
        link: PtyLink,
        *,
        wire_timing: bool = False,
        default_baud: int = 57600,
        faults: WireFaults | None = None,
        seed: int | None = None,
        clock: Callable[[], float] = time.monotonic,
        advance_period_s: float = 0.02,
    ) -> None:
        self.bus = bus
        self.link = link
        self.wire_timing = wire_timing
        self.default_baud = default_baud
        self.faults = faults if faults is not None else WireFaults()
        self.rng = random.Random(seed)
        self.clock = clock
        self.advance_period_s = advance_period_s
        self.stats = WireStats()
        #: lateness (actual write - deadline, seconds) of the latest timed replies
        self.lateness: deque[float] = deque(maxlen=20000)
        self.ready = threading.Event()
        #: hooks run in the loop thread after each batch of host bytes and each ``advance`` (persistence)
        self.after_activity: list[Callable[[], object]] = []
        # select(2), not epoll: epoll_wait's timeout is whole milliseconds, select's is microseconds
        self._sel: selectors.BaseSelector = selectors.SelectSelector()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._stopping = False
        self._closed = False
        self._pending: list[tuple[float, int, bytes]] = []  # (deadline, seq, bytes) heap
        self._seq = itertools.count()
        self._outbuf = bytearray()
        self._wire_free = 0.0
        self._garbage_before_reply = b""
        self._appear_at: float | None = None
        self._next_advance = 0.0
        self._link_cond = threading.Condition()
        self._generation = 0
        self._link_up = False
        self._readers: dict[int, Callable[[], None]] = {}

    # -- thread-safe controls -------------------------------------------------------------------------
    def stop(self) -> None:
        """Ask the loop to finish (safe from other threads and signal handlers)."""
        self._stopping = True
        if self._closed:
            return
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"x")

    @property
    def generation(self) -> int:
        """How many times the link has come up (1 after start, +1 after each vanish and return)."""
        return self._generation

    @property
    def link_up(self) -> bool:
        return self._link_up

    def wait_link(self, up: bool, generation: int = 0, timeout: float = 5.0) -> bool:
        """Block until the link is ``up`` (at ``generation`` or later when up) or down; False on timeout."""
        with self._link_cond:
            return self._link_cond.wait_for(
                lambda: self._link_up == up and (not up or self._generation >= generation), timeout
            )

    # -- loop-thread API (control channel, hooks) -------------------------------------------------------
    def add_reader(self, fd: int, callback: Callable[[], None]) -> None:
        self._readers[fd] = callback
        self._sel.register(fd, selectors.EVENT_READ, callback)

    def remove_reader(self, fd: int) -> None:
        if self._readers.pop(fd, None) is not None:
            self._sel.unregister(fd)

    def host_baud(self) -> int | None:
        """The baud the host set on the terminal, or None when the link is down or it is unreadable."""
        return self.link.host_baud() if self._link_up else None

    def inject_garbage(self, data: bytes, before_reply: bool = False) -> None:
        """Garbage on the wire: now, or in front of the next reply that is sent."""
        if before_reply:
            self._garbage_before_reply += data
        else:
            self.stats.garbage_bytes += len(data)
            self._send_now(data)

    def vanish(self, seconds: float | None = None) -> None:
        """The bus disappears: the pty closes and PATH is removed; it returns after ``seconds`` if given."""
        if not self._link_up:
            return
        self._sel.unregister(self.link.fileno())
        self.link.close()
        self._pending.clear()
        self._outbuf.clear()
        self._appear_at = None if seconds is None else self.clock() + seconds
        with self._link_cond:
            self._link_up = False
            self._link_cond.notify_all()
        log.info("bus vanished (%s)", "until told" if seconds is None else f"{seconds} s")

    def appear(self) -> None:
        """The bus comes back: a new pty, PATH recreated."""
        if self._link_up:
            return
        self.link.open()
        self._sel.register(self.link.fileno(), selectors.EVENT_READ, self._on_link)
        self._appear_at = None
        with self._link_cond:
            self._link_up = True
            self._generation += 1
            self._link_cond.notify_all()
        log.info("bus at %s -> %s (generation %d)", self.link.path, self.link.device, self._generation)

    def timing_summary(self) -> dict[str, float | int]:
        """Lateness of timed replies against their deadlines, in microseconds."""
        samples = sorted(self.lateness)
        if not samples:
            return {"count": 0}
        return {
            "count": len(samples),
            "median_us": statistics.median(samples) * 1e6,
            "p99_us": samples[min(len(samples) - 1, int(len(samples) * 0.99))] * 1e6,
            "max_us": samples[-1] * 1e6,
        }

    # -- the loop -----------------------------------------------------------------------------------------
    def run(self, on_ready: Callable[[], None] | None = None) -> None:
        self._sel.register(self._wake_r, selectors.EVENT_READ, self._on_wake)
        try:
            self.appear()
            self._next_advance = self.clock() + self.advance_period_s
            self.ready.set()
            if on_ready is not None:
                on_ready()
            while not self._stopping:
                events = self._sel.select(self._timeout())
                for key, mask in events:
                    callback: Callable[[], None] = key.data
                    if callback == self._on_link and mask & selectors.EVENT_WRITE:
                        self._flush_outbuf()
                    if mask & selectors.EVENT_READ:
                        callback()
                self._timers()
        finally:
            self._shutdown()

    def _timeout(self) -> float | None:
        now = self.clock()
        deadline = self._next_advance
        if self._pending:
            deadline = min(deadline, self._pending[0][0] - SPIN_MARGIN_S)
        if self._appear_at is not None:
            deadline = min(deadline, self._appear_at)
        return max(0.0, deadline - now)

    def _timers(self) -> None:
        now = self.clock()
        if self._pending and self._pending[0][0] - SPIN_MARGIN_S <= now:
            self._send_due()
        if self._appear_at is not None and now >= self._appear_at:
            self.appear()
        if now >= self._next_advance:
            self.bus.advance(now)
            self._next_advance = now + self.advance_period_s
            self._run_hooks()

    def _on_wake(self) -> None:
        with contextlib.suppress(BlockingIOError):
            os.read(self._wake_r, 4096)

    def _on_link(self) -> None:
        data = self.link.read()
        if not data:
            return
        now = self.clock()
        self.stats.bytes_in += len(data)
        baud = self.link.host_baud()
        replies = self.bus.feed(data, now, baud)
        if replies:
            self._emit(replies, now, len(data), baud or self.default_baud)
        elif self.wire_timing:
            self._wire_free = max(self._wire_free, now) + len(data) * 10.0 / (baud or self.default_baud)
        self._run_hooks()

    def _emit(self, replies: Sequence[ReplyLike], now: float, n_in: int, baud: int) -> None:
        faults = self.faults
        t_byte = 10.0 / baud
        end = max(self._wire_free, now) + n_in * t_byte if self.wire_timing else now
        immediate = bytearray()
        for reply in replies:
            self.stats.replies += 1
            if faults.drop_rate and self.rng.random() < faults.drop_rate:
                self.stats.dropped += 1
                continue
            data = reply.data
            if faults.corrupt_rate and self.rng.random() < faults.corrupt_rate:
                self.stats.corrupted += 1
                data = corrupt_reply(data, self.rng)
            if self._garbage_before_reply:
                self.stats.garbage_bytes += len(self._garbage_before_reply)
                data = self._garbage_before_reply + data
                self._garbage_before_reply = b""
            deliver = now
            if self.wire_timing:
                end = end + reply.return_delay_s + len(data) * t_byte
                deliver = end
            if faults.delay_s > 0:
                self.stats.delayed += 1
                deliver += faults.delay_s
            if deliver <= now and not self._pending:
                immediate += data
            else:
                heapq.heappush(self._pending, (deliver, next(self._seq), data))
        if self.wire_timing:
            self._wire_free = end
        if immediate:
            self._send_now(bytes(immediate))
        if self._pending and self._pending[0][0] - SPIN_MARGIN_S <= self.clock():
            self._send_due()

    def _send_due(self) -> None:
        """Write every pending reply whose deadline is within the spin margin, each at its deadline."""
        while self._pending and self._pending[0][0] - SPIN_MARGIN_S <= self.clock():
            deadline, _, data = heapq.heappop(self._pending)
            t = self.clock()
            while t < deadline:  # at most SPIN_MARGIN_S of spinning
                t = self.clock()
            if self.wire_timing:
                self.lateness.append(t - deadline)
            self._send_now(data)

    def _send_now(self, data: bytes) -> None:
        if not self._link_up:
            return
        self.stats.bytes_out += len(data)
        if self._outbuf:
            self._queue(data)
            return
        n = self.link.write(data)
        if n < len(data):
            self._queue(data[n:])
            self._sel.modify(self.link.fileno(), selectors.EVENT_READ | selectors.EVENT_WRITE, self._on_link)

    def _queue(self, data: bytes) -> None:
        """Hold bytes the pty did not take; past OUTBUF_LIMIT a host that does not read loses them."""
        if len(self._outbuf) + len(data) > OUTBUF_LIMIT:
            self.stats.overrun_bytes += len(data)
            log.warning("host is not reading: %d bytes dropped", len(data))
            return
        self._outbuf += data

    def _flush_outbuf(self) -> None:
        if not self._link_up:
            return
        n = self.link.write(bytes(self._outbuf))
        del self._outbuf[:n]
        if not self._outbuf:
            self._sel.modify(self.link.fileno(), selectors.EVENT_READ, self._on_link)

    def _run_hooks(self) -> None:
        for hook in self.after_activity:
            hook()

    def _shutdown(self) -> None:
        if self._link_up:
            self._sel.unregister(self.link.fileno())
        self.link.close()
        with self._link_cond:
            self._link_up = False
            self._link_cond.notify_all()
        for fd in list(self._readers):
            self.remove_reader(fd)
        self._sel.close()
        self._closed = True
        os.close(self._wake_r)
        os.close(self._wake_w)
        self.ready.clear()
