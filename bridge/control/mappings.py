"""The mappings from ball motion to a target orientation: one class per mode behind one Protocol.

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
- The arcball's and the trackball's **frame** (``mapping.frame``, :func:`turn`): ``eye``, the ball's
  rotation applied in the camera's own frame (``q0 * d``: the lecture's arcball; from a tilted view a
  horizontal drag follows a great circle and lowers the tilt); or ``level``, its horizontal part (about
  the eye's up axis) turned about WORLD up and its vertical part (about the eye's right axis) about the
  camera's right axis, ``Rz(yaw) * q0 * Ry(pitch)``, its part about the optical axis dropped: the horizon is
  kept, as on a fluid head (OrbitControls, Blender's turntable). Default: level on a pan-tilt head, eye
  on a three-axis one.
- ``rate``: the cursor is a spring-loaded stick (it springs back to the centre with time constant
  ``rate_return_s``); its offset sets the pan and tilt rates, up to ``rate_max`` at full deflection.
- ``euler``: the lecture's simple interface: a held ``euler:x|y|z`` button picks a world axis and motion
  turns about it; with none held, horizontal motion pans and vertical motion tilts.

Every mapping answers the same four things (:class:`Mapping`): relative cursor motion (``move``), an
absolute pointer's press, drag and release (a browser's drag on a virtual ball), and the passing of time
(``tick``). The step (``bridge.control.step``) owns the state, looks the mapping up by name in
:data:`MAPPINGS` once per event, and projects every target onto the reachable set. The arcball's drag
(:func:`arcball_drag`) is written once, for counts and pointers alike. Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from bridge.control.kinematics import Joints, Limits, project, quat_from_joints
from bridge.rotation.balls import arcball, camera_delta, project_bell, project_sphere, trackball
from bridge.rotation.quaternion import Quat, Vec3, multiply, normalize

__all__ = [
    "ARC_GAIN",
    "MAPPINGS",
    "MAX_PIECES",
    "Cursor",
    "Mapping",
    "MappingContext",
    "arcball_drag",
    "arcball_move",
    "euler_move",
    "level_parts",
    "projector",
    "rate_stick",
    "rate_tick",
    "trackball_move",
    "turn",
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


@dataclass(frozen=True, slots=True)
class MappingContext:
    """What a mapping needs besides the cursor and the target: the limits and the mapping's settings."""

    limits: Limits
    projection: str = "sphere"
    grab_world: bool = False
    anchor_radius: float = 0.8
    rate_max: float = math.radians(90.0)
    rate_return_s: float = 0.15
    rate_deadzone: float = 0.05
    idle_end_s: float = 0.3
    idle_drag: bool = True  # mapping.drag == "idle": a drag ends after idle_end_s without motion
    euler_axis: str = ""  # the world axis a held euler:AXIS button picks ("": pan/tilt)
    frame: str = "eye"  # arcball/trackball: "eye" (q0 * d) or "level" (the horizon kept: :func:`turn`)


class Mapping(Protocol):
    """One mapping mode. Each method returns the new cursor and target; the target is within limits."""

    name: str

    def move(
        self, cur: Cursor, target: Joints, ux: float, uy: float, ctx: MappingContext
    ) -> tuple[Cursor, Joints]:
        """Relative cursor motion ``(ux, uy)`` in ball units (x right, y up)."""
        ...

    def press(self, cur: Cursor, target: Joints, x: float, y: float) -> Cursor:
        """An absolute pointer went down at ``(x, y)``: the drag starts there."""
        ...

    def drag(
        self, cur: Cursor, target: Joints, x: float, y: float, ctx: MappingContext
    ) -> tuple[Cursor, Joints]:
        """The held pointer moved to ``(x, y)``."""
        ...

    def release(self, cur: Cursor) -> Cursor:
        """The pointer went up."""
        ...

    def drag_button(self, cur: Cursor, pressed: bool) -> Cursor:
        """A ``drag`` button went down (``pressed``) or up (``mapping.drag = "button"``)."""
        ...

    def tick(
        self, cur: Cursor, target: Joints, dt: float, idle: float, ctx: MappingContext
    ) -> tuple[Cursor, Joints]:
        """``dt`` s passed; ``idle`` s since the last motion."""
        ...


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


def level_parts(d: Quat) -> tuple[float, float]:
    """A camera-frame rotation ``d`` as ``(yaw, pitch)``: the components of its rotation vector about the
    camera's up axis (z) and left axis (y), in rad; the part about the optical axis (x) is left out."""
    w, x, y, z = d
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s == 0.0:
        return 0.0, 0.0
    k = 2.0 * math.atan2(s, w) / s
    return k * z, k * y


