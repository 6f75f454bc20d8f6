"""The control step: ``step(state, events, now, params) -> (state, command)``.

One call consumes the events since the last call (trackball batches, pointer drags, commands, servo
readings) and advances time to ``now``:

1. Events, in order. A servo reading that says ``restarted`` (and the very first reading) makes the
   target and the command the present position (the nearest position within the joint limits, for a
   head moved beyond them): nothing jumps at start or after a reconnect. Motion goes
   through the mapping to a new target, which is projected onto the joint limits at once; buttons and
   the wheel trigger their actions (``params.buttons``/``params.wheel``).
   An axis device's deflections (``Deflection``: a SpaceMouse, joystick or game pad, whatever the
   mapping) become rates, which turn the target exactly as a rate command does, with a deadman of their
   own (``mapping.axis_timeout_s``); the local device needs no lease and overrides a command's motion,
   as the trackball does, while a device at rest leaves other motion alone.
2. Time: the mapping's time step (a drag ends after ``idle_end_s`` without motion; the rate stick
   integrates and springs back); a rate (a command's or a device's) turns the target, exactly from the
   moment it was set until its deadman time, held at the joint limits; with the ``neutral`` input-lost
   policy the target becomes home once the input has been gone for ``input_lost_timeout_s``.
3. The command follows the target (:func:`bridge.control.follower.follow`) under the speed and
   acceleration bounds.

``params`` are those of the rig; the input device last announced (``InputDevice``) picks its own
(``Params.for_device``: the ``[[input.profiles]]`` that match it). The state is never mutated: the step
returns a new one. Pure: no I/O, no clock, no logging.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from bridge.control import mappings as mp
from bridge.control.axes import stick_rates
from bridge.control.events import (
    ClearHold,
    Deflection,
    Event,
    Forget,
    Goto,
    Home,
    InputDevice,
    InputLost,
    InputResumed,
    Motion,
    Pointer,
    Present,
    Rate,
    Recall,
    Recenter,
    SetHold,
    SetMapping,
    Stop,
    Store,
)
from bridge.control.follower import follow
from bridge.control.kinematics import Joints, project
from bridge.control.params import Params

__all__ = ["Command", "State", "initial_state", "step"]

_ZERO3: Joints = (0.0, 0.0, 0.0)


@dataclass(slots=True)
class State:
    """Everything the step remembers between calls (treat as immutable: ``step`` returns a new one)."""

    t: float = 0.0
    started: bool = False  # False until the first servo reading
    target: Joints = _ZERO3
    command: Joints = _ZERO3
    velocity: Joints = _ZERO3
    present: Joints | None = None
    mode: str = "arcball"
    cursor: mp.Cursor = mp.REST
    last_motion_t: float = -math.inf
    buttons: int = 0
    hold: bool = False  # the user's hold: ball motion ignored
    fault_hold: bool = False  # a servo shut down: the target holds until cleared
    faulted: frozenset[int] = frozenset()
    input_ok: bool = True
    lost_since: float | None = None
    lost_handled: bool = False
    presets: Mapping[str, Joints] = field(default_factory=dict)
    rate: Joints = _ZERO3  # rad/s of a rate command or an axis device (zero: none)
    rate_until: float = -math.inf  # the rate's deadman: it ends at this clock time
    speed_cap: float | None = None  # rad/s of a goto with a speed, until it arrives or the target changes
    rate_t: float = -math.inf  # the rate has turned the target up to this time
    rate_by_device: bool = False  # the rate is the local axis device's (not a command's)
    device: InputDevice | None = None  # the local input device (its profile applies)


@dataclass(frozen=True, slots=True)
class Command:
    """What the loop writes: ``goals`` in config joint order (``None`` until the servos were read)."""

    goals: tuple[float, ...] | None
    target: Joints
    command: Joints
    velocity: Joints
    target_changed: bool


def initial_state(params: Params, t: float = 0.0) -> State:
    """The state before the first servo reading."""
    return State(t=t, mode=params.mapping.mode, presets=dict(params.presets))


def _joints_of(positions: tuple[float, ...], axes: tuple[str, ...], base: Joints) -> Joints:
    j = list(base)
    for axis, a in zip(axes, positions, strict=True):
        j[("pan", "tilt", "roll").index(axis)] = a
    return (j[0], j[1], j[2])


def _goals(j: Joints, axes: tuple[str, ...]) -> tuple[float, ...]:
    return tuple(j[("pan", "tilt", "roll").index(a)] for a in axes)


class _Step:
    """The working copy of one step (mutable inside ``step`` only)."""

    def __init__(self, s: State, now: float, base: Params, t0: float | None = None) -> None:
        self.s = s
        self.now = now
        self.t0 = now if t0 is None else t0  # the time of the previous step
        self.base = base  # the rig's params
        self.p = base.for_device(s.device)  # the input device's (its profile applied)
        self.changed = False

    # -- helpers ------------------------------------------------------------------------------------
    def set_target(self, j: Joints, *, end_drag: bool = True) -> None:
        """A new target from a command (goto, home, preset, a stop): it ends a rate command and a goto's
        speed, and (``end_drag``) the drag."""
        j = self.p.limits.clamp(j)
        if j != self.s.target:
            self.changed = True
        self.s.target = j
        self.end_motion()
        if end_drag:
            self.s.cursor = mp.REST

    def end_motion(self) -> None:
        s = self.s
        s.rate = _ZERO3
        s.rate_until = -math.inf
        s.rate_by_device = False
        s.speed_cap = None

    def context(self) -> mp.MappingContext:
        """The mapping's settings, with the world axis of a held ``euler:AXIS`` button."""
        ctx = self.p.mapping_context
        held, axis = self.held_kind("euler")
        return dataclasses.replace(ctx, euler_axis=axis) if held else ctx

    def stop_here(self) -> None:
        """Hold: the target becomes the command (the follower brakes within its bound)."""
        self.set_target(self.s.command)

    def brake_here(self) -> None:
        """A rate ends (released, zero, or its deadman): the target becomes where the command comes to
        rest braking at ``max_accel`` from its velocity now (the follower's discrete braking curve:
        ``(v^2 + v a dt) / 2a`` ahead, ``dt`` the control period or this step if longer), within the
        limits. The camera decelerates onto it with no reversal, instead of overshooting the command's
        present position and coming back."""
        s = self.s
        v = s.velocity
        speed = math.hypot(*v)
        if speed == 0.0:
            self.set_target(s.command)
            return
        a = self.p.max_accel
        dt = max(self.now - self.t0, self.p.tick_s)
        ahead = (speed + a * dt) / (2.0 * a)  # distance / speed
        c = s.command
        self.set_target((c[0] + v[0] * ahead, c[1] + v[1] * ahead, c[2] + v[2] * ahead))

    def gain(self) -> float:
        f = 1.0
        held = self.s.buttons
        if not held:
            return f
        for number, (kind, _) in self.p.buttons.items():
            if held >> (number - 1) & 1:
                if kind == "fine":
                    f *= self.p.mapping.fine_factor
                elif kind == "coarse":
                    f *= self.p.mapping.coarse_factor
        return f

    def held_kind(self, kind: str) -> tuple[bool, str]:
        if not self.s.buttons:  # the usual case, asked on every step
            return False, ""
        for number, (k, arg) in self.p.buttons.items():
            if k == kind and self.s.buttons >> (number - 1) & 1:
                return True, arg
        return False, ""

    # -- events -------------------------------------------------------------------------------------
    def present(self, ev: Present) -> None:
        s = self.s
        s.faulted = ev.faulted
        if ev.faulted and not s.fault_hold:
            s.fault_hold = True
            if s.started:
                self.stop_here()
        if ev.positions is None:
            return
        j = _joints_of(ev.positions, self.p.axes, _ZERO3)
        s.present = j
        if ev.restarted or not s.started:
            first = not s.started
            s.started = True
            # A head moved by hand beyond its limits starts at the nearest limit: a goal outside them
            # is never sent (the servo's own position limits would refuse it), so the command is there.
            inside = self.p.limits.clamp(j)
            s.command = inside
            s.velocity = _ZERO3
            s.cursor = mp.REST
            if j != s.target:
                self.changed = True
            s.target = inside
            if ev.restarted and not ev.faulted:
                s.fault_hold = False
            if first and self.p.home_at_start:
                self.set_target(self.p.home)

    def motion(self, ev: Motion) -> None:
        s = self.s
        s.buttons = ev.buttons
        for number in _bits(ev.pressed):
            self.action(self.p.buttons.get(number, ("none", "")), pressed=True)
        for number in _bits(ev.released & ~ev.pressed):
            self.action(self.p.buttons.get(number, ("none", "")), pressed=False)
        if ev.pressed & ev.released:  # a click within one batch: press and release both happened
            for number in _bits(ev.pressed & ev.released & ~ev.buttons):
                self.action(self.p.buttons.get(number, ("none", "")), pressed=False)
        for direction, amount in (
            ("up", ev.wheel),
            ("down", -ev.wheel),
            ("right", ev.hwheel),
            ("left", -ev.hwheel),
        ):
            if amount > 0:
                self.action(self.p.wheel.get(direction, ("none", "")), pressed=True)
        db = self.p.mapping.deadband
        dx = sum(c[0] for c in ev.counts if abs(c[0]) > db)
        dy = sum(c[1] for c in ev.counts if abs(c[1]) > db)
        if dx or dy:
            self.counts(dx, dy)

    def counts(self, dx: float, dy: float) -> None:
        """Relative counts (HID signs) -> cursor motion -> target."""
        s, m = self.s, self.p.mapping
        dt_motion = self.now - s.last_motion_t
        s.last_motion_t = self.now
        if not self.can_steer():
            return
        f = self.gain() / m.counts_per_unit
        if m.curve != 1.0:
            speed = math.hypot(dx, dy) / min(max(dt_motion, 0.001), 0.1)
            f *= min(max((speed / m.curve_ref_counts_s) ** (m.curve - 1.0), 0.1), 10.0)
        ux = (-dx if m.invert_x else dx) * f
        uy = (dy if m.invert_y else -dy) * f  # HID dy > 0 is toward you: cursor down
        self.move(ux, uy)

    def can_steer(self) -> bool:
        s = self.s
        if not s.started or s.hold or s.fault_hold:
            return False
        return not (self.p.mapping.drag == "button" and not self.held_kind("drag")[0])

    def move(self, ux: float, uy: float) -> None:
        """Cursor motion in ball units (x right, y up) through the current mapping."""
        s = self.s
        before = s.target
        s.cursor, s.target = mp.MAPPINGS[s.mode].move(s.cursor, s.target, ux, uy, self.context())
        if s.target != before:
            self.changed = True
            self.end_motion()

    def pointer(self, ev: Pointer) -> None:
        """A drag on a virtual ball (absolute ball coordinates): the same mappings as the counts."""
        s = self.s
        s.last_motion_t = self.now
        if not s.started or s.hold or s.fault_hold:
            return
        mapping = mp.MAPPINGS[s.mode]
        if ev.phase == "down":
            s.cursor = mapping.press(s.cursor, s.target, ev.x, ev.y)
            return
        if ev.phase == "up":
            s.cursor = mapping.release(s.cursor)
            return
        if not s.cursor.dragging:
            return
        before = s.target
        s.cursor, s.target = mapping.drag(s.cursor, s.target, ev.x, ev.y, self.context())
        if s.target != before:
            self.changed = True
            self.end_motion()

    def action(self, action: tuple[str, str], *, pressed: bool) -> None:
        kind, arg = action
        s = self.s
        if kind == "drag":
            s.cursor = mp.MAPPINGS[s.mode].drag_button(s.cursor, pressed)
            return
        if not pressed:
            return
        if kind == "home":
            self.go(self.p.home)
        elif kind == "recenter":
            s.cursor = mp.REST
        elif kind == "hold":
            self.hold(None)
        elif kind == "next_mapping":
            self.mapping("next")
        elif kind == "mapping":
            self.mapping(arg)
        elif kind == "store":
            self.store(arg)
        elif kind == "recall":
            self.recall(arg)

    def go(self, j: Joints) -> None:
        if self.s.started and not self.s.fault_hold:
            self.set_target(j)

    def recall(self, name: str) -> None:
        preset = self.s.presets.get(name)
        if preset is not None:
            self.go(preset)

    def store(self, name: str) -> None:
        s = self.s
        if s.started:
            here = s.present if s.present is not None else s.command
            s.presets = {**s.presets, name: self.p.limits.clamp(here)}

    def hold(self, on: bool | None) -> None:
        s = self.s
        new = (not s.hold) if on is None else on
        if new and not s.hold and s.started:
            self.stop_here()
        s.hold = new
        s.cursor = mp.REST

    def mapping(self, mode: str) -> None:
        s = self.s
        modes = self.p.modes
        if mode != "next" and mode not in modes:
            return
        s.mode = modes[(modes.index(s.mode) + 1) % len(modes)] if mode == "next" else mode
        s.cursor = mp.REST

    def goto(self, ev: Goto) -> None:
        s = self.s
        if not s.started or s.fault_hold:
            return
        if ev.q is not None:
            j, _ = project(ev.q, self.p.limits, s.target)
        else:
            t = s.target
            j = (
                t[0] if ev.pan is None else ev.pan,
                t[1] if ev.tilt is None else ev.tilt,
                t[2] if ev.roll is None else ev.roll,
            )
        self.set_target(j)
        if ev.speed is not None:
            s.speed_cap = ev.speed

    def rate(self, ev: Rate) -> None:
        s = self.s
        if not s.started or s.fault_hold:
            return
        if not any(ev.rates) or ev.until <= self.now:
            if s.rate != _ZERO3:
                self.integrate()
                if s.rate != _ZERO3:
                    self.brake_here()
            return
        self.integrate()  # the rate so far, up to now
        self.set_target(s.target)  # ends a goto's speed and the drag
        s.rate = ev.rates
        s.rate_until = ev.until
        s.rate_t = self.now

    def deflection(self, ev: Deflection) -> None:
        """An axis device's deflections: rates (the mapping's shaping, ``rate_max`` times the held
        fine/coarse factor, the inverts) held until ``axis_timeout_s`` after the device last confirmed
        them; zero rates (every axis in the dead zone) stop the motion the device started, where it is."""
        s, m = self.s, self.p.mapping
        if not s.started or s.hold or s.fault_hold:
            return
        r = stick_rates(
            ev.stick,
            m.rate_max * self.gain(),
            m.axis_shaping,
            invert_pan=m.invert_x,
            invert_tilt=m.invert_y,
        )
        held_by_t = m.axis_reports == "change" or (m.axis_reports == "auto" and not ev.streams)
        until = (ev.t if held_by_t else ev.t_report) + m.axis_timeout_s
        rates = (r.pan, r.tilt, r.roll if self.p.limits.has_roll else 0.0)
        mine = s.rate_by_device and s.rate != _ZERO3
        if rates == _ZERO3 or until <= self.now:
            if mine:
                self.integrate()
                if s.rate != _ZERO3:  # (the deadman may have stopped it already)
                    self.brake_here()
            return
        if mine:
            self.integrate()  # the old rate up to now; then the new one from now
            if s.rate == _ZERO3:  # its deadman had passed: this is a new motion
                self.set_target(s.target)
        else:
            self.integrate()
            self.set_target(s.target)  # ends a command's rate, a goto's speed and the drag
        s.rate = rates
        s.rate_until = until
        s.rate_t = self.now
        s.rate_by_device = True

    def device(self, ev: InputDevice) -> None:
        """The input device (re)appeared: its profile applies from now (and its mapping mode, if its
        profile names another one)."""
        s = self.s
        before = self.p.mapping.mode
        s.device = ev
        self.p = self.base.for_device(ev)
        if self.p.mapping.mode != before and self.p.mapping.mode in self.p.modes:
            s.mode = self.p.mapping.mode
            s.cursor = mp.REST

    def stop(self) -> None:
        if self.s.started:
            self.stop_here()

    def input_lost(self) -> None:
        s = self.s
        if s.input_ok:
            s.input_ok = False
            s.lost_since = self.now
            s.lost_handled = False
        s.buttons = 0
        s.cursor = mp.REST  # a stick or a drag never outlives its input
        if s.started and not s.fault_hold:
            self.stop_here()

    def input_resumed(self) -> None:
        s = self.s
        s.input_ok = True
        s.lost_since = None

    # -- time ---------------------------------------------------------------------------------------
    def advance(self, dt: float) -> None:
        s = self.s
        before = s.target
        s.cursor, s.target = mp.MAPPINGS[s.mode].tick(
            s.cursor, s.target, dt, self.now - s.last_motion_t, self.context()
        )
        if s.target != before:
            self.changed = True
        if s.rate != _ZERO3:
            self.integrate()
        if (
            not s.input_ok
            and not s.lost_handled
            and s.lost_since is not None
            and self.p.input_lost == "neutral"
            and self.now - s.lost_since >= self.p.input_lost_timeout_s
        ):
            s.lost_handled = True
            self.go(self.p.home)
        if s.started:
            lim = self.p.limits
            cmd, vel = follow(
                s.command, s.velocity, s.target, dt, self.max_speed(dt), self.p.max_accel, lim.lo, lim.hi
            )
            s.command = (cmd[0], cmd[1], cmd[2])
            s.velocity = (vel[0], vel[1], vel[2])
            if s.speed_cap is not None and s.command == s.target and s.velocity == _ZERO3:
                s.speed_cap = None  # arrived: the goto's speed is done

    def integrate(self) -> None:
        """The rate (a command's or a device's) turns the target over the part of this step it has been
        on and before its deadman (exactly: from ``rate_t`` or the previous step to ``min(now, until)``),
        held at the joint limits: the rate does not wind up beyond them. At the deadman it stops."""
        s = self.s
        if s.rate == _ZERO3:
            return
        span = min(self.now, s.rate_until) - max(self.t0, s.rate_t)
        if span > 0.0:
            r, t = s.rate, s.target
            moved = self.p.limits.clamp((t[0] + r[0] * span, t[1] + r[1] * span, t[2] + r[2] * span))
            if moved != t:
                self.changed = True
            s.target = moved
        s.rate_t = self.now
        if self.now >= s.rate_until:
            self.brake_here()  # the deadman: the sender (or the device) went quiet

    def max_speed(self, dt: float) -> float:
        """The speed bound of this step: ``max_speed``, or a goto's lower speed (reached from a higher
        speed within the acceleration bound: the follower brakes to it, it does not clamp to it)."""
        p, s = self.p, self.s
        return p.max_speed if s.speed_cap is None else min(p.max_speed, s.speed_cap)


