"""The arcball's and trackball's frame (``mapping.frame``): level and eye, as properties (hypothesis).

eye (the lecture's arcball): ``q0 * d``, from a tilted view a horizontal sweep follows a great circle and
lowers the tilt. level: the rotation vector of ``d``, its part about the camera's up axis turned about
WORLD up and its part about the camera's left axis about that axis: ``pan' = pan + yaw``,
``tilt' = tilt - pitch``, the horizon kept. Both arcballs are absolute within a drag (path independent).
"""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bridge.config import Config, MappingConfig, parse_config
from bridge.control.events import Motion, Present
from bridge.control.kinematics import Limits, quat_from_joints
from bridge.control.mappings import arcball_drag, level_parts, turn
from bridge.control.params import Params, params_from_config
from bridge.control.step import initial_state, step
from bridge.rotation.balls import arcball, camera_delta, project_sphere
from bridge.rotation.gimbal import JointLimits, pan_tilt_from_quat
from bridge.rotation.quaternion import multiply, normalize

DEG = math.pi / 180.0
WIDE = Limits(JointLimits(-3.0, 3.0, -1.5, 1.5))
THREE_AXIS = (
    "[[joints]]\nname='pan'\nid=1\naxis='pan'\n[[joints]]\nname='tilt'\nid=2\naxis='tilt'\n"
    "min_deg=-60.0\nmax_deg=85.0\n[[joints]]\nname='roll'\nid=3\naxis='roll'\nmin_deg=-30.0\nmax_deg=30.0\n"
)

starts = st.tuples(st.floats(-1.5, 1.5), st.floats(-1.0, 1.0))
points = st.tuples(st.floats(-0.55, 0.55), st.floats(-0.55, 0.55))


def params(frame: str, mode: str = "arcball", text: str = "") -> Params:
    cfg = parse_config(text, "frames.toml") if text else Config()
    return params_from_config(
        dataclasses.replace(cfg, mapping=dataclasses.replace(MappingConfig(), frame=frame, mode=mode))
    )


def drive(p: Params, start: tuple[float, ...], counts: list[tuple[int, int]]) -> tuple[float, float, float]:
    """Counts through the step, one report each 5 ms (one drag)."""
    s = initial_state(p)
    s, _ = step(s, [Present(start)], 0.0, p)
    t = 0.0
    for c in counts:
        t += 0.005
        s, _ = step(s, [Motion(counts=(c,))], t, p)
    return s.target


def test_the_default_frame_is_level_on_a_pan_tilt_head_and_eye_with_a_roll_joint() -> None:
    assert params_from_config(Config()).mapping_context.frame == "level"
    assert params_from_config(parse_config(THREE_AXIS, "roll.toml")).mapping_context.frame == "eye"
    assert params("eye").mapping_context.frame == "eye"
    assert params("level", text=THREE_AXIS).mapping_context.frame == "level"


@given(start=starts, x=st.floats(-0.7, 0.7))
def test_level_a_horizontal_drag_pans_about_world_up_and_keeps_the_tilt(
    start: tuple[float, float], x: float
) -> None:
    q0 = quat_from_joints((*start, 0.0))
    (pan, tilt, _), clamped = arcball_drag(
        (0.0, 0.0), q0, (x, 0.0), (*start, 0.0), WIDE, "sphere", False, "level"
    )
    assert not clamped
    # the arcball's angle for a centre-to-x drag is 2 asin(|x|); cursor right pans right (negative)
    assert pan == pytest.approx(start[0] - 2.0 * math.asin(x), abs=1e-12)
    assert tilt == pytest.approx(start[1], abs=1e-12)


@given(start=st.tuples(st.floats(-1.5, 1.5), st.floats(-0.8, 0.8)), y=st.floats(-0.3, 0.3))
def test_level_a_vertical_drag_tilts_about_the_camera_right_axis_and_keeps_the_pan(
    start: tuple[float, float], y: float
) -> None:
    q0 = quat_from_joints((*start, 0.0))
    (pan, tilt, _), _ = arcball_drag((0.0, 0.0), q0, (0.0, y), (*start, 0.0), WIDE, "sphere", False, "level")
    assert pan == pytest.approx(start[0], abs=1e-12)
    assert tilt == pytest.approx(start[1] + 2.0 * math.asin(y), abs=1e-12)  # cursor up tilts up