def turn(q0: Quat, d: Quat, frame: str) -> Quat:
    """``q0`` turned by the ball's camera-frame rotation ``d``: ``q0 * d`` in the ``eye`` frame; in the
    ``level`` frame ``Rz(yaw) * q0 * Ry(pitch)`` with ``(yaw, pitch) = level_parts(d)``: the horizontal part
    about world up, the vertical part about the camera's own right (-y) axis, no roll."""
    if frame != "level":
        return normalize(multiply(q0, d))
    yaw, pitch = level_parts(d)
    rz = (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))
    ry = (math.cos(0.5 * pitch), 0.0, math.sin(0.5 * pitch), 0.0)
    return normalize(multiply(multiply(rz, q0), ry))


def arcball_drag(
    anchor: tuple[float, float],
    anchor_q: Quat,
    pos: tuple[float, float],
    target: Joints,
    limits: Limits,
    projection: str,
    grab_world: bool,
    frame: str = "eye",
) -> tuple[Joints, bool]:
    """The arcball's target for a drag from ``anchor`` (orientation ``anchor_q`` there) to ``pos``:
    ``turn(q0, d(arcball(P(p0), P(p1))), frame)`` (``q0 * d`` in the eye frame), projected onto the limits
    (``True``: the projection moved it). A function of the drag's ends alone, in either frame."""
    proj = projector(projection)
    d = camera_delta(arcball(proj(*anchor), proj(*pos)), grab_world=grab_world)
    return project(turn(anchor_q, d, frame), limits, target)


def arcball_move(
    cur: Cursor,
    target: Joints,
    dx: float,
    dy: float,
    limits: Limits,
    projection: str,
    grab_world: bool,
    anchor_radius: float,
    frame: str = "eye",
) -> tuple[Cursor, Joints]:
    """Move the cursor by ``(dx, dy)`` ball units within a drag (started here if needed)."""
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
        pos = (nx, ny)
        target, clamped = arcball_drag(anchor, q0, pos, target, limits, projection, grab_world, frame)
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
    frame: str = "eye",
) -> tuple[Cursor, Joints]:
    """Roll the ball by ``(dx, dy)``: each piece composes the rotation between successive ball points."""
    n, sx, sy = _pieces(dx, dy, anchor_radius)
    pos = cur.pos if cur.dragging else (0.0, 0.0)
    for _ in range(n):
        nx, ny = pos[0] + sx, pos[1] + sy
        if math.hypot(nx, ny) > anchor_radius:
            pos = (0.0, 0.0)
            nx, ny = sx, sy
        target = _roll(pos, (nx, ny), target, limits, projection, grab_world, frame)
        pos = (nx, ny)
    return Cursor(pos, (0.0, 0.0), cur.anchor_q, True), target


def _roll(
    p0: tuple[float, float],
    p1: tuple[float, float],
    target: Joints,
    limits: Limits,
    projection: str,
    grab_world: bool,
    frame: str = "eye",
) -> Joints:
    """The trackball's rotation from ball point ``p0`` to ``p1`` composed onto ``target`` (:func:`turn`)."""
    proj = projector(projection)
    d = camera_delta(trackball(proj(*p0), proj(*p1)), grab_world=grab_world)
    joints, _ = project(turn(quat_from_joints(target), d, frame), limits, target)
    return joints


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


class _Ball:
    """What the arcball and the trackball share: a drag that ends on release, or after idle time."""

    name = ""

    def release(self, cur: Cursor) -> Cursor:
        return REST

    def drag_button(self, cur: Cursor, pressed: bool) -> Cursor:
        return cur if pressed else REST

    def tick(
        self, cur: Cursor, target: Joints, dt: float, idle: float, ctx: MappingContext
    ) -> tuple[Cursor, Joints]:
        if cur.dragging and not cur.held and ctx.idle_drag and idle >= ctx.idle_end_s:
            return REST, target
        return cur, target


class ArcballMapping(_Ball):
    """Shoemake's arcball: absolute within a drag (:func:`arcball_drag`)."""

    name = "arcball"

    def move(
        self, cur: Cursor, target: Joints, ux: float, uy: float, ctx: MappingContext
    ) -> tuple[Cursor, Joints]:
        return arcball_move(
            cur, target, ux, uy, ctx.limits, ctx.projection, ctx.grab_world, ctx.anchor_radius, ctx.frame
        )

    def press(self, cur: Cursor, target: Joints, x: float, y: float) -> Cursor:
        return Cursor((x, y), (x, y), quat_from_joints(target), True, held=True)

    def drag(
        self, cur: Cursor, target: Joints, x: float, y: float, ctx: MappingContext
    ) -> tuple[Cursor, Joints]:
        target, clamped = arcball_drag(
            cur.anchor, cur.anchor_q, (x, y), target, ctx.limits, ctx.projection, ctx.grab_world, ctx.frame
        )
        anchor, q0 = cur.anchor, cur.anchor_q
        if clamped:
            anchor, q0 = (x, y), quat_from_joints(target)
        return Cursor((x, y), anchor, q0, True, held=True), target


