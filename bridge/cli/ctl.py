"""``bridge ctl``: talk to a running daemon over its control socket.

    bridge ctl [--socket PATH | --config FILE] state | stats
        | goto --pan DEG --tilt DEG [--speed DEG/S] | goto --q W X Y Z [--speed DEG/S]
        | rate [--pan DEG/S] [--tilt DEG/S] [--timeout S] | stop
        | home | preset NAME | store NAME | hold [on|off] | recenter | mapping MODE
        | replay FILE [--speed F] [--loop N] [--interp I] | replay-stop | clear-faults
        | look --enu E N U | --geo LAT LON ALT_M | --azel AZ EL
        | track --tle FILE [--name NAME] | --body sun|moon | --stop
        | lease [status|request|release] [--force]
        | watch [--count N] [--json] | send JSON

Each command sends one JSON message (``docs/control-socket.md``) and prints the reply as one JSON line
(``state`` and ``stats`` indented). A reply with ``ok: false`` goes to stderr as one line, exit 2; no
daemon at the socket: one line, exit 1. ``watch`` prints telemetry until Ctrl-C (``--json``: the
records themselves, one per line).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from bridge.errors import InputError

from ._one_line import add_parser
from ._remote_ctl import add_ctl_args, run_remote


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = add_parser(sub, "ctl", help="control a running daemon (state, goto, presets, replay, watch)")
    p.add_argument("--socket", metavar="PATH", help="the daemon's control socket (default: from the config)")
    p.add_argument("--config", metavar="FILE", help="take the socket path from this config")
    add_ctl_args(p)  # --remote KEY: the same commands over Zenoh (bridge/cli/_remote_ctl.py)
    cmds = p.add_subparsers(dest="ctl_command", metavar="COMMAND", required=True)
    add_parser(cmds, "state", help="the daemon's state (JSON)")
    add_parser(cmds, "stats", help="loop statistics: rate, jitter, latency (JSON)")
    g = add_parser(cmds, "goto", help="glide to pan/tilt (degrees) or a quaternion")
    g.add_argument("--pan", type=float, metavar="DEG")
    g.add_argument("--tilt", type=float, metavar="DEG")
    g.add_argument("--roll", type=float, metavar="DEG")
    g.add_argument("--q", type=float, nargs=4, metavar=("W", "X", "Y", "Z"))
    g.add_argument("--speed", type=float, metavar="DEG/S", help="glide no faster than this")
    ra = add_parser(cmds, "rate", help="turn at angular rates (deg/s) until --timeout passes or a stop")
    ra.add_argument("--pan", type=float, metavar="DEG/S", default=0.0)
    ra.add_argument("--tilt", type=float, metavar="DEG/S", default=0.0)
    ra.add_argument("--roll", type=float, metavar="DEG/S")
    ra.add_argument("--timeout", type=float, metavar="S", help="the deadman (default policy.rate_timeout_s)")
    add_parser(cmds, "stop", help="stop where it is (a rate, a glide, a replay)")
    add_parser(cmds, "home", help="glide to the home pose")
    for name, what in (
        ("preset", "glide to preset NAME"),
        ("store", "store the orientation as preset NAME"),
        ("forget", "forget preset NAME"),
    ):
        c = add_parser(cmds, name, help=what)
        c.add_argument("name", metavar="NAME")
    h = add_parser(cmds, "hold", help="hold on/off (toggle without an argument): ignore the ball")
    h.add_argument("on", nargs="?", choices=("on", "off"))
    add_parser(cmds, "recenter", help="end the drag; the virtual cursor returns to the centre")
    m = add_parser(cmds, "mapping", help="switch the mapping")
    m.add_argument("mode", choices=("arcball", "trackball", "rate", "euler", "next"))
    r = add_parser(cmds, "replay", help="play a tour on the gimbal")
    r.add_argument("file", metavar="FILE")
    r.add_argument("--speed", type=float, default=1.0)
    r.add_argument("--loop", type=int, default=1)
    r.add_argument("--interp", choices=("slerp", "nlerp", "squad"), default="slerp")
    add_parser(cmds, "replay-stop", help="stop a replay (the gimbal holds where it is)")
    lk = add_parser(
        cmds,
        "look",
        help="point at a place or a direction (docs/look-at.md)",
        description="Point at a place: --enu metres east, north and up of the rig; --geo a WGS84 point "
        "(latitude, longitude in degrees, metres above the ellipsoid; needs [site] in the daemon's "
        "config); or a direction: --azel azimuth (clockwise from true north) and elevation in degrees. "
        "The daemon picks the pose within the joint limits nearest the current one (the flipped pose over "
        "the top where the tilt allows it) or refuses the target naming the limits.",
    )
    look_form = lk.add_mutually_exclusive_group(required=True)
    look_form.add_argument(
        "--enu", type=float, nargs=3, metavar=("E", "N", "U"), help="metres east, north, up"
    )
    look_form.add_argument(
        "--geo", type=float, nargs=3, metavar=("LAT", "LON", "ALT_M"), help="a WGS84 point"
    )
    look_form.add_argument(
        "--azel", type=float, nargs=2, metavar=("AZ", "EL"), help="azimuth, elevation (deg)"
    )
    lk.add_argument("--speed", type=float, metavar="DEG_S", help="glide no faster than this")
    tr = add_parser(
        cmds,
        "track",
        help="follow a satellite (TLE file), the sun or the moon; --stop ends it",
        description="Follow a satellite of a TLE file (--name: its name line; default the first), or the "
        "sun or the moon, re-planned continuously until --stop or another look, goto, home, preset or "
        "track. Needs [site] in the daemon's config and the track extra on the daemon's machine.",
    )
    track_what = tr.add_mutually_exclusive_group(required=True)
    track_what.add_argument(
        "--tle", metavar="FILE", help="a TLE file (3-line sets: a name line, lines 1 and 2)"
    )
    track_what.add_argument("--body", choices=("sun", "moon"))
    track_what.add_argument("--stop", action="store_true", help="end the track; the gimbal holds where it is")
    tr.add_argument("--name", metavar="NAME", help="with --tle: the satellite's name line")
    add_parser(cmds, "clear-faults", help="leave the fault hold once the faulted servos are back")
    le = add_parser(cmds, "lease", help="who holds control; request (--force: take over) or release it")
    le.add_argument("action", nargs="?", choices=("status", "request", "release"), default="status")
    le.add_argument("--force", action="store_true", help="with request: take control from its holder")
    w = add_parser(cmds, "watch", help="print telemetry until Ctrl-C")
    w.add_argument("--count", type=int, metavar="N", help="stop after N records")
    w.add_argument("--json", action="store_true", help="the records as JSON lines")
    s = add_parser(cmds, "send", help="send one raw JSON message")
    s.add_argument("message", metavar="JSON")
    p.set_defaults(func=_run)


def _socket_path(args: argparse.Namespace) -> Path:
    if args.socket:
        return Path(args.socket)
    from bridge.config import Config, default_config_path, load_config

    if args.config:
        cfg = load_config(args.config)
    else:
        path = default_config_path()
        cfg = load_config(path) if path is not None else Config()
    return cfg.socket.resolved_path()


def _message(args: argparse.Namespace) -> dict[str, Any]:
    c = args.ctl_command
    if c == "rate":
        msg: dict[str, Any] = {"cmd": "rate", "pan_deg_s": args.pan, "tilt_deg_s": args.tilt}
        if args.roll is not None:
            msg["roll_deg_s"] = args.roll
        if args.timeout is not None:
            msg["timeout_s"] = args.timeout
        return msg
    if c == "goto":
        if args.q is not None:
            if any(v is not None for v in (args.pan, args.tilt, args.roll)):
                raise InputError("goto: give --q or --pan/--tilt/--roll, not both")
            msg = {"cmd": "goto", "q": list(args.q)}
            if args.speed is not None:
                msg["speed_deg_s"] = args.speed
            return msg
        msg = {"cmd": "goto"}
        for key, value in (("pan_deg", args.pan), ("tilt_deg", args.tilt), ("roll_deg", args.roll)):
            if value is not None:
                if not math.isfinite(value):
                    raise InputError(f"goto: --{key[:-4]} must be a finite number")
                msg[key] = value
        if len(msg) == 1:
            raise InputError("goto: give --pan and/or --tilt (degrees), or --q W X Y Z")
        if args.speed is not None:
            msg["speed_deg_s"] = args.speed
        return msg
    if c in ("preset", "store", "forget"):
        return {"cmd": c, "name": args.name}
    if c == "hold":
        return {"cmd": "hold"} if args.on is None else {"cmd": "hold", "on": args.on == "on"}
    if c == "mapping":
        return {"cmd": "mapping", "mode": args.mode}
    if c == "replay":
        return {
            "cmd": "replay",
            "file": str(Path(args.file).resolve()),
            "speed": args.speed,
            "loop": args.loop,
            "interp": args.interp,
        }
    if c == "look":
        for key in ("enu", "geo", "azel"):
            values = getattr(args, key)
            if values is not None:
                if not all(math.isfinite(v) for v in values):
                    raise InputError(f"look: --{key} must be finite numbers")
                msg = {"cmd": "look", key: list(values)}
        if args.speed is not None:
            msg["speed_deg_s"] = args.speed
        return msg
    if c == "track":
        if args.name is not None and args.tle is None:
            raise InputError("track: --name goes with --tle (a satellite of the file)")
        if args.stop:
            return {"cmd": "track_stop"}
        if args.body is not None:
            return {"cmd": "track", "body": args.body}
        msg = {"cmd": "track", "tle": str(Path(args.tle).resolve())}
        if args.name is not None:
            msg["name"] = args.name
        return msg
    if c == "lease":
        msg = {"cmd": "lease", "action": args.action}
        if args.force:
            msg["force"] = True
        return msg
    if c == "send":
        try:
            obj = json.loads(args.message)
        except ValueError as exc:
            raise InputError(f"send: not JSON: {exc}") from None
        if not isinstance(obj, dict):
            raise InputError("send: the message must be a JSON object")
        return obj
    return {"cmd": c.replace("-", "_")}


def _run(args: argparse.Namespace) -> int:
    from bridge.frontends.socket.client import CtlClient

    if args.remote is not None:
        return run_remote(args, _message, _line)
    path = _socket_path(args)
    if args.ctl_command == "watch":
        return _watch(path, args)
    msg = _message(args)
    # a replay's tour is read and checked before the answer: a long one takes seconds
    timeout = 130.0 if msg.get("cmd") == "replay" else 5.0
    with CtlClient(path, timeout=timeout) as client:  # CtlConnectionError is a DeviceError: exit 1
        reply = client.request(msg)
    if not reply.get("ok"):
        raise InputError(str(reply.get("error", "the daemon refused the request")))
    indent = 2 if args.ctl_command in ("state", "stats") else None
    print(json.dumps(reply, indent=indent))
    return 0


def _watch(path: Path, args: argparse.Namespace) -> int:
    from bridge.frontends.socket.client import CtlClient

    n = 0
    with CtlClient(path) as client:
        for rec in client.watch():
            if args.json:
                print(json.dumps(rec))
            else:
                print(_line(rec))
            sys.stdout.flush()
            n += 1
            if args.count is not None and n >= args.count:
                break
    return 0


def _fmt(j: dict[str, float] | None) -> str:
    if j is None:
        return "    -   /   -  "
    return f"{j['pan_deg']:7.2f}/{j['tilt_deg']:6.2f}"


def _line(rec: dict[str, Any]) -> str:
    flags = [rec.get("mode", "?")]
    if rec.get("hold"):
        flags.append("HOLD")
    if rec.get("fault_hold"):
        flags.append("FAULT " + ",".join(rec.get("faulted", [])))
    if rec.get("input") != "ok":
        flags.append("input " + str(rec.get("input")))
    if rec.get("trackball") == "waiting":
        flags.append("trackball waiting")
    if rec.get("bus") != "ok":
        flags.append("bus " + str(rec.get("bus")))
    return (
        f"t={rec.get('t', 0.0):10.3f}  target {_fmt(rec.get('target'))}  goal {_fmt(rec.get('goal'))}  "
        f"present {_fmt(rec.get('present'))}  {rec.get('rate_hz', 0.0):6.1f} Hz  {' '.join(flags)}"
    )
