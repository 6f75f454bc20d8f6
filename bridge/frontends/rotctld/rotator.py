"""The rig as a hamlib rotator: rotctld's commands turned into steering, and their answers.

Azimuth is degrees clockwise from north seen from above; elevation is the tilt. ``north_pan`` is the pan
(rad) that faces north, so ``az = north_pan - pan`` (pan is counter-clockwise). ``P az el`` takes the
azimuth modulo 360 and picks, among the pans within the joint limits that face it, the one nearest the
current target (a tie: the one nearer pan 0); none, or an elevation outside the tilt limits, answers
``RPRT -1`` and moves nothing. ``p`` reports where the servos are: az in [0, 360), el. ``M dir speed``:
dir 2 up, 4 down, 8 left (CCW), 16 right (CW), and hamlib's diagonals 32 up-left, 64 up-right,
128 down-left, 256 down-right (or the names ``UP``, ``LEFT``, ``CCW``, ``UP_LEFT``, ...); speed 1-100 %
of ``move_speed`` (-1, hamlib's ROT_SPEED_NOCHANGE, is 50 %); the move runs until ``S``, ``P``, ``K``
or a limit (no deadman: a rotator keeps turning after its client goes). ``M`` sets both axes' rates:
the axis it does not name stops. ``S`` stops, ``K`` parks at the home pose.

Numbers are read as rotctld reads them: ``sscanf("%f")`` for ``P`` (the first ``,`` of each value
taken for a decimal point, a number prefix enough: ``10abc`` is 10), ``sscanf("%d")`` for ``M``.

Pure: :func:`handle` takes the request, the rig and its pose, and returns what to command and how to
answer.
"""

from __future__ import annotations

import math
import re
import struct
from dataclasses import dataclass

from bridge.frontends.rotctld.protocol import (
    RIG_EINVAL,
    RIG_EIO,
    RIG_ENAVAIL,
    RIG_ERJCTED,
    DumpState,
    Request,
    answer_dump_state,
    answer_error,
    answer_info,
    answer_ok,
    answer_position,
)
from bridge.frontends.steering import Goto, Home, Limits, Pose, Rate, Steering, Stop, within

__all__ = [
    "MOVE_DIRECTIONS",
    "Handling",
    "RotatorRig",
    "azimuth_deg",
    "c_float",
    "c_int",
    "handle",
    "move_rates",
    "pan_for_azimuth",
]

#: ``M``'s directions: hamlib's ROT_MOVE_* bits -> (pan sign, tilt sign); pan + is left (CCW).
MOVE_DIRECTIONS: dict[int, tuple[int, int]] = {
    2: (0, 1),  # UP
    4: (0, -1),  # DOWN
    8: (1, 0),  # LEFT, CCW
    16: (-1, 0),  # RIGHT, CW
    32: (1, 1),  # UP_LEFT, UP_CCW
    64: (-1, 1),  # UP_RIGHT, UP_CW
    128: (1, -1),  # DOWN_LEFT, DOWN_CCW
    256: (-1, -1),  # DOWN_RIGHT, DOWN_CW
}
_DIRECTION_NAMES = {
    "UP": 2, "DOWN": 4, "LEFT": 8, "CCW": 8, "RIGHT": 16, "CW": 16,
    "UP_LEFT": 32, "UP_CCW": 32, "UP_RIGHT": 64, "UP_CW": 64,
    "DOWN_LEFT": 128, "DOWN_CCW": 128, "DOWN_RIGHT": 256, "DOWN_CW": 256,
}  # fmt: skip
_SPEED_NOCHANGE = -1

_C_FLOAT = re.compile(
    r"[ \t\n\v\f\r]*([+-]?)(?:"
    r"(0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][+-]?[0-9]+)?)"
    r"|((?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)"
    r"|(inf(?:inity)?|nan(?:\([0-9A-Za-z_]*\))?)"
    r")",
    re.IGNORECASE,
)
_C_INT = re.compile(r"[ \t\n\v\f\r]*([+-]?[0-9]+)")
_FLOAT32_MAX = struct.unpack("<f", b"\xff\xff\x7f\x7f")[0]


def c_float(text: str) -> float | None:
    """``sscanf(text, "%f")`` (a C float): the number that starts ``text``, or ``None`` when none does.
    Decimal, hexadecimal (``0x1p3``), ``inf``, ``nan``; a value beyond the float range is infinite."""
    m = _C_FLOAT.match(text)
    if m is None:
        return None
    sign, hexa, dec, special = m.groups()
    if hexa is not None:
        mantissa, _, exp = hexa[2:].lower().partition("p")
        whole, _, frac = mantissa.partition(".")
        value = int(whole or "0", 16) + (int(frac, 16) / 16 ** len(frac) if frac else 0.0)
        value = math.ldexp(value, int(exp or "0"))
    elif dec is not None:
        value = float(dec)
    else:
        value = math.inf if special.lower().startswith("inf") else math.nan
    if sign == "-":
        value = -value
    if math.isfinite(value) and abs(value) > _FLOAT32_MAX:
        return math.copysign(math.inf, value)
    return float(struct.unpack("<f", struct.pack("<f", value))[0]) if math.isfinite(value) else value


def c_int(text: str) -> int | None:
    """``sscanf(text, "%d")``: the decimal integer that starts ``text`` (``None``: none, or beyond a C
    ``int``)."""
    m = _C_INT.match(text)
    if m is None:
        return None
    value = int(m.group(1))
    return value if -(2**31) <= value < 2**31 else None


