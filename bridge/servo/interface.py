"""What the daemon needs from a servo bus, in joint angles (rad) and seconds; no ticks, no packets.

Joints are addressed by their index in the config's ``[[joints]]`` list (config order). A
:class:`ServoBus` is used from one thread only.

- ``open()`` connects and runs the rig setup, and returns the first reading (``restarted`` set): the
  loop starts its target and command from ``positions`` (no jump at start).
- ``write_goals(angles)`` sends one Sync Write of every joint's goal. A goal outside the joint's limits
  is never sent: it is clamped to the limit and counted in ``stats.clamped``.
- ``read()`` reads present state once (Fast Sync Read, with the fallback) and does the bus's
  housekeeping: polls Hardware Error Status when due, applies the hardware-error policy, and while the
  port is gone retries the connection when a retry is due (never blocking for a whole backoff). A
  reading with ``restarted`` set means setup ran again (reconnect, reboot, watchdog recovery): the
  servos may have moved, and the loop restarts target and command from ``positions``.
- ``cycle(angles)`` is ``write_goals`` then ``read`` in one bus transaction: the Sync Write and the
  Fast Sync Read go out in one write; the reading is the state after the goals. (The daemon's tick
  reads first, then writes: a report that arrives during the read joins that tick's goals.)
- ``hold()`` makes every goal the present position; ``torque_off()`` switches every torque off.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from bridge.errors import DeviceError, InputError

__all__ = ["BusReading", "BusStats", "HardwareFault", "ServoBus", "ServoBusError", "SetupError"]


class ServoBusError(DeviceError):
    """The bus cannot be used (port missing or unopenable, no servo answers): one line; exit code 1."""


class SetupError(ServoBusError, InputError):
    """The rig does not match its config (wrong model at an ID, a limit the servo refuses): exit code 2.

    A failed setup of the bus (the reconnect loop retries it as any other) that is bad input.

    The message names the joint and the config key (``joints[1] (tilt): ID 2 is an XM430-W350 (model
    number 1020); the config says XL430-W250``).
    """

    exit_code = 2


@dataclass(frozen=True, slots=True)
class HardwareFault:
    """A hardware error a servo reported (Hardware Error Status, address 70)."""

    joint: int  # index in the config's joints
    servo_id: int
    bits: int  # the raw Hardware Error Status
    names: tuple[str, ...]  # decoded: input_voltage, overheating, encoder, electrical_shock, overload
    torque_off: bool  # the servo shut down (the bit is in its Shutdown mask)


@dataclass(frozen=True, slots=True)
class BusReading:
    """One read of the bus. ``positions``/``velocities`` are joint angles (rad) and rates (rad/s) in
    config order, ``None`` when this read failed; ``t`` is the clock time of the read."""

    t: float
    positions: tuple[float, ...] | None
    velocities: tuple[float, ...] | None = None
    connected: bool = True
    restarted: bool = False
    faults: tuple[HardwareFault, ...] = ()
    faulted: frozenset[int] = frozenset()  # joints currently shut down (torque off by a hardware error)


@dataclass
class BusStats:
    """Counters a bus keeps (telemetry, the demo's summary, the reliability report)."""

    writes: int = 0
    reads: int = 0
    read_failures: int = 0
    fast_fallbacks: int = 0  # times Fast Sync Read was given up for plain Sync Read
    clamped: int = 0  # goals clamped into the joint limits before sending
    reconnects: int = 0
    setups: int = 0
    hardware_errors: int = 0
    reboots: int = 0
    watchdog_trips: int = 0
    port_recoveries: int = 0  # SDK port state recovered after an I/O error
    last_error: str = ""
    extra: dict[str, int] = field(default_factory=dict)


class ServoBus(Protocol):
    """The servo bus the daemon drives (the Dynamixel bus, or :class:`~bridge.servo.fake.FakeServoBus`)."""

    @property
    def connected(self) -> bool: ...

    @property
    def stats(self) -> BusStats: ...

    def open(self) -> BusReading: ...

    def write_goals(self, angles: Sequence[float]) -> bool: ...

    def read(self) -> BusReading: ...

    def cycle(self, angles: Sequence[float]) -> BusReading: ...

    def hold(self) -> None: ...

    def torque_off(self) -> None: ...

    def go_limp(self) -> None:
        """Teach mode: torque off on the rig's joints, no goals sent until :meth:`rearm`."""

    def rearm(self) -> BusReading:
        """End teach mode: goals = present, torque on; the reading says ``restarted``."""

    def close(self) -> None: ...
