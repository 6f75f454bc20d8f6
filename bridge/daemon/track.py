"""Tracking the sky: a ``track`` command's target, planned off the loop, followed by the loop.

- The ``track`` job (:func:`prepare_track`, run by the preparer before the loop sees the command) reads
  and checks the TLE file (a regular file only, at most 16 MiB) and picks the satellite, or, for the sun
  and the moon, loads the ephemeris in the preparer's process (once per process); a missing ``track``
  extra is the one-line error of :data:`bridge.pointing.sky.INSTALL_HINT`.
- Its result, :class:`PreparedTrack`, makes the plan, :class:`TrackRun`: the loop's target source until
  ``track_stop`` or another look, goto, home, preset, rate, stop, replay or track.
- The run is re-planned every :data:`REPLAN_S` s by a ``track_plan`` job (:func:`plan_track_job`) on the
  preparer: the target's positions over the next :data:`SATELLITE_HORIZON_S` (or, for the sun and the
  moon, :data:`BODY_HORIZON_S`) at the true UTC instants (the loop's monotonic clock is mapped to UTC once
  per plan), and the pass planned through them from the pose the running plan commands then
  (:func:`bridge.pointing.track.plan_track`). The result is swapped in by the loop at its next tick.
- Each tick the loop only interpolates the plan it holds (:meth:`TrackRun.__call__`: a couple of
  microseconds) and steers the joints there (``Goto(pan, tilt)``: a flipped pose has a tilt past 90 deg,
  which only the joints express).

The state's ``track`` (:meth:`TrackRun.track_status`, read from any thread): ``name``, the target's
``az_deg``, ``el_deg`` now, ``pose`` (``direct``, ``flipped``, ``keyhole``, ``hold``; ``planning`` before
the first plan), ``hold`` (why it holds: ``below every reachable pose``, ``outside the joint limits``),
``error_deg`` (the planned pointing error: the keyhole's, or a hold's distance to the target), ``overrun``
(the next stretch of the plan that asks more than the speed or acceleration limits, one line) and
``problem`` (the last re-plan's error, if it failed).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import TYPE_CHECKING, Any, Literal

from bridge.clock import Clock, utc_now
from bridge.control.events import Event, Goto
from bridge.control.params import Params
from bridge.control.step import State
from bridge.errors import InputError
from bridge.keyframes import read_text_file
from bridge.pointing.planner import Overrun
from bridge.pointing.poses import MotionLimits, PanTiltLimits, Pose
from bridge.pointing.site import Site
from bridge.pointing.tle import MAX_TLE_BYTES, Tle, parse_tle, select_tle
from bridge.pointing.track import TrackPlan, plan_track, sample_instants

if TYPE_CHECKING:
    from bridge.daemon.prepare.jobs import PlanContext
    from bridge.pointing.sky import Satellite, Sky

log = logging.getLogger(__name__)

__all__ = [
    "BODY_HORIZON_S",
    "BODY_STEP_S",
    "REPLAN_S",
    "SATELLITE_HORIZON_S",
    "SATELLITE_STEP_S",
    "PreparedTrack",
    "TrackRun",
    "TrackTarget",
    "plan_track_job",
    "prepare_track",
]

REPLAN_S = 5.0
"""How often a running track is re-planned (s)."""
SATELLITE_HORIZON_S = 900.0
"""How far ahead a satellite is planned (s): a whole pass (a low orbit's is up to ~12 min), and the
waiting pose of one that rises within it."""
SATELLITE_STEP_S = 1.0
"""A satellite's sample spacing (s)."""
BODY_HORIZON_S = 1800.0
"""How far ahead the sun and the moon are planned (s)."""
BODY_STEP_S = 10.0
"""The sun's and the moon's sample spacing (s): they move 0.25 deg/min (near the zenith their azimuth
faster: the flip or the keyhole then carries the pose, as for a satellite)."""

Done = Callable[[bool, object], None]
Submit = Callable[[str, object, Done], object]


@dataclass(frozen=True)
class TrackTarget:
    """What a track follows: a satellite's element set, or the sun or the moon."""

    name: str
    tle: Tle | None = None
    body: Literal["sun", "moon"] | None = None

    @property
    def horizon_s(self) -> float:
        return SATELLITE_HORIZON_S if self.tle is not None else BODY_HORIZON_S

    @property
    def step_s(self) -> float:
        return SATELLITE_STEP_S if self.tle is not None else BODY_STEP_S


# -- in the preparer's process ---------------------------------------------------------------------------

_SKY: list[Sky] = []  # the ephemeris, loaded once per process
_SATELLITES: dict[Tle, Satellite] = {}


def _sky() -> Sky:
    if not _SKY:
        from bridge.pointing.sky import Sky

        _SKY.append(Sky.load())
    return _SKY[0]


def _satellite(tle: Tle) -> Satellite:
    sat = _SATELLITES.get(tle)
    if sat is None:
        from bridge.pointing.sky import satellite

        sat = satellite(tle)
        if len(_SATELLITES) >= 16:
            _SATELLITES.clear()
        _SATELLITES[tle] = sat
    return sat


def prepare_track(payload: Mapping[str, Any]) -> PreparedTrack:
    """The ``track`` job. ``payload``: ``args`` (the command's: ``tle`` and ``name``, or ``body``)."""
    args = payload["args"]
    if args.get("body") is not None:
        body = args["body"]
        _sky()  # checks the extra and loads the ephemeris here, before the loop starts the track
        return PreparedTrack(TrackTarget(str(body), body=body))
    path = str(args["tle"])
    text = read_text_file(path, MAX_TLE_BYTES, "a TLE file", regular_only=True)
    tle = select_tle(parse_tle(text, path), args.get("name"))
    _satellite(tle)  # checks the extra and that SGP4 takes the elements
    _sky()  # UT1 - UTC comes from its time scale
    return PreparedTrack(TrackTarget(tle.name, tle=tle))


def plan_track_job(payload: Mapping[str, Any]) -> TrackPlan:
    """The ``track_plan`` job: the target's positions from ``utc0`` over its horizon, planned from
    ``current`` with the times on the loop's clock (``t0`` is ``utc0`` there)."""
    target: TrackTarget = payload["target"]
    site: Site = payload["site"]
    t0 = float(payload["t0"])
    start = datetime.fromtimestamp(float(payload["utc0"]), UTC)
    whens = sample_instants(start, target.horizon_s, target.step_s)
    sky = _sky()
    if target.tle is not None:
        where = sky.satellite_track(_satellite(target.tle), site, whens)
    else:
        assert target.body is not None
        where = sky.body_track(target.body, site, whens)
    second = timedelta(seconds=1)
    samples = [(t0 + (w - start) / second, p.az, p.el) for w, p in zip(whens, where, strict=True)]
    try:
        return plan_track(
            samples,
            current=payload["current"],
            limits=payload["limits"],
            motion=payload["motion"],
            north_pan=float(payload["north_pan"]),
            now=t0,
        )
    except ValueError as exc:  # a sample the planner cannot take (a non-finite position)
        raise InputError(f"{target.name}: cannot plan the track: {exc}") from None


# -- the result, and the plan on the loop ------------------------------------------------------------------


@dataclass(frozen=True)
class PreparedTrack:
    target: TrackTarget

    def plan(self, args: Mapping[str, Any], ctx: PlanContext) -> tuple[TrackRun, dict[str, Any]]:
        """The track of this target (:class:`TrackRun`) and the reply's fields."""
        if ctx.submit is None or ctx.clock is None:
            raise RuntimeError("track: this daemon cannot re-plan (no preparer or clock in the plan context)")
        run = TrackRun(self.target, ctx.params, submit=ctx.submit, clock=ctx.clock)
        kind = "satellite" if self.target.tle is not None else "body"
        return run, {"name": self.target.name, "target": kind}


def _deg(x: float) -> float:
    return round(math.degrees(x), 6) + 0.0


class TrackRun:
    """The loop's target source for a track (the registry's ``Plan``); see the module docstring."""

    def __init__(
        self,
        target: TrackTarget,
        params: Params,
        *,
        submit: Submit,
        clock: Clock,
        replan_s: float | None = None,
    ) -> None:
        if params.site is None:
            raise InputError("track: no [site] in the config")
        self.target = target
        self.name = f"track of {target.name}"
        self.site: Site = params.site
        self.limits: PanTiltLimits = params.pointing_limits
        self.motion: MotionLimits = params.motion_limits
        self.north_pan = params.north_pan
        self.replan_s = REPLAN_S if replan_s is None else replan_s
        self._submit = submit
        self._clock = clock
        self.plan: TrackPlan | None = None  # the plan being followed (the loop's)
        self._incoming: TrackPlan | None = None  # a new plan, set by the preparer's thread
        self._busy = False
        self._next = -math.inf
        self._i = 0
        self.plans = 0  # plans received
        self.problem: str | None = None  # the last re-plan's error
        self._warned: Overrun | None = None

    @property
    def done(self) -> bool:
        return False  # until stopped or superseded

    # -- the loop's tick --------------------------------------------------------------------------------
    def __call__(self, now: float, state: State) -> tuple[list[Event], Params | None]:
        if not self._busy and now >= self._next and state.started:
            self._replan(now, state)
        incoming = self._incoming
        if incoming is not None:
            self._incoming = None
            self.plan = incoming
            self._i = 0
            self.plans += 1
            self._note(incoming, now)
        plan = self.plan
        if plan is None:
            return [], None  # the first plan is on its way: hold where it is
        i = self._i = plan.locate(now, self._i)
        pan, tilt = plan.pose(now, i)
        return [Goto(pan=pan, tilt=tilt)], None

    def _replan(self, now: float, state: State) -> None:
        plan = self.plan
        if plan is not None:
            pan, tilt = plan.pose(now, plan.locate(now, self._i))
        else:
            pan, tilt = state.command[0], state.command[1]
        # the loop's clock and UTC, read together: the one mapping this plan uses
        mono, utc = self._clock.monotonic(), utc_now(self._clock)
        payload = {
            "target": self.target,
            "site": self.site,
            "limits": self.limits,
            "motion": self.motion,
            "north_pan": self.north_pan,
            "current": Pose(pan, tilt),
            "t0": now,
            "utc0": utc - (mono - now),
        }
        self._busy = True
        self._next = now + self.replan_s
        try:
            self._submit("track_plan", payload, self._done)
        except Exception as exc:  # an inline preparer's job failing must not stop the loop
            log.exception("%s: re-planning failed", self.name)
            self._done(False, f"internal error: {exc}")

    def _done(self, ok: bool, value: object) -> None:
        """The preparer's answer (from its thread, or inline on a fake clock)."""
        if ok and isinstance(value, TrackPlan):
            self._incoming = value
            self.problem = None
        else:
            if str(value) != self.problem:  # once, not every few seconds
                log.warning("%s: re-planning failed: %s", self.name, value)
            self.problem = str(value)
        self._busy = False

    def _note(self, plan: TrackPlan, now: float) -> None:
        """Log an overrun once (a re-plan finds the same one again, its times shifted by the new grid)."""
        over = plan.overrun_after(now)
        seen = self._warned
        if over is None:
            return
        if (
            seen is None
            or (over.kind, over.joint) != (seen.kind, seen.joint)
            or over.t_start > seen.t_end + 1.0
        ):
            log.warning("%s: %s", self.name, _describe(over, now))
        self._warned = over

    # -- what other threads read ------------------------------------------------------------------------
    def track_status(self, t: float) -> dict[str, Any]:
        """The state's ``track`` at time ``t`` (from any thread: it reads one plan reference)."""
        plan = self.plan
        out: dict[str, Any] = {"name": self.target.name}
        if plan is None:
            out.update(az_deg=None, el_deg=None, pose="planning", hold=None, error_deg=None, overrun=None)
        else:
            i = plan.locate(t)
            az, el = plan.azel(t, i)
            over = plan.overrun_after(t)
            out.update(
                az_deg=_deg(az),
                el_deg=_deg(el),
                pose=plan.kind[i],
                hold=plan.hold[i],
                error_deg=_deg(plan.error[i]),
                overrun=None if over is None else _describe(over, t),
            )
        out["problem"] = self.problem
        return out


def _describe(o: Overrun, now: float) -> str:
    """An overrun in time from now: ``pan needs 240 deg/s in 12 s, for 2 s (limit 180 deg/s)``."""
    start = o.t_start - now
    when = "now" if start <= 0 else f"in {start:.0f} s"
    span = f"for {o.t_end - max(o.t_start, now):.0f} s"
    if o.kind == "slew":
        return (
            f"{o.joint} needs {o.needed:.3g} s to reach the pose where the target rises, "
            f"which it reaches {o.t_end - now:.0f} s from now"
        )
    unit = "deg/s" if o.kind == "speed" else "deg/s^2"
    need, limit = math.degrees(o.needed), math.degrees(o.limit)
    return f"{o.joint} needs {need:.4g} {unit} {when}, {span} (limit {limit:.4g} {unit})"
