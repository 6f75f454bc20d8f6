"""One remote operator's input stream -> the control events the local trackball would have produced.

The gimbal keeps an :class:`OperatorTracker` per operator (client name). :meth:`OperatorTracker.receive`
takes each ``KEY/input`` message:

- A message whose sequence number is not above the last one seen (a duplicate, or one overtaken by a
  later message) is ignored: the later message already carried everything it had.
- The next message in sequence gives exactly the events of its batch, as
  :func:`bridge.daemon.inputs.events_of` made them on the operator's machine (``InputResumed``, the
  ``Motion`` with its per-report counts and button edges, ``InputLost``), so remote steering is the
  local steering of the same reports.
- After a gap (messages lost), the session's cumulative counts and press/release counters give what
  the missing messages carried: their counts as one report, their wheel steps summed, each missed press
  and release (a click) as its own ``Motion``, before the message's own batch. No motion and no click is
  lost; what is lost is how the missing counts were split into reports (``mapping.deadband`` applies to
  their sum) and their timing.
- The first message of a session starts the tracking: with sequence number 1 everything applies; a later
  one (the gimbal started after the operator) applies from its own batch on, so nothing jumps.

:meth:`OperatorTracker.check` is the heartbeat watchdog: an operator silent for ``timeout`` s has lost
its input (``InputLost``: the daemon's ``policy.input_lost`` applies); its next message resumes it.

Pure: no I/O, no clock (times come from the caller), no logging.
"""

from __future__ import annotations

from dataclasses import dataclass

from bridge.control.events import Event, InputLost, InputResumed, Motion
from bridge.frontends.remote.protocol import MAX_BUTTONS, InputMessage

__all__ = ["MAX_CLICKS", "OperatorTracker", "TrackerStats", "held_before", "input_time"]

#: Missed clicks replayed after one gap, at most (a bound against a corrupt counter).
MAX_CLICKS = 64


@dataclass
class TrackerStats:
    received: int = 0
    applied: int = 0
    stale: int = 0  # duplicates and messages overtaken by a later one: ignored
    gaps: int = 0  # times one or more messages were missing
    missed: int = 0  # messages missing in all
    timeouts: int = 0  # heartbeat timeouts
    sessions: int = 0  # operator sessions seen (a restart is a new one)


def held_before(msg: InputMessage) -> int:
    """The button state just before the message's batch (its ``buttons`` is the state after it).

    Per button: pressed only -> was up; released only -> was down; neither, or both (a click, or a
    release and a press) -> as after.
    """
    if not msg.batch:
        return msg.buttons
    p, r, after = msg.pressed, msg.released, msg.buttons
    return (after & ~(p & ~r)) | (r & ~p)


def _bit_counts(mask: int) -> list[int]:
    return [mask >> i & 1 for i in range(MAX_BUTTONS)]


def _padded(counts: tuple[int, ...]) -> list[int]:
    return list(counts) + [0] * (MAX_BUTTONS - len(counts))


def input_time(msg: InputMessage, now: float, boot: str) -> float | None:
    """When the message's first report was read, on this machine's monotonic clock, for latency figures:
    the operator's read time when it runs on this boot (the same clock), else the arrival time ``now``;
    ``None`` for a message without reports."""
    if not msg.reports:
        return None
    if boot and msg.boot == boot and msg.t_read is not None and msg.t_read <= now:
        return msg.t_read
    return now


