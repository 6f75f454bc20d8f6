"""Argument errors as one line: ``bridge replay: error: argument --rate: ...`` and exit code 2.

argparse prints the whole usage block before its error message; a front end of this project prints
bad input as exactly one line naming the field. :func:`one_line_errors` turns a subcommand parser (and
every parser later added below it) into a :class:`OneLineArgumentParser`. Unknown arguments are
reported by the subcommand parser that did not recognize them, so they are one line too.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any, NoReturn


class OneLineArgumentParser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose errors are one line on stderr (exit code 2)."""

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


def one_line_errors(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Make ``parser`` report argument errors in one line; returns it (subparsers added later inherit)."""
    parser.__class__ = OneLineArgumentParser
    return parser


def add_parser(sub: argparse._SubParsersAction[Any], name: str, **kwargs: Any) -> argparse.ArgumentParser:
    """``sub.add_parser(name, **kwargs)`` with one-line argument errors."""
    return one_line_errors(sub.add_parser(name, **kwargs))


__all__ = ["OneLineArgumentParser", "add_parser", "one_line_errors"]
