"""The protocol front ends' steering values as the command layer's messages, the daemon's pose read into
the translators' types, and when a kept-alive move is over (at its limits)."""

from __future__ import annotations

import math

import pytest

from bridge.config import Config
from bridge.control.kinematics import Limits as JointLimits
from bridge.control.params import params_from_config
from bridge.daemon.commands.registry import REGISTRY
from bridge.daemon.view import Pose as DaemonPose
from bridge.frontends.rate_keeper import at_limits
from bridge.frontends.steering import (
    ClearPreset,
    Goto,
    Home,
    Limits,
    Pose,
    Rate,
    RecallPreset,
    Stop,
    StorePreset,
    message,
)
from bridge.rotation.gimbal import JointLimits as PanTilt

R = math.radians
PARAMS = params_from_config(Config())


def test_each_value_is_one_message_of_the_command_layer() -> None:
    assert message(Goto(R(10.0), R(-20.0))) == {"cmd": "goto", "pan_deg": 10.0, "tilt_deg": -20.0}
    with_speed = message(Goto(R(10.0), R(-20.0), R(30.0)))
    assert with_speed == {
        "cmd": "goto",
        "pan_deg": 10.0,
        "tilt_deg": -20.0,
        "speed_deg_s": pytest.approx(30.0),
    }
    rate = message(Rate(R(15.0), R(-7.5), deadman=False))
    assert rate == {"cmd": "rate", "pan_deg_s": pytest.approx(15.0), "tilt_deg_s": pytest.approx(-7.5)}
    assert message(Stop()) == {"cmd": "stop"}
    assert message(Home()) == {"cmd": "home"}
    assert message(StorePreset("3")) == {"cmd": "store", "name": "3"}
    assert message(RecallPreset("3")) == {"cmd": "preset", "name": "3"}
    assert message(ClearPreset("3")) == {"cmd": "forget", "name": "3"}


def test_speeds_beyond_the_rigs_are_sent_as_its_top_speed() -> None:
    top = R(45.0)
    assert message(Goto(0.0, 0.0, R(60.0)), top)["speed_deg_s"] == pytest.approx(45.0)
    rate = message(Rate(R(-60.0), R(10.0)), top)
    assert rate["pan_deg_s"] == pytest.approx(-45.0) and rate["tilt_deg_s"] == pytest.approx(10.0)


@pytest.mark.parametrize(
    "steer",
    [
        Goto(R(170.0), R(-60.0), R(180.0)),  # at the limits, at the top speed: accepted, not refused
        Goto(R(-170.0), R(85.0)),
        Rate(R(180.0), R(-180.0)),
        Stop(),
        Home(),
        StorePreset("255"),
        RecallPreset("0"),
        ClearPreset("7"),
    ],
)
def test_the_registry_takes_every_message(steer: object) -> None:
    spec, command = REGISTRY.parse(message(steer, PARAMS.max_speed), PARAMS)  # type: ignore[arg-type]
    assert spec.steers
    if isinstance(steer, Goto):
        assert (command.args["pan"], command.args["tilt"]) == pytest.approx(
            (steer.pan, steer.tilt), abs=1e-12
        )


def test_the_daemons_pose_as_the_translators_read_it() -> None:
    lim = JointLimits(PanTilt(R(-170.0), R(170.0), R(-60.0), R(85.0)))
    pose = DaemonPose(
        t=1.0,
        target=(0.1, 0.2, 0.0),
        goal=(0.05, 0.1, 0.0),
        present=(0.04, 0.09, 0.0),
        velocity=(1.0, 1.0, 0.0),
        limits=lim,
        has_roll=False,
        bus_ok=True,
        fault_hold=False,
    )
    assert Pose.of(pose) == Pose(0.1, 0.2, 0.04, 0.09)
    assert (
        Pose.of(DaemonPose(1.0, (0.1, 0.2, 0.0), (0, 0, 0), None, (0, 0, 0), lim, False, False, False))
        is None
    )
    assert Limits.of(lim) == Limits.from_degrees((-170.0, 170.0), (-60.0, 85.0))
    roll = JointLimits(lim.pan_tilt, R(-30.0), R(30.0))
    assert Limits.of(roll) == Limits.from_degrees((-170.0, 170.0), (-60.0, 85.0), (-30.0, 30.0))


def test_a_move_is_over_when_every_moving_axis_is_at_its_limit() -> None:
    lo, hi = (-1.0, -0.5, 0.0), (1.0, 0.5, 0.0)
    assert at_limits((0.3, 0.0), (1.0, 0.2, 0.0), lo, hi)  # pan at its max, tilt not moving
    assert not at_limits((0.3, 0.1), (1.0, 0.2, 0.0), lo, hi)  # tilt still on its way up
    assert at_limits((-0.3, 0.1), (-1.0, 0.5, 0.0), lo, hi)
    assert not at_limits((-0.3, 0.0), (1.0, 0.0, 0.0), lo, hi)  # at the other limit: moving away
    assert not at_limits((0.0, 0.0), (1.0, 0.5, 0.0), lo, hi)  # nothing moves: not a move
