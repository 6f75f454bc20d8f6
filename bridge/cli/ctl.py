"""``bridge ctl``: talk to a running daemon over its control socket.

    bridge ctl [--socket PATH | --config FILE] state | stats | goto --pan DEG --tilt DEG | goto --q W X Y Z
        | home | preset NAME | store NAME | hold [on|off] | recenter | mapping MODE
        | replay FILE [--speed F] [--loop N] [--interp I] | replay-stop | clear-faults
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
    if c == "goto":
        if args.q is not None:
            if any(v is not None for v in (args.pan, args.tilt, args.roll)):
                raise InputError("goto: give --q or --pan/--tilt/--roll, not both")
            return {"cmd": "goto", "q": list(args.q)}
        msg: dict[str, Any] = {"cmd": "goto"}
        for key, value in (("pan_deg", args.pan), ("tilt_deg", args.tilt), ("roll_deg", args.roll)):
            if value is not None:
                if not math.isfinite(value):
                    raise InputError(f"goto: --{key[:-4]} must be a finite number")
                msg[key] = value
        if len(msg) == 1:
            raise InputError("goto: give --pan and/or --tilt (degrees), or --q W X Y Z")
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
    with CtlClient(path) as client:  # CtlConnectionError is a DeviceError: exit 1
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
