"""An in-process fake of cython-hidapi's ``hidraw`` module, scriptable where umockdev is not.

:class:`FakeHidBackend` has the two module functions the input source uses, ``enumerate()`` and
``device()``, and its device handles have the methods of ``hidraw.device`` with the same semantics
(hid.md §2.1): ``read(n)`` returns ``[]`` when nothing is queued in non-blocking mode, ``read(n,
timeout_ms)`` waits at most that long and returns ``[]`` on timeout, a read on an unplugged device
raises ``OSError('read error')``, a failed open raises ``OSError('open failed')`` (hidapi gives no
errno; :meth:`FakeHidBackend.access` answers what ``os.access`` would).

Scripting (the paths umockdev cannot script): :meth:`~FakeHidBackend.unplug`,
:meth:`~FakeHidBackend.replug` (the device comes back under a new ``/dev/hidrawN``),
:meth:`~FakeHidBackend.fail_reads` (read errors without an unplug), :meth:`~FakeHidBackend.deny_access`
(a node that exists but cannot be opened), :meth:`~FakeHidBackend.push` (a report now) and
:meth:`~FakeHidBackend.schedule` (a report at a clock time).

Time: with a :class:`FakeClock`, a read that would wait advances the clock instead (to the next
scheduled report or to the timeout), so tests never sleep. Without one, reads wait in real time on a
condition variable that :meth:`~FakeHidBackend.push` notifies, for benchmarks with a writer thread.
"""

from __future__ import annotations

import bisect
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from bridge.clock import FakeClock

__all__ = ["HIDRAW_BUFFER_SIZE", "FakeClock", "FakeDeviceSpec", "FakeHidBackend", "FakeHidDevice"]

#: Reports hidraw queues per open file (drivers/hid/hidraw.c HIDRAW_BUFFER_SIZE); newer ones are dropped.
HIDRAW_BUFFER_SIZE = 64


@dataclass
class FakeDeviceSpec:
    """What a fake device enumerates as; ``usages`` lists its top-level collections (page, usage)."""

    descriptor: bytes
    vendor_id: int
    product_id: int
    product: str = "Fake Trackball"
    manufacturer: str = "Fake"
    serial: str = ""
    usages: tuple[tuple[int, int], ...] = ((0x01, 0x02),)
    interface: int = 0
    bus_type: int = 1
    release: int = 0x0100


@dataclass
class _Node:
    path: bytes
    spec: FakeDeviceSpec
    present: bool = True
    readable: bool = True
    open_failures: int = 0
    handles: list[FakeHidDevice] = field(default_factory=list)
    scheduled: list[tuple[float, int, bytes]] = field(default_factory=list)


class FakeHidBackend:
    """The fake ``hidraw`` module: ``enumerate()``, ``device()`` plus scripting methods."""

    def __init__(self, clock: FakeClock | None = None) -> None:
        self.clock = clock
        self._nodes: dict[bytes, _Node] = {}
        self._next_minor = 0
        self._seq = 0
        self._cond = threading.Condition()
        self.enumerate_calls = 0
        self.open_calls: list[bytes] = []
        self._actions: list[tuple[float, int, Callable[[], object]]] = []

    # -- time -------------------------------------------------------------------------------------
    def _now(self) -> float:
        return self.clock.monotonic() if self.clock is not None else time.monotonic()

    def _run_due_actions(self) -> None:
        now = self._now()
        while self._actions and self._actions[0][0] <= now:
            _, _, action = self._actions.pop(0)
            action()

    def _next_action(self) -> float | None:
        return self._actions[0][0] if self._actions else None

    # -- scripting --------------------------------------------------------------------------------
    def call_at(self, at: float, action: Callable[[], object]) -> None:
        """Run ``action`` (e.g. ``lambda: backend.unplug(path)``) once the clock reaches ``at``.

        Actions run at the next backend call (``enumerate``, ``open_path``, ``read``) at or after
        ``at``; a read that would wait past ``at`` wakes up for it.
        """
        with self._cond:
            self._seq += 1
            bisect.insort(self._actions, (at, self._seq, action))
            self._cond.notify_all()

    def add_device(self, spec: FakeDeviceSpec, minor: int | None = None) -> bytes:
        """Plug a device in; returns its path (``/dev/hidrawN``, the next free N unless given)."""
        with self._cond:
            if minor is None:
                minor = self._next_minor
            path = f"/dev/hidraw{minor}".encode()
            if path in self._nodes and self._nodes[path].present:
                raise ValueError(f"{path.decode()} is already plugged in")
            self._next_minor = max(self._next_minor, minor + 1)
            self._nodes[path] = _Node(path, spec)
            return path

    def unplug(self, path: bytes) -> None:
        """The device goes away: gone from ``enumerate()``; reads on open handles raise ``OSError``."""
        with self._cond:
            node = self._nodes[path]
            node.present = False
            node.scheduled.clear()
            for h in node.handles:
                h._queue.clear()
            self._cond.notify_all()

    def replug(self, path: bytes, minor: int | None = None) -> bytes:
        """Plug an unplugged device back in under a new node (as the kernel does); returns its path."""
        with self._cond:
            node = self._nodes[path]
            if node.present:
                raise ValueError(f"{path.decode()} is still plugged in")
        return self.add_device(node.spec, minor)

    def deny_access(self, path: bytes, denied: bool = True) -> None:
        """The node exists but this user may not open it (no udev rule): ``open_path`` fails."""
        with self._cond:
            self._nodes[path].readable = not denied

    def fail_opens(self, path: bytes, count: int = 1) -> None:
        """The next ``count`` opens fail although the node is accessible (e.g. the device is resetting)."""
        with self._cond:
            self._nodes[path].open_failures += count

    def fail_reads(self, path: bytes, count: int = 1) -> None:
        """The next read on each open handle raises ``OSError('read error')``; the device stays present."""
        with self._cond:
            for h in self._nodes[path].handles:
                h._read_failures += count

    def push(self, path: bytes, report: bytes | list[int]) -> None:
        """A report arrives now on every open handle of ``path`` (dropped where 64 are queued)."""
        data = bytes(report)
        with self._cond:
            node = self._nodes[path]
            if not node.present:
                raise ValueError(f"{path.decode()} is unplugged")
            self._deliver(node, data)
            self._cond.notify_all()

    def schedule(self, path: bytes, at: float, report: bytes | list[int]) -> None:
        """A report that arrives when the clock reaches ``at`` (seconds)."""
        with self._cond:
            node = self._nodes[path]
            self._seq += 1
            bisect.insort(node.scheduled, (at, self._seq, bytes(report)))
            self._cond.notify_all()

    def _deliver(self, node: _Node, data: bytes) -> None:
        for h in node.handles:
            if len(h._queue) < HIDRAW_BUFFER_SIZE:
                h._queue.append(data)
            else:
                h.dropped += 1

    def _release_due(self, node: _Node) -> None:
        now = self._now()
        while node.scheduled and node.scheduled[0][0] <= now:
            _, _, data = node.scheduled.pop(0)
            self._deliver(node, data)

    def _next_due(self, node: _Node) -> float | None:
        return node.scheduled[0][0] if node.scheduled else None

    # -- the hidraw module API ------------------------------------------------------------------------
    def access(self, path: bytes) -> bool:
        """What ``os.access(path, R_OK | W_OK)`` says: ``False`` for a denied or missing node."""
        node = self._nodes.get(path)
        return node is not None and node.present and node.readable

    def exists(self, path: bytes) -> bool:
        node = self._nodes.get(path)
        return node is not None and node.present

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict[str, Any]]:
        with self._cond:
            self._run_due_actions()
            self.enumerate_calls += 1
            out: list[dict[str, Any]] = []
            for node in self._nodes.values():
                s = node.spec
                if not node.present:
                    continue
                if vendor_id and s.vendor_id != vendor_id:
                    continue
                if product_id and s.product_id != product_id:
                    continue
                for page, usage in s.usages:
                    out.append(
                        {
                            "path": node.path,
                            "vendor_id": s.vendor_id,
                            "product_id": s.product_id,
                            "serial_number": s.serial,
                            "release_number": s.release,
                            "manufacturer_string": s.manufacturer,
                            "product_string": s.product,
                            "usage_page": page,
                            "usage": usage,
                            "interface_number": s.interface,
                            "bus_type": s.bus_type,
                        }
                    )
            return out

    def device(self) -> FakeHidDevice:
        return FakeHidDevice(self)

    def open_handles(self, path: bytes) -> int:
        with self._cond:
            node = self._nodes.get(path)
            return 0 if node is None else len(node.handles)


