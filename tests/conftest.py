"""Shared pytest options: opt-in hardware tests."""

from __future__ import annotations

import pytest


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
