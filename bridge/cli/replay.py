"""``bridge replay FILE --dry-run``: preview an orientation tour as CSV (and a plot).

The dry run samples the interpolated orientation path at ``t = t0 + k / HZ`` for every ``k`` with
``t <= t_last`` and writes ``t,qw,qx,qy,qz,pan_deg,tilt_deg`` rows. It is the path itself: no speed
or joint limits are applied. ``pan_deg`` is ``atan2(d_y, d_x)`` of the forward vector ``d = q (1, 0, 0)``,
in ``[-180, 180]`` as atan2 gives it; ``--unwrap-pan`` makes it continuous instead (each value nearest the
previous one). The full contract: ``docs/conventions.md``.

Without ``--dry-run`` the tour plays on the gimbal (:func:`_live`): a ramp to the first keyframe at the
approach speed, then the tour at the control rate within the configured speed, acceleration and joint
limits, then a wait until the servos report arrival. The keyframes and the config are checked before the
port is opened: bad input moves nothing.

Keyframes in azimuth and elevation (``t,az_deg,el_deg``) are directions, not poses: both the dry run and
the live replay plan them for the rig of ``--config`` (its joint limits, its speed and acceleration, its
``site.north_pan_deg``) from its home pose with the look/track planner (``bridge.pointing``: over the top
by the flip where the tilt allows, a multi-turn pan unwound before the tour), and interpolate the planned
joints linearly. The dry run's ``pan_deg``/``tilt_deg`` are then those joints (continuous; a tilt past 90
is the flip) and ``q`` the camera's orientation there. A keyframe no pose reaches is ``FILE:LINE``, exit 2.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import logging
import math
import sys
from pathlib import Path
from typing import IO, Any

from bridge.cli._say import say
from bridge.errors import InputError

from ._one_line import add_parser
from ._paths import atomic_output, check_output_path
from ._rig import add_rig_args, positive_float

log = logging.getLogger(__name__)

CSV_HEADER = "t,qw,qx,qy,qz,pan_deg,tilt_deg"
PLOT_INSTALL_HINT = (
    "--plot needs matplotlib, which is an optional extra: install it with `uv sync --extra plot` "
    "(or, from the checkout, `pip install '.[plot]'`)"
)


def _positive_rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0.0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a positive number of Hz, got {text!r}")
    return value


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = add_parser(
        sub,
        "replay",
        help="replay an orientation tour (keyframes); --dry-run previews it as CSV",
        description=(
            "Replay orientation keyframes (CSV t,qw,qx,qy,qz, t,pan_deg,tilt_deg or t,az_deg,el_deg; JSON "
            'Lines {"t":..,"q":[w,x,y,z]}, {"t":..,"pan_deg":..,"tilt_deg":..} or {"t":..,"az_deg":..,'
            '"el_deg":..}). Az/el keyframes (azimuth from true north, elevation) are planned for the rig of '
            "--config (its limits and north; the flip over the top, the cable wrap) and interpolated in the "
            "joints, in the dry run as live. With --dry-run, sample the "
            "interpolated path at t0 + k/HZ up to the last keyframe and write CSV "
            f"({CSV_HEADER}) to stdout or --output; nothing moves. The path itself: no speed or joint "
            "limits. Quaternions: each slerp/nlerp segment starts at its first key as written (normalized) "
            "and ends at the short-way sign of the next key, so q may change sign where the file's keys do "
            "(q and -q are one orientation); squad output is sign-continuous. pan_deg = atan2(d_y, d_x) and "
            "tilt_deg = atan2(d_z, hypot(d_x, d_y)) of the forward vector d = q (1,0,0); pan_deg is atan2's "
            "own value in [-180, 180] unless --unwrap-pan. At tilt +-90 the pan comes from the camera's up "
            "vector. Two keys exactly 180 deg apart: see docs/conventions.md."
        ),
    )
    p.add_argument("file", metavar="FILE", help="keyframe file (.csv or .jsonl)")
    p.add_argument("--dry-run", action="store_true", help="sample the path and write CSV; touch no servo")
    p.add_argument("--rate", type=_positive_rate, metavar="HZ", help="dry run: sample rate (default 50)")
    p.add_argument(
        "--interp",
        choices=("slerp", "nlerp", "squad"),
        default="slerp",
        help="slerp (default) or nlerp between neighbours, or squad (C1 spline through all keyframes)",
    )
    p.add_argument(
        "--unwrap-pan",
        action="store_true",
        help="write pan_deg continuous (nearest the previous row; may pass +-180), not atan2's [-180, 180]",
    )
    p.add_argument("--output", "-o", metavar="OUT.csv", help="dry run: write the CSV here instead of stdout")
    p.add_argument(
        "--plot",
        metavar="OUT.png",
        help="also write a PNG: dry run: pan/tilt and the path on the sphere; live: commanded vs present",
    )
    live = p.add_argument_group("live replay (without --dry-run)")
    add_rig_args(live)
    live.add_argument("--speed", type=positive_float, default=1.0, metavar="F", help="tour speed factor (1)")
    live.add_argument("--loop", type=_loops, default=1, metavar="N", help="play the tour N times (1)")
    live.add_argument(
        "--approach-speed",
        type=positive_float,
        metavar="DEG_S",
        help="speed of the ramp to the first keyframe (default motion.approach_speed_deg_s)",
    )
    live.add_argument(
        "--telemetry",
        metavar="OUT.csv",
        help="write every tick as CSV: t, target, goal and present pan/tilt in degrees",
    )
    p.set_defaults(func=_run)


def _loops(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return n


def write_csv(samples: Any, out: IO[str]) -> None:
    """Write the dry-run CSV (header exactly ``t,qw,qx,qy,qz,pan_deg,tilt_deg``).

    Floats use Python's shortest round-trip repr; ``+ 0.0`` turns negative zeros into ``0.0``.
    """
    import numpy as np

    out.write(CSV_HEADER + "\n")
    q = (samples.q + 0.0).tolist()
    pan = (np.degrees(samples.pan) + 0.0).tolist()
    tilt = (np.degrees(samples.tilt) + 0.0).tolist()
    rows = zip(samples.t.tolist(), q, pan, tilt, strict=True)
    out.writelines(f"{t!r},{r[0]!r},{r[1]!r},{r[2]!r},{r[3]!r},{p!r},{k!r}\n" for t, r, p, k in rows)


def _run(args: argparse.Namespace) -> int:
    if not args.dry_run:
        return _live(args)
    live_only = {
        "--telemetry": args.telemetry,
        "--port": args.port,
        "--baud": args.baud,
        "--approach-speed": args.approach_speed,
    }
    for option, value in live_only.items():
        if value is not None:
            raise InputError(f"{option}: only for a live replay (without --dry-run)")
    if args.rate is None:
        args.rate = 50.0
    # Checked before any work, so nothing is half-written when the extra is missing.
    if args.plot is not None and importlib.util.find_spec("matplotlib") is None:
        raise InputError(PLOT_INSTALL_HINT)

    # Every output path is checked before any work, so bad input writes nothing.
    out_path = None if args.output is None else check_output_path(args.output, "--output")
    plot_path = None if args.plot is None else check_output_path(args.plot, "--plot")

    from bridge.keyframes import load_keyframes
    from bridge.tour import TooManySamplesError, sample, sample_joints

    keyframes = load_keyframes(args.file)
    if not math.isfinite(keyframes.times[-1] - keyframes.times[0]):
        raise InputError(f"{args.file}: the keyframe times span more seconds than a float holds")
    joints = _azel_tour(args, keyframes) if keyframes.is_azel else None
    try:
        if joints is not None:
            samples = sample_joints(joints, args.rate)
        else:
            samples = sample(keyframes, args.rate, args.interp, unwrap=args.unwrap_pan)
    except TooManySamplesError as exc:
        raise InputError(f"--rate: {exc}; lower the rate") from None
    log.info(
        "%s: %d keyframes, %d samples at %g Hz (%s)",
        args.file,
        len(keyframes),
        len(samples.t),
        args.rate,
        args.interp,
    )
    # The plot is rendered first (to a temporary file), so a failing plot leaves no CSV behind; each
    # file appears whole under its name or not at all (an error or Ctrl-C removes the temporary file).
    with contextlib.ExitStack() as stack:
        if plot_path is not None:
            from bridge.cli.plot import plot_tour

            tmp_plot = stack.enter_context(atomic_output(plot_path, "--plot", suffix=".png"))
            try:
                interp = "joints" if joints is not None else args.interp
                plot_tour(
                    samples,
                    keyframes,
                    tmp_plot,
                    title=f"{Path(args.file).name} ({interp}, {args.rate:g} Hz)",
                    joints=joints,
                )
            except OSError as exc:
                raise InputError(f"--plot {args.plot}: cannot write: {exc.strerror or exc}") from None
        if out_path is None:
            write_csv(samples, sys.stdout)
            sys.stdout.flush()
        else:
            tmp_csv = stack.enter_context(atomic_output(out_path, "--output"))
            with tmp_csv.open("w", encoding="utf-8", newline="") as fh:
                write_csv(samples, fh)
    return 0


def _live(args: argparse.Namespace) -> int:
    """Play the tour on the gimbal; 0 when it ended (arrived, or arrival timed out with a warning)."""
    for option, value in (
        ("--output", args.output),
        ("--rate", args.rate),
        ("--unwrap-pan", args.unwrap_pan or None),
    ):
        if value is not None:
            raise InputError(f"{option}: only for --dry-run")
    if args.plot is not None and importlib.util.find_spec("matplotlib") is None:
        raise InputError(PLOT_INSTALL_HINT)
    plot_path = None if args.plot is None else check_output_path(args.plot, "--plot")
    tel_path = None if args.telemetry is None else check_output_path(args.telemetry, "--telemetry")

    from bridge.cli._rig import handle_signals, load_rig_config
    from bridge.control.params import params_from_config
    from bridge.daemon.build import DaemonParts, build_daemon, tick_tolerance
    from bridge.daemon.loop import TickInfo
    from bridge.daemon.replay import ReplayRun, check_tour
    from bridge.daemon.telemetry import CSV_HEADER, csv_row
    from bridge.keyframes import load_keyframes
    from bridge.tour import JointTour, Tour

    cfg = load_rig_config(args)
    keyframes = load_keyframes(args.file)
    params = params_from_config(cfg)
    tour: Tour | JointTour
    if keyframes.is_azel:
        tour = _azel_tour(args, keyframes, cfg)
    else:
        check_tour(keyframes, params)
        tour = Tour(keyframes, args.interp)
        _warn_outside_limits(tour, params, args.file)
    approach = math.radians(args.approach_speed if args.approach_speed else cfg.motion.approach_speed_deg_s)
    replay = ReplayRun(
        tour,
        params,
        speed=args.speed,
        loops=args.loop,
        approach_speed=approach,
        arrival_timeout=cfg.motion.arrival_timeout_s,
        tolerance=tick_tolerance(cfg),
        name=Path(args.file).name,
    )
    rows: list[str] = []
    progress = _Progress(sys.stderr.isatty(), tour.end - tour.start, args.loop, args.speed)
    t0: list[float] = []
    built: list[DaemonParts] = []

    def observe(info: TickInfo) -> None:
        rows.append(csv_row(info.t - t0[0], info.state.target, info.state.command, info.present))
        progress.show(replay)
        if replay.done:
            built[0].daemon.request_stop("replay done")

    def on_built(parts: DaemonParts) -> None:
        built.append(parts)
        # a signal from here on is a stop request, taken as the loop begins (setup included)
        stack.enter_context(handle_signals(parts.daemon))

    with contextlib.ExitStack() as stack:
        parts = build_daemon(stack, cfg, observers=[observe], plan=replay, on_built=on_built)
        parts.start()
        daemon = parts.daemon
        t0.append(parts.clock.monotonic())
        daemon.run(shutdown=False)
        interrupted = daemon.stop_reason != "replay done"
        # Ctrl-C: the configured shutdown policy; the tour's end: hold the last keyframe, torque on
        daemon.shutdown(None if interrupted else "hold")
        progress.done()
        if tel_path is not None:
            with atomic_output(tel_path, "--telemetry") as tmp:
                tmp.write_text(CSV_HEADER + "\n" + "".join(r + "\n" for r in rows))
        if plot_path is not None:
            from bridge.cli.plot import plot_telemetry

            with atomic_output(plot_path, "--plot", suffix=".png") as tmp:
                plot_telemetry(rows, tmp, title=f"{Path(args.file).name}: commanded vs present")
    if interrupted:
        log.warning("replay stopped (%s)", daemon.stop_reason)
        return 130 if daemon.stop_reason == "SIGINT" else 0
    if not replay.arrived:
        timeout = cfg.motion.arrival_timeout_s
        say(f"bridge replay: warning: the servos did not report arrival within {timeout:g} s")
    return 0


def _azel_tour(args: argparse.Namespace, keyframes: Any, cfg: Any = None) -> Any:
    """Az/el keyframes planned for the rig of ``--config`` (:func:`bridge.daemon.prepare.jobs.azel_tour`)."""
    from bridge.cli._rig import load_rig_config
    from bridge.control.params import params_from_config
    from bridge.daemon.prepare.jobs import azel_tour

    if cfg is None:
        cfg = load_rig_config(args)
    return azel_tour(keyframes, params_from_config(cfg), args.interp)


class _Progress:
    """A progress bar on a terminal (stderr)."""

    def __init__(self, enabled: bool, span: float, loops: int, speed: float) -> None:
        self.enabled = enabled
        self.total = span * loops / speed
        self._last = -1

    def show(self, replay: Any) -> None:
        if not self.enabled:
            return
        frac = replay.progress
        n = int(frac * 40)
        if n == self._last:
            return
        self._last = n
        sys.stderr.write(f"\r[{'#' * n}{'.' * (40 - n)}] {frac * 100:5.1f}% {replay.phase:8s}")
        sys.stderr.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


def _warn_outside_limits(tour: Any, params: Any, name: str) -> None:
    """Warn when the path between keyframes leaves the joint limits (the head then holds at the limit or
    goes the long way round, within its speed bound)."""
    from bridge.control.kinematics import project

    span = tour.end - tour.start
    n = max(1, min(100_000, math.ceil(span * 100)))
    previous = params.home
    for k in range(n + 1):
        t = tour.start + span * k / n
        joints, clamped = project(tour.at(t), params.limits, previous)
        previous = joints
        if clamped:
            log.warning(
                "%s: the path leaves the joint limits near t=%.2f s; the gimbal holds at the limit or takes "
                "the long way round there",
                name,
                t,
            )
            return
