"""The ``firmware-sim`` command line: simulated devices for the bridge.

Each device family lives in its own subpackage and exposes ``register(subparsers)`` in its ``cli``
module, which adds its parser and sets ``func`` (called with the parsed namespace, returns the exit
code).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from firmware_sim.dxl import cli as dxl_cli
from firmware_sim.errors import SimInputError
from firmware_sim.trackball import cli as trackball_cli


# The same class as bridge/cli/_one_line.py, kept here on purpose: firmware-sim does not import bridge (the
# simulators stand apart from the code they test).
class OneLineArgumentParser(argparse.ArgumentParser):
    """Argument errors as one line (``firmware-sim dxl: error: argument --ids: ...``), exit code 2.

    Subcommand parsers inherit the class (``add_subparsers`` uses the parent's), and each reports the
    arguments it did not recognize itself, so no usage block is ever printed for bad input.
    """

    def error(self, message: str) -> NoReturn:
        text = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {text} (see '{self.prog} --help')\n")

    # typeshed overloads parse_known_args on the namespace type; one plain signature is all argparse calls
    # (the subparser action passes a Namespace or None), hence the override ignore.
    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        ns, extras = super().parse_known_args(args, namespace)
        if extras:
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return ns, extras


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineArgumentParser(
        prog="firmware-sim",
        description="Simulated Dynamixel X-series servos on a pseudo-terminal and a simulated HID trackball.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    dxl_cli.register(sub)
    trackball_cli.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING if args.verbose <= 0 else logging.INFO if args.verbose == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    try:
        code: int = args.func(args)
    except SimInputError as exc:
        print(f"firmware-sim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # The reader went away (`firmware-sim ... | head`): stop quietly, as Unix tools do.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    return code
