"""Opt-in: the bus on a real Dynamixel rig.

    uv run pytest --hw-port /dev/ttyUSB0 tests/servo/test_hardware.py

Uses the rig of ``configs/default.toml`` (IDs 1 and 2 at 1 Mbit/s; give ``--hw-port`` the adapter) and
moves nothing: setup puts each goal on the present position, and the test only reads.
"""

from __future__ import annotations

import pytest

from bridge.clock import SystemClock
from bridge.config import Config
from bridge.servo.bus import DxlBus

pytestmark = pytest.mark.hw


def test_a_real_rig_sets_up_and_reads_back(hw_port: str) -> None:
    cfg = Config().with_overrides(port=hw_port)
    bus = DxlBus(cfg.bus, cfg.joints, cfg.policy, SystemClock())
    try:
        first = bus.open()
        assert first.restarted and first.positions is not None
        for _ in range(50):
            reading = bus.read()
            assert reading.positions is not None
            for angle, joint in zip(reading.positions, cfg.joints, strict=True):
                assert joint.min_rad - 0.05 <= angle <= joint.max_rad + 0.05
    finally:
        bus.hold()
        bus.close()