class FakeHidDevice:
    """A ``hidraw.device()`` handle on a :class:`FakeHidBackend`."""

    def __init__(self, backend: FakeHidBackend) -> None:
        self._backend = backend
        self._node: _Node | None = None
        self._queue: deque[bytes] = deque()
        self._nonblocking = False
        self._read_failures = 0
        self.dropped = 0
        self.reads = 0

    def open_path(self, path: bytes) -> None:
        b = self._backend
        with b._cond:
            b._run_due_actions()
            b.open_calls.append(path)
            if self._node is not None:
                raise RuntimeError("already open")
            node = b._nodes.get(path)
            if node is None or not node.present or not node.readable:
                raise OSError("open failed")
            if node.open_failures > 0:
                node.open_failures -= 1
                raise OSError("open failed")
            self._node = node
            node.handles.append(self)

    def _require(self) -> _Node:
        if self._node is None:
            raise ValueError("not open")
        return self._node

    def set_nonblocking(self, v: int | bool) -> int:
        self._require()
        self._nonblocking = bool(v)
        return 0

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
        b = self._backend
        with b._cond:
            node = self._require()
            self.reads += 1
            if timeout_ms > 0:
                deadline: float | None = b._now() + timeout_ms / 1000.0
            elif self._nonblocking:
                deadline = b._now()
            else:
                deadline = None  # blocks until a report or an unplug
            while True:
                b._run_due_actions()
                if self._read_failures > 0:
                    self._read_failures -= 1
                    raise OSError("read error")
                if not node.present:
                    raise OSError("read error")
                b._release_due(node)
                if self._queue:
                    return list(self._queue.popleft()[:max_length])
                now = b._now()
                if deadline is not None and now >= deadline:
                    return []
                due = min((t for t in (b._next_due(node), b._next_action()) if t is not None), default=None)
                if b.clock is not None:
                    if deadline is None and due is None:
                        raise RuntimeError("fake: a blocking read with nothing scheduled would hang forever")
                    target = min(t for t in (deadline, due) if t is not None)
                    b.clock.advance_to(target)
                    continue
                waits = [t - now for t in (deadline, due) if t is not None]
                b._cond.wait(min(waits) if waits else None)

    def get_report_descriptor(self) -> list[int]:
        node = self._require()
        if not node.present:
            raise OSError("get_report_descriptor failed")
        return list(node.spec.descriptor)

    def get_manufacturer_string(self) -> str:
        return self._require().spec.manufacturer

    def get_product_string(self) -> str:
        return self._require().spec.product

    def get_serial_number_string(self) -> str:
        return self._require().spec.serial

    def error(self) -> str:
        return ""

    def close(self) -> None:
        b = self._backend
        with b._cond:
            if self._node is not None:
                self._node.handles.remove(self)
                self._node = None
            self._queue.clear()
