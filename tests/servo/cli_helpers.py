"""A small config for the simulator, for the CLI tests (tests/cli_helpers.py runs `bridge` in process)."""

from __future__ import annotations

from pathlib import Path


def sim_config(tmp_path: Path, port: Path, extra: str = "") -> Path:
    """A config for the simulator at ``port`` (10 ms latency: margin for a loaded machine)."""
    path = tmp_path / "rig.toml"
    path.write_text(f'[bus]\nport = "{port}"\nusb_latency_ms = 10.0\n{extra}')
    return path
