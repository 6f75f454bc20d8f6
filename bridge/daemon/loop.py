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
from bridge.daemon.notify import Notifier
from bridge.daemon.prepare import InlinePreparer
from bridge.daemon.prepare.jobs import PlanContext, PreparedConfig
from bridge.daemon.realtime import Collector
from bridge.daemon.reload import Reloader, merged_state
from bridge.daemon.router import Prepared, Router
from bridge.daemon.shutdown import Shutdown
from bridge.daemon.stats import LoopStats, Samples, percentile
from bridge.daemon.telemetry import TelemetryHub
from bridge.daemon.view import LoopView, Published
from bridge.servo.interface import BusReading, ServoBus

log = logging.getLogger(__name__)

__all__ = ["MAX_WAIT_S", "Daemon", "LoopStats", "Notifier", "Samples", "TickInfo", "percentile"]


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


#: The longest the loop waits at once, whatever the control rate: a stop or reload request from a signal
#: handler, which cannot wake it, is seen within this.
MAX_WAIT_S = 0.05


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

    @property
    def teaching(self) -> bool:
        return self._d.teaching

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
        collector: Collector | None = None,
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
        #: teach mode (``bridge record --by-hand``): the bus is limp; steering commands are refused
        self.teaching = False
        #: real-time: the garbage collector runs here, between ticks with room (``bridge.daemon.realtime``)
        self.collector = collector
        self.stop_reason: str | None = None
        self.last_reading: BusReading | None = None
        self.has_roll = config.has_roll
        self.router = Router(_Control(self), self.stats, on_prepared=self._prepared)
        self.reloader = Reloader(service.preparer, self.inbox.put)
        self.shutdown_part = Shutdown(bus, driver, service, self.notifier)
        self._reload_requested = False
        self._seq = 0
        self._watchdog_next = 0.0
        self._unstepped: BusReading | None = None  # the last reading, until a step has taken it
        self._since_tick: list[Event] = []
        self._ready = False
        self._lo = [j.min_rad for j in config.joints]
        self._hi = [j.max_rad for j in config.joints]
        self.view = LoopView(
            config=lambda: self.config,
            params=lambda: self.params,
            stats=self.stats,
            bus=bus,
            connected=lambda: self.driver.connected,
            holder=service.holder,
            counters=service.counters,
            now=clock.monotonic,
            initial=Published(clock.monotonic(), 0, self.state, None),
        )
        service.attach(self.view)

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

    def teach(self) -> None:
        """Teach mode: torque off on the rig's joints; the loop goes on reading where the hand moves
        them (the state's ``present``), and refuses to steer, until :meth:`end_teach`."""
        self.bus.go_limp()
        self.teaching = True

    def end_teach(self) -> None:
        """Torque back on holding where the rig was left (goal = present): nothing drops or jumps."""
        if self.teaching:
            self.teaching = False
            self._take_reading(self.bus.rearm())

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
                    self.reloader.request(self.config)
                error = self.driver.error
                if error is not None:
                    raise RuntimeError(f"the trackball reader failed: {error}") from error
                events: list[Event] = []
                t_input = self.router.route(self.driver.take(), events)
                now = clock.monotonic()
                tick = now >= next_tick
                if tick:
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
                if self.collector is not None and tick:
                    self.collector.after_tick(next_tick - clock.monotonic())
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
            self.hub.publish(self.view.record(now))  # nobody streams: hub.latest builds one when asked

    def _publish(self, now: float) -> None:
        self.view.publish(Published(now, self._seq, self.state, self.last_reading, self.plan))

    # -- plans and reloads (the router calls these) ---------------------------------------------------
    def make_plan(self, command: Request, prepared: object) -> tuple[Plan, Reply]:
        """A prepared command's plan (a replay's tour as the target source) and its reply's fields."""
        make = getattr(prepared, "plan", None)
        if make is None:
            raise TypeError(f"{command.name}: nothing prepared to make a plan of")
        ctx = PlanContext(self.params, self.config, self.tolerance, self.service.preparer.submit, self.clock)
        plan, reply = make(command.args, ctx)
        log.info("%s: %s", plan.name, ", ".join(f"{k} {v}" for k, v in reply.items()))
        return plan, reply

    def _prepared(self, item: Prepared) -> None:
        if item.kind == "reload":
            assert isinstance(item.value, PreparedConfig)
            self.reload(item.value)

    def reload(self, prepared: PreparedConfig) -> None:
        """Take a re-read config (checked and merged off the loop, :mod:`bridge.daemon.reload`)."""
        self.state = merged_state(self.state, self.config, prepared)
        old = self.params
        self.params, self.config = prepared.params, prepared.config
        self.service.preparer.discard(old)
        log.info("reloaded %s", prepared.config.source)

    # -- what other threads read (the view) -----------------------------------------------------------
    def record(self, now: float | None = None) -> dict[str, Any]:
        return self.view.record(now)

    def snapshot(self) -> dict[str, Any]:
        return self.view.state_reply()

    def summary(self) -> dict[str, Any]:
        return self.view.stats_reply()

    # -- stop -----------------------------------------------------------------------------------------
    def shutdown(self, policy: str | None = None) -> None:
        """The shutdown policy (``policy.shutdown`` unless ``policy`` says hold or torque_off), then the
        threads (:mod:`bridge.daemon.shutdown`). Once."""
        self.shutdown_part.run(policy or self.config.policy.shutdown, self.stop_reason)

    @property
    def joints_now(self) -> Joints:
        return self.state.command
