"""The daemon loop: trackball and messages in, goal positions out, at once and at a floor rate.

Each iteration waits for input (a trackball batch, an inbox message) or the next deadline, whichever
comes first. An input that changes the target is stepped and written at once; at each deadline (the
control rate, 200 Hz by default) the loop reads the servos, steps the command toward the target and
writes it. Deadlines are absolute (``t0 + k / rate``): a late tick does not shift the ones after it;
ticks that could not happen at all are counted as overruns, and each tick's lateness is kept as jitter.
Time comes from the injected clock; with :class:`~bridge.daemon.inputs.DirectInput`, the fake HID
backend and :class:`~bridge.servo.fake.FakeServoBus` the loop runs on a fake clock with exact asserts.

At start the target and the command are where the servos are (``bus.open()``'s reading), and so again
after every reading that says ``restarted`` (reconnect, reboot). Shutdown (:meth:`Daemon.request_stop`,
from SIGINT/SIGTERM) applies ``policy.shutdown`` (hold: goals = present, torque on; torque_off) and
returns from :meth:`Daemon.run` within one control period plus the bus's last transaction.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import time
from array import array
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, cast

from bridge.clock import Clock
from bridge.config import Config
from bridge.control.events import ClearHold, Event, Present, Recall
from bridge.control.kinematics import Joints
from bridge.control.params import Params, params_from_config
from bridge.control.step import Command, State, initial_state, step
from bridge.daemon.inbox import Request, Steer
from bridge.daemon.inputs import HidBatch, InputDriver
from bridge.daemon.lease import Lease
from bridge.daemon.messages import READ_ONLY, MessageError, Op, parse_message
from bridge.daemon.telemetry import TelemetryHub, joints_deg, make_record
from bridge.servo.interface import BusReading, ServoBus

log = logging.getLogger(__name__)

__all__ = ["Daemon", "LoopStats", "Notifier", "Reload", "Samples", "TickInfo", "percentile"]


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


@dataclass
class Reload:
    """Put in the inbox (SIGHUP): take the safe parameters of a re-read config."""

    config: Config


@dataclass(frozen=True, slots=True)
class TickInfo:
    """What tick observers (record, replay telemetry, the demo) see after each control tick: ``events``
    are all the events stepped since the previous tick."""

    t: float
    state: State
    command: Command
    reading: BusReading | None
    events: tuple[Event, ...]

    @property
    def present(self) -> Joints | None:
        """The present position telemetry shows for this tick: None when this tick's read failed (the
        state keeps the last one read, which is not where the servos are now)."""
        if self.reading is not None and self.reading.positions is None:
            return None
        return self.state.present


_TRACKBALL = {True: "connected", False: "waiting", None: "none"}

#: The longest the loop waits at once, whatever the control rate: a stop or reload request from a signal
#: handler, which cannot wake it, is seen within this.
MAX_WAIT_S = 0.05


def percentile(values: list[float], p: float) -> float:
    """The ``p``-th percentile (nearest rank) of ``values``; NaN when empty."""
    if not values:
        return math.nan
    s = sorted(values)
    k = max(0, min(len(s) - 1, math.ceil(p / 100.0 * len(s)) - 1))
    return s[k]


def _ms(values: list[float], p: float | None) -> float | None:
    """The ``p``-th percentile (``None``: the maximum) of ``values`` in ms; ``None`` (JSON null) when
    there are none: the summary and the ``stats`` reply are JSON, which has no NaN."""
    if not values:
        return None
    return (max(values) if p is None else percentile(values, p)) * 1e3


class Samples:
    """The newest ``capacity`` samples (floats), in a buffer allocated once at 8 bytes a sample.

    A run's memory does not grow with its samples: a ``deque(maxlen=...)`` of floats takes 32 bytes a
    sample until it is full, 6.4 MB for 200 000 tick lateness samples, which a 500 Hz loop reaches after
    400 s (a soak saw it as resident memory growing 17 kB/s). Indexing and iteration go oldest first.
    """

    __slots__ = ("_buf", "_n", "_next")

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be at least 1, got {capacity}")
        self._buf = array("d", bytes(8 * capacity))  # written now: resident from the start
        self._next = 0
        self._n = 0

    def append(self, x: float) -> None:
        buf = self._buf
        i = self._next
        buf[i] = x
        i += 1
        self._next = 0 if i == len(buf) else i
        if self._n < len(buf):
            self._n += 1

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, k: int) -> float:
        n = self._n
        if not -n <= k < n:
            raise IndexError("sample index out of range")
        start = self._next - n  # the oldest (negative: wrapped)
        return self._buf[(start + (k % n)) % len(self._buf)]

    def __iter__(self) -> Iterator[float]:
        return iter(self.values())

    def values(self) -> list[float]:
        """The samples, oldest first."""
        buf, n, i = self._buf, self._n, self._next
        if n < len(buf):
            return buf[:n].tolist()
        return buf[i:].tolist() + buf[:i].tolist()


@dataclass
class LoopStats:
    """Counters and samples of one run (the demo's summary, telemetry, the benchmarks)."""

    ticks: int = 0
    steps: int = 0
    writes: int = 0
    overruns: int = 0
    input_batches: int = 0
    messages: int = 0
    bad_messages: int = 0
    refused_steering: int = 0  # remote input from a client that does not hold the lease
    started_at: float = 0.0
    cpu_start: float = 0.0
    jitter: Samples = field(default_factory=lambda: Samples(200_000))
    latency: Samples = field(default_factory=lambda: Samples(200_000))
    worst_tracking: float = 0.0  # rad, |goal - present| over the run (after the first reading)
    limit_violations: int = 0  # goals outside the joint limits (must stay 0)
    read_gap_max: float = 0.0  # s, the longest time between two readings with positions
    last_read_ok: float | None = None  # clock time of the last reading with positions

    def summary(self, now: float) -> dict[str, Any]:
        wall = max(now - self.started_at, 1e-9)
        cpu = time.process_time() - self.cpu_start
        jit = self.jitter.values()
        lat = self.latency.values()
        return {
            "ticks": self.ticks,
            "duration_s": wall,
            "rate_hz": self.ticks / wall,
            "overruns": self.overruns,
            "jitter_p50_ms": _ms(jit, 50),
            "jitter_p99_ms": _ms(jit, 99),
            "jitter_max_ms": _ms(jit, None),
            "latency_count": len(lat),
            "latency_p50_ms": _ms(lat, 50),
            "latency_p99_ms": _ms(lat, 99),
            "latency_max_ms": _ms(lat, None),
            "worst_tracking_deg": math.degrees(self.worst_tracking),
            "cpu_share": cpu / wall,
            "writes": self.writes,
            "limit_violations": self.limit_violations,
            "read_gap_max_ms": self.read_gap_max * 1e3,
            "messages": self.messages,
            "bad_messages": self.bad_messages,
            "refused_steering": self.refused_steering,
        }


class Daemon:
    """The loop. ``open()`` sets the rig up; ``run()`` steers until stopped or ``duration`` s passed."""

    def __init__(
        self,
        config: Config,
        bus: ServoBus,
        driver: InputDriver,
        clock: Clock,
        *,
        hub: TelemetryHub | None = None,
        notifier: Notifier | None = None,
        telemetry_hz: float | None = None,
        process_time: Callable[[], float] = time.process_time,
    ) -> None:
        self.config = config
        self.params: Params = params_from_config(config)
        self.bus = bus
        self.driver = driver
        self.inbox = driver.inbox
        self.clock = clock
        self.hub = hub if hub is not None else TelemetryHub()
        self.hub.latest_fn = lambda: self.record(self.clock.monotonic())
        self.notifier = notifier if notifier is not None else Notifier()
        self.period = 1.0 / config.motion.rate_hz
        rate = telemetry_hz if telemetry_hz is not None else config.socket.telemetry_hz
        self.telemetry_every = max(1, round(config.motion.rate_hz / rate))
        self.state: State = initial_state(self.params, clock.monotonic())
        self.command: Command | None = None
        self.stats = LoopStats()
        self.tick_observers: list[Callable[[TickInfo], None]] = []
        self.op_handlers: dict[str, Callable[[Op, Request], dict[str, Any]]] = {}
        self.target_source: Callable[[float, State], tuple[list[Event], Params | None]] | None = None
        self.stop_reason: str | None = None
        #: what SIGHUP does, called from the loop (``request_reload`` only raises a flag)
        self.on_reload: Callable[[], None] | None = None
        self._reload_requested = False
        self.last_reading: BusReading | None = None
        self.has_roll = config.has_roll
        self._process_time = process_time
        self._seq = 0
        self._last_written: tuple[float, ...] | None = None
        self._watchdog_next = 0.0
        self._input_state = "ok"
        self.pending: list[Event] = []  # events an op handler asks the loop to step with its request
        self._unstepped: BusReading | None = None  # the last reading, until a step has taken it
        self._since_tick: list[Event] = []
        self.lease = Lease(ttl=config.policy.lease_ttl_s)
        self._ready = False
        self._closed = False
        self._lo = [j.min_rad for j in config.joints]
        self._hi = [j.max_rad for j in config.joints]

    # -- control from other threads -------------------------------------------------------------------
    def request_stop(self, reason: str = "stop requested", *, wake: bool = True) -> None:
        """Stop at the next iteration. From another thread the loop is woken at once; a signal handler
        passes ``wake=False``: it must take no lock (the main thread it interrupts may hold the one the
        wake-up takes, inside ``Event.wait``: a deadlock), and the loop sees the request within
        ``MAX_WAIT_S`` anyway."""
        if self.stop_reason is None:
            self.stop_reason = reason
        if wake:
            self.inbox.wake()

    def request_reload(self) -> None:
        """SIGHUP: :attr:`on_reload` runs in the loop, within ``MAX_WAIT_S`` (safe from a signal handler:
        it only raises a flag)."""
        self._reload_requested = True

    # -- start ----------------------------------------------------------------------------------------
    def open(self) -> BusReading:
        """Connect the bus and run setup (raises the bus's errors); target and command = present."""
        reading = self.bus.open()
        now = self.clock.monotonic()
        self._apply(now, [], dataclasses.replace(reading, restarted=True), tick=False)
        return reading

    # -- the loop -------------------------------------------------------------------------------------
    def run(self, duration: float | None = None, *, shutdown: bool = True) -> dict[str, Any]:
        """Steer until :meth:`request_stop` or ``duration`` s, then (``shutdown``) apply the shutdown
        policy and close the devices; returns the run's summary. ``shutdown=False`` lets a caller run
        the loop in segments (tests, scripted demos) and call :meth:`shutdown` at the end."""
        clock = self.clock
        t0 = clock.monotonic()
        if not self.stats.started_at:
            self.stats.started_at = t0
            self.stats.cpu_start = self._process_time()
            self.stats.last_read_ok = None  # read gaps count from the first tick (not from setup)
        end = math.inf if duration is None else t0 + duration
        k = 1
        next_tick = t0 + self.period
        self.driver.start()
        if not self._ready:
            self._ready = True
            self.notifier.ready("steering")
        wd = self.notifier.watchdog_interval
        self._watchdog_next = t0
        try:
            while self.stop_reason is None:
                now = clock.monotonic()
                if now >= end:
                    break
                wait = min(next_tick, end, now + MAX_WAIT_S) - now
                if wait > 0:
                    self.driver.wait(wait)
                if self._reload_requested:
                    self._reload_requested = False
                    if self.on_reload is not None:
                        self.on_reload()  # puts a Reload into the inbox, taken below
                items = self.driver.take()
                now = clock.monotonic()
                events, t_input = self._sort(items, now)
                error = getattr(self.driver, "error", None)
                if error is not None:
                    raise RuntimeError(f"the trackball reader failed: {error}") from error
                tick = now >= next_tick
                if tick:
                    self.stats.jitter.append(now - next_tick)
                    behind = math.floor((now - next_tick) / self.period)
                    if behind > 0:
                        self.stats.overruns += behind
                    k += behind + 1
                    next_tick = t0 + k * self.period
                    self._tick(now, events, t_input)
                    if wd is not None and now >= self._watchdog_next:
                        self.notifier.watchdog()
                        self._watchdog_next = now + wd
                elif events:
                    self._apply(now, events, None, tick=False, t_input=t_input)
        except BaseException:
            self.shutdown()
            raise
        if shutdown:
            self.shutdown()
        return self.summary()

    def summary(self) -> dict[str, Any]:
        """The run's figures (:meth:`LoopStats.summary`) and the bus's counters (``bus``: reads, read
        failures, fallbacks, reconnects, watchdog trips, ... with the bus's extra counters flat)."""
        out = self.stats.summary(self.clock.monotonic())
        bus = dataclasses.asdict(self.bus.stats)
        extra = bus.pop("extra")
        out["bus"] = {**bus, **extra}
        return out

    def _sort(self, items: list[object], now: float) -> tuple[list[Event], float | None]:
        """Inbox items -> control events (messages parsed, requests answered); the first input time."""
        events: list[Event] = []
        t_input: float | None = None
        for item in items:
            if isinstance(item, HidBatch):
                self.stats.input_batches += 1
                events.extend(item.events)
                if item.t_first is not None and t_input is None:
                    t_input = item.t_first
            elif isinstance(item, Request):
                events.extend(self._request(item))
            elif isinstance(item, Steer):
                if self.lease.steer(item.client, now):
                    events.extend(item.events)
                    if item.t_first is not None and t_input is None:
                        t_input = item.t_first
                else:
                    self.stats.refused_steering += 1
            elif isinstance(item, Reload):
                self._reload(item.config)
            elif isinstance(item, (list, tuple)):
                events.extend(item)
            else:
                events.append(cast(Event, item))  # a control event put directly (tests, op handlers)
        return events, t_input

    def _request(self, req: Request) -> list[Event]:
        self.stats.messages += 1
        try:
            parsed = parse_message(req.message, self.params)
        except MessageError as exc:
            self.stats.bad_messages += 1
            req.answer({"ok": False, "error": str(exc)})
            return []
        now = self.clock.monotonic()
        cmd = req.message.get("cmd")
        if cmd not in READ_ONLY and not self.lease.steer(req.client, now):
            req.answer(
                {"ok": False, "error": f"{cmd}: control is held by {self.lease.holder}; request the lease"}
            )
            return []
        if isinstance(parsed, Op) and parsed.name == "lease":
            action = parsed.args["action"]
            if action == "request":
                ok = self.lease.request(req.client, now, force=bool(parsed.args["force"]))
                reply: dict[str, Any] = {"ok": ok, "lease": self.lease.status(now)}
                if not ok:
                    reply["error"] = f"lease: held by {self.lease.holder} (force to take it over)"
            elif action == "release":
                self.lease.release(req.client)
                reply = {"ok": True, "lease": self.lease.status(now)}
            else:
                reply = {"ok": True, "lease": self.lease.status(now), "you": req.client}
            req.answer(reply)
            return []
        if isinstance(parsed, Op):
            handler = self.op_handlers.get(parsed.name)
            try:
                if handler is not None:
                    reply = handler(parsed, req)
                elif parsed.name == "state":
                    reply = {"ok": True, "state": self.snapshot()}
                elif parsed.name == "stats":
                    reply = {"ok": True, "stats": self.summary()}
                elif parsed.name == "clear_faults":
                    if self.state.faulted:
                        reply = {
                            "ok": False,
                            "error": f"clear_faults: still shut down: {self._faulted_names()}; power-cycle "
                            "or reboot the servo first (policy.hardware_error = 'reboot' does it itself)",
                        }
                    else:
                        reply = {"ok": True}
                        self.pending.append(ClearHold())
                else:
                    reply = {"ok": False, "error": f"{parsed.name}: not available in this daemon"}
            except MessageError as exc:
                self.stats.bad_messages += 1
                reply = {"ok": False, "error": str(exc)}
            req.answer(reply)
            events, self.pending = self.pending, []
            return events
        refusal = self._refusal(cmd, parsed)
        if refusal is not None:
            req.answer({"ok": False, "error": refusal})
            return []
        req.answer({"ok": True})
        return parsed

    def _refusal(self, cmd: object, events: list[Event]) -> str | None:
        """Why a well-formed steering message would do nothing now (the client is told, not ``ok``)."""
        s = self.state
        if s.fault_hold and cmd in ("goto", "home", "preset"):
            if s.faulted:
                return (
                    f"{cmd}: the gimbal holds after a servo fault ({self._faulted_names()} shut down); "
                    "send clear_faults once the servo is back"
                )
            return f"{cmd}: the gimbal holds after a servo fault; send clear_faults to steer again"
        for ev in events:
            if isinstance(ev, Recall) and ev.name not in s.presets:
                have = ", ".join(sorted(s.presets)) or "none yet"
                return f"preset: field 'name': no preset '{ev.name}' (presets: {have})"
        return None

    def _faulted_names(self) -> str:
        joints = self.config.joints
        return ", ".join(f"{joints[k].name} (ID {joints[k].id})" for k in sorted(self.state.faulted))

    def _reload(self, cfg: Config) -> None:
        """SIGHUP: mapping, motion limits, buttons, presets and policies; never the bus or the joints."""
        if cfg.bus != self.config.bus or cfg.joints != self.config.joints:
            log.warning("reload: [bus] and [[joints]] changes need a restart; keeping them as they are")
            cfg = dataclasses.replace(cfg, bus=self.config.bus, joints=self.config.joints)
        if cfg.motion.rate_hz != self.config.motion.rate_hz:
            log.warning(
                "reload: motion.rate_hz changes need a restart; keeping %g Hz", self.config.motion.rate_hz
            )
            cfg = dataclasses.replace(
                cfg, motion=dataclasses.replace(cfg.motion, rate_hz=self.config.motion.rate_hz)
            )
        new = params_from_config(cfg)
        presets = {**new.presets, **{k: v for k, v in self.state.presets.items() if k not in new.presets}}
        mode = self.state.mode
        if cfg.mapping.mode != self.config.mapping.mode:
            mode = cfg.mapping.mode  # the file changed its mapping: take it (a button switch stays otherwise)
        self.params = new
        self.config = cfg
        self.state = dataclasses.replace(self.state, presets=presets, mode=mode)
        log.info("reloaded %s", cfg.source)

    def _tick(self, now: float, events: list[Event], t_input: float | None = None) -> None:
        self._apply(now, events, tick=True, t_input=t_input)

    def _take_reading(self, reading: BusReading) -> None:
        """Keep a reading for the next step (it is stepped before anything else there)."""
        self.last_reading = reading
        if reading.positions is not None:
            st = self.stats
            if st.last_read_ok is not None:
                st.read_gap_max = max(st.read_gap_max, reading.t - st.last_read_ok)
            st.last_read_ok = reading.t
        for f in reading.faults:
            log.error(
                "joint %s (ID %d): hardware error %s (status 0x%02x)%s",
                self.config.joints[f.joint].name,
                f.servo_id,
                ", ".join(f.names) or "?",
                f.bits,
                "; torque is off" if f.torque_off else "",
            )
        if self._unstepped is not None and self._unstepped.restarted and not reading.restarted:
            # a restart not stepped yet must not be lost behind a newer, ordinary reading
            reading = dataclasses.replace(reading, restarted=True)
        self._unstepped = reading

    def _apply(
        self,
        now: float,
        events: list[Event],
        reading: BusReading | None = None,
        *,
        tick: bool,
        t_input: float | None = None,
    ) -> None:
        """Step ``events`` (after the newest reading) and write the goals. A tick senses first: it reads
        the servos, takes what came in while the read was on the wire (so a report that arrived then is
        in this tick's write, not one after it), steps, and writes. The bus is half duplex: in the other
        order (the goals and the read in one transaction) a report arriving during the transaction
        waited for all of it, then for a write of its own (input-to-wire p99 1.05 ms against 0.8-0.9 ms
        this way, docs/daemon.md)."""
        params = self.params
        if reading is not None:
            self._take_reading(reading)
        if tick:
            # sense first: the tick's read, then whatever came in while it was on the wire joins this step
            self._take_reading(self.bus.read())
            late = self.driver.take()
            if late:
                more, t_late = self._sort(late, now)
                events = [*events, *more]
                if t_input is None:
                    t_input = t_late
        got = self._unstepped
        if got is not None:
            self._unstepped = None
            events = [Present(got.positions, got.restarted, got.faulted), *events]
        if self.target_source is not None and tick:
            extra, override = self.target_source(now, self.state)
            events = [*events, *extra]
            if override is not None:
                params = override
        state, cmd = step(self.state, events, now, params)
        self.state = state
        self.command = cmd
        self.stats.steps += 1
        goals = cmd.goals
        if goals is not None and (tick or cmd.target_changed or got is not None):
            for i, g in enumerate(goals):
                if not self._lo[i] - 1e-9 <= g <= self._hi[i] + 1e-9:
                    self.stats.limit_violations += 1
        if tick:
            if goals is not None and self.bus.write_goals(goals):
                if t_input is not None and cmd.target_changed:
                    self.stats.latency.append(self.clock.monotonic() - t_input)
                self.stats.writes += 1
                self._last_written = goals
                pres = self.last_reading.positions if self.last_reading is not None else None
                if pres is not None and state.started and not state.faulted:
                    err = max(abs(g - p) for g, p in zip(goals, pres, strict=True))
                    self.stats.worst_tracking = max(self.stats.worst_tracking, err)
        elif goals is not None and (cmd.target_changed or got is not None) and self.bus.write_goals(goals):
            self.stats.writes += 1
            self._last_written = goals
            if t_input is not None and cmd.target_changed:
                self.stats.latency.append(self.clock.monotonic() - t_input)
        if not tick:
            self._since_tick.extend(events)
            return
        self.stats.ticks += 1
        self._seq += 1
        info = TickInfo(now, state, cmd, self.last_reading, (*self._since_tick, *events))
        self._since_tick.clear()
        for obs in self.tick_observers:
            obs(info)
        if self._seq % self.telemetry_every == 0 and self.hub.subscribers:
            self.hub.publish(self.record(now))  # nobody streams: hub.latest builds one when asked

    # -- telemetry ------------------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        s = self.state
        r = self.last_reading
        bus_ok = r is None or r.connected
        summary_rate = self.stats.ticks / max(self.clock.monotonic() - self.stats.started_at, 1e-9)
        return {
            "mode": s.mode,
            "hold": s.hold,
            "fault_hold": s.fault_hold,
            "faulted": sorted(self.config.joints[i].name for i in s.faulted),
            "input": "ok" if s.input_ok else "lost",
            # the daemon's own trackball: connected, waiting (not found since the start, or unplugged),
            # or none (this daemon reads no trackball: web, remote or socket input only)
            "trackball": _TRACKBALL[getattr(self.driver, "connected", None)],
            "bus": "ok" if bus_ok else "down",
            "dragging": s.cursor.dragging,
            "rate_hz": summary_rate if self.stats.ticks else 0.0,
            "overruns": self.stats.overruns,
            "presets": sorted(s.presets),
            "controller": self.lease.holder_at(self.clock.monotonic()),
        }

    def record(self, now: float) -> dict[str, Any]:
        s = self.state
        r = self.last_reading
        return make_record(
            t=now,
            seq=self._seq,
            target=s.target,
            goal=s.command,
            present=None if r is not None and r.positions is None else s.present,  # null: the read failed
            has_roll=self.has_roll,
            status=self.status(),
        )

    def snapshot(self) -> dict[str, Any]:
        """The ``state`` reply: the newest record plus the rig's limits and home."""
        rec = self.record(self.clock.monotonic())
        lim = self.params.limits

        def deg(x: float) -> float:  # the config's degrees back (-60, not -59.99999999999999)
            return round(math.degrees(x), 9) + 0.0

        rec["limits"] = {
            "pan_deg": [deg(lim.pan_tilt.pan_min), deg(lim.pan_tilt.pan_max)],
            "tilt_deg": [deg(lim.pan_tilt.tilt_min), deg(lim.pan_tilt.tilt_max)],
        }
        if lim.has_roll:
            rec["limits"]["roll_deg"] = [deg(lim.roll_min), deg(lim.roll_max)]
        rec["home"] = joints_deg(self.params.home, self.has_roll)
        rec["config"] = self.config.source
        rec["pid"] = os.getpid()
        return rec

    # -- stop -----------------------------------------------------------------------------------------
    def shutdown(self, policy: str | None = None) -> None:
        """The shutdown policy (``policy.shutdown`` unless ``policy`` says hold or torque_off) first,
        since it is what matters to the rig, then the threads. Once."""
        if self._closed:
            return
        self._closed = True
        self.notifier.stopping()
        try:
            if (policy or self.config.policy.shutdown) == "torque_off":
                self.bus.torque_off()
                log.info("shutdown (%s): torque off", self.stop_reason)
            else:
                self.bus.hold()
                log.info("shutdown (%s): holding position", self.stop_reason)
        finally:
            self.bus.close()
            self.driver.stop()
            self.hub.close()

    @property
    def joints_now(self) -> Joints:
        return self.state.command
