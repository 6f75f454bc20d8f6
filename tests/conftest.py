"""Shared pytest options (opt-in hardware tests) and the simulator fixture the command tests share."""

from __future__ import annotations

import os
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import settings

from tests.servo.conftest import Sim, launch


def _bytecode_outside_the_tree() -> None:
    """The suite starts a few hundred Python processes (the CLI, the simulators). With
    ``PYTHONDONTWRITEBYTECODE`` set (a machine that keeps ``__pycache__`` out of its trees) each one
    compiles every module it imports again: about 0.3 s apiece, 30 s of a run. The tests keep the
    bytecode in a cache outside the tree instead (``PYTHONPYCACHEPREFIX``), which the workers and every
    process they start inherit; nothing is written into the tree either way."""
    if not os.environ.get("PYTHONDONTWRITEBYTECODE") or os.environ.get("PYTHONPYCACHEPREFIX"):
        return
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "bridge-tests" / "pycache"
    try:
        cache.mkdir(parents=True, exist_ok=True)
    except OSError:
        return  # no writable cache: compile as before
    del os.environ["PYTHONDONTWRITEBYTECODE"]
    os.environ["PYTHONPYCACHEPREFIX"] = str(cache)
    sys.pycache_prefix = str(cache)
    sys.dont_write_bytecode = False


_bytecode_outside_the_tree()

# Property tests: no per-example deadline (the machines are shared and noisy). Under CI the examples are
# derandomized, so a CI run is reproducible; locally each run explores new examples.
settings.register_profile("dev", deadline=None)
settings.register_profile("ci", deadline=None, derandomize=True, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--hw-port", default=None, help="serial port of a real Dynamixel bus (opt-in hw tests)")
    parser.addoption("--hw-hid", default=None, help="selector of a real HID trackball (opt-in hw tests)")


@pytest.fixture
def hw_port(request: pytest.FixtureRequest) -> str:
    port = request.config.getoption("--hw-port")
    if not port:
        pytest.skip("needs a real Dynamixel bus: pass --hw-port /dev/ttyUSB0")
    return str(port)


@pytest.fixture
def hw_hid(request: pytest.FixtureRequest) -> str:
    sel = request.config.getoption("--hw-hid")
    if not sel:
        pytest.skip("needs a real HID trackball: pass --hw-hid VID:PID")
    return str(sel)


@pytest.fixture
def sim(tmp_path: Path) -> Iterator[Sim]:
    """``firmware-sim dxl`` with two XL430-W250 at 1 Mbit/s (no wire timing), its ready line awaited."""
    s = launch(tmp_path)
    yield s
    s.stop()


@pytest.fixture(scope="session")
def umockdev_run() -> str:
    """``umockdev-run`` for the tests of the real hidraw path: skipped without it, except under CI
    (``CI`` set), where a missing umockdev fails (``.ci/run`` installs it)."""
    exe = shutil.which("umockdev-run")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail(
                "umockdev-run is missing under CI: .ci/run must install umockdev (apt-get install umockdev)"
            )
        pytest.skip("umockdev-run not installed (apt-get install umockdev); the real hidraw path is untested")
    return exe
