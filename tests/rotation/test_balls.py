"""Virtual balls: viewport, projections, arcball, trackball, constraint axes, eye -> camera frame."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from bridge.rotation import quaternion as qt
from bridge.rotation.balls import (
    EYE_TO_CAMERA,
    EYE_TO_CAMERA_MATRIX,
    arcball,
    camera_delta,
    constrain_to_axis,
    eye_to_camera,
    nearest_constraint_axis,
    project_bell,
    project_sphere,
    trackball,
    viewport_to_ball,
)
from bridge.rotation.gimbal import pan_tilt_from_quat, quat_from_pan_tilt

EPS = 2.0**-52
PI = math.pi
CENTRE = (0.0, 0.0, 1.0)

Projection = Callable[[float, float], qt.Vec3]
Mapping = Callable[[Sequence[float], Sequence[float]], qt.Quat]

cursor = st.tuples(st.floats(-1.6, 1.6), st.floats(-1.6, 1.6))
projections = st.sampled_from([project_sphere, project_bell])


def deg(q: qt.QuatIn, r: qt.QuatIn = qt.IDENTITY) -> float:
    return math.degrees(qt.angle_between(q, r))


def unit(v: Sequence[float]) -> tuple[float, ...]:
    n = math.hypot(*v)
    return tuple(c / n for c in v)


def close(a: Sequence[float], b: Sequence[float], tol: float) -> bool:
    return max(abs(x - y) for x, y in zip(a, b, strict=True)) <= tol


def circle(cx: float, cy: float, r: float, n: int) -> list[tuple[float, float]]:
    return [(cx + r * math.cos(2 * PI * i / n), cy + r * math.sin(2 * PI * i / n)) for i in range(n + 1)]


def compose(mapping: Mapping, points: Sequence[qt.Vec3]) -> qt.Quat:
    """Incremental composition, one ball rotation per cursor event (eye side)."""
    q: qt.Quat = qt.IDENTITY
    for a, b in itertools.pairwise(points):
        q = qt.normalize(qt.multiply(mapping(a, b), q))
    return q


# --- viewport -------------------------------------------------------------------------------------------


def test_viewport_centre_corners_and_y_flip() -> None:
    assert viewport_to_ball(400.0, 300.0, 800.0, 600.0) == (0.0, 0.0)
    # screen y grows downward; ball y grows upward
    assert viewport_to_ball(400.0, 0.0, 800.0, 600.0) == (0.0, 1.0)
    assert viewport_to_ball(400.0, 600.0, 800.0, 600.0) == (0.0, -1.0)
    # isotropic: the ball radius is min(w, h)/2 = 300 px in both directions
    assert viewport_to_ball(700.0, 300.0, 800.0, 600.0) == (1.0, 0.0)
    assert viewport_to_ball(800.0, 300.0, 800.0, 600.0) == (4.0 / 3.0, 0.0)
    assert viewport_to_ball(100.0, 300.0, 800.0, 600.0) == (-1.0, 0.0)
    # a portrait viewport: the width is the shorter side
    assert viewport_to_ball(300.0, 0.0, 600.0, 800.0) == (0.0, 400.0 / 300.0)


def test_viewport_radius_scales_the_ball() -> None:
    # Shoemake's demo: radius 0.75 of the half-size
    assert viewport_to_ball(400.0 + 225.0, 300.0 - 225.0, 800.0, 600.0, radius=0.75) == (1.0, 1.0)


def test_viewport_batch_matches_scalar() -> None:
    px = np.array([0.0, 123.5, 800.0])
    py = np.array([600.0, 17.25, 0.0])
    X, Y = viewport_to_ball(px, py, 800.0, 600.0, radius=0.8)
    for i in range(3):
        assert (X[i], Y[i]) == viewport_to_ball(float(px[i]), float(py[i]), 800.0, 600.0, radius=0.8)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"width": 0.0}, "width must be a positive finite number, got 0.0"),
        ({"height": -3.0}, "height must be a positive finite number, got -3.0"),
        ({"radius": math.nan}, "radius must be a positive finite number, got nan"),
    ],
)
def test_viewport_rejects_bad_sizes(kwargs: dict[str, float], message: str) -> None:
    args = {"width": 800.0, "height": 600.0, "radius": 1.0} | kwargs
    with pytest.raises(ValueError, match=f"^{message}$"):
        viewport_to_ball(1.0, 1.0, args["width"], args["height"], args["radius"])


# --- projections ----------------------------------------------------------------------------------------


def test_project_sphere_inside_and_rim() -> None:
    assert project_sphere(0.0, 0.0) == (0.0, 0.0, 1.0)
    assert project_sphere(0.6, 0.0) == (0.6, 0.0, 0.8)
    assert project_sphere(1.0, 0.0) == (1.0, 0.0, 0.0)
    assert project_sphere(3.0, -4.0) == (0.6, -0.8, 0.0)


def test_project_bell_sphere_then_hyperbolic_sheet() -> None:
    assert project_bell(0.0, 0.0) == (0.0, 0.0, 1.0)
    assert project_bell(0.6, 0.0) == (0.6, 0.0, 0.8)
    h = math.sqrt(0.5)
    # the two pieces meet at d = 1/sqrt 2 with z = 1/sqrt 2 (45 deg)
    z_sphere = project_bell(h, 0.0)[2]
    z_sheet = project_bell(math.nextafter(h, 2.0), 0.0)[2]
    assert abs(z_sphere - h) <= EPS and abs(z_sheet - h) <= EPS
    assert project_bell(2.0, 0.0) == (2.0, 0.0, 0.25)
    assert project_bell(3.0, 4.0) == (3.0, 4.0, 0.1)


@settings(max_examples=100)
@given(cursor)
def test_projection_batch_matches_scalar(xy: tuple[float, float]) -> None:
    for proj in (project_sphere, project_bell):
        single = proj(*xy)
        batch = proj(np.array([xy[0]]), np.array([xy[1]]))[0]
        np.testing.assert_allclose(batch, single, rtol=0, atol=EPS)
    assert abs(math.hypot(*project_sphere(*xy)) - 1.0) <= 2 * EPS


# --- arcball --------------------------------------------------------------------------------------------


def test_arcball_doubles_the_arc_angle() -> None:
    # centre to rim is a quarter arc: the arcball turns 180 deg, about eye +y for a drag to the right
    q = arcball(CENTRE, project_sphere(1.0, 0.0))
    assert close(q, (0.0, 0.0, 1.0, 0.0), EPS)
    assert deg(q) == 180.0
    # edge to opposite edge: a full turn (-identity)
    assert close(arcball(project_sphere(-1.0, 0.0), project_sphere(1.0, 0.0)), (-1.0, 0.0, 0.0, 0.0), EPS)


@settings(max_examples=200)
@given(cursor, cursor, projections)
def test_arcball_reflects_u0_about_u1_and_is_unit(
    a: tuple[float, float], b: tuple[float, float], proj: Projection
) -> None:
    p0, p1 = proj(*a), proj(*b)
    q = arcball(p0, p1)
    assert abs(qt.norm(q) - 1.0) <= 2 * EPS
    u0, u1 = unit(p0), unit(p1)
    # rotating u0 by twice the arc in the plane of u0, u1 is the reflection of u0 about u1
    c = sum(x * y for x, y in zip(u0, u1, strict=True))
    assert close(qt.rotate(q, u0), [2 * c * y - x for x, y in zip(u0, u1, strict=True)], 8 * EPS)


@settings(max_examples=200)
@given(cursor, cursor, cursor, projections)
def test_arcball_two_drags_equal_one(
    a: tuple[float, float], b: tuple[float, float], c: tuple[float, float], proj: Projection
) -> None:
    p0, p1, p2 = proj(*a), proj(*b), proj(*c)
    two = qt.multiply(arcball(p1, p2), arcball(p0, p1))
    assert deg(two, arcball(p0, p2)) < 1e-11


@pytest.mark.parametrize(
    ("proj", "loop"),
    [
        (project_sphere, (0.2, 0.1, 0.3)),  # small circle inside the ball
        (project_sphere, (0.5, 0.0, 0.8)),  # crosses the rim: part of the loop is pure roll
        (project_bell, (0.2, 0.1, 0.3)),
        (project_bell, (0.3, 0.2, 0.9)),  # sphere and sheet
    ],
)
def test_arcball_closed_loop_residual_below_1e11_degrees(
    proj: Projection, loop: tuple[float, float, float]
) -> None:
    points = [proj(x, y) for x, y in circle(*loop, n=2000)]
    q = compose(arcball, points)
    assert deg(q) < 1e-11
    # the same loop applied on the camera side with the default feel comes back to the start pose
    q0 = quat_from_pan_tilt(0.4, 0.2)
    qc = q0
    for p, r in itertools.pairwise(points):
        qc = qt.normalize(qt.multiply(qc, camera_delta(arcball(p, r))))
    assert deg(qc, q0) < 1e-11


def test_arcball_two_drags_equal_one_on_the_camera_side() -> None:
    q0 = quat_from_pan_tilt(-1.0, 0.3)
    p0, p1, p2 = project_sphere(0.1, -0.2), project_sphere(0.5, 0.4), project_sphere(-0.3, 0.2)
    two = qt.multiply(qt.multiply(q0, camera_delta(arcball(p0, p1))), camera_delta(arcball(p1, p2)))
    one = qt.multiply(q0, camera_delta(arcball(p0, p2)))
    assert deg(two, one) < 1e-11


def test_arcball_batch_matches_scalar() -> None:
    rng = np.random.default_rng(11)
    P0 = project_bell(rng.uniform(-1.5, 1.5, 40), rng.uniform(-1.5, 1.5, 40))
    P1 = project_bell(rng.uniform(-1.5, 1.5, 40), rng.uniform(-1.5, 1.5, 40))
    for mapping in (arcball, trackball):
        Q = mapping(P0, P1)
        assert Q.shape == (40, 4)
        for i in range(40):
            np.testing.assert_allclose(Q[i], mapping(tuple(P0[i]), tuple(P1[i])), rtol=0, atol=2 * EPS)
    assert arcball(np.array(CENTRE), P1).shape == (40, 4)


def test_zero_ball_point_is_an_error() -> None:
    with pytest.raises(
        ValueError, match=r"^ball point p1 must be a non-zero finite vector, got \(0, 0, 0\)$"
    ):
        arcball(CENTRE, (0, 0, 0))
    with pytest.raises(ValueError, match="ball points p0 must be non-zero finite vectors"):
        trackball(np.zeros((2, 3)), np.ones((2, 3)))


# --- trackball ------------------------------------------------------------------------------------------


def test_trackball_single_angle_follows_the_cursor() -> None:
    q = trackball(CENTRE, project_sphere(1.0, 0.0))
    assert abs(deg(q) - 90.0) <= 1e-13
    for a, b in (((0.1, 0.2), (0.5, -0.3)), ((-0.9, 0.1), (2.0, 2.0))):
        p0, p1 = project_sphere(*a), project_sphere(*b)
        assert close(qt.rotate(trackball(p0, p1), p0), p1, 4 * EPS)


def test_trackball_antipodal_rim_points_roll_half_a_turn_about_the_view_axis() -> None:
    assert trackball(project_sphere(-2.0, 0.0), project_sphere(3.0, 0.0)) == (0.0, 0.0, 0.0, 1.0)
    q = trackball((0.0, 0.0, 1.0), (0.0, 0.0, -1.0))
    assert close(q, (0.0, 0.0, 1.0, 0.0), EPS)
    batch = trackball(
        np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    )
    np.testing.assert_allclose(batch, [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0]], rtol=0, atol=EPS)


def test_trackball_is_path_dependent() -> None:
    points = [project_sphere(x, y) for x, y in circle(0.2, 0.1, 0.3, n=2000)]
    residual = deg(compose(trackball, points))
    assert residual > 10.0  # measured 17.07 deg: a closed cursor loop leaves the ball turned
    p0, p1, p2 = project_sphere(0.0, 0.0), project_sphere(0.6, 0.0), project_sphere(0.6, 0.6)
    two = qt.multiply(trackball(p1, p2), trackball(p0, p1))
    assert deg(two, trackball(p0, p2)) > 1.0
    # while the arcball over the same loop comes back
    assert deg(compose(arcball, points)) < 1e-11


@settings(max_examples=100)
@given(cursor, cursor, projections)
@example((1.0, 0.0), (-1.5, 0.0078125), project_sphere)  # nearly antipodal: 1 + u0 . u1 cancelled
def test_trackball_is_unit_and_half_the_arcball_angle(
    a: tuple[float, float], b: tuple[float, float], proj: Projection
) -> None:
    p0, p1 = proj(*a), proj(*b)
    qt_ = trackball(p0, p1)
    assert abs(qt.norm(qt_) - 1.0) <= 2 * EPS
    # same axis, half the angle: the arcball is the trackball applied twice
    assert deg(qt.multiply(qt_, qt_), arcball(p0, p1)) < 1e-12


# --- gains ----------------------------------------------------------------------------------------------


def straight_drag(proj: Projection, mapping: Mapping, end: float, n: int = 1000) -> float:
    points = [proj(end * i / n, 0.0) for i in range(n + 1)]
    return deg(compose(mapping, points))


def test_gains_centre_to_rim() -> None:
    # documented in docs/rotation-balls.md
    assert abs(straight_drag(project_sphere, arcball, 1.0) - 180.0) <= 1e-9
    assert abs(straight_drag(project_sphere, trackball, 1.0) - 90.0) <= 1e-9
    bell_arc = 2 * math.degrees(math.atan2(1.0, 0.5))  # the sheet point (1, 0, 1/2)
    assert abs(bell_arc - 126.86989764584402) <= 1e-12
    assert abs(straight_drag(project_bell, arcball, 1.0) - bell_arc) <= 1e-9
    assert abs(straight_drag(project_bell, trackball, 1.0) - bell_arc / 2) <= 1e-9
    # near the centre: 2 rad (arcball) and 1 rad (trackball) per ball unit
    assert abs(deg(arcball(CENTRE, project_sphere(1e-4, 0.0))) - math.degrees(2e-4)) <= 1e-9
    assert abs(deg(trackball(CENTRE, project_sphere(1e-4, 0.0))) - math.degrees(1e-4)) <= 1e-9
    # far out on the sheet the arcball approaches 180 deg, the rim-projected sphere stays at 180
    assert 179.0 < straight_drag(project_bell, arcball, 60.0) < 180.0
    assert abs(straight_drag(project_sphere, arcball, 3.0) - 180.0) <= 1e-9


# --- constraint axes ------------------------------------------------------------------------------------


def test_constrain_to_axis_projects_normalizes_and_flips_to_the_front() -> None:
    assert close(constrain_to_axis((0.6, 0.0, 0.8), (0.0, 1.0, 0.0)), (0.6, 0.0, 0.8), EPS)
    assert close(constrain_to_axis((0.3, 0.5, 0.4), (0.0, 2.0, 0.0)), (0.6, 0.0, 0.8), EPS)
    # a point behind (z < 0) after projection is flipped to z >= 0
    assert close(constrain_to_axis((0.6, 0.0, -0.8), (0.0, 1.0, 0.0)), (-0.6, 0.0, 0.8), EPS)
    # about the view axis: the constrained point is on the rim
    assert close(constrain_to_axis((0.3, 0.4, 0.866), (0.0, 0.0, 1.0)), (0.6, 0.8, 0.0), EPS)


def test_constrain_to_axis_degenerate_point_on_the_axis() -> None:
    assert constrain_to_axis((0.0, 0.0, 1.0), (0.0, 0.0, 1.0)) == (1.0, 0.0, 0.0)
    assert constrain_to_axis((0.0, 0.0, 1.0), (0.0, 0.0, -1.0)) == (1.0, 0.0, 0.0)
    assert close(constrain_to_axis((0.6, 0.0, 0.8), (0.6, 0.0, 0.8)), (0.0, 1.0, 0.0), EPS)
    with pytest.raises(ValueError, match="constraint axis must be a non-zero finite vector"):
        constrain_to_axis((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


@settings(max_examples=100)
@given(cursor, cursor, st.sampled_from([(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, -2.0, 0.5)]))
@example((0.0, 0.0), (0.4375, -0.8125), (1.0, -2.0, 0.5))  # near the axis: one projection pass was not enough
def test_constrained_arcball_turns_about_the_axis_only(
    a: tuple[float, float], b: tuple[float, float], axis: qt.Vec3
) -> None:
    c0 = constrain_to_axis(project_sphere(*a), axis)
    c1 = constrain_to_axis(project_sphere(*b), axis)
    assert abs(math.hypot(*c0) - 1.0) <= 2 * EPS and c0[2] >= 0.0
    q = arcball(c0, c1)
    ua = unit(axis)
    v = q[1:]
    cross = (v[1] * ua[2] - v[2] * ua[1], v[2] * ua[0] - v[0] * ua[2], v[0] * ua[1] - v[1] * ua[0])
    assert max(abs(c) for c in cross) <= 8 * EPS
    batch = constrain_to_axis(np.array([project_sphere(*a), project_sphere(*b)]), axis)
    np.testing.assert_allclose(batch, [c0, c1], rtol=0, atol=2 * EPS)


def test_constrain_batch_degenerate_fallbacks() -> None:
    out = constrain_to_axis(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]]), np.array([0.0, 0.0, 1.0]))
    np.testing.assert_array_equal(out, [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    out = constrain_to_axis(np.array([[0.0, 0.5, 0.0]]), np.array([0.0, 1.0, 0.0]))
    np.testing.assert_array_equal(out, [[-1.0, 0.0, 0.0]])


def test_nearest_constraint_axis() -> None:
    camera_axes = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
    # a point straight right of the centre lies on the great circle normal to y: the y axis
    assert nearest_constraint_axis(project_sphere(0.5, 0.0), camera_axes) == 1
    assert nearest_constraint_axis(project_sphere(0.0, 0.5), camera_axes) == 0
    # near the rim the view axis wins
    assert nearest_constraint_axis(project_sphere(0.7, 0.69), camera_axes) == 2
    # ties go to the first axis
    assert nearest_constraint_axis(CENTRE, camera_axes[:2]) == 0
    with pytest.raises(ValueError, match="at least one axis"):
        nearest_constraint_axis(CENTRE, [])


# --- eye frame -> camera frame and the default feel -----------------------------------------------------


def test_eye_to_camera_is_the_fixed_change_of_axes() -> None:
    M = np.array(EYE_TO_CAMERA_MATRIX)
    assert np.linalg.det(M) == 1.0
    # screen right -> camera right (-y), screen up -> camera up (+z), toward the viewer -> backward (-x)
    for e, c in (((1, 0, 0), (0, -1, 0)), ((0, 1, 0), (0, 0, 1)), ((0, 0, 1), (-1, 0, 0))):
        assert close(qt.rotate(EYE_TO_CAMERA, e), c, 2 * EPS)
        assert tuple(M @ np.array(e, dtype=float)) == c
    rng = np.random.default_rng(2)
    for q in qt.normalize(rng.normal(size=(20, 4))):
        via_product = qt.multiply(EYE_TO_CAMERA, qt.multiply(tuple(q), qt.conjugate(EYE_TO_CAMERA)))
        assert close(eye_to_camera(tuple(q)), via_product, 4 * EPS)
        np.testing.assert_array_equal(eye_to_camera(q[None])[0], eye_to_camera(tuple(q)))
        np.testing.assert_array_equal(camera_delta(q[None])[0], camera_delta(tuple(q)))
        np.testing.assert_array_equal(camera_delta(q[None], grab_world=True)[0], eye_to_camera(tuple(q)))
        assert camera_delta(tuple(q)) == qt.conjugate(eye_to_camera(tuple(q)))


def drag_pixels(start: tuple[float, float], end: tuple[float, float], q0: qt.Quat, **kw: bool) -> qt.Quat:
    """Pixel drag (screen y down) in an 800x600 viewport -> camera-side update of q0."""
    p0 = project_sphere(*viewport_to_ball(*start, 800.0, 600.0))
    p1 = project_sphere(*viewport_to_ball(*end, 800.0, 600.0))
    return qt.multiply(q0, camera_delta(arcball(p0, p1), **kw))


def test_default_feel_cursor_right_pans_right_cursor_up_tilts_up() -> None:
    pan0, tilt0 = 0.3, 0.0
    q0 = quat_from_pan_tilt(pan0, tilt0)
    angle = 2 * math.asin(30.0 / 300.0)  # 30 px of a 300 px ball radius, doubled
    # cursor right (px grows): pan decreases (pan is positive toward +y, the left)
    pan, tilt = pan_tilt_from_quat(drag_pixels((400.0, 300.0), (430.0, 300.0), q0))
    assert abs(pan - (pan0 - angle)) <= 1e-15 and abs(tilt) <= 1e-16
    # cursor up (screen py shrinks): tilt grows
    pan, tilt = pan_tilt_from_quat(drag_pixels((400.0, 300.0), (400.0, 270.0), q0))
    assert abs(pan - pan0) <= 1e-15 and abs(tilt - angle) <= 1e-15
    # grab the world is the opposite
    pan, tilt = pan_tilt_from_quat(drag_pixels((400.0, 300.0), (430.0, 300.0), q0, grab_world=True))
    assert abs(pan - (pan0 + angle)) <= 1e-15
    pan, tilt = pan_tilt_from_quat(drag_pixels((400.0, 300.0), (400.0, 270.0), q0, grab_world=True))
    assert abs(tilt + angle) <= 1e-15


@settings(max_examples=100)
@given(st.floats(-PI, PI), st.floats(-1.2, 0.85), st.floats(1.0, 100.0))
def test_default_feel_holds_at_any_starting_pose(pan0: float, tilt0: float, px: float) -> None:
    q0 = quat_from_pan_tilt(pan0, tilt0)
    for mapping in (arcball, trackball):
        p0, p1 = CENTRE, project_sphere(px / 300.0, 0.0)
        pan, _ = pan_tilt_from_quat(qt.multiply(q0, camera_delta(mapping(p0, p1))))
        assert math.remainder(pan - pan0, 2 * PI) < 0.0  # pans right
        p1 = project_sphere(0.0, px / 300.0)
        pan, tilt = pan_tilt_from_quat(qt.multiply(q0, camera_delta(mapping(p0, p1))))
        assert tilt > tilt0  # tilts up (at most 0.68 rad here: never past the zenith)
        assert abs(math.remainder(pan - pan0, 2 * PI)) <= 1e-14