def azimuth_deg(pan: float, north_pan: float) -> float:
    """The azimuth (deg, [0, 360)) the camera faces at ``pan`` (rad) when ``north_pan`` faces north."""
    az = math.degrees(north_pan - pan) % 360.0
    return 0.0 if az >= 360.0 else az


def pan_for_azimuth(az_deg: float, north_pan: float, limits: Limits, current_pan: float) -> float | None:
    """The pan (rad) within the joint limits that faces azimuth ``az_deg`` (taken modulo 360), nearest
    ``current_pan`` (a tie: the one nearer 0); ``None`` when no pan within the limits faces it."""
    if not math.isfinite(az_deg):
        return None
    base = north_pan - math.radians(az_deg % 360.0)
    turn = 2.0 * math.pi
    k_lo = math.ceil((limits.pan_min - base) / turn) - 1
    k_hi = math.floor((limits.pan_max - base) / turn) + 1
    candidates = []
    for k in range(k_lo, k_hi + 1):
        pan = base + k * turn
        if within(pan, limits.pan_min, limits.pan_max):
            candidates.append(min(max(pan, limits.pan_min), limits.pan_max))
    if not candidates:
        return None
    return min(candidates, key=lambda p: (abs(p - current_pan), abs(p), p))


def move_rates(direction: int, speed: int, move_speed: float) -> tuple[float, float] | None:
    """``M``'s (pan, tilt) rates (rad/s) for a ROT_MOVE_* ``direction`` and a ``speed`` of 1-100 %
    (or -1: 50 %) of ``move_speed`` rad/s; ``None`` for any other direction or speed."""
    signs = MOVE_DIRECTIONS.get(direction)
    if signs is None:
        return None
    if speed == _SPEED_NOCHANGE:
        speed = 50
    if not 1 <= speed <= 100:
        return None
    v = move_speed * speed / 100.0
    return signs[0] * v, signs[1] * v


@dataclass(frozen=True)
class RotatorRig:
    """What the rotator knows of the rig: the joint limits, the pan facing north (rad), the speed of
    ``M`` at 100 % (rad/s, ``rotator.move_speed_deg_s``) and the ``_`` info line."""

    limits: Limits
    north_pan: float = 0.0
    move_speed: float = math.radians(30.0)
    info: str = "bridge pan-tilt gimbal"

    def dump_state(self) -> DumpState:
        return DumpState(min_el=math.degrees(self.limits.tilt_min), max_el=math.degrees(self.limits.tilt_max))


@dataclass(frozen=True)
class Handling:
    """What to do with one request: ``steer`` the command layer (``None``: nothing to command), then
    answer with :meth:`reply`. ``close``: end the connection afterwards (``q``, or a reader overflow)."""

    request: Request | None
    steer: Steering | None = None
    answer: bytes = b""
    close: bool = False

    def reply(self, accepted: bool = True) -> bytes:
        """The answer once the command layer took ``steer`` (``accepted``) or refused it (the lease is
        held elsewhere, a fault holds the rig): ``RPRT -9`` then."""
        if self.steer is not None and not accepted and self.request is not None:
            return answer_error(self.request, RIG_ERJCTED)
        return self.answer


def handle(req: Request, rig: RotatorRig, pose: Pose | None) -> Handling:
    """What ``req`` asks of the rig at ``pose`` (``None``: no reading of the servos yet)."""
    name = req.name
    if req.spec is None:
        return Handling(req, answer=answer_error(req, 4))
    if name == "set_pos":
        az = c_float(req.args[0].replace(",", ".", 1)) if req.args else None
        el = c_float(req.args[1].replace(",", ".", 1)) if len(req.args) > 1 else None
        if az is None or el is None:
            return Handling(req, answer=answer_error(req, RIG_EINVAL))
        tilt = math.radians(el)
        current = pose.target_pan if pose is not None else 0.0
        pan = pan_for_azimuth(az, rig.north_pan, rig.limits, current)
        if pan is None or not within(tilt, rig.limits.tilt_min, rig.limits.tilt_max):
            return Handling(req, answer=answer_error(req, RIG_EINVAL))
        tilt = min(max(tilt, rig.limits.tilt_min), rig.limits.tilt_max)
        return Handling(req, Goto(pan, tilt), answer_ok(req))
    if name == "get_pos":
        if pose is None:
            return Handling(req, answer=answer_error(req, RIG_EIO))
        az = azimuth_deg(pose.present_pan, rig.north_pan)
        return Handling(req, answer=answer_position(req, az, math.degrees(pose.present_tilt)))
    if name == "stop":
        return Handling(req, Stop(), answer_ok(req))
    if name == "park":
        return Handling(req, Home(), answer_ok(req))
    if name == "move":
        text = req.args[0] if req.args else ""
        direction = _DIRECTION_NAMES.get(text)
        if direction is None:
            direction = c_int(text)
        speed = c_int(req.args[1]) if len(req.args) > 1 else None
        rates = None if direction is None or speed is None else move_rates(direction, speed, rig.move_speed)
        if rates is None:
            return Handling(req, answer=answer_error(req, RIG_EINVAL))
        return Handling(req, Rate(rates[0], rates[1], deadman=False), answer_ok(req))
    if name == "get_info":
        return Handling(req, answer=answer_info(req, rig.info))
    if name == "dump_state":
        return Handling(req, answer=answer_dump_state(req, rig.dump_state()))
    return Handling(req, answer=answer_error(req, RIG_ENAVAIL))