@given(start=starts, p0=points, p1=points)
def test_level_is_the_yaw_and_pitch_parts_of_the_same_arcball_rotation(
    start: tuple[float, float], p0: tuple[float, float], p1: tuple[float, float]
) -> None:
    d = camera_delta(arcball(project_sphere(*p0), project_sphere(*p1)))
    yaw, pitch = level_parts(d)
    # the parts are the rotation vector's components: together no longer than the arcball's angle
    angle = 2.0 * math.atan2(math.hypot(d[1], d[2], d[3]), abs(d[0]))
    assert math.hypot(yaw, pitch) <= angle + 1e-12
    q = turn(quat_from_joints((*start, 0.0)), d, "level")
    pan, tilt = pan_tilt_from_quat(q)
    if abs(start[1] - pitch) < 1.5:  # not over the top
        assert tilt == pytest.approx(start[1] - pitch, abs=1e-9)
        assert math.remainder(pan - (start[0] + yaw), 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


@given(start=starts, p0=points, p1=points)
def test_eye_is_the_lectures_arcball(
    start: tuple[float, float], p0: tuple[float, float], p1: tuple[float, float]
) -> None:
    q0 = quat_from_joints((*start, 0.0))
    d = camera_delta(arcball(project_sphere(*p0), project_sphere(*p1)))
    assert turn(q0, d, "eye") == normalize(multiply(q0, d))


@settings(max_examples=40)
@given(
    frame=st.sampled_from(["level", "eye"]),
    start=st.tuples(st.floats(-1.5, 1.5), st.floats(-0.7, 1.1)),  # clear of the limits (a limit re-anchors)
    a=st.tuples(st.integers(-60, 60), st.integers(-60, 60)),
    b=st.tuples(st.integers(-60, 60), st.integers(-60, 60)),
)
def test_either_arcball_is_path_independent_within_a_drag(
    frame: str, start: tuple[float, float], a: tuple[int, int], b: tuple[int, int]
) -> None:
    p = params(frame)
    one = drive(p, start, [a] * 5 + [b] * 5)
    other = drive(p, start, [b] * 5 + [a] * 5)
    assert one == pytest.approx(other, abs=1e-12)


@settings(max_examples=40)
@given(
    frame=st.sampled_from(["level", "eye"]), tilt=st.floats(10 * DEG, 60 * DEG), reports=st.integers(20, 120)
)
def test_a_long_horizontal_sweep_keeps_the_horizon_only_in_the_level_frame(
    frame: str, tilt: float, reports: int
) -> None:
    """The demo's run: from a tilted view, a long horizontal sweep (re-anchoring at the rim, in both
    mappings): level keeps the tilt exactly; eye lowers it (the great circle), as the demo's plot did."""
    for mode in ("arcball", "trackball"):
        end = drive(params(frame, mode), (0.0, tilt), [(100, 0)] * reports)
        assert end[0] < -0.1  # it panned right
        if frame == "level":
            assert end[1] == pytest.approx(tilt, abs=1e-12)
        else:
            assert end[1] < tilt - 1e-3


def test_the_demo_sweep_in_both_frames() -> None:
    """bridge demo's motion: 60 reports of (40, -20), a pause, 120 of (100, 0). Level: the horizontal run
    keeps the tilt of the first sweep; eye: it falls to below 1 deg (26 -> 0.4 deg in the plot)."""
    for frame, kept in (("level", True), ("eye", False)):
        p = params(frame)
        s = initial_state(p)
        s, _ = step(s, [Present((0.0, 0.0))], 0.0, p)
        t = 0.0
        for _ in range(60):
            t += 0.01
            s, _ = step(s, [Motion(counts=((40, -20),))], t, p)
        t += 0.6
        s, _ = step(s, [], t, p)  # the drag ends
        after_first = s.target[1]
        for _ in range(120):
            t += 0.01
            s, _ = step(s, [Motion(counts=((100, 0),))], t, p)
        assert s.target[0] == pytest.approx(-170 * DEG, abs=1e-9)  # into the pan limit
        if kept:
            assert after_first == pytest.approx(37.7 * DEG, abs=0.1 * DEG)
            assert s.target[1] == pytest.approx(after_first, abs=1e-12)
        else:
            assert after_first == pytest.approx(26.5 * DEG, abs=0.1 * DEG)
            assert s.target[1] < 1.0 * DEG
