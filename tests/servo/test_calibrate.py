"""`bridge.servo.calibrate` on an in-process simulated servo and a fake clock: every poll of the
procedure sees the shaft exactly where the simulator's motor and hard stops put it at that instant, so
the timing of the search (how long a shaft must stay still, when a profile is over) is tested exactly,
with no process, pty or scheduler in between."""

from __future__ import annotations

from typing import Any

import pytest
from firmware_sim.dxl.control_table import model_spec
from firmware_sim.dxl.servo import Servo

from bridge.clock import FakeClock
from bridge.servo.calibrate import STILL_S, find_stops, move_to
from bridge.servo.control_table import MODELS, Item
from bridge.servo.units import profile_velocity_raw


class ServoLink:
    """What :class:`~bridge.servo.link.DxlLink` does for one simulated servo, in the caller's time."""

    def __init__(self, servo: Servo, clock: FakeClock) -> None:
        self.servo, self.clock = servo, clock

    def read_item(self, sid: int, item: Item) -> int:
        self.servo.advance(self.clock.monotonic())
        err, data = self.servo.read(item.address, item.size)
        assert err == 0, (item.name, err)
        return int.from_bytes(data, "little", signed=item.signed)

    def write_item(self, sid: int, item: Item, value: int) -> None:
        now = self.clock.monotonic()
        self.servo.advance(now)
        err = self.servo.write(item.address, value.to_bytes(item.size, "little", signed=value < 0), now)
        assert err == 0, (item.name, value, err)


def _rig(model: str, stops: tuple[int, int]) -> tuple[Any, FakeClock]:
    clock = FakeClock()
    return ServoLink(Servo(model_spec(model), servo_id=1, hard_stop=stops), clock), clock


@pytest.mark.parametrize("model", ["XL430-W250", "XL330-M288"])
@pytest.mark.parametrize(("lo", "hi"), [(1000, 3000), (300, 2400), (1700, 3900)])
def test_the_stops_found_and_the_joint_back_at_its_start(model: str, lo: int, hi: int) -> None:
    link, clock = _rig(model, (lo, hi))
    table = MODELS[model]
    stops = find_stops(link, 1, table, clock=clock, speed_raw=profile_velocity_raw(360.0, model))
    assert (stops.low, stops.high, stops.start) == (lo, hi, 2048)
    assert abs(link.read_item(1, table.item("Present Position")) - 2048) <= 2  # move_to: within 2
    assert link.read_item(1, table.item("Torque Enable")) == 0
    assert link.read_item(1, table.item("Operating Mode")) == 3


def _driving(model: str, stops: tuple[int, int]) -> tuple[Any, FakeClock]:
    """``_rig`` with the servo in extended position mode at 360 deg/s, torque on (as find_stops drives)."""
    link, clock = _rig(model, stops)
    t = MODELS[model].item
    link.write_item(1, t("Operating Mode"), 4)
    link.write_item(1, t("Profile Velocity"), profile_velocity_raw(360.0, model))
    link.write_item(1, t("Torque Enable"), 1)
    return link, clock


def test_a_shaft_held_at_a_stop_while_the_profile_runs_back_is_still_on_its_way() -> None:
    # Driven into the stop, the servo's profile goes on past it; the goal set back, the profile takes
    # its time to come out of the stop again, and the shaft stays still meanwhile -- longer than STILL_S.
    link, clock = _driving("XL430-W250", (1000, 3000))
    table = MODELS["XL430-W250"]
    t = table.item
    link.write_item(1, t("Goal Position"), 3000 + 4096)
    clock.advance(0.5 + 2 * STILL_S)  # the profile is 2 * STILL_S past the stop (about 1230 ticks)
    assert link.read_item(1, t("Present Position")) == 3000
    assert link.read_item(1, t("Position Trajectory")) > 3000 + 1000
    assert abs(move_to(link, 1, table, 2048, clock) - 2048) <= 2


def test_a_shaft_that_stops_short_is_reported_where_it_stopped() -> None:
    link, clock = _driving("XL430-W250", (1000, 3000))
    table = MODELS["XL430-W250"]
    began = clock.monotonic()
    assert move_to(link, 1, table, 4000, clock) == 3000
    # still at the stop from 952 ticks on; said once the profile is over too (1952 ticks at 4096/s)
    profile_end = 1952 / (262 * 0.229 / 60 * 4096)
    assert profile_end <= clock.monotonic() - began <= profile_end + STILL_S + 0.01
