"""A replay's settle phase ends only with the command at rest on the last keyframe."""

from __future__ import annotations

import dataclasses
import math

from bridge.config import Config
from bridge.control.events import Goto
from bridge.control.params import params_from_config
from bridge.control.step import State
from bridge.daemon.replay import ReplayRun
from bridge.tour import JointTour

END = (math.radians(12.0), math.radians(4.0), 0.0)


def settling() -> ReplayRun:
    tour = JointTour([0.0, 0.3], [math.radians(5.0), END[0]], [0.0, END[1]])
    run = ReplayRun(
        tour,
        params_from_config(Config()),
        approach_speed=1.0,
        arrival_timeout=5.0,
        tolerance=(0.01, 0.01),
    )
    run.phase = "settle"
    return run


def test_a_command_that_landed_still_moving_does_not_end_the_replay() -> None:
    run = settling()
    landed = State(started=True, target=END, command=END, velocity=(0.03, 0.017, 0.0), present=END)
    events, _ = run(0.1, landed)
    assert (run.phase, run.done, events) == ("settle", False, [Goto(pan=END[0], tilt=END[1])])
    at_rest = dataclasses.replace(landed, velocity=(0.0, 0.0, 0.0))
    events, _ = run(0.105, at_rest)
    assert (run.phase, run.done, run.arrived) == ("done", True, True)
