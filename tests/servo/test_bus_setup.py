"""Rig setup over the pty: models checked before anything is written, only differing EEPROM values
written (checked by reading them back), torque on holding the present position."""

from __future__ import annotations

import dataclasses
import math

import pytest

from bridge.config import JointConfig
from bridge.servo.bus import DxlBus
from bridge.servo.interface import ServoBusError, SetupError

from .conftest import Probe, SimFactory, rig

LIMITS = ("Return Delay Time", "Max Position Limit", "Min Position Limit")


def test_setup_writes_only_what_differs_and_holds_where_the_servos_are(start_sim: SimFactory) -> None:
    sim = start_sim()
    cfg = rig(sim.path, watchdog_ms=100)
    bus = DxlBus.from_config(cfg)
    first = bus.open()
    assert (first.positions, first.velocities, first.connected, first.restarted) == (
        (0.0, 0.0),
        (0.0, 0.0),
        True,
        True,
    )
    assert [r.written for r in bus.setup_reports] == [LIMITS, LIMITS]
    assert [r.torque_switched_off for r in bus.setup_reports] == [False, False]  # torque was off
    with Probe(sim) as p:  # a second host on the pty, while the bus holds it open
        assert [p.get(i, "Return Delay Time") for i in (1, 2)] == [0, 0]
        assert [(p.get(i, "Min Position Limit"), p.get(i, "Max Position Limit")) for i in (1, 2)] == [
            (114, 3982),
            (1366, 3015),
        ]
        assert [p.get(i, "Torque Enable") for i in (1, 2)] == [1, 1]
        assert [p.get(i, "Goal Position") for i in (1, 2)] == [2048, 2048]
        assert [p.get(i, "Bus Watchdog") for i in (1, 2)] == [5, 5]  # 100 ms
    bus.close()
    again = DxlBus.from_config(cfg)
    again.open()
    assert [r.written for r in again.setup_reports] == [(), ()]
    again.close()


def test_a_servo_whose_eeprom_differs_more_gets_exactly_those_items(start_sim: SimFactory) -> None:
    sim = start_sim()
    with Probe(sim) as p:
        p.set(2, "Operating Mode", 4)
        p.set(2, "Shutdown", 0x3F)
        p.set(2, "Torque Enable", 1)
    bus = DxlBus.from_config(rig(sim.path))
    bus.open()
    r1, r2 = bus.setup_reports
    assert r1.written == LIMITS
    assert r2.written == (
        "Return Delay Time",
        "Operating Mode",
        "Max Position Limit",
        "Min Position Limit",
        "Shutdown",
    )
    assert (r1.torque_switched_off, r2.torque_switched_off) == (False, True)
    with Probe(sim) as p:
        assert (p.get(2, "Operating Mode"), p.get(2, "Shutdown"), p.get(2, "Torque Enable")) == (3, 0x34, 1)
    bus.close()


def test_wrong_model_at_an_id_is_one_line_and_nothing_moves(start_sim: SimFactory) -> None:
    sim = start_sim(model_of=["2=XM430-W350"])
    bus = DxlBus.from_config(rig(sim.path))
    with pytest.raises(SetupError) as exc:
        bus.open()
    assert str(exc.value) == (
        "joints[1].model (tilt): ID 2 is an XM430-W350 (model number 1020); the config says XL430-W250"
    )
    assert not bus.connected
    with Probe(sim) as p:  # nothing was written: factory values, torque off
        assert [p.get(i, "Return Delay Time") for i in (1, 2)] == [250, 250]
        assert [p.get(i, "Torque Enable") for i in (1, 2)] == [0, 0]


def test_missing_servo_and_missing_port(start_sim: SimFactory) -> None:
    sim = start_sim(ids="1")
    with pytest.raises(ServoBusError) as exc:
        DxlBus.from_config(rig(sim.path)).open()
    assert not isinstance(exc.value, SetupError)
    assert str(exc.value) == (
        f"joints[1] (tilt): no reply from ID 2 at 1000000 bit/s on {sim.path} "
        "(`bridge scan --all-bauds` finds servos at another baud or ID)"
    )
    with Probe(sim) as p:
        assert p.get(1, "Return Delay Time") == 250
    with pytest.raises(ServoBusError) as exc:
        DxlBus.from_config(rig(sim.path.with_name("nothing"))).open()
    assert str(exc.value) == f"{sim.path.with_name('nothing')}: cannot open: No such file or directory"