class OperatorTracker:
    """The gimbal's view of one operator (see the module docstring)."""

    def __init__(self, timeout: float) -> None:
        self.timeout = timeout
        self.session: str | None = None
        self.seq = 0
        self.total: tuple[int, int, int, int] = (0, 0, 0, 0)
        self.presses: list[int] = [0] * MAX_BUTTONS
        self.releases: list[int] = [0] * MAX_BUTTONS
        self.buttons = 0
        self.ok = False  # what the daemon was last told: input ok (InputResumed) or lost (InputLost)
        self.silent = False
        self.last_rx: float | None = None
        self.stats = TrackerStats()

    # -- receiving ----------------------------------------------------------------------------------------
    def receive(self, msg: InputMessage, now: float) -> list[Event] | None:
        """The events of ``msg`` received at ``now``; ``None`` when it is ignored (stale)."""
        self.stats.received += 1
        if msg.session == self.session and msg.seq <= self.seq:
            self.stats.stale += 1
            return None
        events: list[Event] = []
        own = (sum(r[0] for r in msg.reports), sum(r[1] for r in msg.reports), msg.wheel, msg.hwheel)
        gap = False
        if msg.session != self.session:
            self.stats.sessions += 1
            self.session = msg.session
            if msg.seq == 1:
                self.total = (0, 0, 0, 0)
                self.presses = [0] * MAX_BUTTONS
                self.releases = [0] * MAX_BUTTONS
            else:  # joined late: apply from this message's batch on
                self.total = (
                    msg.total[0] - own[0],
                    msg.total[1] - own[1],
                    msg.total[2] - own[2],
                    msg.total[3] - own[3],
                )
                pb, rb = _bit_counts(msg.pressed), _bit_counts(msg.released)
                mp, mr = _padded(msg.presses), _padded(msg.releases)
                self.presses = [mp[i] - pb[i] for i in range(MAX_BUTTONS)]
                self.releases = [mr[i] - rb[i] for i in range(MAX_BUTTONS)]
            self.buttons = held_before(msg)
        elif msg.seq > self.seq + 1:
            gap = True
            self.stats.gaps += 1
            self.stats.missed += msg.seq - self.seq - 1
        before_ok = (not msg.resumed) and (msg.input_ok or msg.lost)
        if before_ok and not self.ok:
            events.append(InputResumed())
        elif not before_ok and self.ok:
            events.append(InputLost())
        if gap:
            events.extend(self._recovery(msg, own))
        if msg.batch:
            if msg.resumed:
                events.append(InputResumed())
            if msg.reports or msg.pressed or msg.released or msg.lost:
                events.append(
                    Motion(
                        counts=msg.reports,
                        wheel=msg.wheel,
                        hwheel=msg.hwheel,
                        buttons=msg.buttons,
                        pressed=msg.pressed,
                        released=msg.released,
                    )
                )
            if msg.lost:
                events.append(InputLost())
        self.ok = msg.input_ok
        self.seq = msg.seq
        self.total = msg.total
        self.presses = _padded(msg.presses)
        self.releases = _padded(msg.releases)
        self.buttons = msg.buttons
        self.silent = False
        self.last_rx = now
        self.stats.applied += 1
        return events

    def _recovery(self, msg: InputMessage, own: tuple[int, int, int, int]) -> list[Event]:
        """What the missing messages carried, from the cumulative counters."""
        d = [msg.total[i] - self.total[i] - own[i] for i in range(4)]
        pb, rb = _bit_counts(msg.pressed), _bit_counts(msg.released)
        mp, mr = _padded(msg.presses), _padded(msg.releases)
        dp = [max(0, mp[i] - self.presses[i] - pb[i]) for i in range(MAX_BUTTONS)]
        dr = [max(0, mr[i] - self.releases[i] - rb[i]) for i in range(MAX_BUTTONS)]
        rounds = min(max(max(dp), max(dr)), MAX_CLICKS)
        state = held_before(msg)
        counts = ((d[0], d[1]),) if d[0] or d[1] else ()
        if not (counts or d[2] or d[3] or rounds or state != self.buttons):
            return []
        out: list[Event] = []
        for k in range(max(rounds, 1)):
            pressed = sum(1 << i for i in range(MAX_BUTTONS) if dp[i] > k)
            released = sum(1 << i for i in range(MAX_BUTTONS) if dr[i] > k)
            first = k == 0
            out.append(
                Motion(
                    counts=counts if first else (),
                    wheel=d[2] if first else 0,
                    hwheel=d[3] if first else 0,
                    buttons=state,
                    pressed=pressed,
                    released=released,
                )
            )
        return out

    # -- the heartbeat watchdog -----------------------------------------------------------------------------
    def deadline(self) -> float | None:
        """When the operator counts as silent (``None``: not tracking, or already silent)."""
        if self.last_rx is None or self.silent:
            return None
        return self.last_rx + self.timeout

    def check(self, now: float) -> list[Event]:
        """``[InputLost()]`` once, when the operator has been silent for ``timeout`` s at ``now``."""
        d = self.deadline()
        if d is None or now < d:
            return []
        self.silent = True
        self.stats.timeouts += 1
        if self.ok:
            self.ok = False
            return [InputLost()]
        return []
