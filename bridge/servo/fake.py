"""An in-process twin of the servo bus for fake-clock tests of the loop (no pty, no SDK, no ticks).

Present positions move toward the last goals at ``speed`` rad/s per joint (``math.inf``: they are there
at the next read), on the injected clock. Scripting: :meth:`FakeServoBus.disconnect` /
:meth:`~FakeServoBus.reconnect` (optionally with the servos moved by hand meanwhile),
:meth:`~FakeServoBus.fault` (a hardware error on one joint: its torque goes off),
:meth:`~FakeServoBus.fail_reads`. Every goal written is kept in ``writes`` with its time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from bridge.clock import Clock
from bridge.config import JointConfig
from bridge.servo.interface import BusReading, BusStats, HardwareFault, ServoBusError

__all__ = ["FakeServoBus"]


class FakeServoBus:
    """A :class:`~bridge.servo.interface.ServoBus` whose servos are a few floats."""

    def __init__(
        self,
        joints: Sequence[JointConfig],
        clock: Clock,
        *,
        start: Sequence[float] | None = None,
        speed: float = math.inf,
        present: bool = True,
    ) -> None:
        self.joints = tuple(joints)
        self.clock = clock
        self.speed = speed
        self.positions = list(start) if start is not None else [0.0] * len(self.joints)
        self.goals = list(self.positions)
        self.torque = [False] * len(self.joints)
        self.writes: list[tuple[float, tuple[float, ...]]] = []
        self.present = present  # False: open() finds no servos
        self._stats = BusStats()
        self._connected = False
        self._restart_pending = False
        self._faults: list[HardwareFault] = []
        self._faulted: set[int] = set()
        self._fail_reads = 0
        self._t = clock.monotonic()
        self.closed = False
        self.limp = False  # teach mode (go_limp): goals are not taken
        self._port_back = False
        self._velocity = [0.0] * len(self.joints)

    # -- scripting ----------------------------------------------------------------------------------
    def disconnect(self) -> None:
        """The port vanishes: reads fail and writes are dropped until :meth:`reconnect`."""
        self._move()
        self._connected = False

    def reconnect(self, positions: Sequence[float] | None = None) -> None:
        """The port is back; ``positions``: where the servos are now (moved by hand meanwhile). As on the
        real bus, the connection and its setup happen inside the next ``read``/``cycle`` (whose reading
        says ``restarted``); until then writes are still dropped."""
        self._move()
        if positions is not None:
            self.positions = list(positions)
        self.goals = list(self.positions)  # the servos hold where they were left
        self._port_back = True

    def fault(self, joint: int, names: tuple[str, ...] = ("overload",)) -> None:
        """A hardware error on ``joint``: its torque goes off and the next read reports it."""
        self._move()
        bits = sum(1 << {"input_voltage": 0, "overheating": 2, "encoder": 3, "electrical_shock": 4,
                         "overload": 5}[n] for n in names)  # fmt: skip
        self._faults.append(HardwareFault(joint, self.joints[joint].id, bits, names, True))
        self._faulted.add(joint)
        self.torque[joint] = False
        self._stats.hardware_errors += 1

    def clear_fault(self, joint: int) -> None:
        """The joint rebooted: torque back on at its present position; the next read says restarted."""
        self._move()
        self._faulted.discard(joint)
        self.torque[joint] = True
        self.goals[joint] = self.positions[joint]
        self._restart_pending = True
        self._stats.reboots += 1

    def fail_reads(self, count: int = 1) -> None:
        """The next ``count`` reads fail (no positions) while the port stays up."""
        self._fail_reads += count

    # -- the bus --------------------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self._connected

    @property
    def stats(self) -> BusStats:
        return self._stats

    def open(self) -> BusReading:
        if not self.present:
            raise ServoBusError("no servo answers on the fake bus")
        self._t = self.clock.monotonic()
        self._connected = True
        self.goals = list(self.positions)
        self.torque = [True] * len(self.joints)
        self._stats.setups += 1
        self._restart_pending = False
        return BusReading(self._t, tuple(self.positions), (0.0,) * len(self.joints), True, True)

    def write_goals(self, angles: Sequence[float]) -> bool:
        if len(angles) != len(self.joints):
            raise ValueError(f"expected {len(self.joints)} goals, got {len(angles)}")
        if not self._connected or self.limp:
            return False
        self._move()
        sent = []
        for i, (joint, a) in enumerate(zip(self.joints, angles, strict=True)):
            if not math.isfinite(a):
                raise ValueError(f"goal of joint {joint.name} is not finite: {a!r}")
            c = min(max(a, joint.min_rad), joint.max_rad)
            if c != a:
                self._stats.clamped += 1
            sent.append(c)
            self.goals[i] = c
        self.writes.append((self.clock.monotonic(), tuple(sent)))
        self._stats.writes += 1
        return True

    def read(self) -> BusReading:
        now = self.clock.monotonic()
        self._move()
        if self._port_back and not self._connected:  # reconnect and rerun setup: goal = present
            self._port_back = False
            self.goals = list(self.positions)
            self._connected = True
            self._restart_pending = True
            self._stats.reconnects += 1
            self._stats.setups += 1
        if not self._connected:
            self._stats.read_failures += 1
            return BusReading(now, None, None, False, False, (), frozenset(self._faulted))
        if self._fail_reads:
            self._fail_reads -= 1
            self._stats.read_failures += 1
            return BusReading(now, None, None, True, False, (), frozenset(self._faulted))
        self._stats.reads += 1
        faults = tuple(self._faults)
        self._faults.clear()
        restarted = self._restart_pending
        self._restart_pending = False
        return BusReading(
            now,
            tuple(self.positions),
            tuple(self._velocity),
            True,
            restarted,
            faults,
            frozenset(self._faulted),
        )

    def cycle(self, angles: Sequence[float]) -> BusReading:
        """``write_goals`` then ``read`` (:meth:`bridge.servo.bus.DxlBus.cycle` sends both in one write)."""
        self.write_goals(angles)
        return self.read()

    def hold(self) -> None:
        self._move()
        self.goals = list(self.positions)

    def torque_off(self) -> None:
        self._move()
        self.torque = [False] * len(self.joints)

    def go_limp(self) -> None:
        """Teach mode: torque off; goals written meanwhile are ignored (a test moves ``positions``)."""
        self.torque_off()
        self.limp = True

    def rearm(self) -> BusReading:
        """Goals = where the hand left the servos, torque on; the reading says ``restarted``."""
        self.limp = False
        self.goals = list(self.positions)
        self.torque = [True] * len(self.joints)
        reading = self.read()
        return BusReading(reading.t, reading.positions, reading.velocities, reading.connected, True)

    def close(self) -> None:
        self._connected = False
        self.closed = True

    # -- the servos' motion ---------------------------------------------------------------------------
    def _move(self) -> None:
        now = self.clock.monotonic()
        dt = max(now - self._t, 0.0)
        self._t = now
        self._velocity = [0.0] * len(self.joints)
        for i in range(len(self.joints)):
            if not self.torque[i]:
                continue
            err = self.goals[i] - self.positions[i]
            step = math.inf if math.isinf(self.speed) else self.speed * dt
            if abs(err) <= step:
                self.positions[i] = self.goals[i]
            else:
                self.positions[i] += math.copysign(step, err)
            if dt > 0:
                self._velocity[i] = (err if abs(err) <= step else math.copysign(step, err)) / dt
            elif err:
                self._velocity[i] = math.copysign(math.inf, err)
