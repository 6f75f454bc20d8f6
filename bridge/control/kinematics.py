"""Joint angles of the head <-> orientation, and the projection of any orientation onto what it reaches.

Joints are always the triple ``(pan, tilt, roll)`` in rad; a pan-tilt head has roll fixed at 0. The
orientation is ``q = Rz(pan) * Ry(-tilt) * Rx(roll)`` (the design's ``q(pan, tilt)`` followed by a roll
about the camera's optical axis), camera -> world.

:func:`project` is the per-tick projection: roll is dropped on a pan-tilt head (or kept within its limits
on a three-axis head), pan is taken nearest the previous pan among its equivalents inside the limits,
tilt is clamped, and a target pushed over the top holds at the limit (``gimbal.project_pan_tilt``). It
also says whether a limit changed the forward vector (``clamped``), which the mappings use to re-anchor
so that motion reverses at once after a limit hit.

A head whose tilt reaches past +-90 deg (``JointLimits.over_the_top``, e.g. 0..180) reaches most
directions twice: directly, and flipped (``pan + pi``, ``pi - tilt``: over the top, the picture upside
down). Of the exact poses the projection takes the one nearest the previous joints by ``|d pan| + |d
tilt|`` (ties: the direct one), so a drag from a flipped pose stays flipped, as the look/track planner
(``bridge.pointing``) left it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bridge.rotation.gimbal import JointLimits, nearest_pan, pan_tilt_from_quat, project_pan_tilt
from bridge.rotation.quaternion import Quat, QuatIn

__all__ = ["Joints", "Limits", "forward", "project", "quat_from_joints"]

Joints = tuple[float, float, float]
"""``(pan, tilt, roll)`` in rad."""

_CLAMP_EPS = 1e-9  # rad of forward-vector change that counts as a limit hit (rounding is ~1e-16)


@dataclass(frozen=True)
class Limits:
    """Joint ranges (rad). ``roll_min == roll_max == 0`` is a pan-tilt head (no roll joint)."""

    pan_tilt: JointLimits
    roll_min: float = 0.0
    roll_max: float = 0.0

    @property
    def lo(self) -> Joints:
        return (self.pan_tilt.pan_min, self.pan_tilt.tilt_min, self.roll_min)

    @property
    def hi(self) -> Joints:
        return (self.pan_tilt.pan_max, self.pan_tilt.tilt_max, self.roll_max)

    @property
    def has_roll(self) -> bool:
        return self.roll_max > self.roll_min

    def clamp(self, j: Joints) -> Joints:
        pan, tilt = self.pan_tilt.clamp(j[0], j[1])
        return (pan, tilt, min(max(j[2], self.roll_min), self.roll_max))

    def contains(self, j: Joints) -> bool:
        return self.pan_tilt.contains(j[0], j[1]) and self.roll_min <= j[2] <= self.roll_max


def quat_from_joints(j: Joints) -> Quat:
    """``Rz(pan) * Ry(-tilt) * Rx(roll)`` as a unit quaternion (closed form)."""
    hp, ht, hr = 0.5 * j[0], 0.5 * j[1], 0.5 * j[2]
    cp, sp = math.cos(hp), math.sin(hp)
    ct, st = math.cos(ht), math.sin(ht)
    cr, sr = math.cos(hr), math.sin(hr)
    # Rz(pan) * Ry(-tilt) = (cp ct, sp st, -cp st, sp ct); then * (cr, sr, 0, 0)
    w, x, y, z = cp * ct, sp * st, -cp * st, sp * ct
    return (w * cr - x * sr, w * sr + x * cr, y * cr + z * sr, z * cr - y * sr)


def forward(q: QuatIn) -> tuple[float, float, float]:
    """The camera's forward vector ``q * (1, 0, 0)`` (for a unit ``q``)."""
    w, x, y, z = q
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y))


def _roll_of(q: QuatIn, pan: float, tilt: float) -> float:
    """The roll about the optical axis that remains of ``q`` after ``Rz(pan) Ry(-tilt)``."""
    w, x, y, z = q
    hp, ht = 0.5 * pan, 0.5 * tilt
    cp, sp, ct, st = math.cos(hp), math.sin(hp), math.cos(ht), math.sin(ht)
    a = (cp * ct, -sp * st, cp * st, -sp * ct)  # conj(q_pt)
    rw = a[0] * w - a[1] * x - a[2] * y - a[3] * z
    rx = a[0] * x + a[1] * w + a[2] * z - a[3] * y
    return 2.0 * math.atan2(rx, rw) if rw >= 0.0 else 2.0 * math.atan2(-rx, -rw)


