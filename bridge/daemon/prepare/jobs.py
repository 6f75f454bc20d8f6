"""The work done off the loop before a command reaches it: each job reads and checks what a command
names and returns a ready result the loop only has to install.

- ``tour`` (``replay``): the keyframe file (a regular file only: a FIFO without a writer would block),
  parsed, every keyframe checked against the joint limits, and the :class:`~bridge.tour.Tour` built (its
  numpy arrays are handed over out of band).
- ``config`` (SIGHUP): the config file re-read and checked, merged with the running one (the bus and
  the joints stay), and the step's parameters computed.
- ``track`` (``track``): the TLE file read and checked and the satellite picked, or the ephemeris of the
  sun and the moon loaded (:mod:`bridge.daemon.track`); ``track_plan``: a running track's re-plan (the
  sky positions over the horizon ahead and the pass planned through them), which the track submits
  itself every few seconds.

A job raises :class:`~bridge.errors.InputError` (one line naming the file, line or key) for bad input;
:func:`run_job` turns it into ``(False, message)``. These run in the preparer's child process
(:mod:`bridge.daemon.prepare.worker`) or, on a fake clock, inline.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from bridge.clock import Clock
from bridge.config import Config, load_config
from bridge.control.params import Params, params_from_config
from bridge.errors import InputError
from bridge.keyframes import Keyframes, load_keyframes
from bridge.pointing.poses import Pose
from bridge.tour import JointTour, Tour, plan_azel_tour

__all__ = [
    "JOBS",
    "PlanContext",
    "PreparedConfig",
    "PreparedTour",
    "azel_tour",
    "prepare_config",
    "prepare_tour",
    "run_job",
]


@dataclass(frozen=True)
class PlanContext:
    """What the loop gives a prepared command to become its plan: the step's parameters now, the config
    and one servo tick per joint (how close "arrived" is); for a plan that keeps planning off the loop (a
    track), the preparer's ``submit`` and the loop's clock."""

    params: Params
    config: Config
    tolerance: tuple[float, ...]
    submit: Callable[[str, object, Callable[[bool, object], None]], object] | None = None
    clock: Clock | None = None


@dataclass(frozen=True)
class PreparedTour:
    tour: Tour | JointTour
    keyframes: int
    duration_s: float
    name: str

    def plan(self, args: Mapping[str, Any], ctx: PlanContext) -> tuple[Any, dict[str, Any]]:
        """The replay of this tour (:class:`~bridge.daemon.replay.ReplayRun`) and the reply's fields."""
        from bridge.daemon.replay import ReplayRun

        cfg = ctx.config
        run = ReplayRun(
            self.tour,
            ctx.params,
            speed=float(args["speed"]),
            loops=int(args["loop"]),
            approach_speed=math.radians(cfg.motion.approach_speed_deg_s),
            arrival_timeout=cfg.motion.arrival_timeout_s,
            tolerance=ctx.tolerance,
            name=f"replay of {self.name}",
        )
        return run, {"keyframes": self.keyframes, "duration_s": self.duration_s}


@dataclass(frozen=True)
class PreparedConfig:
    config: Config
    params: Params
    warnings: tuple[str, ...] = ()


def prepare_tour(payload: Mapping[str, Any]) -> PreparedTour:
    """``payload``: ``args`` (the replay command's: file, interp) and ``params`` (the step's)."""
    from bridge.daemon.replay import check_tour

    args = payload["args"]
    params: Params = payload["params"]
    path = str(args["file"])
    keyframes = load_keyframes(path, regular_only=True)
    tour: Tour | JointTour
    if keyframes.is_azel:
        tour = azel_tour(keyframes, params, str(args["interp"]))
    else:
        check_tour(keyframes, params)
        tour = Tour(keyframes, args["interp"])
    return PreparedTour(tour, len(keyframes), keyframes.times[-1] - keyframes.times[0], path)


def azel_tour(keyframes: Keyframes, params: Params, interp: str = "slerp") -> JointTour:
    """Az/el keyframes planned for the rig of ``params`` (its joint and motion limits, its north) from
    the home pose (the approach then glides from wherever the head is to the first keyframe): the same
    planner as a look or a track. They are interpolated in the joints: ``interp`` must be the default."""
    if interp != "slerp":
        raise InputError(
            f"{keyframes.source}: az/el keyframes are interpolated linearly in the joints; "
            f"--interp {interp} is for quaternion keyframes"
        )
    return plan_azel_tour(
        keyframes,
        current=Pose(params.home[0], params.home[1]),
        limits=params.pointing_limits,
        motion=params.motion_limits,
        north_pan=params.north_pan,
    )


def prepare_config(payload: Mapping[str, Any]) -> PreparedConfig:
    """``payload``: ``path`` (the config file), ``overrides`` (the command line's ``--port``/``--baud``)
    and ``current`` (the running config): the new config with what needs a restart kept as it is."""
    current: Config = payload["current"]
    cfg = load_config(payload["path"]).with_overrides(**payload.get("overrides", {}))
    warnings: list[str] = []
    if cfg.bus != current.bus or cfg.joints != current.joints:
        warnings.append("reload: [bus] and [[joints]] changes need a restart; keeping them as they are")
        cfg = dataclasses.replace(cfg, bus=current.bus, joints=current.joints)
    if cfg.motion.rate_hz != current.motion.rate_hz:
        warnings.append(
            f"reload: motion.rate_hz changes need a restart; keeping {current.motion.rate_hz:g} Hz"
        )
        cfg = dataclasses.replace(cfg, motion=dataclasses.replace(cfg.motion, rate_hz=current.motion.rate_hz))
    params = params_from_config(cfg)
    _ = params.mapping_context  # made here, not on the loop
    return PreparedConfig(cfg, params, tuple(warnings))


def _track(payload: Mapping[str, Any]) -> object:
    from bridge.daemon.track import prepare_track

    return prepare_track(payload)


def _track_plan(payload: Mapping[str, Any]) -> object:
    from bridge.daemon.track import plan_track_job

    return plan_track_job(payload)


JOBS: dict[str, Callable[[Mapping[str, Any]], object]] = {
    "tour": prepare_tour,
    "config": prepare_config,
    "track": _track,
    "track_plan": _track_plan,
}


def run_job(kind: str, payload: Mapping[str, Any]) -> tuple[bool, object]:
    """Run one job: ``(True, result)`` or ``(False, the one-line error)``."""
    job = JOBS.get(kind)
    if job is None:
        return False, f"no such job {kind!r}"
    try:
        return True, job(payload)
    except InputError as exc:
        return False, str(exc)
    except MemoryError:
        return False, "not enough memory to read it"
    except RecursionError:
        return False, "nested too deeply to read"
