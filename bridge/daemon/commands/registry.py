"""The command registry: every command the daemon takes, with its schema, its handler and whether it
steers (and so needs the lease). One table for every front end.

A :class:`CommandSpec` says:

- ``parse``: the schema (:mod:`bridge.daemon.commands.schema`): message -> :class:`Command`, or a
  :class:`~bridge.daemon.commands.schema.MessageError` naming the field;
- ``steers``: a steering command needs the lease (:mod:`bridge.daemon.commands.lease`);
- ``where``: ``"service"`` commands are answered by the command service in the caller's thread (they only
  read: ``state``, ``stats``, ``lease``); ``"loop"`` commands are applied by the loop, which answers them;
- ``prepare``: the name of a job the preparer runs OFF the loop before the loop sees the command (reading
  and checking a file); the loop is handed the ready result;
- ``handler``: what the loop does with the command (pure: it works on a :class:`LoopControl`).

Adding a command is adding a spec (``docs/architecture.md``). Pure: no I/O, no threads, no clock.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Literal, Protocol

from bridge.control.events import Event
from bridge.control.params import Params
from bridge.control.step import State
from bridge.daemon.commands import handlers, schema
from bridge.daemon.commands.schema import Command, MessageError, show

__all__ = ["REGISTRY", "CommandSpec", "Handler", "LoopControl", "Plan", "Registry", "Reply"]

Reply = dict[str, Any]


class Plan(Protocol):
    """A target source the loop asks each tick (a replay, a track): the events that set the target and
    the params to step with (``None``: the loop's own)."""

    name: str

    @property
    def done(self) -> bool: ...

    def __call__(self, now: float, state: State) -> tuple[list[Event], Params | None]: ...


class LoopControl(Protocol):
    """What a handler may see and do on the loop."""

    @property
    def now(self) -> float: ...

    @property
    def state(self) -> State: ...

    @property
    def params(self) -> Params: ...

    @property
    def bus_ok(self) -> bool: ...

    @property
    def plan(self) -> Plan | None: ...

    @property
    def teaching(self) -> bool:
        """The rig is in teach mode (torque off, moved by hand): nothing steers it."""

    def emit(self, events: tuple[Event, ...] | list[Event]) -> None:
        """Step these events with this iteration's."""

    def start_plan(self, plan: Plan) -> None:
        """Make ``plan`` the target source (the one before it ends)."""

    def stop_plan(self) -> bool:
        """End the target source, if any (``True``): the gimbal then holds where it is."""

    def faulted_names(self) -> str:
        """The joints a hardware error shut down, named for a person (``pan (ID 1)``)."""

    def make_plan(self, command: Command, prepared: object) -> tuple[Plan, Reply]:
        """The plan of a prepared command (a replay's tour) and its reply's fields."""


Handler = Callable[[Command, LoopControl, object], Reply]


@dataclass(frozen=True)
class CommandSpec:
    name: str
    parse: Callable[[Mapping[str, Any], Params], Command]
    steers: bool
    where: Literal["service", "loop"] = "loop"
    handler: Handler | None = None
    prepare: str | None = None
    supersedes: bool = False  # it ends a replay or track, running or still being prepared
    doc: str = ""


class Registry:
    """The commands by name (insertion order: the order ``docs/control-socket.md`` lists them)."""

    def __init__(self, specs: tuple[CommandSpec, ...] = ()) -> None:
        self._specs: dict[str, CommandSpec] = {}
        for spec in specs:
            self.add(spec)

    def add(self, spec: CommandSpec) -> None:
        if spec.name in self._specs:
            raise ValueError(f"command {spec.name!r} is registered twice")
        if spec.where == "loop" and spec.handler is None:
            raise ValueError(f"command {spec.name!r} runs on the loop but has no handler")
        self._specs[spec.name] = spec

    def __contains__(self, name: object) -> bool:
        return name in self._specs

    def __iter__(self) -> Iterator[CommandSpec]:
        return iter(self._specs.values())

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._specs)

    def get(self, name: str) -> CommandSpec:
        return self._specs[name]

    def parse(self, msg: object, params: Params) -> tuple[CommandSpec, Command]:
        """Check ``msg``: its spec and command, or a :class:`MessageError` naming the field."""
        if not isinstance(msg, dict):
            raise MessageError(f"a message must be a JSON object, got {show(msg)}")
        cmd = msg.get("cmd")
        if not isinstance(cmd, str):
            raise MessageError(f"field 'cmd' must be one of {', '.join(self.names)}, got {show(cmd)}")
        spec = self._specs.get(cmd)
        if spec is None:
            near = difflib.get_close_matches(cmd, self.names, n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            raise MessageError(f"field 'cmd': unknown command {show(cmd)}{hint}")
        return spec, spec.parse(msg, params)


def _watch(msg: Mapping[str, Any], params: Params) -> Command:
    schema.only(msg, "watch", ())
    return Command("watch")


REGISTRY = Registry(
    (
        CommandSpec("state", schema.bare("state"), False, "service", doc="the newest state"),
        CommandSpec("stats", schema.bare("stats"), False, "service", doc="the loop's figures"),
        CommandSpec(
            "goto", schema.parse_goto, True, handler=handlers.move, supersedes=True, doc="glide to a pose"
        ),
        CommandSpec(
            "rate",
            schema.parse_rate,
            True,
            handler=handlers.rate,
            supersedes=True,
            doc="turn at angular rates",
        ),
        CommandSpec(
            "stop", schema.bare("stop", *schema.STOP_EVENTS), True, handler=handlers.move, supersedes=True
        ),
        CommandSpec(
            "home", schema.bare("home", *schema.HOME_EVENTS), True, handler=handlers.move, supersedes=True
        ),
        CommandSpec("preset", schema.parse_preset, True, handler=handlers.move, supersedes=True),
        CommandSpec("store", schema.parse_store, True, handler=handlers.events),
        CommandSpec("forget", schema.parse_forget, True, handler=handlers.events, doc="forget a preset"),
        CommandSpec("hold", schema.parse_hold, True, handler=handlers.events),
        CommandSpec(
            "recenter", schema.bare("recenter", *schema.RECENTER_EVENTS), True, handler=handlers.events
        ),
        CommandSpec("mapping", schema.parse_mapping, True, handler=handlers.events),
        CommandSpec(
            "replay", schema.parse_replay, True, handler=handlers.start_plan, prepare="tour", supersedes=True
        ),
        CommandSpec(
            "replay_stop", schema.bare("replay_stop"), True, handler=handlers.replay_stop, supersedes=True
        ),
        CommandSpec(
            "look",
            schema.parse_look,
            True,
            handler=handlers.look,
            supersedes=True,
            doc="point at a place (enu, geo) or a direction (azel)",
        ),
        CommandSpec(
            "track",
            schema.parse_track,
            True,
            handler=handlers.track,
            prepare="track",
            supersedes=True,
            doc="follow a satellite (tle), the sun or the moon (body)",
        ),
        CommandSpec(
            "track_stop",
            schema.bare("track_stop"),
            True,
            handler=handlers.track_stop,
            supersedes=True,
            doc="end the track; the gimbal holds where it is",
        ),
        CommandSpec("clear_faults", schema.bare("clear_faults"), True, handler=handlers.clear_faults),
        CommandSpec("ball", schema.parse_ball, True, handler=handlers.events),
        CommandSpec("watch", _watch, False, "service", doc="a telemetry stream (the front end serves it)"),
        CommandSpec("lease", schema.parse_lease, False, "service", doc="who holds control"),
    )
)
