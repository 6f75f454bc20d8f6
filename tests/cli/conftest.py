"""Fixtures for the command tests that run against the simulators."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.servo.conftest import Sim, launch


@pytest.fixture
def sim(tmp_path: Path) -> Iterator[Sim]:
    """``firmware-sim dxl`` with two XL430-W250 at 1 Mbit/s (no wire timing), its ready line awaited."""
    s = launch(tmp_path)
    yield s
    s.stop()
