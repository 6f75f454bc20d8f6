"""The daemon loop: read, update, write -- trackball and commands in, goal positions out.

Each iteration waits for input (a trackball batch, a command) or the next deadline, whichever comes
first. An input that changes the target is stepped and written at once; at each deadline (the control
rate, 200 Hz by default) the loop reads the servos, steps the command toward the target and writes it.
Deadlines are absolute (``t0 + k / rate``): a late tick does not shift the ones after it; ticks that
could not happen at all are counted as overruns, and each tick's lateness is kept as jitter.

The loop is a small composition of parts, each given to it when it is built (:mod:`bridge.daemon.build`):

- the **router** (:mod:`bridge.daemon.router`): inbox items -> control events; tickets applied by the
  command registry's handlers and answered after the step;
- the **plan**: a target source a command started (a replay), asked each tick;
- the **stats** (:mod:`bridge.daemon.stats`): bounded counters and histograms;
- **telemetry**: a record to the hub every few ticks while someone streams;
- **reload**: SIGHUP has the preparer re-read the config off the loop; the loop swaps it in;
- **shutdown**: the stop policy (hold or torque off), then the devices.

It never waits on a request's work: files are read and checked by the preparer, ``state`` and ``stats``
are answered by the command service from what the loop publishes, and a plan that ends is handed to
the preparer's thread to be freed. Time comes from the injected clock; with
:class:`~bridge.daemon.inputs.DirectInput`, the fake HID backend and
:class:`~bridge.servo.fake.FakeServoBus` the loop runs on a fake clock with exact asserts.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from bridge.clock import Clock
from bridge.config import Config
from bridge.control.events import Event, Present
from bridge.control.kinematics import Joints
from bridge.control.params import Params, params_from_config
from bridge.control.step import Command, State, initial_state, step
from bridge.daemon.commands.registry import Plan, Reply
from bridge.daemon.commands.schema import Command as Request
from bridge.daemon.commands.service import CommandService
from bridge.daemon.inputs import InputDriver
from bridge.daemon.prepare import InlinePreparer
from bridge.daemon.prepare.jobs import PreparedConfig, PreparedTour
from bridge.daemon.replay import ReplayRun
from bridge.daemon.router import Prepared, Router
from bridge.daemon.stats import LoopStats, Samples, percentile
from bridge.daemon.telemetry import TelemetryHub, joints_deg, make_record
from bridge.servo.interface import BusReading, ServoBus

log = logging.getLogger(__name__)

__all__ = ["MAX_WAIT_S", "Daemon", "LoopStats", "Notifier", "Samples", "TickInfo", "percentile"]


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


@dataclass(frozen=True, slots=True)
class _Published:
    """What the loop publishes each iteration for the other threads (one assignment: consistent)."""

    t: float
    seq: int
    state: State
    reading: BusReading | None


class _Control:
    """The loop as the command handlers see it (:class:`~bridge.daemon.commands.registry.LoopControl`)."""

    def __init__(self, daemon: Daemon) -> None:
        self._d = daemon

    @property
    def now(self) -> float:
        return self._d.clock.monotonic()

    @property
    def state(self) -> State:
        return self._d.state

    @property
    def params(self) -> Params:
        return self._d.params

    @property
    def bus_ok(self) -> bool:
        r = self._d.last_reading
        return r is None or r.connected

    @property
    def plan(self) -> Plan | None:
        return self._d.plan

    def emit(self, events: tuple[Event, ...] | list[Event]) -> None:
        self._d.router.emit(events)

    def start_plan(self, plan: Plan) -> None:
        self.stop_plan()
        self._d.plan = plan

    def stop_plan(self) -> bool:
        plan = self._d.plan
        if plan is None:
            return False
        self._d.plan = None
        self._d.service.preparer.discard(plan)  # a big tour is freed away from the loop
        return True

    def faulted_names(self) -> str:
        d = self._d
        return ", ".join(
            f"{d.config.joints[k].name} (ID {d.config.joints[k].id})" for k in sorted(d.state.faulted)
        )

    def make_plan(self, command: Request, prepared: object) -> tuple[Plan, Reply]:
        return self._d.make_plan(command, prepared)


class Daemon:
    """The loop. ``open()`` sets the rig up; ``run()`` steers until stopped or ``duration`` s passed."""

    def __init__(
        self,
        config: Config,
        bus: ServoBus,
        driver: InputDriver,
        clock: Clock,
        *,
        service: CommandService | None = None,
        notifier: Notifier | None = None,
        telemetry_hz: float | None = None,
        observers: Sequence[Callable[[TickInfo], None]] = (),
        tolerance: Sequence[float] = (0.0, 0.0, 0.0),
        plan: Plan | None = None,
        process_time: Callable[[], float] = time.process_time,
    ) -> None:
        self.config = config
        self.params: Params = params_from_config(config)
        self.bus = bus
        self.driver = driver
        self.inbox = driver.inbox
        self.clock = clock
        if service is None:
            service = CommandService(
                driver.inbox, clock, lease_ttl=config.policy.lease_ttl_s, preparer=InlinePreparer()
            )
        self.service = service
        self.hub: TelemetryHub = service.hub
        self.notifier = notifier if notifier is not None else Notifier()
        self.period = 1.0 / config.motion.rate_hz
        rate = telemetry_hz if telemetry_hz is not None else config.socket.telemetry_hz
        self.telemetry_every = max(1, round(config.motion.rate_hz / rate))
        self.state: State = initial_state(self.params, clock.monotonic())
        self.command: Command | None = None
        self.stats = LoopStats(process_time=process_time)
        self.observers: tuple[Callable[[TickInfo], None], ...] = tuple(observers)
        self.tolerance = tuple(tolerance)
        self.plan: Plan | None = plan
        self.stop_reason: str | None = None
        self.last_reading: BusReading | None = None
        self.has_roll = config.has_roll
        self.router = Router(_Control(self), self.stats, on_prepared=self._prepared)
        self._reload_requested = False
        self.reload_source: tuple[str, dict[str, Any]] | None = None  # (path, overrides) of SIGHUP
        self._seq = 0
        self._watchdog_next = 0.0
        self._unstepped: BusReading | None = None  # the last reading, until a step has taken it
        self._since_tick: list[Event] = []
        self._ready = False
        self._closed = False
        self._lo = [j.min_rad for j in config.joints]
        self._hi = [j.max_rad for j in config.joints]
        self._published = _Published(clock.monotonic(), 0, self.state, None)
        service.attach(self)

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
        """SIGHUP: the config is re-read by the preparer, off the loop, and swapped in by the loop
        (safe from a signal handler: it only raises a flag)."""
        self._reload_requested = True

    # -- start ----------------------------------------------------------------------------------------
    def open(self) -> BusReading:
        """Connect the bus and run setup (raises the bus's errors); target and command = present."""
        reading = self.bus.open()
        now = self.clock.monotonic()
        self._take_reading(dataclasses.replace(reading, restarted=True))
        self._update(now, [], tick=False, t_input=None)
        return reading

    # -- the loop -------------------------------------------------------------------------------------
    def run(self, duration: float | None = None, *, shutdown: bool = True) -> dict[str, Any]:
        """Steer until :meth:`request_stop` or ``duration`` s, then (``shutdown``) apply the shutdown
        policy and close the devices; returns the run's summary. ``shutdown=False`` lets a caller run
        the loop in segments (tests, scripted demos) and call :meth:`shutdown` at the end."""
        clock = self.clock
        t0 = clock.monotonic()
        st = self.stats
        if not st.started_at:
            st.started_at = t0
            st.cpu_start = st.process_time()
            st.last_read_ok = None  # read gaps count from the first tick (not from setup)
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
                    self._request_reload()
                error = self.driver.error
                if error is not None:
                    raise RuntimeError(f"the trackball reader failed: {error}") from error
                events: list[Event] = []
                t_input = self.router.route(self.driver.take(), events)
                now = clock.monotonic()
                if now >= next_tick:
                    st.jitter.append(now - next_tick)
                    behind = math.floor((now - next_tick) / self.period)
                    if behind > 0:
                        st.overruns += behind
                    k += behind + 1
                    next_tick = t0 + k * self.period
                    self._tick(now, events, t_input)
                    if wd is not None and now >= self._watchdog_next:
                        self.notifier.watchdog()
                        self._watchdog_next = now + wd
                elif events:
                    self._update(now, events, tick=False, t_input=t_input)
                elif self.router.answering:
                    self._publish(now)
                if self.router.answering:
                    self.router.answer()
        except BaseException:
            self.shutdown()
            raise
        if shutdown:
            self.shutdown()
        return self.summary()

    def _tick(self, now: float, events: list[Event], t_input: float | None) -> None:
        """Read, update, write. The tick senses first: the read, then what came in while it was on the
        half-duplex wire joins this step (so a report that arrived then is in this tick's write, not one
        after it: input-to-wire p99 0.8-0.9 ms against 1.05 ms the other way, docs/daemon.md)."""
        self._take_reading(self.bus.read())
        late = self.driver.take()
        if late:
            t_late = self.router.route(late, events)
            if t_input is None:
                t_input = t_late
        self._update(now, events, tick=True, t_input=t_input)

    # -- read -----------------------------------------------------------------------------------------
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

    # -- update and write -----------------------------------------------------------------------------
    def _update(self, now: float, events: list[Event], *, tick: bool, t_input: float | None) -> None:
        """Step ``events`` (after the newest reading and the plan's) and write the goals."""
        params = self.params
        got = self._unstepped
        if got is not None:
            self._unstepped = None
            events = [Present(got.positions, got.restarted, got.faulted), *events]
        plan = self.plan
        if plan is not None and tick:
            extra, override = plan(now, self.state)
            events.extend(extra)
            if override is not None:
                params = override
            if plan.done:
                self.plan = None
                self.service.preparer.discard(plan)
                log.info("%s done", plan.name)
        state, cmd = step(self.state, events, now, params)
        self.state = state
        self.command = cmd
        st = self.stats
        st.steps += 1
        goals = cmd.goals
        if goals is not None and (tick or cmd.target_changed or got is not None):
            for i, g in enumerate(goals):
                if not self._lo[i] - 1e-9 <= g <= self._hi[i] + 1e-9:
                    st.limit_violations += 1
            if self.bus.write_goals(goals):
                if t_input is not None and cmd.target_changed:
                    st.latency.append(self.clock.monotonic() - t_input)
                st.writes += 1
                if tick:
                    pres = self.last_reading.positions if self.last_reading is not None else None
                    if pres is not None and state.started and not state.faulted:
                        err = max(abs(g - p) for g, p in zip(goals, pres, strict=True))
                        st.worst_tracking = max(st.worst_tracking, err)
        if not tick:
            self._since_tick.extend(events)
            self._publish(now)
            return
        st.ticks += 1
        self._seq += 1
        self._publish(now)
        if self.observers:
            info = TickInfo(now, state, cmd, self.last_reading, (*self._since_tick, *events))
            for obs in self.observers:
                obs(info)
        self._since_tick.clear()
        if self._seq % self.telemetry_every == 0 and self.hub.subscribers:
            self.hub.publish(self.record(now))  # nobody streams: hub.latest builds one when asked

    def _publish(self, now: float) -> None:
        self._published = _Published(now, self._seq, self.state, self.last_reading)

    # -- plans and reloads (the router calls these) ---------------------------------------------------
    def make_plan(self, command: Request, prepared: object) -> tuple[Plan, Reply]:
        """A prepared ``replay``: its tour as the target source."""
        assert isinstance(prepared, PreparedTour), prepared
        cfg = self.config
        run = ReplayRun(
            prepared.tour,
            self.params,
            speed=float(command.args["speed"]),
            loops=int(command.args["loop"]),
            approach_speed=math.radians(cfg.motion.approach_speed_deg_s),
            arrival_timeout=cfg.motion.arrival_timeout_s,
            tolerance=self.tolerance,
            name=f"replay of {prepared.name}",
        )
        log.info("replay of %s: %d keyframes, %g s", prepared.name, prepared.keyframes, prepared.duration_s)
        return run, {"keyframes": prepared.keyframes, "duration_s": prepared.duration_s}

    def _request_reload(self) -> None:
        if self.reload_source is None:
            log.warning("SIGHUP: no --config file to reload")
            return
        path, overrides = self.reload_source
        payload = {"path": path, "overrides": overrides, "current": self.config}

        def done(ok: bool, value: object) -> None:  # the preparer's thread
            if ok:
                self.inbox.put(Prepared("reload", value))
            else:
                log.error("SIGHUP: keeping the running config: %s", value)

        self.service.preparer.submit("config", payload, done)

    def _prepared(self, item: Prepared) -> None:
        if item.kind == "reload":
            assert isinstance(item.value, PreparedConfig)
            self.reload(item.value)

    def reload(self, prepared: PreparedConfig) -> None:
        """Take a re-read config (checked and merged off the loop): mapping, motion limits, buttons,
        presets and policies; never the bus or the joints."""
        for text in prepared.warnings:
            log.warning("%s", text)
        cfg, new = prepared.config, prepared.params
        presets = {**new.presets, **{k: v for k, v in self.state.presets.items() if k not in new.presets}}
        mode = self.state.mode
        if cfg.mapping.mode != self.config.mapping.mode:
            mode = cfg.mapping.mode  # the file changed its mapping: take it (a button switch stays otherwise)
        old = self.params
        self.params = new
        self.config = cfg
        self.state = dataclasses.replace(self.state, presets=presets, mode=mode)
        self.service.preparer.discard(old)
        log.info("reloaded %s", cfg.source)

    # -- what other threads read (the command service) ------------------------------------------------
    def status(self, state: State | None = None, reading: BusReading | None = None) -> dict[str, Any]:
        s = self.state if state is None else state
        r = self.last_reading if reading is None else reading
        bus_ok = r is None or r.connected
        st = self.stats
        rate = st.ticks / max(self.clock.monotonic() - st.started_at, 1e-9)
        return {
            "mode": s.mode,
            "hold": s.hold,
            "fault_hold": s.fault_hold,
            "faulted": sorted(self.config.joints[i].name for i in s.faulted),
            "input": "ok" if s.input_ok else "lost",
            # the daemon's own trackball: connected, waiting (not found since the start, or unplugged),
            # or none (this daemon reads no trackball: web, remote or socket input only)
            "trackball": _TRACKBALL[self.driver.connected],
            "bus": "ok" if bus_ok else "down",
            "dragging": s.cursor.dragging,
            "rate_hz": rate if st.ticks else 0.0,
            "overruns": st.overruns,
            "presets": sorted(s.presets),
            "controller": self.service.holder(),
        }

    def record(self, now: float | None = None) -> dict[str, Any]:
        """The newest telemetry record (from what the loop published last)."""
        p = self._published
        s, r = p.state, p.reading
        return make_record(
            t=p.t if now is None else now,
            seq=p.seq,
            target=s.target,
            goal=s.command,
            present=None if r is not None and r.positions is None else s.present,  # null: the read failed
            has_roll=self.has_roll,
            status=self.status(s, r),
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

    def state_reply(self) -> dict[str, Any]:
        return self.snapshot()

    def stats_reply(self) -> dict[str, Any]:
        return self.summary()

    def summary(self) -> dict[str, Any]:
        """The run's figures (:meth:`LoopStats.summary`, bounded: cheap at any uptime), the command
        service's counters, and the bus's counters (``bus``: reads, read failures, fallbacks,
        reconnects, watchdog trips, ... with the bus's extra counters flat)."""
        out = self.stats.summary(self.clock.monotonic())
        c = self.service.counters()
        out["messages"] = c["messages"]
        out["bad_messages"] = c["bad_messages"]
        out["refused_steering"] = c["refused_steering"]
        out["busy"] = c["busy"]
        bus = dataclasses.asdict(self.bus.stats)
        extra = bus.pop("extra")
        out["bus"] = {**bus, **extra}
        return out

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
            self.service.close()
            self.hub.close()

    @property
    def joints_now(self) -> Joints:
        return self.state.command
