"""Fuzz the control-message parser: JSON lines as a control-socket client (or a remote operator, or a
web page) sends them, and what the control step then does with the accepted ones.

Target: each line decoded as :mod:`bridge.frontends.socket.server` decodes it (``json.loads`` of the
bytes; a ``ValueError``, ``UnicodeDecodeError`` or ``RecursionError`` is answered ``not a JSON line``),
then the command registry's schemas (``bridge.daemon.commands.registry.REGISTRY``) against the default
rig's parameters (or a rig with a roll joint), then the events of every accepted message through
:func:`bridge.control.step.step` on a started state, tick after tick, as the daemon's loop runs them.

Input: byte 0 selects the rig and the form of the rest: up to 16 lines as they are (a session on one
connection: a ``ball`` down then moves, a mapping switch, a goto...), or an edit script for
:class:`atheris.FuzzedDataProvider` that builds up to 16 messages from the commands and fields of
``docs/control-socket.md`` with values from a list of edge cases (wrong types, NaN and infinities, huge
and tiny numbers, huge integers, odd strings), since byte mutation rarely turns ``200`` into ``1e308``.

Accepted: the JSON decoder's errors the socket catches, and :class:`MessageError` (the socket's
``{"ok": false, "error": ...}``), as documented. A finding is any other exception (in the parser, or in
the step: the loop would die of it), an error of more than one line, or a command outside the joint
limits, not finite, or a goto quaternion that is not a unit one.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # the harness helpers sit next to this script (not a package)

with atheris.instrument_imports(include=_harness.INSTRUMENT):
    from bridge.config import Config, JointConfig
    from bridge.control.events import Goto, Present, Rate
    from bridge.control.params import Params, params_from_config
    from bridge.control.step import State, initial_state, step
    from bridge.daemon.commands.registry import REGISTRY
    from bridge.daemon.commands.schema import MessageError


def _params(roll: bool) -> Params:
    cfg = Config()
    if roll:
        joint = JointConfig(name="roll", id=3, axis="roll", min_deg=-45.0, max_deg=45.0)
        cfg = dataclasses.replace(cfg, joints=[*cfg.joints, joint])
    return params_from_config(cfg)


_RIGS = (_params(False), _params(True))
_FIELDS = (
    "pan_deg", "tilt_deg", "roll_deg", "q", "name", "on", "mode", "phase", "px", "py", "width",
    "height", "file", "speed", "loop", "interp", "action", "force", "id", "client", "cmd", "x",
    "speed_deg_s", "pan_deg_s", "tilt_deg_s", "roll_deg_s", "timeout_s",
)  # fmt: skip
_VALUES: tuple[object, ...] = (
    *(0, 1, -1, 2, 10, 30, 85, 90, -90, 170, -170, 180, 300, 10**20, 10**400, -(10**400), 2**63),
    *(0.0, -0.0, 0.5, 1e-300, 5e-324, 1e-9, 89.99999999, 90.0, 1e150, 1e200, 1e308, -1e308, 1.7e308),
    *(math.nan, math.inf, -math.inf, True, False, None, "", "x", "a", "a" * 65, "down", "move", "up"),
    *("arcball", "trackball", "rate", "euler", "next", "request", "release", "status", "slerp", "squad"),
    *("configs/tours/survey.csv", [], [1, 0, 0, 0], [0, 0, 0, 0], [1e308, 1e308, 1e308, 1e308]),
    *([1e-320, 0, 0, 0], [0.5, 0.5, 0.5, 0.5], [1, 0, 0], [True, 0, 0, 0], {}, {"a": 1}),
)


def _built(fdp: atheris.FuzzedDataProvider) -> list[object]:
    """Messages made of the schema's commands and fields with edge-case values."""
    out: list[object] = []
    for _ in range(fdp.ConsumeIntInRange(1, _MAX_LINES)):
        msg: dict[str, object] = {"cmd": fdp.PickValueInList(list(REGISTRY.names))}
        for _ in range(fdp.ConsumeIntInRange(0, 5)):
            key = fdp.PickValueInList(list(_FIELDS))
            if fdp.ConsumeBool():
                msg[key] = _VALUES[fdp.ConsumeIntInRange(0, len(_VALUES) - 1)]
            else:
                msg[key] = fdp.ConsumeRegularFloat() if fdp.ConsumeBool() else fdp.ConsumeInt(8)
        out.append(msg)
    return out


