"""The one daemon builder: every command that steers a rig (``run``, ``record``, ``replay``, ``demo``,
and those to come) assembles its daemon here, the same way.

:func:`build_daemon` makes the parts and gives each to the one that uses it, once: the servo bus, the
trackball's reader, the preparer (the child process that reads files off the loop), the command service
(the one way in), the loop, and the front ends (each an adapter on the command service: the control
socket, the web console, Zenoh, ...). Everything it opens is closed by the caller's exit stack, in
reverse order. :meth:`DaemonParts.start` then sets the rig up and opens the trackball.

Order matters for "bad input moves nothing": the config (and every file argument) was checked before
this is called; the front ends start before the rig's setup (they take up to a second or two, and once
setup has armed the servos' Bus Watchdog the loop must tick within its time), so a front end that cannot
start (an address in use) is reported before anything has moved, and requests meanwhile wait in the
inbox.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeAlias

from bridge.clock import Clock, InterruptibleClock, SystemClock
from bridge.config import Config
from bridge.daemon.commands.registry import Plan
from bridge.daemon.commands.service import CommandService, Preparer
from bridge.daemon.inputs import InputDriver, ThreadedInput
from bridge.daemon.loop import Daemon, TickInfo
from bridge.daemon.notify import Notifier
from bridge.daemon.realtime import Collector, RealtimeStatus, enter_loop
from bridge.errors import DeviceError, InputError
from bridge.servo.interface import ServoBus

if TYPE_CHECKING:
    from bridge.hid.source import HidBackend, HidrawSource

log = logging.getLogger(__name__)

__all__ = ["DaemonParts", "FrontEnd", "build_daemon", "make_bus", "make_hid", "open_hid", "tick_tolerance"]

#: A front end: started with the command service and the config; registers its cleanup on the stack.
FrontEnd: TypeAlias = Callable[[CommandService, Config, contextlib.ExitStack], None]


def tick_tolerance(cfg: Config) -> tuple[float, float, float]:
    """One servo tick of each joint (rad), in (pan, tilt, roll) order: how close "arrived" is."""
    from bridge.servo.units import MODEL_UNITS

    tick = {j.axis: MODEL_UNITS[j.model].rad_per_tick for j in cfg.joints}
    return (tick.get("pan", 0.0), tick.get("tilt", 0.0), tick.get("roll", float("inf")))


def make_bus(cfg: Config, clock: Clock) -> ServoBus:
    """The Dynamixel bus of ``cfg`` (not opened yet). A joint limit no tick can express (``zero_tick``
    too near the end of the range) is bad input: exit 2, nothing opened."""
    from bridge.servo.bus import DxlBus
    from bridge.servo.interface import SetupError

    try:
        return DxlBus(cfg.bus, cfg.joints, cfg.policy, clock)
    except SetupError as exc:
        raise InputError(f"{cfg.source}: {exc}") from None


def make_hid(selector_text: str, clock: Clock, *, backend: HidBackend | None = None) -> HidrawSource:
    """The trackball's source (not opened yet: :func:`open_hid` opens it, after the bus is set up, so
    that a missing bus is reported alone). ``backend``: another hidraw module (the demo's in-process
    fake device); default hidapi's ``hidraw``."""
    from bridge.hid.select import parse_selector
    from bridge.hid.source import HidrawSource

    return HidrawSource(parse_selector(selector_text), backend, clock=clock)


def open_hid(src: HidrawSource, *, wait_for_it: bool = True) -> None:
    """Open the trackball now, or (``wait_for_it``) scan for it until it is plugged in; a node this
    user may not open is exit 1 (with the udev hint)."""
    from bridge.hid.source import HidPermissionError

    try:
        if wait_for_it:
            src.open_later()
        else:
            src.open()
    except HidPermissionError as exc:
        raise DeviceError(str(exc).splitlines()[0] + " (see 'bridge devices' for the udev rule)") from None


@dataclass
class DaemonParts:
    """A built daemon and what it was built from."""

    config: Config
    clock: Clock
    bus: ServoBus
    driver: InputDriver
    source: HidrawSource | None
    service: CommandService
    daemon: Daemon

    def start(self) -> None:
        """Set the rig up (``Daemon.open``: a rig that does not match its config is exit 2, a bus that
        is not there exit 1), then open the trackball (or wait for it)."""
        self.daemon.open()
        if self.source is not None:
            open_hid(self.source)

    def enter_realtime(self) -> RealtimeStatus:
        """Make the calling thread (the one about to run the loop) real-time, as ``[daemon]`` asks
        (:mod:`bridge.daemon.realtime`); what is in effect is in the state from now on."""
        d = self.config.daemon
        status = enter_loop(d.realtime_priority, lock_memory=d.lock_memory, cpus=d.cpu)
        self.daemon.view.realtime = status.as_dict()
        return status


def build_daemon(
    stack: contextlib.ExitStack,
    cfg: Config,
    *,
    hid: str | None = None,
    hid_backend: HidBackend | None = None,
    clock: Clock | None = None,
    bus: ServoBus | None = None,
    preparer: Preparer | None = None,
    observers: Sequence[Callable[[TickInfo], None]] = (),
    notifier: Notifier | None = None,
    config_path: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    front_ends: Sequence[FrontEnd] = (),
    plan: Plan | None = None,
    on_built: Callable[[DaemonParts], None] | None = None,
) -> DaemonParts:
    """Build the daemon of ``cfg`` (see the module docstring). ``hid``: the trackball's selector (none:
    no trackball); ``config_path``/``overrides``: what SIGHUP re-reads; ``plan``: a target source to
    start with (``bridge replay``'s tour); ``on_built``: called once the parts exist, before the front
    ends start (signal handlers go in there)."""
    from bridge.daemon.prepare import ProcessPreparer

    clock = clock if clock is not None else SystemClock()
    if bus is None:
        bus = make_bus(cfg, clock)
    stack.callback(bus.close)
    stop_reader = threading.Event()
    source = make_hid(hid, InterruptibleClock(stop_reader), backend=hid_backend) if hid else None
    priority = cfg.daemon.realtime_priority
    driver = ThreadedInput(source, stop_event=stop_reader, realtime_priority=priority)
    if preparer is None:
        preparer = ProcessPreparer()
    stack.callback(preparer.close)
    service = CommandService(driver.inbox, clock, lease_ttl=cfg.policy.lease_ttl_s, preparer=preparer)
    daemon = Daemon(
        cfg,
        bus,
        driver,
        clock,
        service=service,
        notifier=notifier,
        observers=observers,
        tolerance=tick_tolerance(cfg),
        plan=plan,
        collector=Collector() if priority else None,
    )
    if config_path is not None:
        daemon.reloader.source = (config_path, dict(overrides or {}))
    parts = DaemonParts(cfg, clock, bus, driver, source, service, daemon)
    if on_built is not None:
        on_built(parts)
    for front_end in front_ends:
        front_end(service, cfg, stack)
    return parts
