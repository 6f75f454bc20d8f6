"""The mappings from ball motion to a target orientation: arcball, trackball, rate and euler.

A trackball reports relative counts; the step keeps a virtual cursor in ball units (radius 1, y up),
moved by ``counts / counts_per_unit`` (times the fine/coarse factor and the curve). What the mappings do
with it (``docs/control.md``):

- ``arcball`` (Shoemake): within a drag the target is absolute, ``q0 * d(arcball(P(p0), P(c)))``, with
  ``p0``/``q0`` the cursor and orientation at drag start and ``d`` the eye -> camera map of the default
  feel (``balls.camera_delta``): any path between the same two cursor positions gives the same target.
  Before the cursor reaches ``anchor_radius`` the drag re-anchors (``q0`` = the target, the cursor back to
  the centre), so the arcball never rolls at the rim; and when the projection onto the joint limits
  changes where the target points, the drag re-anchors at the limit, so motion reverses at once.
- ``trackball`` (Gortler/Bell): each step rotates by the rolling-ball rotation between successive
  projected cursor points, composed onto the target (path dependent, like the physical ball).
- ``rate``: the cursor is a spring-loaded stick (it springs back to the centre with time constant
  ``rate_return_s``); its offset sets the pan and tilt rates, up to ``rate_max`` at full deflection.
- ``euler``: the lecture's simple interface: a held ``euler:x|y|z`` button picks a world axis and motion
  turns about it; with none held, horizontal motion pans and vertical motion tilts.

Pure functions on a :class:`Cursor`; the step (``bridge.control.step``) owns the state and projects
every target onto the reachable set.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from bridge.control.kinematics import Joints, Limits, project, quat_from_joints
from bridge.rotation.balls import arcball, camera_delta, project_bell, project_sphere, trackball
from bridge.rotation.quaternion import Quat, Vec3, multiply, normalize

__all__ = [
    "ARC_GAIN",
    "Cursor",
    "arcball_move",
    "euler_move",
    "projector",
    "rate_stick",
    "rate_tick",
    "trackball_move",
]

ARC_GAIN = 2.0
"""rad per ball unit near the centre (the arcball's 2 theta): the euler and rate mappings use the same
scale, so a given ball travel turns the camera about as far in every mapping."""


@dataclass(frozen=True, slots=True)
class Cursor:
    """The virtual cursor and the current drag: ``pos`` (ball units), the drag's start point ``anchor``
    and its start orientation ``anchor_q``; ``dragging`` false means the cursor rests at the centre.
    ``held``: a pointer holds the drag (a browser's button is down): it ends on release, never on idle."""

    pos: tuple[float, float] = (0.0, 0.0)
    anchor: tuple[float, float] = (0.0, 0.0)
    anchor_q: Quat = (1.0, 0.0, 0.0, 0.0)
    dragging: bool = False
    held: bool = False


REST = Cursor()


def projector(name: str) -> Callable[[float, float], Vec3]:
    return project_bell if name == "bell" else project_sphere


#: A cursor move is split into at most this many pieces: a longer move (more than 1024 half-radii in one
#: batch of reports, millions of counts per second, which no trackball sends but a broken or malicious
#: device can) is shortened along its direction, so one step's time stays bounded.
MAX_PIECES = 1024


def _pieces(dx: float, dy: float, radius: float) -> tuple[int, float, float]:
    """Split a cursor move into pieces no longer than ``radius / 2`` (re-anchoring needs room)."""
    length = math.hypot(dx, dy)
    if not length < math.inf:
        return 0, 0.0, 0.0
    n = max(1, math.ceil(length / (0.5 * radius)))
    if n > MAX_PIECES:
        return MAX_PIECES, dx / length * 0.5 * radius, dy / length * 0.5 * radius
    return n, dx / n, dy / n


def arcball_move(
    cur: Cursor,
    target: Joints,
    dx: float,
    dy: float,
    limits: Limits,
    projection: str,
    grab_world: bool,
    anchor_radius: float,
) -> tuple[Cursor, Joints]:
    """Move the cursor by ``(dx, dy)`` ball units within a drag (started here if needed)."""
    proj = projector(projection)
    if not cur.dragging:
        cur = Cursor((0.0, 0.0), (0.0, 0.0), quat_from_joints(target), True)
    n, sx, sy = _pieces(dx, dy, anchor_radius)
    pos, anchor, q0 = cur.pos, cur.anchor, cur.anchor_q
    for _ in range(n):
        nx, ny = pos[0] + sx, pos[1] + sy
        if math.hypot(nx, ny) > anchor_radius:
            # re-anchor before the rim: the drag continues from the centre at the current target
            q0 = quat_from_joints(target)
            anchor = (0.0, 0.0)
            nx, ny = sx, sy
        d = camera_delta(arcball(proj(*anchor), proj(nx, ny)), grab_world=grab_world)
        target, clamped = project(normalize(multiply(q0, d)), limits, target)
        pos = (nx, ny)
        if clamped:
            # a limit held the target: re-anchor there so that motion back reverses at once
            q0 = quat_from_joints(target)
            anchor = pos
    return Cursor(pos, anchor, q0, True), target


def trackball_move(
    cur: Cursor,
    target: Joints,
    dx: float,
    dy: float,
    limits: Limits,
    projection: str,
    grab_world: bool,
    anchor_radius: float,
) -> tuple[Cursor, Joints]:
    """Roll the ball by ``(dx, dy)``: each piece composes the rotation between successive ball points."""
    proj = projector(projection)
    n, sx, sy = _pieces(dx, dy, anchor_radius)
    pos = cur.pos if cur.dragging else (0.0, 0.0)
    for _ in range(n):
        nx, ny = pos[0] + sx, pos[1] + sy
        if math.hypot(nx, ny) > anchor_radius:
            pos = (0.0, 0.0)
            nx, ny = sx, sy
        d = camera_delta(trackball(proj(*pos), proj(nx, ny)), grab_world=grab_world)
        target, _ = project(normalize(multiply(quat_from_joints(target), d)), limits, target)
        pos = (nx, ny)
    return Cursor(pos, (0.0, 0.0), cur.anchor_q, True), target


def euler_move(target: Joints, ux: float, uy: float, axis: str, limits: Limits) -> Joints:
    """Turn by cursor motion ``(ux, uy)`` (ball units, y up): about world ``axis`` (x, y or z), or with
    ``axis = ""`` directly in the joints (right pans right, up tilts up)."""
    if not axis:
        return limits.clamp((target[0] - ARC_GAIN * ux, target[1] + ARC_GAIN * uy, target[2]))
    if axis == "z":
        angle, (ax, ay, az) = -ARC_GAIN * ux, (0.0, 0.0, 1.0)
    elif axis == "y":
        angle, (ax, ay, az) = -ARC_GAIN * uy, (0.0, 1.0, 0.0)
    else:
        angle, (ax, ay, az) = ARC_GAIN * ux, (1.0, 0.0, 0.0)
    h = 0.5 * angle
    s = math.sin(h)
    r = (math.cos(h), ax * s, ay * s, az * s)
    joints, _ = project(normalize(multiply(r, quat_from_joints(target))), limits, target)
    return joints


def rate_stick(pos: tuple[float, float], deadzone: float) -> tuple[float, float]:
    """The stick deflection in [-1, 1]^2 for a cursor offset: saturated at 1, zero inside ``deadzone``."""
    m = math.hypot(*pos)
    if m <= deadzone:
        return (0.0, 0.0)
    k = min(m, 1.0)
    k = (k - deadzone) / (1.0 - deadzone) / m
    return (pos[0] * k, pos[1] * k)


def rate_tick(
    pos: tuple[float, float],
    target: Joints,
    dt: float,
    rate_max: float,
    return_s: float,
    deadzone: float,
    limits: Limits,
    grab_world: bool,
) -> tuple[tuple[float, float], Joints]:
    """Advance the rate mapping by ``dt``: the target turns at the stick's rate, the stick springs back."""
    sx, sy = rate_stick(pos, deadzone)
    sign = -1.0 if grab_world else 1.0
    if sx or sy:
        target = limits.clamp(
            (target[0] - sign * rate_max * sx * dt, target[1] + sign * rate_max * sy * dt, target[2])
        )
    decay = math.exp(-dt / return_s)
    return (pos[0] * decay, pos[1] * decay), target
