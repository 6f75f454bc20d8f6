"""The loop's router: what came into the inbox becomes control events, and every ticket its answer.

Each iteration the loop hands the router what its inbox held: trackball batches (their events), tickets
of the command layer (applied by their registry handler, each a constant amount of work), streamed
events of a client the command service already let steer, prepared reloads, and control events put
directly (tests). A ticket is applied only if the loop can claim it (one that timed out was cancelled
and is never applied), and it is answered only after the step that applied it has been written and
published (:meth:`Router.answer`): a reply reflects the state after the request.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from bridge.control.events import Event
from bridge.daemon.commands.service import SteerItem
from bridge.daemon.commands.ticket import Ticket
from bridge.daemon.inputs import HidBatch

if TYPE_CHECKING:
    from bridge.daemon.commands.registry import LoopControl
    from bridge.daemon.stats import LoopStats

log = logging.getLogger(__name__)

__all__ = ["Prepared", "Router"]


class Prepared:
    """A result the preparer made for the loop itself (a re-read config: ``kind`` "reload")."""

    __slots__ = ("kind", "value")

    def __init__(self, kind: str, value: object) -> None:
        self.kind = kind
        self.value = value


class Router:
    def __init__(
        self,
        control: LoopControl,
        stats: LoopStats,
        *,
        on_prepared: Callable[[Prepared], None],
    ) -> None:
        self.control = control
        self.stats = stats
        self.on_prepared = on_prepared
        self._emitted: list[Event] = []
        self._answers: list[tuple[Ticket, dict[str, Any]]] = []

    def emit(self, events: tuple[Event, ...] | list[Event]) -> None:
        """A handler's events, stepped with this iteration's."""
        self._emitted.extend(events)

    def route(self, items: list[object], events: list[Event]) -> float | None:
        """Append the events of ``items`` to ``events``; the first input's read time (or ``None``)."""
        t_input: float | None = None
        for item in items:
            kind = type(item)
            if kind is HidBatch:
                assert isinstance(item, HidBatch)
                self.stats.input_batches += 1
                events.extend(item.events)
                if t_input is None:
                    t_input = item.t_first
            elif kind is Ticket:
                assert isinstance(item, Ticket)
                self._apply(item)
                if self._emitted:
                    events.extend(self._emitted)
                    self._emitted.clear()
            elif kind is SteerItem:
                assert isinstance(item, SteerItem)
                events.extend(item.events)
                if t_input is None:
                    t_input = item.t_first
            elif kind is Prepared:
                assert isinstance(item, Prepared)
                self.on_prepared(item)
            elif isinstance(item, (list, tuple)):
                events.extend(item)
            else:
                events.append(item)  # type: ignore[arg-type]  # a control event put directly (tests)
        return t_input

    def _apply(self, ticket: Ticket) -> None:
        if not ticket.claim():
            return  # cancelled (timed out, superseded): never applied
        spec, command = ticket.spec, ticket.command
        assert spec is not None and spec.handler is not None and command is not None
        try:
            reply = spec.handler(command, self.control, ticket.prepared)
        except Exception as exc:  # a handler's bug must not stop the rig: refuse the request, say why
            log.exception("%s: the handler failed", command.name)
            self._emitted.clear()
            reply = {"ok": False, "error": f"{command.name}: internal error: {exc}"}
        if not reply.get("ok"):
            self._emitted.clear()  # a refusal moves nothing
        ticket.prepared = None  # the loop holds a tour now (or never will): the ticket need not
        self._answers.append((ticket, reply))

    @property
    def answering(self) -> bool:
        return bool(self._answers)

    def answer(self) -> None:
        """Answer the tickets applied this iteration (after the step was written and published)."""
        answers, self._answers = self._answers, []
        for ticket, reply in answers:
            ticket.answer(reply)
