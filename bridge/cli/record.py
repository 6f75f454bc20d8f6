"""``bridge record OUT.jsonl``: record keyframes while you steer, loadable by ``bridge replay``.

    bridge record OUT.jsonl [--config FILE] [--hid SELECTOR] [--port PATH] [--baud N]
                  [--rate HZ | --on-button N] [--duration S] [--by-hand]

The daemon runs as ``bridge run`` does (trackball, control socket, policies); each keyframe is where
the camera is (the servos' present position; the commanded one while a read fails), ``--rate`` times a
second (default 10) or once per press of button ``N``. Times start at 0 and increase strictly. A pan-tilt
rig writes ``{"t", "pan_deg", "tilt_deg"}`` lines (``{"t", "q"}`` where the tilt is past +-90 deg, over the
top), a rig with a roll joint ``{"t", "q"}``. The file is
written to a temporary name and renamed into place when the recording stops (Ctrl-C included): what was
recorded is kept, and OUT never holds half a line.

``--by-hand`` teaches instead of steering: the daemon in teach mode (``Daemon.teach``): torque off on the
rig's joints (only theirs), the pose recorded as you move the rig, steering refused with the reason, and
torque back on at the end holding where it was left (goal = present: nothing drops or jumps).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
from typing import Any

from ._one_line import add_parser
from ._paths import atomic_output, check_output_path
from ._rig import add_rig_args, load_rig_config, positive_float

log = logging.getLogger(__name__)


def _button(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a button number: {text!r}") from None
    if not 1 <= n <= 32:
        raise argparse.ArgumentTypeError(f"button numbers are 1 to 32, got {text!r}")
    return n


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = add_parser(sub, "record", help="record keyframes while you steer (JSON Lines for bridge replay)")
    p.add_argument("out", metavar="OUT.jsonl", help="the keyframe file to write")
    add_rig_args(p)
    p.add_argument("--hid", metavar="SELECTOR", help="the trackball (default input.device)")
    when = p.add_mutually_exclusive_group()
    when.add_argument("--rate", type=positive_float, metavar="HZ", help="keyframes per second (default 10)")
    when.add_argument("--on-button", type=_button, metavar="N", help="one keyframe per press of button N")
    p.add_argument("--duration", type=positive_float, metavar="S", help="stop after S seconds")
    p.add_argument("--socket", metavar="PATH", help="control socket path (overrides socket.path)")
    p.add_argument(
        "--by-hand", action="store_true", help="torque off: record the rig as you move it by hand (teach)"
    )
    p.set_defaults(func=_run, fast_exit=True)


class Recorder:
    """A tick observer that collects keyframes (at a rate, or on a button's presses)."""

    def __init__(self, *, rate: float | None, button: int | None, has_roll: bool) -> None:
        self.period = None if rate is None else 1.0 / rate
        self.button = button
        self.has_roll = has_roll
        self.lines: list[str] = []
        self._t0: float | None = None
        self._next = 0.0
        self._last_t = -math.inf

    def __call__(self, info: Any) -> None:
        from bridge.control.events import Motion

        if not info.state.started:
            return
        if self._t0 is None:
            self._t0 = info.t
        t = round(info.t - self._t0, 6)
        if self.period is not None:
            if t + 1e-9 < self._next:
                return
            while self._next <= t + 1e-9:  # absolute schedule: k / rate, no drift
                self._next += self.period
        else:
            bit = 1 << (self.button - 1) if self.button else 0
            if not any(isinstance(e, Motion) and e.pressed & bit for e in info.events):
                return
        if t <= self._last_t:
            return
        self._last_t = t
        where = info.state.present if info.state.present is not None else info.state.command
        self.lines.append(self.line(t, where))

    def line(self, t: float, joints: tuple[float, float, float]) -> str:
        # a tilt past +-90 deg (a tilt joint that looks over the top) is no elevation: write the orientation
        if self.has_roll or abs(joints[1]) > math.pi / 2:
            from bridge.control.kinematics import quat_from_joints

            return json.dumps({"t": t, "q": [c + 0.0 for c in quat_from_joints(joints)]})
        pan, tilt = math.degrees(joints[0]) + 0.0, math.degrees(joints[1]) + 0.0
        return json.dumps({"t": t, "pan_deg": pan, "tilt_deg": tilt})


def _run(args: argparse.Namespace) -> int:
    cfg = load_rig_config(args)
    if args.socket:
        cfg = dataclasses.replace(cfg, socket=dataclasses.replace(cfg.socket, path=args.socket))
    out = check_output_path(args.out, "OUT")
    if args.hid is not None:
        from bridge.hid.select import parse_selector

        parse_selector(args.hid)
    from bridge.cli.run import run_daemon

    recorder = Recorder(
        rate=args.rate if args.rate is not None or args.on_button is not None else 10.0,
        button=args.on_button,
        has_roll=cfg.has_roll,
    )
    if args.on_button is not None:
        recorder.period = None
    # teaching by hand needs the trackball only for its button (--on-button); steering, it always does
    hid = args.hid if args.hid is not None else cfg.input.device
    if args.by_hand and args.on_button is None and args.hid is None:
        hid = None
    with atomic_output(out, "OUT") as tmp:
        try:
            code = run_daemon(
                cfg,
                hid=hid,
                teach=args.by_hand,
                duration=args.duration,
                telemetry=None,
                summary=None,
                config_path=args.config,
                overrides={"port": args.port, "baud": args.baud},
                tick_observers=[recorder],
            )
        finally:
            tmp.write_text("".join(line + "\n" for line in recorder.lines))
    print(f"bridge record: {len(recorder.lines)} keyframes to {args.out}", flush=True)
    return code
