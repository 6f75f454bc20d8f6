"""Keeping a "move until told otherwise" rate alive, for the protocol servers whose protocol says so
(VISCA's Pan-tiltDrive, rotctld's ``M``).

The command layer's ``rate`` always has a deadman (``policy.rate_timeout_s``): a sender that goes quiet
stops the rig. A protocol whose move runs until another command re-sends its rate message, from a thread
of its own (this one, owned by the server, not by a connection: rotctld's ``M`` goes on after its client
disconnects), every third of the deadman, until

- the server stops it (:meth:`RateKeeper.stop`: the same client's next steering command, which must be
  called BEFORE that command is submitted so that no refresh can follow it),
- a refresh is refused (the lease was taken over, a fault hold, the bus down), or
- every moving axis has reached its joint limit in the direction it moves (the move is over; the
  deadman then ends the rate, which holds at the limit meanwhile).

One move at a time per server (one lease holder steers at a time).
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass

from bridge.daemon.commands.service import CommandService
from bridge.frontends.steering import LIMIT_SLACK, Message

log = logging.getLogger(__name__)

__all__ = ["RateKeeper", "at_limits"]


def at_limits(
    rates: tuple[float, float], target: tuple[float, ...], lo: tuple[float, ...], hi: tuple[float, ...]
) -> bool:
    """Whether every axis with a nonzero rate (pan, tilt) has its target at the limit it moves toward."""
    moving = [(r, t, a, b) for r, t, a, b in zip(rates, target, lo, hi, strict=False) if r != 0.0]
    return bool(moving) and all(
        (t >= b - LIMIT_SLACK) if r > 0.0 else (t <= a + LIMIT_SLACK) for r, t, a, b in moving
    )


@dataclass
class _Move:
    client: str
    message: Message
    rates: tuple[float, float]  # rad/s, the project's signs (for the limit check)


class RateKeeper:
    """Re-sends the current move's rate message to ``service`` until it ends (see the module text)."""

    def __init__(self, service: CommandService, name: str) -> None:
        self.service = service
        self.name = name
        self._cond = threading.Condition()
        self._move: _Move | None = None
        self._closing = False
        self._thread: threading.Thread | None = None
        self.refreshes = 0
        self.refused = 0

    @property
    def client(self) -> str | None:
        """Whose move is on (``None``: none)."""
        move = self._move
        return None if move is None else move.client

    def start(self, client: str, message: Message, rates: tuple[float, float]) -> None:
        """Keep ``message`` (a ``rate`` the command layer has just accepted from ``client``) going."""
        with self._cond:
            if self._closing:
                return
            self._move = _Move(client, dict(message), rates)
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=f"{self.name}-rate", daemon=True)
                self._thread.start()
            self._cond.notify_all()

    def stop(self, client: str | None = None) -> _Move | None:
        """End the move (``client``'s only, when given): no refresh is submitted after this returns.
        The move that was on, for :meth:`resume` (``None``: none was)."""
        with self._cond:
            move = self._move
            if move is None or (client is not None and move.client != client):
                return None
            self._move = None
            self._cond.notify_all()
            return move

    def resume(self, move: _Move | None) -> None:
        """Go on with ``move`` (what :meth:`stop` returned) when the command that was to replace it was
        refused, so that a refused request changes nothing: refreshed at once (the gap since its last
        refresh stays under the deadman), unless another move started meanwhile."""
        if move is None:
            return
        with self._cond:
            if self._closing or self._move is not None:
                return
            self.service.submit(move.message, move.client)
            self.refreshes += 1
            self._move = move
            self._cond.notify_all()

    def close(self) -> None:
        with self._cond:
            self._closing = True
            self._move = None
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        while True:
            try:
                if not self._refresh_one():
                    return
            except Exception:  # a bug must not go unseen; the move ends (its deadman stops the rig)
                log.exception("%s: the move could not be refreshed", self.name)
                with self._cond:
                    self._move = None

    def _refresh_one(self) -> bool:
        """Wait for the next refresh of the move that is on and send it; ``False`` once closed."""
        with self._cond:
            if self._closing:
                return False
            if self._move is None:
                self._cond.wait()
                return True
            period = max(self.service.view.params.rate_timeout_s / 3.0, 0.01)
            move = self._move
            self._cond.wait(period)
            if self._closing or self._move is not move:
                return True  # stopped or replaced meanwhile: the new move starts its own period
            pose = self.service.view.pose()
            lim = pose.limits
            if at_limits(move.rates, pose.target, lim.lo, lim.hi):
                log.debug("%s: %s's move reached the joint limits", self.name, move.client)
                self._move = None
                return True
            # submitted under the lock: a stop() returns only after this is in the inbox, so the
            # stop's own command is applied after it
            ticket = self.service.submit(move.message, move.client)
            self.refreshes += 1
        reply = ticket.wait(max(period * 3.0, 1.0))
        if reply is None and ticket.cancel("the daemon did not answer in time; nothing was done"):
            reply = ticket.reply
        elif reply is None:
            reply = ticket.wait(1.0)  # claimed by the loop just now: its answer follows
        if reply is not None and reply.get("ok") is True:
            return True
        with self._cond:
            if self._move is move:
                self._move = None
                self.refused += 1
        why = "no answer" if reply is None else reply.get("error", "refused")
        log.info("%s: %s's move ended: %s", self.name, move.client, why)
        return True
