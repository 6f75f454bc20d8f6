"""The pure control step: default feel, gains, mappings, drag rules, buttons, limits, input loss."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bridge.config import MAPPING_MODES, Config, MappingConfig, parse_config
from bridge.control.events import (
    ClearHold,
    Forget,
    Goto,
    Home,
    InputLost,
    InputResumed,
    Motion,
    Pointer,
    Present,
    Recall,
    SetHold,
    SetMapping,
    Store,
)
from bridge.control.kinematics import Limits, forward, joints_of, quat_from_joints
from bridge.control.params import MappingParams, Params, params_from_config
from bridge.control.step import State, initial_state, step
from bridge.rotation.balls import arcball, camera_delta, project_sphere, trackball
from bridge.rotation.gimbal import JointLimits, pan_tilt_from_quat, quat_from_pan_tilt
from bridge.rotation.quaternion import multiply

DEG = math.pi / 180.0


class Driver:
    """Steps the pure control step with a 200 Hz clock."""

    def __init__(self, params: Params, start: tuple[float, ...] = (0.0, 0.0)) -> None:
        self.p = params
        self.t = 0.0
        self.s: State = initial_state(params)
        self.s, self.cmd = step(self.s, [Present(start)], 0.0, params)

    def send(self, *events: object, dt: float = 0.005) -> None:
        self.t += dt
        self.s, self.cmd = step(self.s, list(events), self.t, self.p)

    def idle(self, seconds: float) -> None:
        for _ in range(round(seconds / 0.005)):
            self.send()

    def roll(self, dx: int, dy: int, reports: int = 1, **kw: int) -> None:
        for _ in range(reports):
            self.send(Motion(counts=((dx, dy),), **kw))

    @property
    def target_deg(self) -> tuple[float, float]:
        return (self.s.target[0] / DEG, self.s.target[1] / DEG)


def params(**mapping: object) -> Params:
    cfg = Config()
    if mapping:
        cfg = dataclasses.replace(cfg, mapping=dataclasses.replace(MappingConfig(), **mapping))
    return params_from_config(cfg)


def test_default_feel_right_pans_right_up_tilts_up_an_inch_is_10_to_60_deg() -> None:
    d = Driver(params())
    d.roll(120, 0, reports=10)  # 1200 counts right
    pan, tilt = d.target_deg
    assert -60.0 <= pan <= -10.0
    assert tilt == pytest.approx(0.0, abs=1e-9)
    d.idle(0.5)  # the drag ends
    d.roll(0, -120, reports=10)  # 1200 counts away from you: cursor up
    pan2, tilt2 = d.target_deg
    assert pan2 == pytest.approx(pan, abs=1e-9)
    assert 10.0 <= tilt2 <= 60.0


def test_the_arcball_target_is_the_rotation_core_formula() -> None:
    # the lecture's arcball: the eye frame (q0 * d); the default on a pan-tilt head is the level frame
    d = Driver(params(frame="eye"))
    d.roll(50, -30, reports=8)  # one drag: cursor (400, 240) counts = (0.1, 0.06) ball units
    expected = multiply(
        (1.0, 0.0, 0.0, 0.0), camera_delta(arcball(project_sphere(0.0, 0.0), project_sphere(0.1, 0.06)))
    )
    pan, tilt = pan_tilt_from_quat(expected)
    assert d.s.target[0] == pytest.approx(pan, abs=1e-12)
    assert d.s.target[1] == pytest.approx(tilt, abs=1e-12)


def test_the_level_arcball_pans_by_the_yaw_part_and_tilts_by_the_pitch_part() -> None:
    # the default on a pan-tilt head: the same arcball rotation d, its rotation vector's part about the
    # camera's up axis turned about world up, its part about the camera's left axis about that axis
    assert params().mapping_context.frame == "level"
    d = Driver(params())
    d.roll(50, -30, reports=8)
    w, x, y, z = camera_delta(arcball(project_sphere(0.0, 0.0), project_sphere(0.1, 0.06)))
    k = 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), w) / math.sqrt(x * x + y * y + z * z)
    assert d.s.target[0] == pytest.approx(k * z, abs=1e-12)  # pan += yaw (cursor right: negative)
    assert d.s.target[1] == pytest.approx(-k * y, abs=1e-12)  # tilt -= pitch about +y (cursor up: up)
    assert d.s.target[0] < 0.0 < d.s.target[1]


def test_arcball_is_path_independent_within_a_drag() -> None:
    a, b = Driver(params()), Driver(params())
    a.roll(100, 0, reports=6)
    a.roll(0, -80, reports=5)
    b.roll(0, -80, reports=5)
    b.roll(100, 0, reports=6)
    assert a.s.target == pytest.approx(b.s.target, abs=1e-12)
    # and the trackball is not: the same two paths end apart
    c, e = Driver(params(mode="trackball")), Driver(params(mode="trackball"))
    c.roll(400, 0, reports=6)
    c.roll(0, -400, reports=6)
    e.roll(0, -400, reports=6)
    e.roll(400, 0, reports=6)
    assert max(abs(x - y) for x, y in zip(c.s.target, e.s.target, strict=True)) > 1e-3


def test_deadband_passes_five_counts() -> None:
    d = Driver(params())
    d.roll(5, 0)
    assert d.s.target[0] < 0.0
    e = Driver(params())
    e.roll(1, 1)  # the default deadband (1) drops single-count jitter
    assert e.s.target == (0.0, 0.0, 0.0)


def test_drag_ends_after_idle_and_the_next_starts_at_the_centre() -> None:
    d = Driver(params())
    d.roll(100, 0)
    assert d.s.cursor.dragging
    d.idle(0.29)
    assert d.s.cursor.dragging
    d.idle(0.02)
    assert not d.s.cursor.dragging and d.s.cursor.pos == (0.0, 0.0)


def test_button_drag_mode_steers_only_while_held() -> None:
    p = dataclasses.replace(params(drag="button"), buttons={1: ("drag", "")})
    d = Driver(p)
    d.roll(100, 0, reports=3)
    assert d.s.target == (0.0, 0.0, 0.0)
    d.send(Motion(counts=((100, 0),), buttons=1, pressed=1))
    d.roll(100, 0, reports=2, buttons=1)
    assert d.s.target[0] < 0.0
    d.send(Motion(buttons=0, released=1))
    assert not d.s.cursor.dragging


def test_limit_hit_reverses_at_once() -> None:
    d = Driver(params())
    d.roll(127, 0, reports=300)
    assert d.target_deg[0] == pytest.approx(-170.0, abs=1e-9)
    d.roll(-40, 0)
    assert d.target_deg[0] > -169.5


def test_invert_and_grab_world() -> None:
    for kw, sign in (({"invert_x": True}, 1.0), ({"grab_world": True}, 1.0), ({}, -1.0)):
        d = Driver(params(**kw))
        d.roll(120, 0, reports=5)
        assert math.copysign(1.0, d.s.target[0]) == sign, kw
    d = Driver(params(invert_y=True))
    d.roll(0, -120, reports=5)
    assert d.s.target[1] < 0.0


def test_fine_and_coarse_gain() -> None:
    base = Driver(params())
    base.roll(60, 0, reports=2)
    fine = Driver(params())
    fine.send(Motion(buttons=1, pressed=1))  # default button 1: fine
    fine.roll(60, 0, reports=2, buttons=1)
    assert abs(fine.s.target[0]) == pytest.approx(abs(base.s.target[0]) * 0.25, rel=1e-3)


def test_rate_mapping_is_a_spring_loaded_stick() -> None:
    d = Driver(params(mode="rate"))
    d.roll(400, 0)  # stick 0.1 right
    d.idle(0.2)
    assert d.s.target[0] < 0.0  # turning right
    d.idle(1.5)  # the stick springs back: the turn stops
    stopped = d.s.target[0]
    d.idle(0.5)
    assert d.s.target[0] == pytest.approx(stopped, abs=1e-6)


def test_euler_mapping_turns_about_the_held_axis_or_directly() -> None:
    p = dataclasses.replace(params(mode="euler"), buttons={3: ("euler", "z")})
    d = Driver(p)
    d.roll(100, -100, reports=4)  # no axis: direct pan right, tilt up
    pan, tilt = d.target_deg
    assert pan < 0.0 and tilt > 0.0
    d.send(Motion(buttons=4, pressed=4))
    d.roll(100, -100, reports=4, buttons=4)  # about world z: pan only
    assert d.target_deg[1] == pytest.approx(tilt, abs=1e-9)
    assert d.target_deg[0] < pan


def test_buttons_home_store_recall_hold_and_mappings() -> None:
    d = Driver(params(), start=(0.5, 0.2))
    d.send(Motion(buttons=8, pressed=8, released=8))  # button 4 click: store:a
    assert d.s.presets["a"] == (0.5, 0.2, 0.0)
    d.send(Motion(buttons=2, pressed=2))  # button 2: home
    assert d.s.target == (0.0, 0.0, 0.0)
    d.idle(2.0)
    assert d.s.command == (0.0, 0.0, 0.0)
    d.send(Motion(buttons=16, pressed=16))  # button 5: recall:a
    assert d.s.target == (0.5, 0.2, 0.0)
    d.send(Motion(buttons=4, pressed=4))  # button 3: hold toggle
    held = d.s.target
    assert d.s.hold
    d.idle(0.5)  # the command brakes (within its bound) onto the held target
    assert d.s.command == held
    d.roll(120, 0, reports=3, buttons=4)
    assert d.s.target == held  # the ball does nothing while held
    d.send(SetHold(False))
    d.send(SetMapping("next"))
    assert d.s.mode == "trackball"
    d.send(Recall("nope"))  # an unknown preset moves nothing
    assert d.s.target == held
    d.send(Forget("a"))  # forgotten: a recall of it moves nothing; forgetting it again changes nothing
    d.send(Forget("a"))
    assert "a" not in d.s.presets
    d.send(Recall("a"))
    assert d.s.target == held


def test_wheel_actions() -> None:
    p = dataclasses.replace(params(), wheel={"up": ("mapping", "rate"), "down": ("home", "")})
    d = Driver(p, start=(0.3, 0.0))
    d.send(Motion(wheel=1))
    assert d.s.mode == "rate"
    d.send(Motion(wheel=-1))
    assert d.s.target == (0.0, 0.0, 0.0)


def test_input_lost_holds_and_neutral_goes_home_after_the_timeout() -> None:
    d = Driver(params(), start=(0.4, 0.1))
    d.roll(120, 0, reports=3)
    before = d.s.command
    d.send(InputLost())
    assert not d.s.input_ok and not d.s.cursor.dragging
    assert d.s.target == before  # stop where the command was: no stale drag goes on
    d.idle(0.5)
    assert d.s.command == before
    p = dataclasses.replace(params(), input_lost="neutral", input_lost_timeout_s=0.5)
    n = Driver(p, start=(0.4, 0.1))
    n.send(InputLost())
    n.idle(0.49)
    assert n.s.target == (0.4, 0.1, 0.0)
    n.idle(0.02)
    assert n.s.target == (0.0, 0.0, 0.0)
    n.send(InputResumed())
    assert n.s.input_ok


def test_fault_hold_and_clear() -> None:
    d = Driver(params())
    d.send(Present((0.0, 0.0), faulted=frozenset({1})))
    assert d.s.fault_hold
    d.roll(120, 0, reports=2)
    d.send(Goto(pan=0.3))
    assert d.s.target == (0.0, 0.0, 0.0)
    d.send(Present((0.0, 0.0)))
    d.send(ClearHold())
    assert not d.s.fault_hold
    d.send(Goto(pan=0.3))
    assert d.s.target == (0.3, 0.0, 0.0)


def test_goto_quaternion_and_home_glide_never_snaps() -> None:
    d = Driver(params())
    d.send(Goto(q=quat_from_pan_tilt(1.0, 0.5)))
    assert d.s.target == pytest.approx((1.0, 0.5, 0.0), abs=1e-12)
    step_deg = math.hypot(*d.s.command) / DEG
    # one tick at the acceleration bound: v = a dt, moved v dt
    assert step_deg == pytest.approx(1440.0 * 0.005**2, rel=1e-9)
    d.send(Home())
    d.idle(3.0)
    assert d.s.command == (0.0, 0.0, 0.0)


def test_pointer_drag_is_the_same_arcball_as_counts() -> None:
    a, b = Driver(params()), Driver(params())
    a.send(Pointer("down", 0.0, 0.0))
    a.send(Pointer("move", 0.15, 0.05))
    b.roll(60, -20, reports=10)  # 600, -200 counts = (0.15, 0.05) ball units
    assert a.s.target == pytest.approx(b.s.target, abs=1e-12)
    a.send(Pointer("up"))
    assert not a.s.cursor.dragging


def test_roll_rig_kinematics_round_trip() -> None:
    for j in ((0.3, 0.2, 0.1), (-2.0, -0.5, 0.7), (3.0, 1.2, -1.0)):
        q = quat_from_joints(j)
        assert joints_of(q, (j[0], 0.0, 0.0)) == pytest.approx(j, abs=1e-12)
        fx, fy, fz = forward(q)
        assert (fz, math.atan2(fy, fx)) == pytest.approx((math.sin(j[1]), j[0]), abs=1e-12)


def test_roll_rig_steps_and_projects_roll_within_limits() -> None:
    cfg = parse_config(
        "[[joints]]\nname='pan'\nid=1\naxis='pan'\n[[joints]]\nname='tilt'\nid=2\naxis='tilt'\n"
        "min_deg=-60.0\nmax_deg=85.0\n[[joints]]\nname='roll'\nid=3\naxis='roll'\nmin_deg=-30.0\nmax_deg=30.0\n",
        "roll.toml",
    )
    p = params_from_config(cfg)
    d = Driver(p, start=(0.0, 0.0, 0.0))
    d.send(Goto(q=quat_from_joints((0.2, 0.1, 0.4))))
    assert d.s.target == pytest.approx((0.2, 0.1, 0.4), abs=1e-12)
    d.send(Goto(q=quat_from_joints((0.2, 0.1, 1.0))))  # roll beyond 30 deg: held at the limit
    assert d.s.target[2] == pytest.approx(30 * DEG, abs=1e-12)
    d.idle(2.0)
    assert d.cmd.goals == pytest.approx((0.2, 0.1, 30 * DEG), abs=1e-12)


events = st.one_of(
    st.builds(
        lambda dx, dy, b: Motion(counts=((dx, dy),), buttons=b, pressed=b),
        st.integers(-2047, 2047),
        st.integers(-2047, 2047),
        st.integers(0, 31),
    ),
    st.builds(Goto, pan=st.floats(-2.9, 2.9), tilt=st.floats(-1.0, 1.4)),
    st.just(Home()),
    st.just(InputLost()),
    st.just(InputResumed()),
    st.builds(Pointer, st.sampled_from(["down", "move", "up"]), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
    st.builds(SetMapping, st.sampled_from(["arcball", "trackball", "rate", "euler", "next"])),
    st.builds(Store, st.sampled_from(["a", "b"])),
    st.builds(Recall, st.sampled_from(["a", "b"])),
    st.builds(Forget, st.sampled_from(["a", "b"])),
    st.builds(SetHold, st.sampled_from([None, True, False])),
)


@given(
    seq=st.lists(
        st.tuples(st.sampled_from([0.005, 0.0007, 0.013, 0.1]), st.lists(events, max_size=3)), max_size=120
    )
)
def test_any_events_keep_commands_in_bounds(seq: list[tuple[float, list[object]]]) -> None:
    """Property: whatever comes in, every command is within the limits, the speed and acceleration
    bounds hold, and nothing is NaN or infinite."""
    check_bounds(Driver(params()), seq)


def check_bounds(d: Driver, seq: list[tuple[float, list[object]]], tol: float = 0.0) -> None:
    """Send ``seq`` (clock steps and their events); after each step: command and target within the
    limits (``tol`` rad), the speed and acceleration bounds, nothing NaN or infinite."""
    p = d.p
    lo, hi = p.limits.lo, p.limits.hi
    prev = d.s.velocity
    for dt, evs in seq:
        d.send(*evs, dt=dt)
        c, v = d.s.command, d.s.velocity
        assert all(math.isfinite(x) for x in (*c, *v, *d.s.target))
        assert all(a - tol <= x <= b + tol for x, a, b in zip(c, lo, hi, strict=True)), (c, lo, hi)
        assert all(a - tol <= x <= b + tol for x, a, b in zip(d.s.target, lo, hi, strict=True))
        assert math.hypot(*v) <= p.max_speed * (1 + 1e-12)
        dv = math.hypot(*(a - b for a, b in zip(v, prev, strict=True)))
        assert dv <= p.max_accel * dt * (1 + 1e-9) + 1e-15
        prev = v


def test_trackball_mapping_uses_the_gortler_rotation() -> None:
    d = Driver(params(mode="trackball"))
    d.roll(200, 0)
    expected = camera_delta(trackball(project_sphere(0.0, 0.0), project_sphere(0.05, 0.0)))
    assert d.s.target[0] == pytest.approx(pan_tilt_from_quat(expected)[0], abs=1e-12)


def test_a_held_pointer_drag_does_not_end_on_idle() -> None:
    d = Driver(params())
    d.send(Pointer("down", 0.0, 0.0))
    d.send(Pointer("move", 0.1, 0.0))
    d.idle(1.0)  # the button is still down: the drag goes on
    assert d.s.cursor.dragging
    d.send(Pointer("move", 0.2, 0.0))
    expected = pan_tilt_from_quat(camera_delta(arcball(project_sphere(0.0, 0.0), project_sphere(0.2, 0.0))))[
        0
    ]
    assert d.s.target[0] == pytest.approx(expected, abs=1e-12)
    d.send(Pointer("up"))
    assert not d.s.cursor.dragging


def test_the_quiet_tick_is_the_general_step(monkeypatch: pytest.MonkeyPatch) -> None:
    """At rest with only readings to take, step() skips the mappings and the follower: same result."""
    import bridge.control.step as step_module

    for start, events in [
        ((0.3, 0.1), [Present((0.31, 0.1))]),
        ((0.0, 0.0), [Present((0.0, 0.0)), Present((0.001, -0.002))]),
        ((-1.0, 0.5), []),
    ]:
        d = Driver(params(), start=start)
        d.idle(0.5)
        assert step_module._quiet(d.s, events, d.p)
        fast = step(d.s, events, d.t + 0.005, d.p)
        monkeypatch.setattr(step_module, "_quiet", lambda *a: False)
        general = step(d.s, events, d.t + 0.005, d.p)
        monkeypatch.undo()
        assert fast[1] == general[1]
        assert dataclasses.asdict(fast[0]) == dataclasses.asdict(general[0])


def test_the_state_clone_copies_every_field() -> None:
    from bridge.control.step import _clone

    d = Driver(params(), start=(0.2, 0.1))
    d.roll(50, 0, reports=2)
    copy = _clone(d.s)
    assert copy is not d.s
    for f in dataclasses.fields(State):
        assert getattr(copy, f.name) is getattr(d.s, f.name), f.name


@st.composite
def rigs(draw: st.DrawFn) -> tuple[Params, tuple[float, ...]]:
    """A rig's step parameters (limits, with or without roll and pan over more than a turn; speed,
    acceleration, mapping, home, presets) and the servos' position at start (sometimes outside the
    limits: a head moved by hand while the daemon was down)."""
    pan_lo = draw(st.floats(-300.0, 0.0))
    pan_hi = draw(st.floats(0.0, 300.0))
    tilt_lo = draw(st.floats(-90.0, 0.0))
    tilt_hi = draw(st.floats(0.0, 90.0))
    roll = draw(st.one_of(st.just((0.0, 0.0)), st.tuples(st.floats(-90.0, 0.0), st.floats(0.0, 90.0))))
    limits = Limits(
        JointLimits(pan_lo * DEG, pan_hi * DEG, tilt_lo * DEG, tilt_hi * DEG), roll[0] * DEG, roll[1] * DEG
    )
    mapping = MappingParams(
        mode=draw(st.sampled_from(MAPPING_MODES)),
        drag=draw(st.sampled_from(["idle", "button"])),
        counts_per_unit=draw(st.floats(50.0, 20000.0)),
        curve=draw(st.floats(1.0, 3.0)),
        grab_world=draw(st.booleans()),
    )
    p = dataclasses.replace(
        params(),
        axes=("pan", "tilt", "roll") if roll[1] > roll[0] else ("pan", "tilt"),
        limits=limits,
        max_speed=draw(st.floats(5.0, 720.0)) * DEG,
        max_accel=draw(st.floats(20.0, 20000.0)) * DEG,
        home=limits.clamp((draw(st.floats(-3.0, 3.0)), draw(st.floats(-1.6, 1.6)), 0.0)),
        home_at_start=draw(st.booleans()),
        mapping=mapping,
        presets={"a": limits.clamp((1.0, 0.5, 0.2)), "b": limits.clamp((-2.5, -0.7, -0.3))},
        input_lost=draw(st.sampled_from(["hold", "neutral"])),
    )
    n = len(p.axes)
    start = tuple(draw(st.floats(-4.0, 4.0)) if i != 1 else draw(st.floats(-1.6, 1.6)) for i in range(n))
    return p, start


@given(
    rig=rigs(),
    seq=st.lists(
        st.tuples(st.sampled_from([0.005, 0.0007, 0.013, 0.1, 2.0]), st.lists(events, max_size=3)),
        max_size=80,
    ),
)
def test_any_rig_limits_and_events_keep_commands_in_bounds(
    rig: tuple[Params, tuple[float, ...]], seq: list[tuple[float, list[object]]]
) -> None:
    """Property over the rig too: any limits, bounds, mapping and start position; whatever comes in,
    every command and target is within the limits, the speed and acceleration bounds hold, and nothing
    is NaN or infinite."""
    p, start = rig
    check_bounds(Driver(p, start), seq, tol=1e-12)


def test_a_head_found_beyond_its_limits_starts_at_the_nearest_limit() -> None:
    # moved by hand to tilt 100 deg and pan -175 while the daemon was down (limits -170..170, -60..85)
    d = Driver(params(), start=(-175 * DEG, 100 * DEG))
    assert d.s.command == pytest.approx((-170 * DEG, 85 * DEG, 0.0), abs=1e-15)
    assert d.s.target == d.s.command
    assert d.cmd.goals == pytest.approx((-170 * DEG, 85 * DEG), abs=1e-15)
