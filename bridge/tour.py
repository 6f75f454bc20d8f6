"""Sampling a keyframe tour: the orientation path itself (no speed or joint limits).

Pure and batch: times and quaternions are numpy arrays, one vectorised interpolation per call.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from bridge.errors import InputError
from bridge.keyframes import Keyframes
from bridge.pointing.planner import joint_keyframes
from bridge.pointing.poses import MotionLimits, PanTiltLimits, Pose
from bridge.rotation.gimbal import pan_tilt_from_quat, quat_from_pan_tilt, unwrap_pan
from bridge.rotation.interpolation import make_continuous, nlerp, slerp, squad, squad_controls
from bridge.rotation.quaternion import Array

Interp = Literal["slerp", "nlerp", "squad"]
INTERPOLATIONS: tuple[Interp, ...] = ("slerp", "nlerp", "squad")


@dataclass(frozen=True)
class Samples:
    """Sampled path: times (s), quaternions (n, 4), pan and tilt (rad).

    ``pan`` is ``atan2(d_y, d_x)`` in ``[-pi, pi]`` unless the path was sampled with ``unwrap=True``
    (then each value is the one nearest its predecessor and may leave that range).
    """

    t: Array
    q: Array
    pan: Array
    tilt: Array


MAX_SAMPLES = 20_000_000
"""Refuse grids longer than this (about 1.5 GB of CSV): a mistyped rate, not a tour."""


class TooManySamplesError(InputError, ValueError):
    """The grid would have more than :data:`MAX_SAMPLES` samples."""


def sample_times(t0: float, t_last: float, rate_hz: float) -> Array:
    """``t0 + k / rate_hz`` for every integer ``k >= 0`` with ``t <= t_last`` (computed exactly so).

    More than :data:`MAX_SAMPLES` samples raise :class:`TooManySamplesError`.
    """
    if not (rate_hz > 0.0 and math.isfinite(rate_hz)):
        raise ValueError(f"rate must be a positive finite number, got {rate_hz}")
    estimate = (t_last - t0) * rate_hz
    if not estimate < MAX_SAMPLES:
        raise TooManySamplesError(
            f"{rate_hz:g} Hz over {t_last - t0:g} s is {estimate:.3g} samples, more than {MAX_SAMPLES:,}"
        )
    if 2.0 * math.ulp(max(abs(t0), abs(t_last))) > 1.0 / rate_hz:
        # times this large are farther apart than one period: t0 + k / rate_hz would repeat (or, past
        # 1e20 s or so, never pass t_last at all)
        raise TooManySamplesError(
            f"{rate_hz:g} Hz at t = {max(abs(t0), abs(t_last)):g} s: a float cannot tell times "
            f"{1.0 / rate_hz:g} s apart there"
        )
    n = max(0, math.floor(estimate))
    while t0 + (n + 1) / rate_hz <= t_last:
        n += 1
    while n > 0 and t0 + n / rate_hz > t_last:
        n -= 1
    k = np.arange(n + 1, dtype=np.float64)
    result: Array = t0 + k / rate_hz
    return result


def sample(keyframes: Keyframes, rate_hz: float, interp: Interp = "slerp", unwrap: bool = False) -> Samples:
    """Sample the tour at ``rate_hz`` from its first to its last keyframe.

    ``slerp`` (Gortler's ``(cn(q1 q0^-1))**a q0``) and ``nlerp`` interpolate between neighbours, each
    segment on its own: a sample with ``t_i <= t < t_i+1`` comes from keys ``i`` and ``i+1`` (the last
    sample, ``t == t_last``, ends the last segment). Each segment starts at its first key as written
    (normalized), so a sample at a key time reproduces that key, and ends at the short-way sign of the
    next key: neighbours that flip sign (the same orientation written as ``-q``) still take the short
    way, but the output quaternions change sign where the file's keys do (``q`` and ``-q`` are one
    orientation). ``squad`` runs Shoemake's C1 spline through all keyframes after making their signs
    continuous (from the first key), so its output is sign-continuous.

    Pan and tilt come from the forward vector (:func:`bridge.rotation.gimbal.pan_tilt_from_quat`); pan is
    ``atan2(d_y, d_x)`` itself, in ``[-pi, pi]`` (``-pi`` only where ``atan2`` gives it, e.g. a key written
    at pan -180 deg), unless ``unwrap``: then continuous, starting in ``(-pi, pi]``.
    """
    times = np.asarray(keyframes.times, dtype=np.float64)
    keys = np.asarray(keyframes.quats, dtype=np.float64)
    t = sample_times(float(times[0]), float(times[-1]), rate_hz)
    if interp not in INTERPOLATIONS:
        raise ValueError(f"unknown interpolation {interp!r}")
    if len(times) == 1:
        q = np.broadcast_to(keys[0], (len(t), 4)).copy()
    else:
        seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        t_a = times[seg]
        t_b = times[seg + 1]
        alpha = (t - t_a) / (t_b - t_a)
        if interp == "slerp":
            q = slerp(keys[seg], keys[seg + 1], alpha)
        elif interp == "nlerp":
            q = nlerp(keys[seg], keys[seg + 1], alpha)
        else:
            keys = make_continuous(keys)
            ctrl = squad_controls(keys, times)
            q = squad(keys[seg], keys[seg + 1], ctrl[seg], ctrl[seg + 1], alpha)
    pt = pan_tilt_from_quat(q, half_open=unwrap)
    pan = unwrap_pan(pt[..., 0]) if unwrap else pt[..., 0].copy()
    return Samples(t=t, q=q, pan=pan, tilt=pt[..., 1].copy())


class Tour:
    """A tour evaluated one time at a time (the live replay's per-tick path; the same curve as
    :func:`sample`). Times outside the keyframes give the first or the last key.

    It holds numpy arrays only (times, keys and squad's control points): a tour of a million keyframes
    is three buffers, cheap to hand from a process to another (pickled out of band) and to free."""

    def __init__(self, keyframes: Keyframes, interp: Interp = "slerp") -> None:
        if interp not in INTERPOLATIONS:
            raise ValueError(f"unknown interpolation {interp!r}")
        if keyframes.is_azel:
            raise ValueError(
                "az/el keyframes are planned for a rig first: plan_azel_tour() gives a JointTour"
            )
        self.interp = interp
        self.times: Array = np.asarray(keyframes.times, dtype=np.float64)
        keys = np.asarray(keyframes.quats, dtype=np.float64).reshape(-1, 4)
        self.ctrl: Array | None = None
        if interp == "squad" and len(self.times) > 1:
            keys = make_continuous(keys)
            self.ctrl = np.ascontiguousarray(squad_controls(keys, self.times), dtype=np.float64)
        self.keys: Array = np.ascontiguousarray(keys)

    def __len__(self) -> int:
        return len(self.times)

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    def at(self, t: float) -> tuple[float, float, float, float]:
        times = self.times
        n = len(times)
        if n == 1 or t <= times[0]:
            return _quat(self.keys[0])
        if t >= times[-1]:
            return _quat(self.keys[-1])
        i = int(np.searchsorted(times, t, side="right")) - 1
        t0, t1 = float(times[i]), float(times[i + 1])
        alpha = (t - t0) / (t1 - t0)
        a, b = _quat(self.keys[i]), _quat(self.keys[i + 1])
        if self.interp == "slerp":
            return slerp(a, b, alpha)
        if self.interp == "nlerp":
            return nlerp(a, b, alpha)
        assert self.ctrl is not None
        return squad(a, b, _quat(self.ctrl[i]), _quat(self.ctrl[i + 1]), alpha)


def _quat(row: Array) -> tuple[float, float, float, float]:
    return (float(row[0]), float(row[1]), float(row[2]), float(row[3]))


# --- az/el keyframes: planned into joints ------------------------------------------------------------------


class JointTour:
    """A tour in joint space: keyframe times and the planned ``(pan, tilt)`` of each (rad; a flipped pose
    has a tilt past 90 deg), interpolated linearly in the joints. :meth:`at` is the camera's orientation
    ``q(pan, tilt)`` (upside down over the top), :meth:`joints` what the loop commands."""

    interp = "joints"

    def __init__(self, times: Sequence[float], pans: Sequence[float], tilts: Sequence[float]) -> None:
        self.times: Array = np.ascontiguousarray(times, dtype=np.float64)
        self.pans: Array = np.ascontiguousarray(pans, dtype=np.float64)
        self.tilts: Array = np.ascontiguousarray(tilts, dtype=np.float64)
        if not (len(self.times) == len(self.pans) == len(self.tilts) >= 1):
            raise ValueError("a joint tour needs as many pans and tilts as times, at least one")

    def __len__(self) -> int:
        return len(self.times)

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    def joints(self, t: float) -> tuple[float, float]:
        """``(pan, tilt)`` at ``t`` (rad): linear between keyframes, the first or last outside them."""
        times = self.times
        if len(times) == 1 or t <= times[0]:
            return (float(self.pans[0]), float(self.tilts[0]))
        if t >= times[-1]:
            return (float(self.pans[-1]), float(self.tilts[-1]))
        i = int(np.searchsorted(times, t, side="right")) - 1
        t0, t1 = float(times[i]), float(times[i + 1])
        f = (t - t0) / (t1 - t0)
        p0, q0 = float(self.pans[i]), float(self.tilts[i])
        return (p0 + f * (float(self.pans[i + 1]) - p0), q0 + f * (float(self.tilts[i + 1]) - q0))

    def at(self, t: float) -> tuple[float, float, float, float]:
        pan, tilt = self.joints(t)
        return quat_from_pan_tilt(pan, tilt)


def plan_azel_tour(
    keyframes: Keyframes,
    *,
    current: Pose,
    limits: PanTiltLimits,
    motion: MotionLimits,
    north_pan: float = 0.0,
) -> JointTour:
    """The joint tour of az/el keyframes for a rig: planned as one pass from ``current`` by the look
    planner (:func:`bridge.pointing.planner.joint_keyframes`: over the top by the flip where the tilt
    allows, a multi-turn pan unwound before the tour). A keyframe no pose within the limits reaches is an
    :class:`InputError` naming ``FILE:LINE``."""
    if not keyframes.is_azel:
        raise ValueError("plan_azel_tour takes az/el keyframes")
    keys = [(t, az, el) for t, (az, el) in zip(keyframes.times, keyframes.azel, strict=True)]
    where = [keyframes.where(i) for i in range(len(keys))]
    joints = joint_keyframes(
        keys, current=current, limits=limits, motion=motion, north_pan=north_pan, where=where
    )
    return JointTour([j[0] for j in joints], [j[1] for j in joints], [j[2] for j in joints])


def sample_joints(tour: JointTour, rate_hz: float) -> Samples:
    """A joint tour sampled at ``rate_hz`` from its first to its last keyframe (the dry run): ``pan``
    and ``tilt`` are the joints themselves (continuous; a tilt past 90 deg is the flip) and ``q`` the
    camera's orientation there."""
    t = sample_times(tour.start, tour.end, rate_hz)
    pan = np.interp(t, tour.times, tour.pans)
    tilt = np.interp(t, tour.times, tour.tilts)
    q = quat_from_pan_tilt(pan, tilt)
    return Samples(t=t, q=q, pan=pan, tilt=tilt)