def test_a_late_reply_in_front_of_the_ping_is_not_taken_for_the_model(start_sim: SimFactory) -> None:
    """A setup attempt that timed out on a busy machine: its Read's reply (Return Delay Time 250, ID 1)
    arrives in front of the next attempt's ping reply. The stock SDK takes it for the ping's (the ID
    matches) and reads model number 250 out of it; setup must not stop on that."""
    from firmware_sim.dxl.protocol2 import encode_status

    sim = start_sim()
    late = encode_status(1, 0, bytes([250, 0]))
    sim.ctl(cmd="garbage", bytes=late.hex(" "), when="next_reply")
    bus = DxlBus.from_config(rig(sim.path))
    assert bus.open().positions == (0.0, 0.0)
    bus.close()


def test_a_servo_of_another_model_is_still_refused(start_sim: SimFactory) -> None:
    sim = start_sim()
    cfg = rig(sim.path)
    other = dataclasses.replace(
        cfg, joints=(dataclasses.replace(cfg.joints[0], model="XM430-W350"), cfg.joints[1])
    )
    with pytest.raises(SetupError) as exc:
        DxlBus.from_config(other).open()
    assert str(exc.value) == (
        "joints[0].model (pan): ID 1 is an XL430-W250 (model number 1060); the config says XM430-W350"
    )


def test_a_second_bus_on_the_same_port_is_refused_and_the_first_keeps_steering(start_sim: SimFactory) -> None:
    sim = start_sim()
    first = DxlBus.from_config(rig(sim.path))
    assert first.open().positions == (0.0, 0.0)
    with pytest.raises(ServoBusError) as exc:
        DxlBus.from_config(rig(sim.path)).open()
    assert str(exc.value) == f"{sim.path}: cannot open: in use by another program (it holds the port's lock)"
    assert first.write_goals((0.5, 0.25))
    assert first.read().connected
    side_by_side = DxlBus.from_config(rig(sim.path), exclusive=False)  # a benchmark's handlers
    assert side_by_side.open().connected
    side_by_side.close()
    first.close()


def test_a_limit_no_tick_can_hold_is_refused_before_any_port_is_opened() -> None:
    cfg = rig("/nonexistent")
    bad = dataclasses.replace(cfg.joints[0], zero_tick=100)
    with pytest.raises(SetupError) as exc:
        DxlBus(cfg.bus, [bad, cfg.joints[1]], cfg.policy)
    assert str(exc.value) == (
        "joints[0].min_deg: -170 deg is tick -1834 with zero_tick 100, outside 0..4095 of position mode "
        "on the XL430-W250 (pan)"
    )


def test_extended_position_joint_and_servo_profile(start_sim: SimFactory) -> None:
    sim = start_sim()
    pan = JointConfig(
        name="pan",
        id=1,
        mode="extended_position",
        min_deg=-720.0,
        max_deg=720.0,
        profile_velocity_deg_s=137.4,
        profile_acceleration_deg_s2=2145.77,
    )
    cfg = rig(sim.path)
    bus = DxlBus.from_config(dataclasses.replace(cfg, joints=[pan, cfg.joints[1]]))
    bus.open()
    assert bus.setup_reports[0].written == ("Return Delay Time", "Operating Mode")
    with Probe(sim) as p:
        assert (
            p.get(1, "Operating Mode"),
            p.get(1, "Profile Velocity"),
            p.get(1, "Profile Acceleration"),
        ) == (
            4,
            100,
            100,
        )
    bus.write_goals([math.radians(400.0), 0.0])
    assert bus.stats.clamped == 0
    with Probe(sim) as p:
        assert p.get(1, "Goal Position") == 2048 + round(400 * 4096 / 360)
    bus.close()


def test_setup_is_retried_when_replies_are_lost(start_sim: SimFactory) -> None:
    sim = start_sim()
    sim.ctl(cmd="drop_rate", value=0.1)  # seeded: the same replies are lost on every run
    bus = DxlBus.from_config(rig(sim.path))
    reading = bus.open()
    assert reading.positions == (0.0, 0.0)
    bus.close()
    sim.ctl(cmd="drop_rate", value=1.0)  # every reply lost: a missing rig fails, after its attempts
    with pytest.raises(ServoBusError, match=r"joints\[0\] \(pan\): no reply from ID 1 at 1000000 bit/s"):
        DxlBus.from_config(rig(sim.path)).open()
