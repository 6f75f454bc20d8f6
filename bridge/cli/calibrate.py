"""``bridge calibrate --joint NAME``: find a joint's mechanical stops and write its limits.

    bridge calibrate --joint NAME [--margin-deg D] [--output FILE] [--speed-deg-s S]
                     [--config FILE] [--port PATH] [--baud N] [--check-direction]

The joint's servo (only it) is driven gently toward each stop: extended or current-based position mode,
a slow profile, the effort held at a quarter of the motor's (Goal Current on models with current
sensing, else Goal PWM), so the servo's Overload never comes near. Every setting it changes is restored
at the end, and the joint goes back to where it started. The output is a copy of the config file with
only that joint's ``min_deg``/``max_deg`` changed: the stops moved inward by the margin (default 5 deg);
the file's text, comments and order are kept. Without ``--output`` the copy goes to stdout; progress
goes to stderr.

``--check-direction`` instead moves the joint +5 deg (its ``direction`` applied) and back, and asks
whether it turned the way a positive angle must (pan: counter-clockwise seen from above; tilt: up).

Exit 0 done; 2 bad input (nothing moved); 1 no servo, no stop within a turn, or a joint that does not
move (its settings restored).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bridge.cli._say import say
from bridge.errors import DeviceError, InputError

from ._one_line import add_parser
from ._paths import atomic_output, check_output_path
from ._rig import add_rig_args, load_rig_config, positive_float

if TYPE_CHECKING:
    from bridge.config import JointConfig

log = logging.getLogger(__name__)

CHECK_DEG = 5.0


def _margin(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (0.0 <= value <= 90.0):
        raise argparse.ArgumentTypeError(f"must be 0 to 90 degrees, got {text!r}")
    return value


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = add_parser(
        sub,
        "calibrate",
        help="find a joint's mechanical stops and write its limits into a copy of the config",
        description="Drive one joint gently to both of its mechanical stops and write a copy of the config "
        "with that joint's min_deg/max_deg set to the stops moved inward by the margin.",
    )
    p.add_argument("--joint", metavar="NAME", required=True, help="the joint (its name in [[joints]])")
    p.add_argument(
        "--margin-deg",
        type=_margin,
        default=5.0,
        metavar="D",
        help="keep this far from each stop (default 5)",
    )
    p.add_argument("--output", metavar="FILE", help="the calibrated config (default: stdout)")
    p.add_argument(
        "--speed-deg-s", type=positive_float, default=30.0, metavar="S", help="search speed (default 30)"
    )
    p.add_argument(
        "--check-direction",
        action="store_true",
        help="move the joint +5 deg and back and ask whether `direction` matches (no search)",
    )
    add_rig_args(p)
    p.set_defaults(func=_run)


def _say(text: str) -> None:
    say(f"bridge calibrate: {text}")


def _config_text(args: argparse.Namespace, cfg: Any) -> tuple[str, str]:
    """The config file's text and its name (the built-in defaults' dump when there is no file)."""
    from bridge.config import default_config_path, dump_config

    path = Path(args.config) if args.config is not None else default_config_path()
    if path is None:
        return dump_config(cfg), "<built-in defaults>"
    try:
        return path.read_text(encoding="utf-8"), str(path)
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None


def _run(args: argparse.Namespace) -> int:
    from bridge.servo.protocols import protocol_of

    cfg = load_rig_config(args)
    names = [j.name for j in cfg.joints]
    if args.joint not in names:
        raise InputError(
            f"--joint: no joint named {args.joint!r} in {cfg.source} (joints: {', '.join(names)})"
        )
    index = names.index(args.joint)
    joint = cfg.joints[index]
    if protocol_of(cfg.bus.protocol).family != "X":
        raise InputError(
            f"--joint {joint.name}: calibrate needs an X-series servo ({joint.model} is not one)"
        )
    out = None if args.output is None else check_output_path(args.output, "--output")
    text, source = ("", "") if args.check_direction else _config_text(args, cfg)

    from bridge.clock import SystemClock
    from bridge.servo.calibrate import CalibrationError, find_stops
    from bridge.servo.errors import TransactionError
    from bridge.servo.interface import ServoBusError, SetupError
    from bridge.servo.link import DxlLink
    from bridge.servo.port import BusPort
    from bridge.servo.rig_setup import check_models, make_joints
    from bridge.servo.units import profile_velocity_raw

    try:
        j = make_joints(cfg.joints)[index]
    except SetupError as exc:
        raise InputError(f"{cfg.source}: {exc}") from None
    speed_raw = profile_velocity_raw(args.speed_deg_s, joint.model)
    clock = SystemClock()
    port = BusPort(cfg.bus.port, cfg.bus.baud, usb_latency_s=cfg.bus.usb_latency_ms / 1000.0)
    try:
        port.open()
        link = DxlLink(port, cfg.bus.protocol)
        check_models(link, [j])
        if args.check_direction:
            return _check_direction(link, j, clock, speed_raw)
        _say(f"{joint.name}: ID {joint.id} ({joint.model}) at {cfg.bus.baud} bit/s on {cfg.bus.port}")
        stops = find_stops(link, j.servo_id, j.table, clock=clock, speed_raw=speed_raw, progress=_say)
    except SetupError as exc:
        raise InputError(str(exc)) from None
    except CalibrationError as exc:
        raise DeviceError(f"{joint.name}: {exc} (settings restored)") from None
    except (ServoBusError, TransactionError) as exc:
        raise DeviceError(f"{joint.name}: {exc}") from None
    finally:
        port.close()
    return _write(args, cfg, index, stops, text, source, out)


def _angle_deg(tick: int, joint: JointConfig) -> float:
    from bridge.servo.units import MODEL_UNITS

    return (tick - joint.zero_tick) * joint.direction * MODEL_UNITS[joint.model].degrees_per_tick


def _write(
    args: argparse.Namespace, cfg: Any, index: int, stops: Any, text: str, source: str, out: Path | None
) -> int:
    from bridge.config import parse_config
    from bridge.config_text import check_only_limits_changed, format_deg, set_joint_limits
    from bridge.servo.interface import SetupError
    from bridge.servo.rig_setup import make_joints

    joint = cfg.joints[index]
    a, b = _angle_deg(stops.low, joint), _angle_deg(stops.high, joint)
    stop_lo, stop_hi = min(a, b), max(a, b)
    lo, hi = stop_lo + args.margin_deg, stop_hi - args.margin_deg
    if joint.axis == "tilt":
        lo, hi = max(lo, -90.0), min(hi, 90.0)
    _say(
        f"{joint.name}: stops at {stop_lo:.2f} and {stop_hi:.2f} deg (ticks {stops.low} and {stops.high}); "
        f"limits {format_deg(lo)} .. {format_deg(hi)} deg"
    )
    if not lo < hi:
        raise DeviceError(
            f"{joint.name}: the stops are {stop_hi - stop_lo:.2f} deg apart, too close for a margin of "
            f"{args.margin_deg:g} deg on each side"
        )
    lo, hi = float(format_deg(lo)), float(format_deg(hi))
    new_joint = dataclasses.replace(joint, min_deg=lo, max_deg=hi)
    try:
        make_joints([new_joint])
    except SetupError as exc:
        raise DeviceError(
            f"{joint.name}: limits {lo:g} .. {hi:g} deg cannot be ticks of this joint ({exc}); "
            'change its zero_tick or use mode = "extended_position"'
        ) from None
    original = parse_config(text, source)
    edited = set_joint_limits(text, index, lo, hi, source)
    check_only_limits_changed(original, edited, index, source)
    if out is None:
        sys.stdout.write(edited)
        sys.stdout.flush()
    else:
        with atomic_output(out, "--output") as tmp:
            tmp.write_text(edited, encoding="utf-8")
        _say(f"{joint.name}: written to {out}")
    return 0


def _check_direction(link: Any, j: Any, clock: Any, speed_raw: int) -> int:
    from bridge.servo.calibrate import nudge
    from bridge.servo.units import MODEL_UNITS

    joint = j.config
    per_deg = 1.0 / MODEL_UNITS[joint.model].degrees_per_tick
    delta = round(joint.direction * CHECK_DEG * per_deg)
    start, reached = nudge(link, j.servo_id, j.table, delta, clock=clock, speed_raw=speed_raw)
    moved = reached - start
    print(
        f"{joint.name}: +{CHECK_DEG:g} deg (direction = {joint.direction:+d}) moved ID {joint.id} from tick "
        f"{start} to {reached} ({moved:+d} ticks) and back",
        flush=True,
    )
    if abs(moved) < abs(delta) / 2:
        raise DeviceError(f"{joint.name}: the joint did not move {CHECK_DEG:g} deg (blocked, or at a stop?)")
    want = {
        "pan": "counter-clockwise seen from above (the camera to the left)",
        "tilt": "up (the camera looked higher)",
        "roll": "clockwise seen from behind the camera",
    }[joint.axis]
    print(f"a positive {joint.axis} turns {want}. Did it? [y/n] ", end="", flush=True)
    answer = sys.stdin.readline().strip().lower()
    print()
    if answer.startswith("y"):
        print(f"{joint.name}: direction = {joint.direction:+d} matches")
    elif answer.startswith("n"):
        print(f"{joint.name}: direction does not match: set direction = {-joint.direction:+d} for this joint")
    else:
        print(f"{joint.name}: no answer; direction = {joint.direction:+d} unchecked")
    return 0