_MAX_LINES = 16
_TICK = 0.005


def _check(state: State, goals: tuple[float, ...] | None, params: Params) -> None:
    lo, hi = params.limits.lo, params.limits.hi
    for j in (state.target, state.command):
        assert all(math.isfinite(a) for a in j), j
        assert all(lo[k] - 1e-9 <= j[k] <= hi[k] + 1e-9 for k in range(3)), (j, lo, hi)
    assert goals is not None and all(math.isfinite(g) for g in goals), goals


def TestOneInput(data: bytes) -> None:
    if not data:
        return
    params = _RIGS[data[0] & 1]
    state = initial_state(params)
    start = (0.1, 0.05, 0.02) if params.limits.has_roll else (0.1, 0.05)
    state, cmd = step(state, [Present(start)], 0.0, params)
    now = 0.0
    messages: list[object] = []
    if data[0] & 2:
        messages = _built(atheris.FuzzedDataProvider(data[1:]))
    for line in [] if data[0] & 2 else data[1:].split(b"\n")[:_MAX_LINES]:
        if line.strip():
            try:
                messages.append(json.loads(line))  # as the control socket decodes a line
            except (ValueError, UnicodeDecodeError, RecursionError):
                continue
    for msg in messages:
        try:
            _, command = REGISTRY.parse(msg, params)
        except MessageError as exc:
            assert "\n" not in str(exc), str(exc)
            continue
        parsed = list(command.events)
        if command.name == "rate":  # the loop makes a rate's event, with the deadman from its now
            parsed = [Rate(command.args["rates"], now + command.args["timeout"])]
        for ev in parsed:
            if isinstance(ev, Goto) and ev.q is not None:
                assert all(math.isfinite(c) for c in ev.q), ev
                assert abs(math.fsum(c * c for c in ev.q) - 1.0) < 1e-9, ev
        for k in range(3):  # the events at the next tick, then two more ticks of the follower
            now += _TICK
            state, cmd = step(state, parsed if k == 0 else [], now, params)
            _check(state, cmd.goals, params)


def seeds() -> list[bytes]:
    sessions = [
        [{"cmd": "state", "id": 1}, {"cmd": "stats"}, {"cmd": "goto", "pan_deg": 30, "tilt_deg": 10}],
        [{"cmd": "goto", "q": [0.9, 0.1, 0.1, 0.2]}, {"cmd": "home"}, {"cmd": "recenter"}],
        [{"cmd": "store", "name": "a"}, {"cmd": "preset", "name": "a"}, {"cmd": "hold", "on": True}],
        [{"cmd": "hold"}, {"cmd": "mapping", "mode": "next"}, {"cmd": "mapping", "mode": "rate"}],
        [
            {"cmd": "ball", "phase": "down", "px": 200, "py": 150, "width": 400, "height": 300},
            {"cmd": "ball", "phase": "move", "px": 260, "py": 120, "width": 400, "height": 300},
            {"cmd": "ball", "phase": "up"},
        ],
        [
            {"cmd": "mapping", "mode": "euler"},
            {"cmd": "ball", "phase": "down", "px": 10, "py": 10, "width": 20, "height": 20},
            {"cmd": "ball", "phase": "move", "px": 19, "py": 1, "width": 20, "height": 20},
        ],
        [{"cmd": "replay", "file": "configs/tours/survey.csv", "speed": 2, "loop": 3, "interp": "squad"}],
        [{"cmd": "replay_stop"}, {"cmd": "clear_faults"}, {"cmd": "lease", "action": "request"}],
        [{"cmd": "goto", "roll_deg": 10}, {"cmd": "goto", "pan_deg": -170, "tilt_deg": 85}],
        [{"cmd": "watch"}, {"cmd": "lease"}],
    ]
    out = []
    for k, session in enumerate(sessions):
        text = "\n".join(json.dumps(m) for m in session).encode()
        out.append(bytes((k & 1,)) + text)
    out += [bytes((2 | k & 1, k, 7 * k + 1, (11 * k + 5) % 256)) * 6 for k in range(24)]  # built messages
    return out


def dictionary() -> list[bytes]:
    names = [f'"{n}"'.encode() for n in (*REGISTRY.names, *_FIELDS, "slerp", "nlerp", "squad")]
    return [*_harness.JSON_TOKENS, *names]


if __name__ == "__main__":
    _harness.main(TestOneInput, seeds, dictionary())
