"""Control messages: the JSON objects the control socket, remote links and the web console carry.

:func:`parse_message` checks one message and turns it into control events (the step consumes them) or
an :class:`Op` (something only the loop can do: answer a state query, start a replay, clear faults).
A bad message raises :class:`MessageError`, whose text names the field
(``goto: field 'pan_deg' must be a number, got "x"``); nothing moves. Schema: ``docs/control-socket.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from bridge.config import MAPPING_MODES
from bridge.control.events import Event, Goto, Home, Pointer, Recall, Recenter, SetHold, SetMapping, Store
from bridge.control.kinematics import project
from bridge.control.params import Params
from bridge.errors import InputError
from bridge.rotation.balls import viewport_to_ball

__all__ = ["COMMANDS", "READ_ONLY", "MessageError", "Op", "parse_message"]

#: Every ``cmd`` a message may carry.
COMMANDS = (
    "state",
    "stats",
    "goto",
    "home",
    "preset",
    "store",
    "hold",
    "recenter",
    "mapping",
    "replay",
    "replay_stop",
    "clear_faults",
    "ball",
    "watch",
    "lease",
)

#: Commands that only read: every other command steers, and needs the lease.
READ_ONLY = ("state", "stats", "watch", "lease")

MAX_NAME = 64
#: A ``ball`` point farther than this from the viewport's centre (in ball radii) is refused: no pointer
#: is a million radii off its ball, and the ball mappings' squares stay far from overflowing.
MAX_BALL = 1e6


class MessageError(InputError, ValueError):
    """A message that cannot be acted on; the text names the field."""


@dataclass(frozen=True)
class Op:
    """An operation for the loop itself: ``name`` (state, stats, replay, replay_stop, clear_faults, watch)."""

    name: str
    args: Mapping[str, Any] = field(default_factory=dict)


def _number(msg: Mapping[str, Any], cmd: str, key: str, *, required: bool = True) -> float | None:
    if key not in msg:
        if required:
            raise MessageError(f"{cmd}: field '{key}' is missing")
        return None
    v = msg[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise MessageError(f"{cmd}: field '{key}' must be a number, got {_show(v)}")
    if not _finite(v):
        shown = repr(v) if isinstance(v, float) else _show(v)
        raise MessageError(f"{cmd}: field '{key}' must be finite, got {shown}")
    return float(v)


def _finite(v: float) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # a JSON integer beyond the float range
        return False


def _show(v: Any) -> str:
    import json

    try:
        text = json.dumps(v)
    except (TypeError, ValueError):
        text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _name(msg: Mapping[str, Any], cmd: str) -> str:
    v = msg.get("name")
    if not isinstance(v, str) or not v:
        raise MessageError(f"{cmd}: field 'name' must be a non-empty string, got {_show(v)}")
    if len(v) > MAX_NAME or not all(c.isalnum() or c in "-_" for c in v):
        raise MessageError(f"{cmd}: field 'name' must be up to {MAX_NAME} letters, digits, - or _")
    return v


def _only(msg: Mapping[str, Any], cmd: str, allowed: tuple[str, ...]) -> None:
    for key in msg:
        if key not in allowed and key not in ("cmd", "id", "client"):
            raise MessageError(f"{cmd}: unknown field '{key}'")


def parse_message(msg: object, params: Params) -> list[Event] | Op:
    """Check ``msg`` (a decoded JSON value) and return its events or operation."""
    if not isinstance(msg, dict):
        raise MessageError(f"a message must be a JSON object, got {_show(msg)}")
    cmd = msg.get("cmd")
    if not isinstance(cmd, str):
        raise MessageError(f"field 'cmd' must be one of {', '.join(COMMANDS)}, got {_show(cmd)}")
    if cmd not in COMMANDS:
        import difflib

        near = difflib.get_close_matches(cmd, COMMANDS, n=1)
        hint = f" (did you mean '{near[0]}'?)" if near else ""
        raise MessageError(f"field 'cmd': unknown command {_show(cmd)}{hint}")
    if cmd in ("state", "stats", "clear_faults", "replay_stop", "watch", "home", "recenter"):
        _only(msg, cmd, ())
        if cmd == "home":
            return [Home()]
        if cmd == "recenter":
            return [Recenter()]
        return Op(cmd)
    if cmd == "goto":
        return [_goto(msg, params)]
    if cmd == "preset":
        _only(msg, cmd, ("name",))
        return [Recall(_name(msg, cmd))]
    if cmd == "store":
        _only(msg, cmd, ("name",))
        return [Store(_name(msg, cmd))]
    if cmd == "hold":
        _only(msg, cmd, ("on",))
        on = msg.get("on")
        if on is not None and not isinstance(on, bool):
            raise MessageError(f"hold: field 'on' must be true, false or absent (toggle), got {_show(on)}")
        return [SetHold(on)]
    if cmd == "mapping":
        _only(msg, cmd, ("mode",))
        mode = msg.get("mode")
        if mode not in (*MAPPING_MODES, "next"):
            raise MessageError(
                f"mapping: field 'mode' must be one of {', '.join(MAPPING_MODES)}, next; got {_show(mode)}"
            )
        return [SetMapping(str(mode))]
    if cmd == "ball":
        return [_ball(msg)]
    if cmd == "lease":
        _only(msg, cmd, ("action", "force"))
        action = msg.get("action", "status")
        if action not in ("request", "release", "status"):
            raise MessageError(
                f"lease: field 'action' must be request, release or status, got {_show(action)}"
            )
        force = msg.get("force", False)
        if not isinstance(force, bool):
            raise MessageError(f"lease: field 'force' must be true or false, got {_show(force)}")
        return Op("lease", {"action": action, "force": force})
    # replay
    _only(msg, cmd, ("file", "speed", "loop", "interp"))
    f = msg.get("file")
    if not isinstance(f, str) or not f:
        raise MessageError(f"replay: field 'file' must be a path, got {_show(f)}")
    speed = _number(msg, cmd, "speed", required=False)
    if speed is not None and not speed > 0:
        raise MessageError(f"replay: field 'speed' must be positive, got {speed!r}")
    loops = msg.get("loop", 1)
    if isinstance(loops, bool) or not isinstance(loops, int) or loops < 1:
        raise MessageError(f"replay: field 'loop' must be a positive integer, got {_show(loops)}")
    interp = msg.get("interp", "slerp")
    if interp not in ("slerp", "nlerp", "squad"):
        raise MessageError(f"replay: field 'interp' must be slerp, nlerp or squad, got {_show(interp)}")
    return Op("replay", {"file": f, "speed": speed or 1.0, "loop": loops, "interp": interp})


def _goto(msg: Mapping[str, Any], params: Params) -> Goto:
    cmd = "goto"
    _only(msg, cmd, ("pan_deg", "tilt_deg", "roll_deg", "q"))
    lim = params.limits
    if "q" in msg:
        if any(k in msg for k in ("pan_deg", "tilt_deg", "roll_deg")):
            raise MessageError("goto: give either 'q' or pan_deg/tilt_deg, not both")
        q = msg["q"]
        if not isinstance(q, list) or len(q) != 4:
            raise MessageError(f"goto: field 'q' must be [w, x, y, z], got {_show(q)}")
        vals: list[float] = []
        for i, c in enumerate(q):
            if isinstance(c, bool) or not isinstance(c, (int, float)) or not _finite(c):
                raise MessageError(f"goto: field 'q[{i}]' must be a finite number, got {_show(c)}")
            vals.append(float(c))
        n = math.sqrt(sum(c * c for c in vals))
        if not 0.0 < n < math.inf:  # zero, or squares that overflow or underflow: scale first
            big = max(abs(c) for c in vals)
            if big == 0.0:
                raise MessageError("goto: field 'q' is the zero quaternion")
            vals = [c / big for c in vals]
            n = math.sqrt(sum(c * c for c in vals))
        unit = (vals[0] / n, vals[1] / n, vals[2] / n, vals[3] / n)
        _, clamped = project(unit, lim, (0.0, 0.0, 0.0))
        if clamped:
            raise MessageError("goto: field 'q' points outside the joint limits")
        return Goto(q=unit)
    pan = _number(msg, cmd, "pan_deg", required=False)
    tilt = _number(msg, cmd, "tilt_deg", required=False)
    roll = _number(msg, cmd, "roll_deg", required=False)
    if pan is None and tilt is None and roll is None:
        raise MessageError("goto: give pan_deg and/or tilt_deg (or q)")
    if roll is not None and not lim.has_roll:
        raise MessageError("goto: field 'roll_deg': this rig has no roll joint")
    checks = (
        ("pan_deg", pan, lim.pan_tilt.pan_min, lim.pan_tilt.pan_max),
        ("tilt_deg", tilt, lim.pan_tilt.tilt_min, lim.pan_tilt.tilt_max),
        ("roll_deg", roll, lim.roll_min, lim.roll_max),
    )
    out: list[float | None] = []
    for key, deg, lo, hi in checks:
        if deg is None:
            out.append(None)
            continue
        rad = math.radians(deg)
        if abs(deg) == 90.0 and key == "tilt_deg":
            rad = math.copysign(math.pi / 2, deg)
        if not lo - 1e-12 <= rad <= hi + 1e-12:
            raise MessageError(
                f"goto: field '{key}': {deg:g} is outside the joint limits "
                f"[{math.degrees(lo):g}, {math.degrees(hi):g}]"
            )
        out.append(min(max(rad, lo), hi))
    return Goto(pan=out[0], tilt=out[1], roll=out[2])


def _ball(msg: Mapping[str, Any]) -> Pointer:
    cmd = "ball"
    _only(msg, cmd, ("phase", "px", "py", "width", "height"))
    phase = msg.get("phase")
    if phase not in ("down", "move", "up"):
        raise MessageError(f"ball: field 'phase' must be down, move or up, got {_show(phase)}")
    if phase == "up" and "px" not in msg:
        return Pointer("up")
    px = _number(msg, cmd, "px")
    py = _number(msg, cmd, "py")
    w = _number(msg, cmd, "width")
    h = _number(msg, cmd, "height")
    assert px is not None and py is not None and w is not None and h is not None
    if not (w > 0 and h > 0):
        raise MessageError("ball: fields 'width' and 'height' must be positive")
    try:
        x, y = viewport_to_ball(px, py, w, h)
    except ZeroDivisionError:  # a viewport so small that its ball's radius underflows to 0
        x = y = math.inf
    if not (abs(x) <= MAX_BALL and abs(y) <= MAX_BALL):
        raise MessageError(
            f"ball: fields 'px', 'py': ({px:g}, {py:g}) is more than {MAX_BALL:g} ball radii from the "
            f"centre of a {w:g} x {h:g} viewport"
        )
    return Pointer(phase, x, y)
