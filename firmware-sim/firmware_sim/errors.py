"""Errors the ``firmware-sim`` front end turns into a one-line message and exit code 2."""

from __future__ import annotations


class SimInputError(Exception):
    """Bad user input (argument, file, field): one line naming it, exit code 2."""
