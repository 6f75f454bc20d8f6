"""Status lines on stderr, each written in one call.

The log has a thread of its own (:func:`bridge.cli._configure_logging`); ``print`` writes a line's text
and its newline in two calls, so a log line could land between them. :func:`say` writes both at once.
"""

from __future__ import annotations

import sys

__all__ = ["say"]


def say(text: str) -> None:
    """``text`` and a newline on stderr in one write, flushed."""
    err = sys.stderr
    err.write(f"{text}\n")
    err.flush()
