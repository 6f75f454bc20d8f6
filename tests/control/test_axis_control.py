"""Axis devices in the pure step: deflections -> rates (dead zone, expo, full scale, fine/coarse, inverts),
the exact integration, the limits without wind-up, the deadman of a streaming and of a change-only device,
the device's place beside commands, its profile, and bounds for any sequence (hypothesis)."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bridge.config import Config, parse_config
from bridge.control.events import (
    Deflection,
    Goto,
    InputDevice,
    InputLost,
    Motion,
    Present,
    Rate,
    SetHold,
    SetMapping,
)
from bridge.control.params import Params, params_from_config
from bridge.control.step import State, initial_state, step
from tests.control.test_step import check_bounds, events, rigs

DEG = math.pi / 180.0
MAX = 90.0 * DEG  # mapping.rate_max_deg_s
DT = 0.005


def shaped(d: float, zone: float = 0.1, e: float = 0.3) -> float:
    """The issue's shaping, written out: dead zone, rescaled to reach 1, then (1 - e) u + e u^3."""
    if abs(d) <= zone:
        return 0.0
    u = math.copysign((abs(d) - zone) / (1.0 - zone), d)
    return (1.0 - e) * u + e * u**3


class Rig:
    """The step on an exact clock: ``t`` in steps of DT from 0."""

    def __init__(self, p: Params | None = None, start: tuple[float, ...] = (0.0, 0.0)) -> None:
        self.p = p if p is not None else params_from_config(Config())
        self.t = 0.0
        self.s: State = initial_state(self.p)
        self.s, _ = step(self.s, [Present(start)], 0.0, self.p)

    def send(self, *evs: object, dt: float = DT) -> None:
        self.t += dt
        self.s, self.cmd = step(self.s, list(evs), self.t, self.p)  # type: ignore[arg-type]

    def stick(self, pan: float = 0.0, tilt: float = 0.0, roll: float = 0.0, streams: bool = True) -> None:
        """A report read at the next step's time and stepped at once (``t_report = t``)."""
        self.t += DT
        ev = Deflection((pan, tilt, roll), self.t, self.t, streams)
        self.s, self.cmd = step(self.s, [ev], self.t, self.p)

    def idle(self, seconds: float) -> None:
        for _ in range(round(seconds / DT)):
            self.send()


def cfg(text: str) -> Params:
    return params_from_config(parse_config(text, "axes.toml"))


def test_full_deflection_turns_at_rate_max_exactly_from_the_report_on() -> None:
    r = Rig()
    r.stick(pan=1.0)  # +1 is the rate's + sign: pan LEFT (the HID layer has applied the device's signs)
    t0 = r.t
    assert r.s.target == (0.0, 0.0, 0.0)  # the rate starts when it is set: nothing before it
    for _ in range(20):
        r.stick(pan=1.0)  # a streaming device repeats its report every step
    assert r.s.target[0] == pytest.approx(MAX * (r.t - t0), abs=1e-12)
    assert r.s.rate == (MAX, 0.0, 0.0) and r.s.rate_by_device


def test_a_rate_change_integrates_the_old_rate_up_to_it_and_the_new_one_after() -> None:
    r = Rig()
    r.stick(tilt=1.0)
    r.idle(0.1)  # held (a streaming device's deadman is 0.2 s after its report)
    r.stick(tilt=0.5)
    t1 = r.t
    r.idle(0.05)
    expected = MAX * (t1 - DT * 1) + MAX * shaped(0.5) * (r.t - t1)
    assert r.s.target[1] == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("d", [0.0, 0.05, 0.1, -0.1, 0.0999])
def test_inside_the_dead_zone_nothing_moves(d: float) -> None:
    r = Rig(start=(0.3, 0.1))
    for _ in range(40):
        r.stick(pan=d, tilt=d, roll=d)
    assert r.s.target == (0.3, 0.1, 0.0) and r.s.command == (0.3, 0.1, 0.0)


