"""The ``bridge`` command line.

Each subcommand lives in its own module under :mod:`bridge.cli` and exposes ``register(subparsers)``,
which adds its parser and sets ``func`` (called with the parsed namespace, returns the exit code).
Subcommand modules import heavy things (numpy, scipy, matplotlib, hidapi, the SDK) inside their
``func``, never at module level, so ``bridge --help`` stays fast.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import logging.handlers
import os
import queue
import sys
from collections.abc import Sequence

from bridge import __version__
from bridge.cli._say import say
from bridge.errors import BridgeError

from . import calibrate, ctl, demo, devices, hid, operate, record, replay, run, scan, servo
from ._one_line import OneLineArgumentParser

_SUBCOMMAND_MODULES = (demo, run, operate, replay, record, ctl, devices, scan, calibrate, servo, hid)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineArgumentParser(
        prog="bridge",
        description="Point a Dynamixel pan-tilt gimbal with a HID trackball; replay and record tours.",
    )
    parser.add_argument("--version", action="version", version=f"bridge {__version__}")
    parser.add_argument(
        "-v", "--verbose", action="count", default=0, help="more log output (-v info, -vv debug)"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in _SUBCOMMAND_MODULES:
        module.register(sub)
    return parser


def _configure_logging(verbosity: int) -> logging.handlers.QueueListener | None:
    """Log lines on stderr, written by a thread of their own: the thread that logs (the daemon's loop
    among them) only formats the line and queues it, and never waits on a full pipe to a slow reader.
    ``None`` where logging is set up already (an in-process caller, pytest)."""
    level = logging.WARNING if verbosity <= 0 else logging.INFO if verbosity == 1 else logging.DEBUG
    root = logging.getLogger()
    if root.handlers:
        return None
    out = logging.StreamHandler(sys.stderr)
    out.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    lines: queue.SimpleQueue[logging.LogRecord] = queue.SimpleQueue()
    listener = logging.handlers.QueueListener(lines, out)
    listener.start()
    root.addHandler(logging.handlers.QueueHandler(lines))
    root.setLevel(level)
    return listener


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    listener = _configure_logging(args.verbose)
    try:
        code: int = args.func(args)
    except BridgeError as exc:  # the one handler: the error's class carries the exit code (2 or 1)
        _flush_log(listener)
        say(f"bridge: error: {exc}")
        return exc.exit_code
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # The reader went away (`bridge ... | head`): stop quietly, as Unix tools do.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    finally:
        _flush_log(listener)
    if argv is None and getattr(args, "fast_exit", False):
        _fast_exit(code)
    return code


def _flush_log(listener: logging.handlers.QueueListener | None) -> None:
    """Write out every queued log line (the listener stops; later lines are written directly)."""
    if listener is None or listener._thread is None:
        return
    listener.stop()
    root = logging.getLogger()
    for h in list(root.handlers):
        if isinstance(h, logging.handlers.QueueHandler):
            root.removeHandler(h)
            root.addHandler(listener.handlers[0])


def _fast_exit(code: int) -> None:
    """The daemon commands end here once everything is closed and written: flush, then leave without
    tearing the interpreter down (50-90 ms on a small machine with numpy loaded), so SIGTERM ->
    exit stays well inside 200 ms. Only for the console command, never for in-process callers."""
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    os._exit(code)
