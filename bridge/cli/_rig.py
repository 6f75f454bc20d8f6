"""Shared by the commands that drive a rig (run, replay, record, demo): the config with the CLI's
overrides, and the signal handlers (the daemon itself is built by :mod:`bridge.daemon.build`).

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

from bridge.errors import InputError

if TYPE_CHECKING:
    from bridge.config import Config
    from bridge.daemon.loop import Daemon

log = logging.getLogger(__name__)

__all__ = ["add_rig_args", "handle_signals", "int_arg", "load_rig_config", "positive_float"]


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


@contextlib.contextmanager
def handle_signals(daemon: Daemon) -> Iterator[None]:
    """SIGINT/SIGTERM stop the loop (its shutdown policy applies); SIGHUP has the daemon re-read its
    config off the loop (``Daemon.request_reload``).

    The handlers only raise flags the loop looks at: a handler runs in the main thread between two
    bytecodes, possibly inside ``Event.wait`` holding the lock a wake-up or an inbox put would take."""
    previous: dict[int, Any] = {}

    def stop(signum: int, frame: FrameType | None) -> None:
        daemon.request_stop(signal.Signals(signum).name, wake=False)

    def hup(signum: int, frame: FrameType | None) -> None:
        daemon.request_reload()

    wanted: list[tuple[int, Callable[[int, FrameType | None], None]]] = [
        (signal.SIGINT, stop),
        (signal.SIGTERM, stop),
        (signal.SIGHUP, hup),
    ]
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