@pytest.mark.parametrize("d", [0.2, 0.5, -0.75, 1.0])
def test_expo_and_dead_zone_shape_the_rate(d: float) -> None:
    r = Rig()
    r.stick(pan=d, tilt=-d)
    assert r.s.rate == pytest.approx((MAX * shaped(d), -MAX * shaped(d), 0.0), abs=1e-15)
    zone, e = 0.25, 0.8
    q = Rig(cfg(f"[mapping]\naxis_deadzone = {zone}\naxis_expo = {e}\nrate_max_deg_s = 30.0\n"))
    q.stick(pan=d)
    assert q.s.rate[0] == pytest.approx(30.0 * DEG * shaped(d, zone, e), abs=1e-15)


#: How far the command may come back after a stop: the follower's last discrete step (a dt^2-sized
#: landing, 8e-5 rad), far below a servo tick (1.5e-3 rad). Setting the target to the command instead
#: (as a hold does) would swing it back by the whole braking distance (2 deg from 73 deg/s).
BACK_TOL = 1e-4


def settles_without_reversal(r: Rig, seconds: float = 1.0) -> None:
    """The command comes to rest on the target, each joint moving one way only (within BACK_TOL)."""
    target = r.s.target
    signs = [math.copysign(1.0, v) if v else 0.0 for v in r.s.velocity]
    far = list(r.s.command)
    for _ in range(round(seconds / DT)):
        r.send()
        assert r.s.target == target
        for i, (c, sign) in enumerate(zip(r.s.command, signs, strict=True)):
            far[i] = max(far[i] * sign, c * sign) * sign if sign else far[i]
            assert (far[i] - c) * sign <= BACK_TOL
    assert r.s.command == target and r.s.velocity == (0.0, 0.0, 0.0)


def test_release_stops_where_it_is_with_no_drift() -> None:
    r = Rig()
    for _ in range(40):
        r.stick(pan=-0.8, tilt=0.6)
    moving = r.s.command
    r.stick()  # back in the dead zone: the target becomes where the command can brake to rest
    assert r.s.rate == (0.0, 0.0, 0.0)
    assert math.dist(r.s.target, moving) < math.radians(5.0)
    settles_without_reversal(r)
    stopped = r.s.target
    for _ in range(40):
        r.stick(pan=0.05, tilt=-0.09)  # a device that is never exactly centred (a DS4's 128)
    assert r.s.target == stopped and r.s.command == stopped and r.s.velocity == (0.0, 0.0, 0.0)


def test_held_at_the_limits_without_wind_up() -> None:
    r = Rig(start=(165 * DEG, 80 * DEG))
    for _ in range(200):  # 1 s at 90 deg/s toward both limits (pan 170, tilt 85)
        r.stick(pan=1.0, tilt=1.0)
    assert r.s.target == pytest.approx((170 * DEG, 85 * DEG, 0.0), abs=1e-15)
    r.stick(pan=-1.0, tilt=-1.0)  # reversing leaves the limit at once
    r.stick(pan=-1.0, tilt=-1.0)
    assert r.s.target[0] == pytest.approx(170 * DEG - MAX * DT, abs=1e-12)
    assert r.s.target[1] == pytest.approx(85 * DEG - MAX * DT, abs=1e-12)


def test_fine_coarse_and_invert() -> None:
    r = Rig()
    r.send(Motion(buttons=1, pressed=1))  # default button 1: fine (0.25)
    r.stick(pan=1.0, tilt=1.0)
    assert r.s.rate == pytest.approx((0.25 * MAX, 0.25 * MAX, 0.0), abs=1e-15)
    c = Rig(dataclasses.replace(params_from_config(Config()), buttons={3: ("coarse", "")}))
    c.send(Motion(buttons=4, pressed=4))
    c.stick(pan=0.5)
    assert c.s.rate[0] == pytest.approx(3.0 * MAX * shaped(0.5), abs=1e-15)
    i = Rig(cfg("[mapping]\ninvert_x = true\ninvert_y = true\n"))
    i.stick(pan=1.0, tilt=1.0)
    assert i.s.rate == (-MAX, -MAX, 0.0)


