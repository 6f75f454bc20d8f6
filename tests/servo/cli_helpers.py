"""Running ``bridge`` in-process for the CLI tests, with a small config for the simulator."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pytest

from bridge.cli import main


def run(argv: Sequence[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``(exit code, stdout, stderr)`` of ``bridge ARGV``."""
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def sim_config(tmp_path: Path, port: Path, extra: str = "") -> Path:
    """A config for the simulator at ``port`` (10 ms latency: margin for a loaded machine)."""
    path = tmp_path / "rig.toml"
    path.write_text(f'[bus]\nport = "{port}"\nusb_latency_ms = 10.0\n{extra}')
    return path