def _bits(mask: int) -> Iterable[int]:
    n = 1
    while mask:
        if mask & 1:
            yield n
        mask >>= 1
        n += 1


def _clone(s: State) -> State:
    """A copy of a State, field by field in straight-line code: several times cheaper than
    ``copy.copy`` on the per-tick path (a test checks it copies every field of the dataclass)."""
    n = object.__new__(State)
    n.t = s.t
    n.started = s.started
    n.target = s.target
    n.command = s.command
    n.velocity = s.velocity
    n.present = s.present
    n.mode = s.mode
    n.cursor = s.cursor
    n.last_motion_t = s.last_motion_t
    n.buttons = s.buttons
    n.hold = s.hold
    n.fault_hold = s.fault_hold
    n.faulted = s.faulted
    n.input_ok = s.input_ok
    n.lost_since = s.lost_since
    n.lost_handled = s.lost_handled
    n.presets = s.presets
    n.rate = s.rate
    n.rate_until = s.rate_until
    n.speed_cap = s.speed_cap
    n.rate_t = s.rate_t
    n.rate_by_device = s.rate_by_device
    n.device = s.device
    return n


def _quiet(state: State, events: Sequence[Event], params: Params) -> bool:
    """At rest on the target, nothing timed pending, and only ordinary readings to take: the tick of an
    idle gimbal, which :func:`step` answers without running the mappings and the follower."""
    if not (
        state.started
        and not state.cursor.dragging
        and state.velocity == _ZERO3
        and state.command == state.target
        and state.rate == _ZERO3
        and (state.input_ok or state.lost_handled or params.input_lost != "neutral")
    ):
        return False
    for ev in events:
        if type(ev) is not Present or ev.positions is None or ev.restarted or ev.faulted != state.faulted:
            return False
    return True


