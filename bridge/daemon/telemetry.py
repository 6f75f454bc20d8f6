"""Telemetry records: what the loop publishes each telemetry period (control socket ``watch``, remote
links, the web console) and what ``--telemetry`` CSV files hold.

A record is a plain JSON-able dict, version 1 (``docs/control-socket.md``): times in s, angles in
degrees (the edge of the program), quaternions scalar-first.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

from bridge.control.kinematics import Joints, quat_from_joints

__all__ = ["CSV_HEADER", "CsvWriter", "Subscription", "TelemetryHub", "csv_row", "joints_deg", "make_record"]

CSV_HEADER = "t,target_pan_deg,target_tilt_deg,goal_pan_deg,goal_tilt_deg,present_pan_deg,present_tilt_deg"


def joints_deg(j: Joints | None, has_roll: bool) -> dict[str, float] | None:
    if j is None:
        return None
    out = {"pan_deg": math.degrees(j[0]) + 0.0, "tilt_deg": math.degrees(j[1]) + 0.0}
    if has_roll:
        out["roll_deg"] = math.degrees(j[2]) + 0.0
    return out


def _q(j: Joints | None) -> list[float] | None:
    return None if j is None else [c + 0.0 for c in quat_from_joints(j)]


def make_record(
    *,
    t: float,
    seq: int,
    target: Joints,
    goal: Joints,
    present: Joints | None,
    has_roll: bool,
    status: Mapping[str, Any],
) -> dict[str, Any]:
    """One telemetry record; ``status`` adds the loop's state (mode, hold, faults, input, rates...)."""
    rec: dict[str, Any] = {
        "v": 1,
        "t": t,
        "seq": seq,
        "target": joints_deg(target, has_roll),
        "goal": joints_deg(goal, has_roll),
        "present": joints_deg(present, has_roll),
        "q_target": _q(target),
        "q_goal": _q(goal),
        "q_present": _q(present),
    }
    rec.update(status)
    return rec


def csv_row(t: float, target: Joints, goal: Joints, present: Joints | None) -> str:
    """A row under :data:`CSV_HEADER` (present columns empty when the read failed)."""
    vals: Sequence[float | None] = (
        t,
        math.degrees(target[0]) + 0.0,
        math.degrees(target[1]) + 0.0,
        math.degrees(goal[0]) + 0.0,
        math.degrees(goal[1]) + 0.0,
        None if present is None else math.degrees(present[0]) + 0.0,
        None if present is None else math.degrees(present[1]) + 0.0,
    )
    return ",".join("" if v is None else repr(v) for v in vals)


class CsvWriter:
    """``--telemetry``: every tick's row, formatted and written by a thread of its own. The loop only
    appends the tick's numbers to a queue (a file write can block on a busy disk's writeback, and the
    loop must not): the thread writes what is queued every :data:`FLUSH_S` and all of it at :meth:`close`.
    """

    FLUSH_S = 0.1

    def __init__(self, fh: Any, t0: float = 0.0) -> None:
        self.fh = fh
        self.t0 = t0
        self._rows: deque[tuple[float, Joints, Joints, Joints | None]] = deque()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="telemetry-csv", daemon=True)
        self._thread.start()

    def add(self, t: float, target: Joints, goal: Joints, present: Joints | None) -> None:
        self._rows.append((t, target, goal, present))

    def _drain(self) -> None:
        rows = self._rows
        out = []
        while rows:
            t, target, goal, present = rows.popleft()
            out.append(csv_row(t - self.t0, target, goal, present) + "\n")
        if out:
            self.fh.write("".join(out))

    def _run(self) -> None:
        while not self._stop.wait(self.FLUSH_S):
            self._drain()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self._drain()


class Subscription:
    """A subscriber's queue: the newest records, older ones dropped when it falls behind (latest wins)."""

    def __init__(self, hub: TelemetryHub, maxlen: int) -> None:
        self._hub = hub
        self._q: deque[dict[str, Any]] = deque(maxlen=maxlen)
        self._cond = threading.Condition()
        self.closed = False

    def push(self, record: dict[str, Any]) -> None:
        with self._cond:
            self._q.append(record)
            self._cond.notify()

    def get(self, timeout: float) -> dict[str, Any] | None:
        with self._cond:
            if not self._q and not self.closed:
                self._cond.wait(timeout)
            return self._q.popleft() if self._q else None

    def close(self) -> None:
        with self._cond:
            self.closed = True
            self._cond.notify_all()
        self._hub.unsubscribe(self)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        while not self.closed:
            rec = self.get(0.5)
            if rec is not None:
                yield rec


class TelemetryHub:
    """Fan-out of telemetry records to any number of subscribers; ``latest`` for state queries."""

    def __init__(self) -> None:
        self._subs: list[Subscription] = []
        self._lock = threading.Lock()
        self._latest: dict[str, Any] | None = None
        #: builds a record on demand (the daemon's), for ``latest`` when nobody streams
        self.latest_fn: Callable[[], dict[str, Any]] | None = None

    @property
    def latest(self) -> dict[str, Any] | None:
        """The newest record: the last one published while someone streams, else one built now."""
        if self._subs or self.latest_fn is None:
            return self._latest
        return self.latest_fn()

    def subscribe(self, maxlen: int = 256) -> Subscription:
        sub = Subscription(self, maxlen)
        with self._lock:
            self._subs.append(sub)
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        with self._lock:
            if sub in self._subs:
                self._subs.remove(sub)

    @property
    def subscribers(self) -> int:
        return len(self._subs)

    def publish(self, record: dict[str, Any]) -> None:
        self._latest = record
        with self._lock:
            subs = list(self._subs)
        for sub in subs:
            sub.push(record)

    def close(self) -> None:
        with self._lock:
            subs = list(self._subs)
        for sub in subs:
            sub.close()
