"""Options shared by the commands that talk to servos directly (``bridge scan``, ``bridge servo``).

``--config FILE`` (default: ``configs/default.toml`` of the checkout, else the built-in defaults) with
the overrides ``--port PATH`` and ``--baud N``; the config is read and checked before any port is opened,
so bad input fails with exit code 2 and nothing moves. A bus that cannot be opened or a servo that does
not answer is a :class:`~bridge.errors.DeviceError`: one line on stderr and exit code 1.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from bridge.config import Config

__all__ = ["add_bus_args", "int_arg", "load_bus_config"]


def int_arg(text: str) -> int:
    """An integer argument (decimal, or 0x hex): argparse reports a bad one in one line."""
    try:
        return int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def add_bus_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--config",
        metavar="FILE",
        help="rig config (TOML; default: configs/default.toml of the checkout, else the built-in defaults)",
    )
    p.add_argument(
        "--port", metavar="PATH", help="serial port or pyserial URL of the bus (overrides bus.port)"
    )
    p.add_argument("--baud", type=int_arg, metavar="N", help="bit rate of the bus (overrides bus.baud)")


def load_bus_config(args: argparse.Namespace) -> Config:
    """The config of ``--config`` (or the default) with ``--port``/``--baud`` applied; checked."""
    from bridge.config import Config, default_config_path, load_config

    if args.config is not None:
        cfg = load_config(args.config)
    else:
        path = default_config_path()
        cfg = load_config(path) if path is not None else Config()
    return cfg.with_overrides(port=args.port, baud=getattr(args, "baud", None))
