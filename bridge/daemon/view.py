"""What other threads read of the daemon: the loop publishes, the view answers.

Each iteration the loop publishes one immutable :class:`Published` (its time, tick count, state and
last reading) with one assignment; front ends, the command service and telemetry read it from any
thread through the :class:`LoopView`: the ``state`` and ``stats`` replies, telemetry records, and the
:class:`Pose` the protocol servers answer inquiries with. Nothing here runs on the loop, except
:meth:`LoopView.record` when the loop itself publishes telemetry; everything reads bounded structures
(the figures' histograms), so a flood of requests costs the loop nothing.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from bridge.config import Config
from bridge.control.kinematics import Joints, Limits
from bridge.control.params import Params
from bridge.control.step import State
from bridge.daemon.stats import LoopStats
from bridge.daemon.telemetry import joints_deg, make_record
from bridge.servo.interface import BusReading, ServoBus

__all__ = ["LoopView", "Pose", "Published"]

_TRACKBALL = {True: "connected", False: "waiting", None: "none"}


def _track(plan: object, t: float) -> dict[str, Any] | None:
    """The state's ``track``: null unless the target source is a track (``bridge.daemon.track``)."""
    status = getattr(plan, "track_status", None)
    return status(t) if callable(status) else None


@dataclass(frozen=True, slots=True)
class Published:
    """What the loop publishes each iteration for the other threads (one assignment: consistent)."""

    t: float
    seq: int
    state: State
    reading: BusReading | None
    plan: object = None  # the target source (a track answers the state's ``track``)


@dataclass(frozen=True, slots=True)
class Pose:
    """Where the gimbal is and is going, in the registry's units (rad, rad/s; joints ``(pan, tilt,
    roll)``): what a protocol server answers a position inquiry with. ``present`` is where the servos
    are (``None`` while a read fails), never the target; ``velocity`` the commanded joint rates."""

    t: float
    target: Joints
    goal: Joints
    present: Joints | None
    velocity: Joints
    limits: Limits
    has_roll: bool
    bus_ok: bool
    fault_hold: bool


class LoopView:
    """Reads the loop's published state for other threads. ``config``/``params`` are functions: the loop
    swaps them on a reload."""

    def __init__(
        self,
        *,
        config: Callable[[], Config],
        params: Callable[[], Params],
        stats: LoopStats,
        bus: ServoBus,
        connected: Callable[[], bool | None],
        holder: Callable[[], str | None],
        counters: Callable[[], dict[str, Any]],
        now: Callable[[], float],
        initial: Published,
    ) -> None:
        self._config = config
        self._params = params
        self._stats = stats
        self._bus = bus
        self._connected = connected
        self._holder = holder
        self._counters = counters
        self._now = now
        self.published = initial
        #: what real-time operation is in effect (``RealtimeStatus.as_dict``; None: not asked for)
        self.realtime: dict[str, Any] | None = None

    def publish(self, published: Published) -> None:
        self.published = published

    @property
    def params(self) -> Params:
        return self._params()

    def status(
        self, state: State, reading: BusReading | None, plan: object = None, t: float = 0.0
    ) -> dict[str, Any]:
        cfg = self._config()
        bus_ok = reading is None or reading.connected
        st = self._stats
        rate = st.ticks / max(self._now() - st.started_at, 1e-9)
        return {
            "mode": state.mode,
            "hold": state.hold,
            "fault_hold": state.fault_hold,
            "faulted": sorted(cfg.joints[i].name for i in state.faulted),
            "input": "ok" if state.input_ok else "lost",
            # the daemon's own trackball: connected, waiting (not found since the start, or unplugged),
            # or none (this daemon reads no trackball: web, remote or socket input only)
            "trackball": _TRACKBALL[self._connected()],
            "bus": "ok" if bus_ok else "down",
            "dragging": state.cursor.dragging,
            "rate_hz": rate if st.ticks else 0.0,
            "overruns": st.overruns,
            "presets": sorted(state.presets),
            "controller": self._holder(),
            "realtime": self.realtime,
            "track": _track(plan, t),
        }

    def record(self, now: float | None = None) -> dict[str, Any]:
        """The newest telemetry record (from what the loop published last)."""
        p = self.published
        s, r = p.state, p.reading
        return make_record(
            t=p.t if now is None else now,
            seq=p.seq,
            target=s.target,
            goal=s.command,
            present=None if r is not None and r.positions is None else s.present,  # null: the read failed
            has_roll=self._config().has_roll,
            status=self.status(s, r, p.plan, p.t if now is None else now),
        )

    def state_reply(self) -> dict[str, Any]:
        """The ``state`` reply: the newest record plus the rig's limits and home."""
        rec = self.record(self._now())
        params, cfg = self._params(), self._config()
        lim = params.limits

        def deg(x: float) -> float:  # the config's degrees back (-60, not -59.99999999999999)
            return round(math.degrees(x), 9) + 0.0

        rec["limits"] = {
            "pan_deg": [deg(lim.pan_tilt.pan_min), deg(lim.pan_tilt.pan_max)],
            "tilt_deg": [deg(lim.pan_tilt.tilt_min), deg(lim.pan_tilt.tilt_max)],
        }
        if lim.has_roll:
            rec["limits"]["roll_deg"] = [deg(lim.roll_min), deg(lim.roll_max)]
        rec["home"] = joints_deg(params.home, cfg.has_roll)
        rec["config"] = cfg.source
        rec["pid"] = os.getpid()
        return rec

    def stats_reply(self) -> dict[str, Any]:
        """The run's figures (:meth:`LoopStats.summary`, bounded: cheap at any uptime), the command
        service's counters, and the bus's counters (``bus``: reads, read failures, fallbacks,
        reconnects, watchdog trips, ... with the bus's extra counters flat)."""
        out = self._stats.summary(self._now())
        out.update(self._counters())
        bus = dataclasses.asdict(self._bus.stats)
        extra = bus.pop("extra")
        out["bus"] = {**bus, **extra}
        return out

    def pose(self) -> Pose:
        p = self.published
        s, r = p.state, p.reading
        present = None if r is not None and r.positions is None else s.present
        params = self._params()
        return Pose(
            t=p.t,
            target=s.target,
            goal=s.command,
            present=present,
            velocity=s.velocity,
            limits=params.limits,
            has_roll=params.limits.has_roll,
            bus_ok=r is None or r.connected,
            fault_hold=s.fault_hold,
        )
