"""Live replay: a tour as the loop's target source.

A :class:`ReplayRun` is the plan a ``replay`` command starts (``bridge.daemon.commands``) and what
``bridge replay`` runs; its tour was read and checked off the loop (``bridge.daemon.prepare``). A tour of
orientations (:class:`~bridge.tour.Tour`) sets the target as an orientation; a tour of az/el keyframes,
planned into joints (:class:`~bridge.tour.JointTour`: a flipped pose has a tilt past 90 deg), sets the
joints.

Phases: ``approach`` (glide to the first keyframe at the approach speed), ``play`` (the tour at
``speed`` times real time, sampled each tick, within the loop's speed, acceleration and joint limits),
again ``approach`` + ``play`` for each further loop, then ``settle`` (hold the last keyframe until the
servos report arrival within ``tolerance`` of the goal, or ``arrival_timeout`` passes), then ``done``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence

from bridge.control.events import Event, Goto
from bridge.control.kinematics import project
from bridge.control.params import Params
from bridge.control.step import State
from bridge.errors import InputError
from bridge.keyframes import Keyframes
from bridge.tour import JointTour, Tour

log = logging.getLogger(__name__)

__all__ = ["ReplayRun", "check_tour"]


class ReplayRun:
    """Call it each tick with ``(now, state)``: the events that set the target, and the params to use."""

    def __init__(
        self,
        tour: Tour | JointTour,
        params: Params,
        *,
        speed: float = 1.0,
        loops: int = 1,
        approach_speed: float,
        arrival_timeout: float,
        tolerance: Sequence[float],
        name: str = "tour",
    ) -> None:
        self.tour = tour
        self.name = name
        self.speed = speed
        self.loops = loops
        self.arrival_timeout = arrival_timeout
        self.tolerance = tuple(tolerance)
        self.approach_params = dataclasses.replace(params, max_speed=min(approach_speed, params.max_speed))
        self.phase = "approach"
        self.loop_index = 0
        self.arrived = False
        self._t0 = 0.0
        self._settle_start = 0.0
        self.t_play = 0.0  # tour time of the last sample
        self._aimed = False

    @property
    def done(self) -> bool:
        return self.phase == "done"

    @property
    def progress(self) -> float:
        span = self.tour.end - self.tour.start
        if self.phase == "done" or self.phase == "settle":
            return 1.0
        within = 0.0 if self.phase == "approach" or span <= 0 else (self.t_play - self.tour.start) / span
        return (self.loop_index + within) / self.loops

    def stop(self) -> None:
        self.phase = "done"

    def __call__(self, now: float, state: State) -> tuple[list[Event], Params | None]:
        if self.phase == "approach":
            if (
                state.started
                and state.command == state.target
                and state.velocity == (0.0, 0.0, 0.0)
                and self._aimed
            ):
                self.phase = "play"
                self._t0 = now
                log.info(
                    "%s: at the first keyframe; playing (loop %d of %d)",
                    self.name,
                    self.loop_index + 1,
                    self.loops,
                )
            else:
                self._aimed = True
                return [self._goto(self.tour.start)], self.approach_params
        if self.phase == "play":
            t = self.tour.start + (now - self._t0) * self.speed
            self.t_play = min(t, self.tour.end)
            if t >= self.tour.end:
                self.loop_index += 1
                if self.loop_index < self.loops:
                    self.phase = "approach"
                    self._aimed = False
                else:
                    self.phase = "settle"
                    self._settle_start = now
            return [self._goto(self.t_play)], None
        if self.phase == "settle":
            # at rest on the target: a command that landed still carries the landing step's velocity,
            # and a shorter step after it (a late tick, then one on time) can carry it past and back
            if (
                state.command == state.target
                and state.velocity == (0.0, 0.0, 0.0)
                and self._present_at_goal(state)
            ):
                self.phase = "done"
                self.arrived = True
            elif now - self._settle_start > self.arrival_timeout:
                self.phase = "done"
                log.warning(
                    "%s: the servos did not report arrival within %g s", self.name, self.arrival_timeout
                )
            return [self._goto(self.tour.end)], None
        return [], None

    def _goto(self, t: float) -> Goto:
        tour = self.tour
        if isinstance(tour, JointTour):
            pan, tilt = tour.joints(t)
            return Goto(pan=pan, tilt=tilt)
        return Goto(q=tour.at(t))

    def _present_at_goal(self, state: State) -> bool:
        p = state.present
        if p is None:
            return False
        return all(abs(a - b) <= tol for a, b, tol in zip(p, state.command, self.tolerance, strict=False))


def check_tour(keyframes: Keyframes, params: Params) -> None:
    """Refuse a tour with a keyframe the gimbal cannot reach (``InputError`` naming its file and line)."""
    previous = params.home
    for i, (t, q) in enumerate(zip(keyframes.times, keyframes.quats, strict=True)):
        joints, clamped = project(q, params.limits, previous)
        if clamped:
            pan, tilt = math.degrees(joints[0]), math.degrees(joints[1])
            raise InputError(
                f"{keyframes.where(i)}: keyframe {i + 1} (t={t:g}) points outside the joint limits "
                f"(nearest reachable: pan {pan:.2f}, tilt {tilt:.2f} deg)"
            )
        previous = joints
