"""Finding a joint's two mechanical stops, gently (``bridge calibrate``).

One servo, on an open :class:`~bridge.servo.link.DxlLink`, nothing else on the bus touched:

1. every setting the procedure changes is read first (:class:`SavedSettings`) and written back at the
   end, whatever happens (torque off first, the EEPROM items, then the RAM ones, the goal at the present
   position, torque as it was);
2. torque off; extended position mode (4), or current-based position mode (5) on models with current
   sensing; a slow Profile Velocity; the effort held low: Goal Current at :data:`GENTLE_EFFORT` of the
   stall current in mode 5, else Goal PWM at :data:`GENTLE_EFFORT` of the PWM range. The servos' own
   Overload needs a sustained effort near full output: this never comes near it;
3. toward each stop in turn the goal is set one turn (plus a little) away and the shaft followed: a stop
   is where it stays still (within :data:`STILL_TICKS` for :data:`STILL_S`) with the following error
   (goal - present) large or the effort (Present Current / Load) at its limit. At a stop the goal is set
   to the present position at once, so the motor does not push on;
4. no stop within a turn, or a joint that does not move at all, is a :class:`CalibrationError`.

Positions are ticks as the servo reads them in extended position mode (the frame of its position mode
at the start, continued past 0 and 4095). Time comes from the injected clock.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

from bridge.clock import Clock
from bridge.servo.control_table import Item, ModelTable
from bridge.servo.errors import TransactionError
from bridge.servo.interface import ServoBusError
from bridge.servo.link import DxlLink

__all__ = [
    "GENTLE_EFFORT",
    "CalibrationError",
    "SavedSettings",
    "Stops",
    "find_stops",
    "move_to",
    "nudge",
]

log = logging.getLogger(__name__)

GENTLE_EFFORT = 0.25  # fraction of the stall current / PWM range the motor may use
STILL_TICKS = 3  # the shaft counts as still when it moves less than this ...
STILL_S = 0.15  # ... for this long
RETURN_STILL_S = 2.0  # ... on the way back to where the joint started (nothing stops it there)
STALL_ERROR_TICKS = 20  # a following error this large at a still shaft is a stop
MOVED_TICKS = 12  # a joint that moves less than this in both directions "does not move"
POLL_S = 0.005
_TURN = 4096

Progress = Callable[[str], None]

#: The items the procedure writes, in the order they are restored (EEPROM, then RAM).
_EEPROM = ("Operating Mode",)
_RAM = ("Goal PWM", "Goal Current", "Profile Acceleration", "Profile Velocity", "Bus Watchdog")


class CalibrationError(ServoBusError):
    """No stop found within a turn, or the joint does not move: exit 1, the settings restored."""


@dataclass(frozen=True)
class Stops:
    """The two stops in ticks (``low < high``), where the search started, and how far the joint moved."""

    low: int
    high: int
    start: int


@dataclass
class SavedSettings:
    """What the servo had before: restored by :meth:`restore`."""

    values: dict[str, int]
    torque: int

    @classmethod
    def read(cls, link: DxlLink, sid: int, table: ModelTable) -> SavedSettings:
        values = {}
        for name in _EEPROM + _RAM:
            if table.has(name):
                values[name] = link.read_item(sid, table.item(name))
        torque = link.read_item(sid, table.item("Torque Enable"))
        return cls(values, torque)

    def restore(self, link: DxlLink, sid: int, table: ModelTable) -> None:
        """Torque off, every saved item back (the mode first: a mode change resets the RAM items), the
        goal at the present position, torque as it was."""
        link.write_item(sid, table.item("Torque Enable"), 0)
        for name in _EEPROM + _RAM:
            if name in self.values and link.read_item(sid, table.item(name)) != self.values[name]:
                link.write_item(sid, table.item(name), self.values[name])
        present = link.read_item(sid, table.item("Present Position"))  # re-based if back in mode 3
        try:
            link.write_item(sid, table.item("Goal Position"), present)
        except TransactionError as exc:  # outside its Min/Max Position Limit: torque on holds it there
            log.info("ID %d: goal = present (%d) refused: %s", sid, present, exc)
        if self.torque:
            link.write_item(sid, table.item("Torque Enable"), 1)


def _gentle(link: DxlLink, sid: int, table: ModelTable, speed_raw: int) -> None:
    """Torque off; extended / current-based position mode; slow profile; low effort; torque on holding."""
    t = table.item
    link.write_item(sid, t("Torque Enable"), 0)
    current_based = 5 in table.operating_modes and table.has("Goal Current")
    link.write_item(sid, t("Operating Mode"), 5 if current_based else 4)
    link.write_item(sid, t("Bus Watchdog"), 0)
    link.write_item(sid, t("Profile Acceleration"), 0)
    link.write_item(sid, t("Profile Velocity"), max(1, speed_raw))
    if current_based:
        limit = link.read_item(sid, t("Current Limit"))
        link.write_item(sid, t("Goal Current"), max(1, round(limit * GENTLE_EFFORT)))
    else:
        limit = link.read_item(sid, t("PWM Limit"))
        link.write_item(sid, t("Goal PWM"), max(1, round(limit * GENTLE_EFFORT)))
    present = link.read_item(sid, t("Present Position"))
    link.write_item(sid, t("Goal Position"), present)
    link.write_item(sid, t("Torque Enable"), 1)


def _effort_item(table: ModelTable) -> Item:
    return table.item("Present Current") if table.has("Present Current") else table.item("Present Load")


def _seek(
    link: DxlLink, sid: int, table: ModelTable, sign: int, start: int, clock: Clock, progress: Progress
) -> tuple[int, bool]:
    """Drive toward ``sign`` until a stop or one turn from ``start``; (where it ended, found a stop)."""
    t = table.item
    goal = start + sign * (_TURN + 64)
    link.write_item(sid, t("Goal Position"), goal)
    present_item = t("Present Position")
    last = link.read_item(sid, present_item)
    still_since = clock.monotonic()
    next_report = still_since + 0.5
    while True:
        clock.sleep(POLL_S)
        now = clock.monotonic()
        p = link.read_item(sid, present_item)
        if sign * (p - start) >= _TURN:
            link.write_item(sid, t("Goal Position"), p)
            return p, False
        if abs(p - last) >= STILL_TICKS:
            last = p
            still_since = now
        elif now - still_since >= STILL_S and abs(goal - p) >= STALL_ERROR_TICKS:
            link.write_item(sid, t("Goal Position"), p)  # stop pushing at once
            return p, True
        if now >= next_report:
            progress(f"  {'+' if sign > 0 else '-'} ... tick {p} ({p - start:+d} from the start)")
            next_report = now + 0.5


def move_to(
    link: DxlLink,
    sid: int,
    table: ModelTable,
    goal: int,
    clock: Clock,
    timeout_s: float = 30.0,
    *,
    still_s: float = STILL_S,
) -> int:
    """Goal Position ``goal``, then wait until the shaft is there and the servo's profile over (or the
    shaft stops short); the present tick.

    A shaft still for ``still_s`` has stopped short only once the servo's own profile is over
    (Moving Status bit 1, "Profile Ongoing", clear where the model has it): a shaft held at a stop
    while the profile runs back out of it is still on its way. A move back to where the joint was (no
    stop in the way) gives a longer ``still_s``: a shaft that merely looked still (a bus or a servo
    late on a busy machine) is waited for, not left short with its torque going off."""
    t = table.item
    link.write_item(sid, t("Goal Position"), goal)
    deadline = clock.monotonic() + timeout_s
    last = link.read_item(sid, t("Present Position"))
    still_since = clock.monotonic()
    while clock.monotonic() < deadline:
        clock.sleep(POLL_S)
        p = link.read_item(sid, t("Present Position"))
        if abs(p - goal) <= 2 and not _profile_ongoing(link, sid, table):
            return p
        if abs(p - last) >= STILL_TICKS:
            last, still_since = p, clock.monotonic()
        elif clock.monotonic() - still_since >= still_s:
            if not _profile_ongoing(link, sid, table):
                return p
            still_since = clock.monotonic()
    return link.read_item(sid, t("Present Position"))


def _profile_ongoing(link: DxlLink, sid: int, table: ModelTable) -> bool:
    if not table.has("Moving Status"):
        return False
    return bool(link.read_item(sid, table.item("Moving Status")) & 0x02)


def find_stops(
    link: DxlLink,
    sid: int,
    table: ModelTable,
    *,
    clock: Clock,
    speed_raw: int,
    progress: Progress = lambda _: None,
) -> Stops:
    """Both stops of the joint on servo ``sid``, every setting restored afterwards (also on failure)."""
    saved = SavedSettings.read(link, sid, table)
    failure: BaseException | None = None
    try:
        _gentle(link, sid, table, speed_raw)
        start = link.read_item(sid, table.item("Present Position"))
        progress(f"searching the stops from tick {start} (effort held at {GENTLE_EFFORT:.0%})")
        high, found_high = _seek(link, sid, table, +1, start, clock, progress)
        if not found_high:
            raise CalibrationError(f"ID {sid}: no stop within a turn in the positive direction")
        progress(f"  stop at tick {high}")
        low, found_low = _seek(link, sid, table, -1, high, clock, progress)
        if not found_low:
            raise CalibrationError(f"ID {sid}: no stop within a turn in the negative direction")
        progress(f"  stop at tick {low}")
        if high - low < MOVED_TICKS:
            raise CalibrationError(
                f"ID {sid}: the joint does not move (it stayed within {high - low} ticks of tick {start}); "
                "is it blocked, or its power off?"
            )
        progress(f"back to tick {start}")
        move_to(link, sid, table, start, clock, still_s=RETURN_STILL_S)
        return Stops(low, high, start)
    except BaseException as exc:
        failure = exc
        raise
    finally:
        try:
            saved.restore(link, sid, table)
        except (TransactionError, ServoBusError) as exc:
            log.error("ID %d: restoring its settings failed: %s", sid, exc)
            if failure is None:
                raise


def nudge(
    link: DxlLink, sid: int, table: ModelTable, delta: int, *, clock: Clock, speed_raw: int
) -> tuple[int, int]:
    """Move the shaft ``delta`` ticks (gently, as :func:`find_stops`) and back; (start, reached) ticks.
    Every setting is restored afterwards."""
    saved = SavedSettings.read(link, sid, table)
    try:
        _gentle(link, sid, table, speed_raw)
        start = link.read_item(sid, table.item("Present Position"))
        reached = move_to(link, sid, table, start + delta, clock)
        move_to(link, sid, table, start, clock, still_s=RETURN_STILL_S)
        return start, reached
    finally:
        saved.restore(link, sid, table)
