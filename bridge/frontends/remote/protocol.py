"""The remote wire format: versioned JSON payloads on the rig's key expressions (``docs/remote.md``).

``KEY/input`` (operator -> gimbal, best effort, latest wins) carries :class:`InputMessage`: a sequence
number, the operator's clock, this batch's reports and button edges, and the *cumulative* counts and
press/release counters of the operator's session, so a lost message loses no motion and no click, and a
duplicate or reordered one is recognised by its sequence number. A message without a batch is a
heartbeat. ``KEY/telemetry`` carries the daemon's telemetry records as they are (``"v": 1``);
``KEY/ctl`` and ``KEY/state`` are queries whose payloads are the control socket's messages and replies.

Pure: :class:`InputEncoder` (operator side) turns the control events of one drained HID batch into a
message, :func:`parse_input` checks a received one (:class:`ProtocolError` names the field).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from bridge.control.events import Event, InputLost, InputResumed, Motion
from bridge.errors import InputError

__all__ = [
    "MAX_BUTTONS",
    "MAX_PAYLOAD",
    "MAX_REPORTS",
    "VERSION",
    "InputEncoder",
    "InputMessage",
    "ProtocolError",
    "ctl_key",
    "decode_json",
    "encode_json",
    "has_wildcard",
    "input_key",
    "parse_input",
    "rig_of",
    "state_key",
    "telemetry_key",
]

VERSION = 1
#: The largest payload read from the network (an input message is a few hundred bytes).
MAX_PAYLOAD = 64 * 1024
#: Reports one input message may carry (hidraw queues 64; a drain reads at most 4096).
MAX_REPORTS = 4096
#: Buttons with press/release counters (HID Button page 1..32, as the config's buttons table).
MAX_BUTTONS = 32
_MAX_INT = 2**53  # JSON integers every reader represents exactly
_MAX_COUNT = 1 << 16  # one report's counts (HID fields are at most 16 bits wide)
_NAME_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_.:@")


class ProtocolError(InputError, ValueError):
    """A payload that is not a valid message; the text names the field."""


# --- key expressions -----------------------------------------------------------------------------------


def input_key(key: str) -> str:
    return f"{key}/input"


def telemetry_key(key: str) -> str:
    return f"{key}/telemetry"


def ctl_key(key: str) -> str:
    return f"{key}/ctl"


def state_key(key: str) -> str:
    return f"{key}/state"


def rig_of(key_expr: str, suffix: str) -> str:
    """``site/mast1/telemetry`` -> ``site/mast1`` (the rig a sample or a reply came from)."""
    tail = "/" + suffix
    return key_expr[: -len(tail)] if key_expr.endswith(tail) else key_expr


def has_wildcard(key: str) -> bool:
    return any(chunk in ("*", "**") for chunk in key.split("/"))


# --- JSON ----------------------------------------------------------------------------------------------


def encode_json(obj: Any) -> bytes:
    """Compact, strict JSON: a NaN or an infinity (an empty run's latency percentile) becomes ``null``."""
    try:
        return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()
    except ValueError:
        return json.dumps(_finite(obj), separators=(",", ":"), allow_nan=False).encode()


def _finite(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def decode_json(payload: bytes) -> Any:
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError(f"payload of {len(payload)} bytes is larger than {MAX_PAYLOAD}")
    try:
        return json.loads(payload)
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:  # RecursionError: nested too deep
        raise ProtocolError(f"not JSON: {exc}") from None


# --- the input message ---------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class InputMessage:
    """One ``KEY/input`` message (``docs/remote.md``).

    ``reports``/``wheel``/``hwheel``/``pressed``/``released`` are this batch's (``batch`` false: a
    heartbeat, none of them; the batch has a ``Motion`` when it has reports, button edges or ``lost``,
    as :func:`bridge.daemon.inputs.events_of` makes them); ``buttons`` the button state after it;
    ``resumed``/``lost`` the trackball's edges within it and ``input_ok`` its state after it.
    ``total`` is ``(dx, dy, wheel, hwheel)`` summed over the session, ``presses``/``releases``
    per-button counters over the session (index 0 = button 1). ``t`` is the operator's monotonic clock
    when sent, ``t_read`` when the batch's first report was read (``None``: no report), ``boot`` the
    operator's boot ID (the same boot ID: the same monotonic clock).
    """

    client: str
    session: str
    seq: int
    t: float
    boot: str = ""
    batch: bool = False
    reports: tuple[tuple[int, int], ...] = ()
    wheel: int = 0
    hwheel: int = 0
    pressed: int = 0
    released: int = 0
    t_read: float | None = None
    buttons: int = 0
    resumed: bool = False
    lost: bool = False
    input_ok: bool = True
    total: tuple[int, int, int, int] = (0, 0, 0, 0)
    presses: tuple[int, ...] = ()
    releases: tuple[int, ...] = ()

    def to_json(self) -> dict[str, Any]:
        obj: dict[str, Any] = {
            "v": VERSION,
            "client": self.client,
            "session": self.session,
            "seq": self.seq,
            "t": self.t,
            "boot": self.boot,
            "buttons": self.buttons,
            "input": "ok" if self.input_ok else "lost",
            "total": list(self.total),
            "presses": list(self.presses),
            "releases": list(self.releases),
        }
        if self.batch:
            obj["batch"] = {
                "reports": [list(r) for r in self.reports],
                "wheel": self.wheel,
                "hwheel": self.hwheel,
                "pressed": self.pressed,
                "released": self.released,
                "t_read": self.t_read,
                "resumed": self.resumed,
                "lost": self.lost,
            }
        return obj

    def encode(self) -> bytes:
        return encode_json(self.to_json())


def _counter_add(counts: tuple[int, ...], mask: int) -> tuple[int, ...]:
    """``counts`` with 1 added for every set bit of ``mask`` (bit n-1 = button n)."""
    if not mask:
        return counts
    n = min(mask.bit_length(), MAX_BUTTONS)
    out = list(counts) + [0] * max(0, n - len(counts))
    for i in range(n):
        if mask >> i & 1:
            out[i] += 1
    return tuple(out)


class InputEncoder:
    """The operator's side of one session: control events of drained batches -> :class:`InputMessage`.

    Pure (times come from the caller). Each message gets the next sequence number (from 1) and the
    session's running totals; :meth:`heartbeat` repeats the state without a batch.
    """

    def __init__(self, client: str, session: str, *, boot: str = "", input_ok: bool = True) -> None:
        self.client = client
        self.session = session
        self.boot = boot
        self.seq = 0
        self.total = (0, 0, 0, 0)
        self.presses: tuple[int, ...] = ()
        self.releases: tuple[int, ...] = ()
        self.buttons = 0
        self.input_ok = input_ok

    def _next(self, t: float, **batch: Any) -> InputMessage:
        self.seq += 1
        return InputMessage(
            client=self.client,
            session=self.session,
            seq=self.seq,
            t=t,
            boot=self.boot,
            buttons=self.buttons,
            input_ok=self.input_ok,
            total=self.total,
            presses=self.presses,
            releases=self.releases,
            **batch,
        )

    def batch(self, events: Sequence[Event], t_read: float | None, t: float) -> InputMessage:
        """The message of one batch: ``events`` as :func:`bridge.daemon.inputs.events_of` makes them
        (``InputResumed``, then a ``Motion``, then ``InputLost``, each optional)."""
        motion: Motion | None = None
        resumed = lost = False
        for ev in events:
            if isinstance(ev, Motion):
                if motion is not None:
                    raise ValueError("one batch has one Motion")
                motion = ev
            elif isinstance(ev, InputResumed):
                resumed = True
            elif isinstance(ev, InputLost):
                lost = True
            else:
                raise ValueError(f"not a trackball event: {ev!r}")
        if motion is None and not (resumed or lost):
            return self.heartbeat(t)
        m = motion if motion is not None else Motion(buttons=self.buttons)
        dx = sum(c[0] for c in m.counts)
        dy = sum(c[1] for c in m.counts)
        tot = self.total
        self.total = (tot[0] + dx, tot[1] + dy, tot[2] + m.wheel, tot[3] + m.hwheel)
        self.presses = _counter_add(self.presses, m.pressed)
        self.releases = _counter_add(self.releases, m.released)
        self.buttons = m.buttons
        if resumed:
            self.input_ok = True
        if lost:
            self.input_ok = False
        return self._next(
            t,
            batch=True,
            reports=m.counts,
            wheel=m.wheel,
            hwheel=m.hwheel,
            pressed=m.pressed,
            released=m.released,
            t_read=t_read,
            resumed=resumed,
            lost=lost,
        )

    def heartbeat(self, t: float) -> InputMessage:
        return self._next(t)


# --- parsing -------------------------------------------------------------------------------------------


def _int(obj: dict[str, Any], key: str, where: str, *, lo: int = -_MAX_INT, hi: int = _MAX_INT) -> int:
    v = obj.get(key)
    if isinstance(v, bool) or not isinstance(v, int):
        raise ProtocolError(f"{where}field '{key}' must be an integer, got {_show(v)}")
    if not lo <= v <= hi:
        raise ProtocolError(f"{where}field '{key}': {v} is outside [{lo}, {hi}]")
    return v


def _time(v: Any, key: str, where: str = "") -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ProtocolError(f"{where}field '{key}' must be a finite number, got {_show(v)}")
    return float(v)


def _counters(obj: dict[str, Any], key: str) -> tuple[int, ...]:
    v = obj.get(key)
    if not isinstance(v, list) or len(v) > MAX_BUTTONS:
        raise ProtocolError(f"field '{key}' must be a list of up to {MAX_BUTTONS} counters, got {_show(v)}")
    out = []
    for i, c in enumerate(v):
        if isinstance(c, bool) or not isinstance(c, int) or not 0 <= c <= _MAX_INT:
            raise ProtocolError(f"field '{key}[{i}]' must be a counter (an integer >= 0), got {_show(c)}")
        out.append(c)
    return tuple(out)


def _show(v: Any) -> str:
    try:
        text = json.dumps(v)
    except (TypeError, ValueError):
        text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _name(obj: dict[str, Any], key: str) -> str:
    v = obj.get(key)
    if not isinstance(v, str) or not 0 < len(v) <= 64 or not set(v) <= _NAME_CHARS:
        raise ProtocolError(f"field '{key}' must be 1 to 64 letters, digits or - _ . : @, got {_show(v)}")
    return v


_MASK = (1 << MAX_BUTTONS) - 1
_TOP = frozenset(("v", "client", "session", "seq", "t", "boot", "buttons", "input", "total", "presses",
                  "releases", "batch"))  # fmt: skip
_BATCH = frozenset(("reports", "wheel", "hwheel", "pressed", "released", "t_read", "resumed", "lost"))


def parse_input(obj: Any) -> InputMessage:
    """Check a decoded ``KEY/input`` payload; :class:`ProtocolError` names the first bad field."""
    if not isinstance(obj, dict):
        raise ProtocolError(f"an input message must be a JSON object, got {_show(obj)}")
    v = obj.get("v")
    if v != VERSION or isinstance(v, bool):
        raise ProtocolError(f"field 'v': version {_show(v)} is not supported (this gimbal reads {VERSION})")
    for key in obj:
        if key not in _TOP:
            raise ProtocolError(f"unknown field '{key}'")
    client = _name(obj, "client")
    session = _name(obj, "session")
    seq = _int(obj, "seq", "", lo=1)
    t = _time(obj.get("t"), "t")
    boot = obj.get("boot", "")
    if not isinstance(boot, str) or len(boot) > 64:
        raise ProtocolError(f"field 'boot' must be a string of up to 64 characters, got {_show(boot)}")
    buttons = _int(obj, "buttons", "", lo=0, hi=_MASK)
    state = obj.get("input")
    if state not in ("ok", "lost"):
        raise ProtocolError(f'field \'input\' must be "ok" or "lost", got {_show(state)}')
    total = obj.get("total")
    if not isinstance(total, list) or len(total) != 4:
        raise ProtocolError(f"field 'total' must be [dx, dy, wheel, hwheel], got {_show(total)}")
    tot: list[int] = []
    for i, c in enumerate(total):
        if isinstance(c, bool) or not isinstance(c, int) or not -_MAX_INT <= c <= _MAX_INT:
            raise ProtocolError(f"field 'total[{i}]' must be an integer, got {_show(c)}")
        tot.append(c)
    presses = _counters(obj, "presses")
    releases = _counters(obj, "releases")
    msg = InputMessage(
        client=client,
        session=session,
        seq=seq,
        t=t,
        boot=boot,
        buttons=buttons,
        input_ok=state == "ok",
        total=(tot[0], tot[1], tot[2], tot[3]),
        presses=presses,
        releases=releases,
    )
    b = obj.get("batch")
    if b is None:
        return msg
    if not isinstance(b, dict):
        raise ProtocolError(f"field 'batch' must be an object, got {_show(b)}")
    for key in b:
        if key not in _BATCH:
            raise ProtocolError(f"batch: unknown field '{key}'")
    reports = b.get("reports")
    if not isinstance(reports, list) or len(reports) > MAX_REPORTS:
        raise ProtocolError(f"batch: field 'reports' must be a list of up to {MAX_REPORTS} [dx, dy]")
    reps: list[tuple[int, int]] = []
    for i, r in enumerate(reports):
        if (
            not isinstance(r, list)
            or len(r) != 2
            or any(isinstance(c, bool) or not isinstance(c, int) or abs(c) > _MAX_COUNT for c in r)
        ):
            raise ProtocolError(f"batch: field 'reports[{i}]' must be [dx, dy] (integers), got {_show(r)}")
        reps.append((r[0], r[1]))
    t_read_raw = b.get("t_read")
    t_read = None if t_read_raw is None else _time(t_read_raw, "t_read", "batch: ")
    flags = []
    for key in ("resumed", "lost"):
        f = b.get(key, False)
        if not isinstance(f, bool):
            raise ProtocolError(f"batch: field '{key}' must be true or false, got {_show(f)}")
        flags.append(f)
    return InputMessage(
        client=client,
        session=session,
        seq=seq,
        t=t,
        boot=boot,
        batch=True,
        reports=tuple(reps),
        wheel=_int(b, "wheel", "batch: ", lo=-_MAX_COUNT, hi=_MAX_COUNT),
        hwheel=_int(b, "hwheel", "batch: ", lo=-_MAX_COUNT, hi=_MAX_COUNT),
        pressed=_int(b, "pressed", "batch: ", lo=0, hi=_MASK),
        released=_int(b, "released", "batch: ", lo=0, hi=_MASK),
        t_read=t_read,
        buttons=buttons,
        resumed=flags[0],
        lost=flags[1],
        input_ok=msg.input_ok,
        total=msg.total,
        presses=presses,
        releases=releases,
    )
