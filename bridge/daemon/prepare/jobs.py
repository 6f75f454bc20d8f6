"""The work done off the loop before a command reaches it: each job reads and checks what a command
names and returns a ready result the loop only has to install.

- ``tour`` (``replay``): the keyframe file (a regular file only: a FIFO without a writer would block),
  parsed, every keyframe checked against the joint limits, and the :class:`~bridge.tour.Tour` built (its
  numpy arrays are handed over out of band).
- ``config`` (SIGHUP): the config file re-read and checked, merged with the running one (the bus and
  the joints stay), and the step's parameters computed.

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

from bridge.config import Config, load_config
from bridge.control.params import Params, params_from_config
from bridge.errors import InputError
from bridge.keyframes import load_keyframes
from bridge.tour import Tour

__all__ = [
    "JOBS",
    "PlanContext",
    "PreparedConfig",
    "PreparedTour",
    "prepare_config",
    "prepare_tour",
    "run_job",
]


@dataclass(frozen=True)
class PlanContext:
    """What the loop gives a prepared command to become its plan: the step's parameters now, the config
    and one servo tick per joint (how close "arrived" is)."""

    params: Params
    config: Config
    tolerance: tuple[float, ...]


@dataclass(frozen=True)
class PreparedTour:
    tour: Tour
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
    check_tour(keyframes, params)
    tour = Tour(keyframes, args["interp"])
    return PreparedTour(tour, len(keyframes), keyframes.times[-1] - keyframes.times[0], path)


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


JOBS: dict[str, Callable[[Mapping[str, Any]], object]] = {"tour": prepare_tour, "config": prepare_config}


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
