"""Running a command line in process, as the CLI tests do."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import pytest

from bridge.cli import main as bridge_main

Main = Callable[[Sequence[str]], int]


def run(main: Main, argv: Sequence[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``(exit code, stdout, stderr)`` of ``main(argv)`` (an argparse exit counts as its code)."""
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def run_bridge(argv: Sequence[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``(exit code, stdout, stderr)`` of ``bridge ARGV``."""
    return run(bridge_main, argv, capsys)
