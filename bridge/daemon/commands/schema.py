"""The commands' schemas: a message (a decoded JSON object) checked and turned into a :class:`Command`.

Every front end carries the same messages (``docs/control-socket.md``): ``{"cmd": NAME, ...fields}``.
Each command's parser (in :data:`bridge.daemon.commands.registry.REGISTRY`) checks its fields and gives
a :class:`Command` in the registry's own units: radians, rad/s and seconds inside, degrees only in the
message's field names (``pan_deg``, ``speed_deg_s``). A bad message raises :class:`MessageError`, whose
text names the field (``goto: field 'pan_deg' must be a number, got "x"``); nothing moves.

Pure: the parsers take the step's parameters (limits, motion bounds) and nothing else.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from bridge.config import MAPPING_MODES
from bridge.control.events import (
    Event,
    Forget,
    Goto,
    Home,
    Pointer,
    Recall,
    Recenter,
    SetHold,
    SetMapping,
    Stop,
    Store,
)
from bridge.control.kinematics import project
from bridge.control.params import Params
from bridge.errors import InputError
from bridge.pointing.geodesy import enu_to_azel
from bridge.rotation.balls import viewport_to_ball

__all__ = [
    "MAX_BALL",
    "MAX_NAME",
    "Command",
    "MessageError",
    "parse_ball",
    "parse_forget",
    "parse_goto",
    "parse_lease",
    "parse_look",
    "parse_mapping",
    "parse_rate",
    "parse_replay",
    "parse_track",
    "show",
]

MAX_NAME = 64
#: A ``ball`` point farther than this from the viewport's centre (in ball radii) is refused: no pointer
#: is a million radii off its ball, and the ball mappings' squares stay far from overflowing.
MAX_BALL = 1e6
#: The longest deadman a rate command may ask for (s).
MAX_RATE_TIMEOUT_S = 60.0
#: Fields any message may carry besides its own: the command, a request id echoed in the reply, and
#: (remote links) the sender's name.
COMMON_FIELDS = ("cmd", "id", "client")


class MessageError(InputError, ValueError):
    """A message that cannot be acted on; the text names the field."""


@dataclass(frozen=True, slots=True)
class Command:
    """A checked command: its ``name``, its arguments in the registry's units, and the control events it
    gives the step when the loop applies it (for commands that are just events)."""

    name: str
    args: Mapping[str, Any] = field(default_factory=dict)
    events: tuple[Event, ...] = ()


def show(v: Any) -> str:
    """A value as it appears in an error: JSON, cut to 40 characters."""
    try:
        text = json.dumps(v)
    except (TypeError, ValueError):
        text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _finite(v: float) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # a JSON integer beyond the float range
        return False


def number(msg: Mapping[str, Any], cmd: str, key: str, *, required: bool = True) -> float | None:
    """Field ``key``: a finite JSON number (``None`` when absent and not ``required``)."""
    if key not in msg:
        if required:
            raise MessageError(f"{cmd}: field '{key}' is missing")
        return None
    v = msg[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise MessageError(f"{cmd}: field '{key}' must be a number, got {show(v)}")
    if not _finite(v):
        shown = repr(v) if isinstance(v, float) else show(v)
        raise MessageError(f"{cmd}: field '{key}' must be finite, got {shown}")
    return float(v)


def name_field(msg: Mapping[str, Any], cmd: str) -> str:
    """Field ``name``: letters, digits, ``-`` and ``_``, up to :data:`MAX_NAME`."""
    v = msg.get("name")
    if not isinstance(v, str) or not v:
        raise MessageError(f"{cmd}: field 'name' must be a non-empty string, got {show(v)}")
    if len(v) > MAX_NAME or not all(c.isalnum() or c in "-_" for c in v):
        raise MessageError(f"{cmd}: field 'name' must be up to {MAX_NAME} letters, digits, - or _")
    return v


def only(msg: Mapping[str, Any], cmd: str, allowed: tuple[str, ...]) -> None:
    """Refuse any field but ``allowed`` (and the common ones)."""
    for key in msg:
        if key not in allowed and key not in COMMON_FIELDS:
            raise MessageError(f"{cmd}: unknown field '{key}'")


# -- the parsers: (message, params) -> Command ------------------------------------------------------------


def bare(name: str, *events: Event) -> Any:
    """The parser of a command without fields (``state``, ``home``, ...)."""

    def parse(msg: Mapping[str, Any], params: Params) -> Command:
        only(msg, name, ())
        return Command(name, events=events)

    return parse


def parse_preset(msg: Mapping[str, Any], params: Params) -> Command:
    only(msg, "preset", ("name",))
    name = name_field(msg, "preset")
    return Command("preset", {"name": name}, (Recall(name),))


def parse_store(msg: Mapping[str, Any], params: Params) -> Command:
    only(msg, "store", ("name",))
    name = name_field(msg, "store")
    return Command("store", {"name": name}, (Store(name),))


def parse_forget(msg: Mapping[str, Any], params: Params) -> Command:
    only(msg, "forget", ("name",))
    name = name_field(msg, "forget")
    return Command("forget", {"name": name}, (Forget(name),))


def parse_hold(msg: Mapping[str, Any], params: Params) -> Command:
    only(msg, "hold", ("on",))
    on = msg.get("on")
    if on is not None and not isinstance(on, bool):
        raise MessageError(f"hold: field 'on' must be true, false or absent (toggle), got {show(on)}")
    return Command("hold", {"on": on}, (SetHold(on),))


def parse_mapping(msg: Mapping[str, Any], params: Params) -> Command:
    only(msg, "mapping", ("mode",))
    mode = msg.get("mode")
    if mode not in (*MAPPING_MODES, "next"):
        raise MessageError(
            f"mapping: field 'mode' must be one of {', '.join(MAPPING_MODES)}, next; got {show(mode)}"
        )
    return Command("mapping", {"mode": mode}, (SetMapping(str(mode)),))


def parse_lease(msg: Mapping[str, Any], params: Params) -> Command:
    only(msg, "lease", ("action", "force"))
    action = msg.get("action", "status")
    if action not in ("request", "release", "status"):
        raise MessageError(f"lease: field 'action' must be request, release or status, got {show(action)}")
    force = msg.get("force", False)
    if not isinstance(force, bool):
        raise MessageError(f"lease: field 'force' must be true or false, got {show(force)}")
    return Command("lease", {"action": action, "force": force})


def _path(msg: Mapping[str, Any], cmd: str, key: str) -> str:
    f = msg.get(key)
    if not isinstance(f, str) or not f:
        raise MessageError(f"{cmd}: field '{key}' must be a path, got {show(f)}")
    if "\0" in f or len(f) > 4096:
        raise MessageError(f"{cmd}: field '{key}' must be a path (no NUL, at most 4096 characters)")
    return f


def parse_replay(msg: Mapping[str, Any], params: Params) -> Command:
    cmd = "replay"
    only(msg, cmd, ("file", "speed", "loop", "interp"))
    f = _path(msg, cmd, "file")
    speed = number(msg, cmd, "speed", required=False)
    if speed is not None and not speed > 0:
        raise MessageError(f"replay: field 'speed' must be positive, got {speed!r}")
    loops = msg.get("loop", 1)
    if isinstance(loops, bool) or not isinstance(loops, int) or not 1 <= loops <= 1_000_000:
        raise MessageError(f"replay: field 'loop' must be a positive integer, got {show(loops)}")
    interp = msg.get("interp", "slerp")
    if interp not in ("slerp", "nlerp", "squad"):
        raise MessageError(f"replay: field 'interp' must be slerp, nlerp or squad, got {show(interp)}")
    return Command(cmd, {"file": f, "speed": speed or 1.0, "loop": loops, "interp": interp})


def _speed(msg: Mapping[str, Any], cmd: str, key: str, params: Params) -> float | None:
    """An optional speed field in deg/s: positive, at most ``motion.max_speed_deg_s``; rad/s."""
    deg = number(msg, cmd, key, required=False)
    if deg is None:
        return None
    top = math.degrees(params.max_speed)
    if not 0.0 < deg <= top + 1e-9:
        raise MessageError(f"{cmd}: field '{key}': {deg:g} is not in (0, {top:g}] (motion.max_speed_deg_s)")
    return min(math.radians(deg), params.max_speed)


def parse_goto(msg: Mapping[str, Any], params: Params) -> Command:
    """``goto``: joints in degrees or a quaternion, and an optional ``speed_deg_s``."""
    cmd = "goto"
    only(msg, cmd, ("pan_deg", "tilt_deg", "roll_deg", "q", "speed_deg_s"))
    speed = _speed(msg, cmd, "speed_deg_s", params)
    lim = params.limits
    if "q" in msg:
        if any(k in msg for k in ("pan_deg", "tilt_deg", "roll_deg")):
            raise MessageError("goto: give either 'q' or pan_deg/tilt_deg, not both")
        q = msg["q"]
        if not isinstance(q, list) or len(q) != 4:
            raise MessageError(f"goto: field 'q' must be [w, x, y, z], got {show(q)}")
        vals: list[float] = []
        for i, c in enumerate(q):
            if isinstance(c, bool) or not isinstance(c, (int, float)) or not _finite(c):
                raise MessageError(f"goto: field 'q[{i}]' must be a finite number, got {show(c)}")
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
        return Command(cmd, {"q": unit, "speed": speed}, (Goto(q=unit, speed=speed),))
    pan = number(msg, cmd, "pan_deg", required=False)
    tilt = number(msg, cmd, "tilt_deg", required=False)
    roll = number(msg, cmd, "roll_deg", required=False)
    if pan is None and tilt is None and roll is None:
        raise MessageError("goto: give pan_deg and/or tilt_deg (or q)")
    if roll is not None and not lim.has_roll:
        raise MessageError("goto: field 'roll_deg': this rig has no roll joint")
    out = [_joint(cmd, key, deg, lo, hi) for key, deg, lo, hi in _axes(lim, pan, tilt, roll)]
    ev = Goto(pan=out[0], tilt=out[1], roll=out[2], speed=speed)
    return Command(cmd, {"pan": out[0], "tilt": out[1], "roll": out[2], "speed": speed}, (ev,))


def _axes(lim: Any, pan: float | None, tilt: float | None, roll: float | None) -> list[tuple[Any, ...]]:
    return [
        ("pan_deg", pan, lim.pan_tilt.pan_min, lim.pan_tilt.pan_max),
        ("tilt_deg", tilt, lim.pan_tilt.tilt_min, lim.pan_tilt.tilt_max),
        ("roll_deg", roll, lim.roll_min, lim.roll_max),
    ]


def _joint(cmd: str, key: str, deg: float | None, lo: float, hi: float) -> float | None:
    """A joint angle in degrees -> rad, refused outside the limits (naming them in degrees)."""
    if deg is None:
        return None
    rad = math.radians(deg)
    if abs(deg) == 90.0 and key == "tilt_deg":
        rad = math.copysign(math.pi / 2, deg)
    if not lo - 1e-12 <= rad <= hi + 1e-12:
        raise MessageError(
            f"{cmd}: field '{key}': {deg:g} is outside the joint limits "
            f"[{math.degrees(lo):g}, {math.degrees(hi):g}]"
        )
    return min(max(rad, lo), hi)


def parse_rate(msg: Mapping[str, Any], params: Params) -> Command:
    """``rate``: ``pan_deg_s``, ``tilt_deg_s`` (and ``roll_deg_s``) in deg/s, any of them (the others 0),
    each at most ``motion.max_speed_deg_s``; ``timeout_s``: the deadman (default ``policy.rate_timeout_s``).
    The events are made by the loop, which knows the time the deadman counts from."""
    cmd = "rate"
    only(msg, cmd, ("pan_deg_s", "tilt_deg_s", "roll_deg_s", "timeout_s"))
    top = math.degrees(params.max_speed)
    rates: list[float] = []
    for key in ("pan_deg_s", "tilt_deg_s", "roll_deg_s"):
        deg = number(msg, cmd, key, required=False)
        if deg is None:
            rates.append(0.0)
            continue
        if key == "roll_deg_s" and deg and not params.limits.has_roll:
            raise MessageError("rate: field 'roll_deg_s': this rig has no roll joint")
        if abs(deg) > top + 1e-9:
            raise MessageError(
                f"rate: field '{key}': {deg:g} is faster than motion.max_speed_deg_s ({top:g})"
            )
        rates.append(math.radians(deg))
    timeout = number(msg, cmd, "timeout_s", required=False)
    if timeout is None:
        timeout = params.rate_timeout_s
    elif not 0.0 < timeout <= MAX_RATE_TIMEOUT_S:
        raise MessageError(
            f"rate: field 'timeout_s' must be in (0, {MAX_RATE_TIMEOUT_S:g}] s, got {timeout:g}"
        )
    return Command(cmd, {"rates": (rates[0], rates[1], rates[2]), "timeout": timeout})


def _vector(msg: Mapping[str, Any], cmd: str, key: str, n: int, shape: str) -> list[float]:
    v = msg[key]
    if not isinstance(v, list) or len(v) != n:
        raise MessageError(f"{cmd}: field '{key}' must be {shape}, got {show(v)}")
    out: list[float] = []
    for i, c in enumerate(v):
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not _finite(c):
            raise MessageError(f"{cmd}: field '{key}[{i}]' must be a finite number, got {show(c)}")
        out.append(float(c))
    return out


LOOK_FORMS = ("enu", "geo", "azel")


def parse_look(msg: Mapping[str, Any], params: Params) -> Command:
    """``look``: one of ``enu: [E, N, U]`` (metres east, north, up of the rig), ``geo: [lat_deg, lon_deg,
    alt_m]`` (WGS84, height above the ellipsoid; needs ``[site]``) or ``azel: [az_deg, el_deg]``, and an
    optional ``speed_deg_s``. The direction is worked out here (azimuth, elevation, range); the loop picks
    the pose (``handlers.look``)."""
    cmd = "look"
    only(msg, cmd, (*LOOK_FORMS, "speed_deg_s"))
    given = [k for k in LOOK_FORMS if k in msg]
    if len(given) != 1:
        raise MessageError(
            "look: give one of 'enu': [E, N, U], 'geo': [lat_deg, lon_deg, alt_m] or 'azel': [az_deg, el_deg]"
        )
    form = given[0]
    speed = _speed(msg, cmd, "speed_deg_s", params)
    if form == "azel":
        az_deg, el_deg = _vector(msg, cmd, "azel", 2, "[az_deg, el_deg]")
        if not -90.0 <= el_deg <= 90.0:
            raise MessageError(f"look: field 'azel[1]': elevation {el_deg:g} is outside [-90, 90]")
        el = math.copysign(math.pi / 2, el_deg) if abs(el_deg) == 90.0 else math.radians(el_deg)
        az, rng = math.radians(az_deg % 360.0), math.inf
    elif form == "enu":
        e, n, u = _vector(msg, cmd, "enu", 3, "[east_m, north_m, up_m]")
        try:
            az, el, rng = enu_to_azel(e, n, u)
        except InputError:
            raise MessageError(
                f"look: field 'enu': {show([e, n, u])} is the rig's own position and has no direction"
            ) from None
    else:
        if params.site is None:
            raise MessageError("look: no [site] in the config")
        lat, lon, alt = _vector(msg, cmd, "geo", 3, "[lat_deg, lon_deg, alt_m]")
        if not -90.0 <= lat <= 90.0:
            raise MessageError(f"look: field 'geo[0]': latitude {lat:g} is outside [-90, 90]")
        if not -180.0 <= lon <= 360.0:
            raise MessageError(f"look: field 'geo[1]': longitude {lon:g} is outside [-180, 360]")
        if not -1e7 <= alt <= 1e9:
            raise MessageError(f"look: field 'geo[2]': height {alt:g} m is outside [-1e7, 1e9] m")
        lat_r = math.copysign(math.pi / 2, lat) if abs(lat) == 90.0 else math.radians(lat)
        try:
            az, el, rng = params.site.azel_of_geodetic(lat_r, math.radians(lon), alt)
        except InputError:
            raise MessageError(
                f"look: field 'geo': {show([lat, lon, alt])} is the rig's own position and has no direction"
            ) from None
    return Command(cmd, {"form": form, "az": az, "el": el, "range_m": rng, "speed": speed})


TRACK_BODIES = ("sun", "moon")
MAX_TLE_NAME = 128


def parse_track(msg: Mapping[str, Any], params: Params) -> Command:
    """``track``: ``tle`` (a TLE file on the daemon's machine) with an optional ``name`` (a name line of
    the file; without it the first satellite), or ``body``: sun or moon. Needs ``[site]``."""
    cmd = "track"
    only(msg, cmd, ("tle", "name", "body"))
    if params.site is None:
        raise MessageError("track: no [site] in the config")
    if ("tle" in msg) == ("body" in msg):
        raise MessageError("track: give either 'tle' (a TLE file, with an optional 'name') or 'body'")
    if "body" in msg:
        if "name" in msg:
            raise MessageError("track: field 'name' goes with 'tle' (a satellite of the file), not 'body'")
        body = msg["body"]
        if body not in TRACK_BODIES:
            raise MessageError(f"track: field 'body' must be sun or moon, got {show(body)}")
        return Command(cmd, {"body": body})
    path = _path(msg, cmd, "tle")
    name = msg.get("name")
    if name is not None:
        if not isinstance(name, str) or not name.strip():
            raise MessageError(f"track: field 'name' must be a satellite's name, got {show(name)}")
        if len(name) > MAX_TLE_NAME or any(not c.isprintable() for c in name):
            raise MessageError(f"track: field 'name' must be up to {MAX_TLE_NAME} printable characters")
    return Command(cmd, {"tle": path, "name": name})


def parse_ball(msg: Mapping[str, Any], params: Params) -> Command:
    cmd = "ball"
    only(msg, cmd, ("phase", "px", "py", "width", "height"))
    phase = msg.get("phase")
    if phase not in ("down", "move", "up"):
        raise MessageError(f"ball: field 'phase' must be down, move or up, got {show(phase)}")
    if phase == "up" and "px" not in msg:
        return Command(cmd, {"phase": phase}, (Pointer("up"),))
    px = number(msg, cmd, "px")
    py = number(msg, cmd, "py")
    w = number(msg, cmd, "width")
    h = number(msg, cmd, "height")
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
    return Command(cmd, {"phase": phase}, (Pointer(phase, x, y),))


STOP_EVENTS: tuple[Event, ...] = (Stop(),)
HOME_EVENTS: tuple[Event, ...] = (Home(),)
RECENTER_EVENTS: tuple[Event, ...] = (Recenter(),)