class TrackballMapping(_Ball):
    """Gortler/Bell's trackball: the rotation between successive ball points, composed."""

    name = "trackball"

    def move(
        self, cur: Cursor, target: Joints, ux: float, uy: float, ctx: MappingContext
    ) -> tuple[Cursor, Joints]:
        return trackball_move(
            cur, target, ux, uy, ctx.limits, ctx.projection, ctx.grab_world, ctx.anchor_radius, ctx.frame
        )

    def press(self, cur: Cursor, target: Joints, x: float, y: float) -> Cursor:
        return Cursor((x, y), (0.0, 0.0), cur.anchor_q, True, held=True)

    def drag(
        self, cur: Cursor, target: Joints, x: float, y: float, ctx: MappingContext
    ) -> tuple[Cursor, Joints]:
        target = _roll(cur.pos, (x, y), target, ctx.limits, ctx.projection, ctx.grab_world, ctx.frame)
        return Cursor((x, y), (0.0, 0.0), cur.anchor_q, True, held=True), target


class RateMapping:
    """A spring-loaded virtual stick: its offset sets the pan and tilt rates (:func:`rate_tick`)."""

    name = "rate"

    def move(
        self, cur: Cursor, target: Joints, ux: float, uy: float, ctx: MappingContext
    ) -> tuple[Cursor, Joints]:
        px, py = cur.pos[0] + ux, cur.pos[1] + uy
        n = math.hypot(px, py)
        if n > 1.0:
            px, py = px / n, py / n
        return Cursor((px, py), (0.0, 0.0), cur.anchor_q, True), target

    def press(self, cur: Cursor, target: Joints, x: float, y: float) -> Cursor:
        return Cursor((x, y), (0.0, 0.0), cur.anchor_q, True, held=True)

    def drag(
        self, cur: Cursor, target: Joints, x: float, y: float, ctx: MappingContext
    ) -> tuple[Cursor, Joints]:
        return Cursor((x, y), (0.0, 0.0), cur.anchor_q, True, held=True), target

    def release(self, cur: Cursor) -> Cursor:
        # the pointer lets go of the stick: it springs back from where it was held
        return Cursor(cur.pos, (0.0, 0.0), cur.anchor_q, cur.dragging, held=False)

    def drag_button(self, cur: Cursor, pressed: bool) -> Cursor:
        return REST  # the stick starts (and ends) at the centre

    def tick(
        self, cur: Cursor, target: Joints, dt: float, idle: float, ctx: MappingContext
    ) -> tuple[Cursor, Joints]:
        if not (cur.dragging and dt > 0):
            return cur, target
        pos, target = rate_tick(
            cur.pos,
            target,
            dt,
            ctx.rate_max,
            ctx.rate_return_s,
            ctx.rate_deadzone,
            ctx.limits,
            ctx.grab_world,
        )
        if cur.held:  # a pointer holds the stick where it is: no spring back
            pos = cur.pos
        return Cursor(pos, (0.0, 0.0), cur.anchor_q, math.hypot(*pos) > 1e-6, cur.held), target


class EulerMapping(_Ball):
    """Turns about a world axis (a held ``euler:AXIS`` button), or pan and tilt directly."""

    name = "euler"

    def move(
        self, cur: Cursor, target: Joints, ux: float, uy: float, ctx: MappingContext
    ) -> tuple[Cursor, Joints]:
        sign = -1.0 if ctx.grab_world else 1.0
        return cur, euler_move(target, sign * ux, sign * uy, ctx.euler_axis, ctx.limits)

    def press(self, cur: Cursor, target: Joints, x: float, y: float) -> Cursor:
        return Cursor((x, y), (0.0, 0.0), cur.anchor_q, True, held=True)

    def drag(
        self, cur: Cursor, target: Joints, x: float, y: float, ctx: MappingContext
    ) -> tuple[Cursor, Joints]:
        ux, uy = x - cur.pos[0], y - cur.pos[1]
        cur, target = self.move(cur, target, ux, uy, ctx)
        return Cursor((x, y), (0.0, 0.0), cur.anchor_q, True, held=True), target


#: Every mapping, by the name the config, the messages and the buttons use (in ``next_mapping`` order).
MAPPINGS: dict[str, Mapping] = {
    m.name: m for m in (ArcballMapping(), TrackballMapping(), RateMapping(), EulerMapping())
}