def test_roll_only_on_a_rig_with_a_roll_joint() -> None:
    r = Rig()
    r.stick(roll=1.0)
    assert r.s.rate == (0.0, 0.0, 0.0) and r.s.target == (0.0, 0.0, 0.0)
    three = cfg(
        "[[joints]]\nname='pan'\nid=1\naxis='pan'\n[[joints]]\nname='tilt'\nid=2\naxis='tilt'\n"
        "min_deg=-60.0\nmax_deg=85.0\n[[joints]]\nname='roll'\nid=3\naxis='roll'\nmin_deg=-30.0\nmax_deg=30.0\n"
    )
    q = Rig(three, start=(0.0, 0.0, 0.0))
    q.stick(roll=1.0)
    q.idle(0.1)
    assert q.s.target[2] == pytest.approx(MAX * 0.1, abs=1e-12)


@pytest.mark.parametrize("mode", ["arcball", "trackball", "rate", "euler"])
def test_rate_control_whatever_the_mapping_mode(mode: str) -> None:
    r = Rig()
    r.send(SetMapping(mode))
    r.stick(pan=-1.0)
    r.idle(0.1)
    assert r.s.target[0] == pytest.approx(-MAX * 0.1, abs=1e-12)


def test_a_streaming_device_that_falls_silent_stops_at_its_deadman() -> None:
    r = Rig()
    r.stick(pan=1.0)  # the last report: t_report = r.t
    t_last = r.t
    r.idle(0.19)
    assert r.s.rate == (MAX, 0.0, 0.0)
    assert r.s.target[0] == pytest.approx(MAX * (r.t - t_last), abs=1e-12)
    # the reader re-asserts a silent device's state; for a streaming one its old t_report still counts
    r.send(Deflection((1.0, 0.0, 0.0), t_last, r.t, True))
    r.idle(0.015)
    assert r.s.rate == (0.0, 0.0, 0.0)  # 0.2 s after the last report: stopped
    settles_without_reversal(r)


def test_a_change_only_device_held_still_keeps_turning_while_reasserted() -> None:
    r = Rig()
    r.stick(pan=1.0, streams=False)  # a report, then silence: the joystick is held still
    t_report = r.t
    for _ in range(50):  # the reader re-asserts it every 20 ms while the device is connected
        r.idle(0.02)
        r.send(Deflection((1.0, 0.0, 0.0), t_report, r.t, False))
    assert r.s.rate == (MAX, 0.0, 0.0)
    assert r.s.target[0] == pytest.approx(MAX * (r.t - t_report), abs=1e-9)
    r.idle(0.2)  # no re-assertion (the reader stalled): it stops 0.2 s after the last one
    assert r.s.rate == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(("reports", "streams", "runs"), [("stream", False, False), ("change", True, True)])
def test_axis_reports_forces_the_deadman_rule(reports: str, streams: bool, runs: bool) -> None:
    r = Rig(cfg(f"[mapping]\naxis_reports = {reports!r}\n"))
    r.stick(pan=1.0, streams=streams)
    t_report = r.t
    for _ in range(20):
        r.idle(0.02)
        r.send(Deflection((1.0, 0.0, 0.0), t_report, r.t, streams))
    assert (r.s.rate != (0.0, 0.0, 0.0)) is runs


def test_the_device_at_rest_leaves_commands_alone_and_deflected_overrides_them() -> None:
    r = Rig()
    r.send(Rate((0.5, 0.0, 0.0), r.t + 10.0))
    for _ in range(20):
        r.stick()  # a game pad streams its centred sticks all the time
    assert r.s.rate == (0.5, 0.0, 0.0) and not r.s.rate_by_device
    r.send(Goto(pan=1.0, speed=0.2))
    r.stick()
    assert r.s.target == (1.0, 0.0, 0.0) and r.s.speed_cap == 0.2
    r.stick(tilt=1.0)  # the local device always steers: the goto and its speed end
    assert r.s.speed_cap is None and r.s.rate == (0.0, MAX, 0.0) and r.s.rate_by_device
    r.stick()  # released: stops where it is
    assert r.s.rate == (0.0, 0.0, 0.0)
    settles_without_reversal(r)


