"""Shared by the commands that drive a rig (run, replay, record, demo): the config with the CLI's
overrides, the servo bus, the trackball, the control socket, and the signal handlers.

Order matters for "bad input moves nothing": the config (and every file argument) is checked first;
only then are devices opened.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import logging
import signal
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

from bridge.errors import DeviceError, InputError

if TYPE_CHECKING:
    from bridge.clock import Clock
    from bridge.config import Config
    from bridge.daemon.loop import Daemon
    from bridge.hid.source import HidBackend, HidrawSource
    from bridge.servo.interface import ServoBus

log = logging.getLogger(__name__)

__all__ = [
    "add_rig_args",
    "handle_signals",
    "int_arg",
    "load_rig_config",
    "make_bus",
    "make_hid",
    "open_hid",
    "positive_float",
    "start_daemon",
    "tick_tolerance",
]


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0.0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def int_arg(text: str) -> int:
    """An integer argument (decimal, or 0x hex): argparse reports a bad one in one line."""
    try:
        return int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def add_rig_args(p: argparse._ActionsContainer) -> None:
    """``--config FILE`` and the overrides ``--port PATH`` / ``--baud N``: every command that talks to
    servos takes them (the config is checked before any port is opened)."""
    p.add_argument(
        "--config",
        metavar="FILE",
        help="rig config (TOML; default: configs/default.toml of the checkout, else the built-in defaults)",
    )
    p.add_argument(
        "--port", metavar="PATH", help="serial port or pyserial URL of the bus (overrides bus.port)"
    )
    p.add_argument("--baud", type=int_arg, metavar="N", help="bit rate of the bus (overrides bus.baud)")


def load_rig_config(args: argparse.Namespace) -> Config:
    """The config of ``--config`` (or the default) with ``--port``/``--baud`` applied; checked."""
    from bridge.config import Config, default_config_path, load_config

    if args.config is not None:
        cfg = load_config(args.config)
    else:
        path = default_config_path()
        cfg = load_config(path) if path is not None else Config()
    cfg = cfg.with_overrides(port=getattr(args, "port", None), baud=getattr(args, "baud", None))
    protocol = getattr(args, "protocol", None)
    if protocol is not None and protocol != cfg.bus.protocol:
        cfg = dataclasses.replace(cfg, bus=dataclasses.replace(cfg.bus, protocol=protocol))
    check_input_device(cfg)
    check_baud(cfg, from_option=getattr(args, "baud", None) is not None)
    return cfg


def check_baud(cfg: Config, *, from_option: bool) -> None:
    """The bus's baud must be one the servos can run at (a wrong one would only ever get no reply);
    the error names ``--baud`` or the file and ``bus.baud``."""
    from bridge.servo.protocols import protocol_of

    baud, proto = cfg.bus.baud, protocol_of(cfg.bus.protocol)
    if proto.baud_supported(baud):
        return
    where = "--baud" if from_option else f"{cfg.source}: bus.baud"
    raise InputError(f"{where}: {baud} is not a baud rate of {proto.name} servos ({proto.baud_rates_text()})")


def check_input_device(cfg: Config) -> None:
    """``input.device`` must be a selector ``bridge hid`` takes (checked here: the config module is pure
    data and knows no HID); the error names the file and the key."""
    from bridge.hid.select import parse_selector

    try:
        parse_selector(cfg.input.device)
    except InputError as exc:
        raise InputError(f"{cfg.source}: input.device: {exc}") from None


def tick_tolerance(cfg: Config) -> tuple[float, float, float]:
    """One servo tick of each joint (rad), in (pan, tilt, roll) order: how close "arrived" is."""
    from bridge.servo.units import MODEL_UNITS

    tick = {j.axis: MODEL_UNITS[j.model].rad_per_tick for j in cfg.joints}
    return (tick.get("pan", 0.0), tick.get("tilt", 0.0), tick.get("roll", float("inf")))


def make_bus(cfg: Config, clock: Clock) -> ServoBus:
    """The Dynamixel bus of ``cfg`` (not opened yet: :func:`start_daemon` sets it up). A joint limit no
    tick can express (``zero_tick`` too near the end of the range) is bad input: exit 2, nothing opened."""
    from bridge.servo.bus import DxlBus
    from bridge.servo.interface import SetupError

    try:
        return DxlBus(cfg.bus, cfg.joints, cfg.policy, clock)
    except SetupError as exc:
        raise InputError(f"{cfg.source}: {exc}") from None


def start_daemon(daemon: Daemon) -> None:
    """Set the rig up (``Daemon.open``): a rig that does not match its config -> exit 2 (nothing
    moved), a bus that is not there -> exit 1."""
    from bridge.servo.interface import ServoBusError, SetupError

    try:
        daemon.open()
    except SetupError as exc:
        raise InputError(str(exc)) from None
    except ServoBusError as exc:
        raise DeviceError(str(exc)) from None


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
    from bridge.hid.source import HidPermissionError, HidSourceError

    try:
        if wait_for_it:
            src.open_later()
        else:
            src.open()
    except HidPermissionError as exc:
        raise DeviceError(str(exc).splitlines()[0] + " (see 'bridge devices' for the udev rule)") from None
    except HidSourceError as exc:
        raise DeviceError(str(exc)) from None


@contextlib.contextmanager
def handle_signals(daemon: Daemon, reload: Callable[[], None] | None = None) -> Iterator[None]:
    """SIGINT/SIGTERM stop the loop (its shutdown policy applies); SIGHUP has the loop call ``reload``.

    The handlers only raise flags the loop looks at: a handler runs in the main thread between two
    bytecodes, possibly inside ``Event.wait`` holding the lock a wake-up or an inbox put would take."""
    previous: dict[int, Any] = {}
    daemon.on_reload = reload

    def stop(signum: int, frame: FrameType | None) -> None:
        daemon.request_stop(signal.Signals(signum).name, wake=False)

    def hup(signum: int, frame: FrameType | None) -> None:
        daemon.request_reload()

    wanted: list[tuple[int, Callable[[int, FrameType | None], None]]] = [
        (signal.SIGINT, stop),
        (signal.SIGTERM, stop),
    ]
    if reload is not None:
        wanted.append((signal.SIGHUP, hup))
    for sig, handler in wanted:
        previous[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def write_summary(path: Path | None, summary: dict[str, Any]) -> None:
    if path is None:
        return
    import json

    from ._paths import atomic_output

    with atomic_output(path, "--summary") as tmp:
        tmp.write_text(json.dumps(summary, indent=1) + "\n")


def stderr_is_tty() -> bool:
    return sys.stderr.isatty()
