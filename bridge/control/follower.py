"""Joint-space motion toward a target under a speed and an acceleration bound, inside the joint limits,
with exact arrival.

The command follows the target along the straight line in joint space ``(pan, tilt, roll)``. For the
pan-tilt head ``Rz(pan) Ry(-tilt)`` the camera's angular velocity is ``pan' z - tilt' Rz(pan) y`` (two
orthogonal axes), so the joint-space speed ``|(pan', tilt')|`` *is* the camera's angular speed, and
``max_speed`` bounds it exactly. The acceleration bound applies to the joint-space velocity vector
(``|v_new - v| <= max_accel * dt`` per step). Joint space rather than the quaternion geodesic of
``rotate_towards``: with a pan range narrower than a turn (-170..170 deg) the geodesic between pan 160
and pan -160 crosses the forbidden 180, while the joint-space line goes the long way round inside the
limits, as the real head must. See ``docs/control.md``.

Each step, the desired speed toward the target is the largest that can still stop on it,
``s* = min(max_speed, brake(d, a), d / dt)``, with the discrete braking curve
``brake(d, b) = sqrt(b^2 dt^2 / 4 + 2 b d) - b dt / 2`` (braking along it takes exactly ``b dt`` per step);
the velocity moves toward ``s* e / d`` by at most ``a dt``. When it reaches ``e / dt`` the step lands on the
target exactly (that last step is at most ``a dt`` fast, so stopping after it is within the bound too).
On the target that velocity runs out within the bound while the command stays there, whatever the next
step's length (a shorter one would otherwise carry it past the target and back).

Limits: a command chasing a moving target lags it on a curve, which could leave the box of joint limits
even though the target never does. So each velocity component moving toward a limit is capped by
``brake(distance to the limit, a / sqrt(n))`` (``n`` limited axes): braking at every limit at once then
fits the acceleration budget, and the capped components get their share of it first. That holds for
steps of one length; after a much shorter step than the last, the velocity changes by the budget only and
the position is held at the limit (clamped) until the velocity has run out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["brake_speed", "follow"]

Vec = tuple[float, ...]


def brake_speed(distance: float, decel: float, dt: float) -> float:
    """The highest speed from which braking at ``decel`` per step of ``dt`` stops within ``distance``."""
    if distance <= 0.0:
        return 0.0
    h = 0.5 * decel * dt
    return math.sqrt(h * h + 2.0 * decel * distance) - h


def follow(
    position: Sequence[float],
    velocity: Sequence[float],
    target: Sequence[float],
    dt: float,
    max_speed: float,
    max_accel: float,
    lo: Sequence[float] | None = None,
    hi: Sequence[float] | None = None,
) -> tuple[Vec, Vec]:
    """One step of ``dt`` s from ``position`` (moving at ``velocity``) toward ``target``: the new position
    and velocity. ``lo``/``hi``: the joint limits (the target must lie within them)."""
    p = tuple(position)
    v = tuple(velocity)
    if dt <= 0.0:
        return p, v
    if not any(v) and all(a == b for a, b in zip(p, target, strict=True)):
        return p, v  # at rest on the target (the idle tick)
    n = len(p)
    e = [g - x for g, x in zip(target, p, strict=True)]
    d = math.hypot(*e)
    adt = max_accel * dt
    if d == 0.0:
        # On the target with the landing step's velocity (at most ``a dt`` of that step): it runs out
        # within the acceleration bound while the command stays on the target. Carried on, a step shorter
        # than the landing one (a tick on time after a late one) would take the command past the target
        # and back.
        vn = math.hypot(*v)
        k = 0.0 if vn <= adt else 1.0 - adt / vn
        return p, tuple(c * k for c in v)
    land = False
    if d > 0.0:
        reach = d / dt
        s = min(max_speed, brake_speed(d, max_accel, dt), reach)
        want = [c * (s / d) for c in e]
        land = s >= reach
    else:
        want = [0.0] * n
    dv = [w - c for w, c in zip(want, v, strict=True)]
    dvn = math.hypot(*dv)
    if dvn <= adt:
        v_new = list(want)
    else:
        land = False
        k = adt / dvn
        v_new = [c + x * k for c, x in zip(v, dv, strict=True)]
    if lo is not None and hi is not None and not land:
        v_new = _respect_limits(p, v, v_new, want, dt, max_accel, lo, hi)
    elif land:
        return tuple(target), tuple(v_new)
    # rounding guard: never above the speed bound -- or, when the bound has just been lowered below the
    # speed (a goto with a lower speed), above the speed it had: braking down to a lower bound is the
    # acceleration-bounded step's job (v_new lies between v and the wanted velocity, so it never exceeds
    # the larger of the two), and a clamp here would brake harder than the acceleration bound
    vn = math.hypot(*v_new)
    bound = max(max_speed, math.hypot(*v))
    if vn > bound:
        v_new = [c * (bound / vn) for c in v_new]
    new = [x + c * dt for x, c in zip(p, v_new, strict=True)]
    if lo is not None and hi is not None:  # rounding guard, for axes that were inside
        new = [min(max(x, a), b) if a <= x0 <= b else x for x, x0, a, b in zip(new, p, lo, hi, strict=True)]
    return tuple(new), tuple(v_new)


def _respect_limits(
    p: Vec,
    v: Vec,
    v_new: list[float],
    want: list[float],
    dt: float,
    max_accel: float,
    lo: Sequence[float],
    hi: Sequence[float],
) -> list[float]:
    axes = [i for i in range(len(p)) if hi[i] > lo[i]]
    if not axes:
        return v_new
    b = max_accel / math.sqrt(len(axes))
    capped: list[int] = []
    out = list(v_new)
    for i in range(len(p)):
        if hi[i] <= lo[i]:
            out[i] = 0.0
            continue
        # outside the box (a servo found beyond its limits at start) only the way back is open
        up = min(brake_speed(hi[i] - p[i], b, dt), max(hi[i] - p[i], 0.0) / dt)
        down = min(brake_speed(p[i] - lo[i], b, dt), max(p[i] - lo[i], 0.0) / dt)
        c = min(max(out[i], -down), up)
        if c != out[i]:
            out[i] = c
            capped.append(i)
    if not capped:
        return out
    adt = max_accel * dt
    used = sum((out[i] - v[i]) ** 2 for i in capped)
    free = [i for i in range(len(p)) if i not in capped and hi[i] > lo[i]]
    room = math.sqrt(max(adt * adt - used, 0.0))
    dvf = [want[i] - v[i] for i in free]
    nf = math.sqrt(sum(c * c for c in dvf))
    k = 1.0 if nf <= room else room / nf
    for i, c in zip(free, dvf, strict=True):
        out[i] = v[i] + c * k
    # With steps of one length the caps fit the budget. A step much shorter than the one before (an
    # input batch just after a tick, a tick after a stall) can ask for more: the velocity then changes by
    # the budget only, and the caller's clamp keeps the position at the limit while it runs out.
    dv = math.sqrt(sum((a - b) ** 2 for a, b in zip(out, v, strict=True)))
    if dv > adt:
        k = adt / dv
        out = [b + (a - b) * k for a, b in zip(out, v, strict=True)]
    return out