def test_hold_fault_and_input_lost() -> None:
    r = Rig()
    r.send(SetHold(True))
    r.stick(pan=1.0)
    assert r.s.rate == (0.0, 0.0, 0.0)
    r.send(SetHold(False))
    r.stick(pan=1.0)
    r.idle(0.05)
    before = r.s.command
    r.send(Deflection((0.0, 0.0, 0.0), r.t, r.t), InputLost())  # the unplug's batch: centred, then lost
    assert r.s.rate == (0.0, 0.0, 0.0) and r.s.target == before and not r.s.input_ok  # stop, as a hold
    r.idle(0.5)
    assert r.s.command == r.s.target == before  # policy.input_lost = hold: it holds there
    f = Rig()
    f.send(Present((0.0, 0.0), faulted=frozenset({0})))
    f.stick(pan=1.0)
    assert f.s.rate == (0.0, 0.0, 0.0)


PROFILES = """
[mapping]
mode = "arcball"
[[input.profiles]]
match = "usage:gamepad"
mapping = { rate_max_deg_s = 45.0, axis_deadzone = 0.2 }
[[input.profiles]]
match = "054c:05c4"
mapping = { mode = "euler", axis_expo = 0.0 }
buttons = { 2 = "none" }
"""


def test_the_device_announced_picks_its_profile() -> None:
    p = cfg(PROFILES)
    r = Rig(p)
    r.stick(pan=0.5)
    assert r.s.rate[0] == pytest.approx(MAX * shaped(0.5), abs=1e-15)  # no device yet: [mapping]
    r.send(InputDevice(0x054C, 0x05C4, 0x01, 0x05))  # a DualShock 4: both profiles, in order
    assert r.s.mode == "euler"  # its profile's mode
    r.stick(pan=0.5)
    assert r.s.rate[0] == pytest.approx(45.0 * DEG * shaped(0.5, 0.2, 0.0), abs=1e-15)
    r.send(Motion(buttons=2, pressed=2))  # button 2 is "none" for it (home for the trackball)
    assert r.s.rate != (0.0, 0.0, 0.0)
    other = Rig(p)
    other.send(InputDevice(0x046D, 0xC216, 0x01, 0x05))  # another game pad: the usage profile only
    other.stick(pan=0.5)
    assert other.s.rate[0] == pytest.approx(45.0 * DEG * shaped(0.5, 0.2, 0.3), abs=1e-15)
    assert other.s.mode == "arcball"
    mouse = Rig(p)
    mouse.send(InputDevice(0x047D, 0x2041, 0x01, 0x02))
    assert mouse.p.for_device(mouse.s.device) is mouse.p  # no profile matches: the rig's own params


deflections = st.builds(
    lambda a, b, c, lag, streams: ("deflect", (a, b, c), lag, streams),
    st.floats(-1.0, 1.0),
    st.floats(-1.0, 1.0),
    st.floats(-1.0, 1.0),
    st.sampled_from([0.0, 0.001, 0.3]),
    st.booleans(),
)


@given(
    rig=rigs(),
    seq=st.lists(
        st.tuples(
            st.sampled_from([0.005, 0.0007, 0.013, 0.1, 2.0]),
            st.lists(st.one_of(events, deflections), max_size=3),
        ),
        max_size=80,
    ),
)
def test_any_deflections_keep_commands_in_bounds(
    rig: tuple[Params, tuple[float, ...]], seq: list[tuple[float, list[object]]]
) -> None:
    """Property: deflections mixed with every other event, on any rig: commands and targets within the
    limits, speed and acceleration bounds, nothing NaN or infinite."""
    from tests.control.test_step import Driver

    p, start = rig
    d = Driver(p, start)
    t = 0.0
    steps: list[tuple[float, list[object]]] = []
    for dt, evs in seq:
        t += dt
        steps.append((dt, [_event(e, d.t + t) for e in evs]))
    check_bounds(d, steps, tol=1e-12)


def _event(e: object, t: float) -> object:
    if isinstance(e, tuple) and e[0] == "deflect":
        _, stick, lag, streams = e
        return Deflection(stick, t - lag, t, streams)
    return e