def step(state: State, events: Iterable[Event], now: float, params: Params) -> tuple[State, Command]:
    """Consume ``events`` and advance to ``now`` (s): the new state and the command to write."""
    events = events if isinstance(events, (list, tuple)) else list(events)
    if _quiet(state, events, params):
        s = _clone(state)
        s.t = max(now, s.t)
        for ev in events:
            assert isinstance(ev, Present) and ev.positions is not None
            s.present = _joints_of(ev.positions, params.axes, _ZERO3)
        return s, Command(_goals(s.command, params.axes), s.target, s.command, s.velocity, False)
    s = _clone(state)
    dt = max(now - s.t, 0.0)
    s.t = max(now, s.t)
    w = _Step(s, now, params, now - dt)
    for ev in events:
        if isinstance(ev, Present):
            w.present(ev)
        elif isinstance(ev, Motion):
            w.motion(ev)
        elif isinstance(ev, Pointer):
            w.pointer(ev)
        elif isinstance(ev, Goto):
            w.goto(ev)
        elif isinstance(ev, Rate):
            w.rate(ev)
        elif isinstance(ev, Deflection):
            w.deflection(ev)
        elif isinstance(ev, InputDevice):
            w.device(ev)
        elif isinstance(ev, Stop):
            w.stop()
        elif isinstance(ev, Home):
            w.go(params.home)
        elif isinstance(ev, Recall):
            w.recall(ev.name)
        elif isinstance(ev, Store):
            w.store(ev.name)
        elif isinstance(ev, Forget):
            s.presets = {k: v for k, v in s.presets.items() if k != ev.name}
        elif isinstance(ev, Recenter):
            s.cursor = mp.REST
        elif isinstance(ev, SetHold):
            w.hold(ev.on)
        elif isinstance(ev, ClearHold):
            s.fault_hold = bool(s.faulted)
        elif isinstance(ev, SetMapping):
            w.mapping(ev.mode)
        elif isinstance(ev, InputLost):
            w.input_lost()
        elif isinstance(ev, InputResumed):
            w.input_resumed()
    w.advance(dt)
    goals = _goals(s.command, params.axes) if s.started else None
    return s, Command(goals, s.target, s.command, s.velocity, w.changed)