def project(q: QuatIn, limits: Limits, previous: Joints) -> tuple[Joints, bool]:
    """The reachable joints for orientation ``q``, nearest ``previous``; and whether a limit was hit.

    ``clamped`` is true when the result does not point where ``q`` points (a pan or tilt limit, or the
    over-the-top hold), or when the roll of a three-axis head was clamped. Dropping roll on a pan-tilt
    head is not a limit hit.
    """
    # An exactly reachable solution (pan nearest the previous one) always wins; only when the tilt
    # limit is what holds it does the over-the-top alternative (less joint travel, held at the tilt
    # limit) compete: a target pushed past the zenith does not swing the pan by 180 deg.
    pan, tilt = project_pan_tilt(q, limits.pan_tilt, previous[0])
    off = _off(q, pan, tilt)
    if limits.pan_tilt.over_the_top:
        flipped = _flipped(q, limits, previous, pan, tilt, off)
        if flipped is not None:
            pan, tilt = flipped
            off = 0.0
    if off > _CLAMP_EPS:
        raw_tilt = pan_tilt_from_quat(q)[1]
        if not limits.pan_tilt.tilt_min <= raw_tilt <= limits.pan_tilt.tilt_max:
            pan, tilt = project_pan_tilt(q, limits.pan_tilt, previous[0], previous[1])
            off = _off(q, pan, tilt)
    roll = 0.0
    if limits.has_roll:
        raw = _roll_of(q, pan, tilt)
        roll = nearest_pan(raw, previous[2])
        clamped_roll = min(max(roll, limits.roll_min), limits.roll_max)
        roll_hit = clamped_roll != roll
        roll = clamped_roll
    else:
        roll_hit = False
    return (pan, tilt, roll), roll_hit or off > _CLAMP_EPS


def _flipped(
    q: QuatIn, limits: Limits, previous: Joints, pan: float, tilt: float, off: float
) -> tuple[float, float] | None:
    """The exact over-the-top pose for ``q`` when it is nearer ``previous`` than the direct one
    ``(pan, tilt)`` (or the direct one is not exact), else ``None``."""
    lim = limits.pan_tilt
    raw_pan, raw_tilt = pan_tilt_from_quat(q)
    best: tuple[float, float] | None = None
    cost = abs(pan - previous[0]) + abs(tilt - previous[1]) if off <= _CLAMP_EPS else math.inf
    for t in (math.pi - raw_tilt, -math.pi - raw_tilt):
        if not lim.tilt_min <= t <= lim.tilt_max:
            continue
        p = lim.choose_pan(raw_pan + math.pi, previous[0])
        if _off(q, p, t) > _CLAMP_EPS:
            continue  # the flipped pan is in a gap of the pan range
        if limits.has_roll and not limits.roll_min <= nearest_pan(_roll_of(q, p, t), previous[2]) <= (
            limits.roll_max
        ):
            continue  # the flip turns the roll by a half-turn, beyond the roll joint
        c = abs(p - previous[0]) + abs(t - previous[1])
        if c < cost:
            best, cost = (p, t), c
    return best


def _off(q: QuatIn, pan: float, tilt: float) -> float:
    """How far (chord) the forward vector of ``(pan, tilt)`` is from that of ``q``."""
    fx, fy, fz = forward(q)
    n = math.sqrt(fx * fx + fy * fy + fz * fz)
    ct = math.cos(tilt)
    gx, gy, gz = ct * math.cos(pan), ct * math.sin(pan), math.sin(tilt)
    return math.sqrt((fx / n - gx) ** 2 + (fy / n - gy) ** 2 + (fz / n - gz) ** 2)


def joints_of(q: QuatIn, previous: Joints | None = None) -> Joints:
    """The joint angles of ``q`` without limits (pan nearest ``previous``' pan, roll from the twist)."""
    pan, tilt = pan_tilt_from_quat(q)
    if previous is not None:
        pan = nearest_pan(pan, previous[0])
    return (pan, tilt, _roll_of(q, pan, tilt))
