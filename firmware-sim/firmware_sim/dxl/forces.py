"""Forces on a simulated shaft: hard stops, a hand that turns it, a steady external load. Pure code.

The motor (:mod:`firmware_sim.dxl.motor`) plans an ideal shaft that follows its profile exactly. This
module puts the world around it, in *world ticks* (the shaft's position as Present Position reads it at
power-up with factory settings: Homing Offset 0, normal direction, the shaft starting at 2048):

- the shaft is the ideal position plus a displacement ``D`` (a hand's turn, the give under a load),
  held inside the hard stops ``[lo, hi]``. Driving into a stop *stalls* the motor: the shaft stays at
  the stop, the following error (ideal - shaft) grows, and the drive's effort rises toward what its
  limits allow;
- the position loop is a spring with its full output at :data:`FULL_EFFORT_ERROR` ticks of following
  error; its output is limited to ``available`` (the fraction of stall output the PWM limit, Goal PWM,
  Current Limit and, in the current modes, Goal Current allow);
- with torque on, a displaced shaft returns to the ideal one with time constant :data:`RETURN_TAU_S`
  (a hand's turn gives a current spike that decays); a steady load ``L`` (a fraction of the stall
  torque) holds it at ``D = L * FULL_EFFORT_ERROR``, a steady following error and current; a load
  beyond ``available`` overpowers the motor and turns the shaft at the free speed times the excess;
- with torque off, a turn moves the shaft freely, and a load turns it at the free speed times the load;
- the effort (Present Current / Load / PWM) follows the demand with time constant :data:`EFFORT_TAU_S`;
- an effort of :data:`OVERLOAD_EFFORT` or more held for :data:`OVERLOAD_AFTER_S` is an Overload (the
  e-manual: "persistent load that exceeds maximum output"; it gives no time, this is the simulator's);
- the temperature rises :data:`HEAT_RISE_C` above idle at full effort, with time constant
  :data:`COOL_TAU_S`, and is reported in whole degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "COOL_TAU_S",
    "EFFORT_TAU_S",
    "FULL_EFFORT_ERROR",
    "HEAT_RISE_C",
    "OVERLOAD_AFTER_S",
    "OVERLOAD_EFFORT",
    "RETURN_TAU_S",
    "Forces",
    "Shaft",
]

FULL_EFFORT_ERROR = 64.0  # ticks of following error for the full output (5.6 degrees)
RETURN_TAU_S = 0.05
EFFORT_TAU_S = 0.02
OVERLOAD_EFFORT = 0.9
OVERLOAD_AFTER_S = 2.0
HEAT_RISE_C = 40.0
COOL_TAU_S = 300.0


@dataclass(frozen=True, slots=True)
class Shaft:
    """Where the shaft is (world ticks), how fast it turns (ticks/s), and whether it is stalled."""

    position: float
    velocity: float
    stalled: bool


class Forces:
    """The world around one shaft. ``stops``: (lo, hi) world ticks, or None; ``free_speed``: ticks/s at
    no load (the model's no-load speed)."""

    def __init__(self, stops: tuple[float, float] | None = None, free_speed: float = 4096.0) -> None:
        if stops is not None and not stops[0] < stops[1]:
            raise ValueError(f"hard stop {stops[0]:g}:{stops[1]:g}: LO must be below HI")
        self.stops = stops
        self.free_speed = free_speed
        self.load = 0.0  # fraction of the stall torque, in the world's positive direction
        self.displacement = 0.0
        self.effort = 0.0  # fraction of the stall output the drive gives now (signed)
        self.heat = 0.0  # degrees above idle
        self.overload_s = 0.0  # how long the effort has been at OVERLOAD_EFFORT or more
        self._last: float | None = None
        self._shaft: float | None = None
        self._used = stops is not None

    @property
    def active(self) -> bool:
        """False until something acts on the shaft (then the ideal motor is all there is)."""
        return self._used

    @property
    def overloaded(self) -> bool:
        return self.overload_s >= OVERLOAD_AFTER_S

    def clamp(self, position: float) -> float:
        if self.stops is None:
            return position
        lo, hi = self.stops
        return lo if position < lo else hi if position > hi else position

    def turn(self, ticks: float) -> None:
        """A hand turns the shaft by ``ticks`` (the stops still hold it)."""
        self._used = True
        self.displacement += ticks

    def set_load(self, fraction: float) -> None:
        """A steady external torque, as a fraction of the stall torque (0 removes it)."""
        self._used = True
        self.load = fraction

    def fold(self) -> float:
        """Take the displacement out (it becomes part of the motor's position): at a torque change."""
        d, self.displacement = self.displacement, 0.0
        return d

    def step(self, now: float, ideal: float, ideal_velocity: float, torque: bool, available: float) -> Shaft:
        """Advance to ``now`` with the ideal shaft at ``ideal`` (world ticks) and return the real one."""
        last = self._last
        dt = 0.0 if last is None else max(0.0, now - last)
        self._last = now
        d0 = self.displacement
        load = self.load
        avail = max(0.0, min(1.0, available))
        rate = 0.0  # dD/dt at ``now``
        if not torque:
            rate = load * self.free_speed
        elif abs(load) > avail:
            rate = math.copysign((abs(load) - avail) * self.free_speed, load)
        d = d0 + rate * dt
        if torque and abs(load) <= avail:
            target = load * FULL_EFFORT_ERROR
            d = target + (d0 - target) * math.exp(-dt / RETURN_TAU_S)
            rate = -(d - target) / RETURN_TAU_S
        raw = ideal + d
        shaft = self.clamp(raw)
        clamped = shaft != raw
        if clamped:
            d = shaft - ideal
        self.displacement = d
        self._shaft = shaft
        velocity = 0.0 if clamped else ideal_velocity + rate
        demand = 0.0
        if torque:
            demand = max(-avail, min(avail, -d / FULL_EFFORT_ERROR))
        if dt > 0.0:
            k = 1.0 - math.exp(-dt / EFFORT_TAU_S)
            self.effort += (demand - self.effort) * k
            if torque and abs(self.effort) >= OVERLOAD_EFFORT - 1e-9:
                self.overload_s += dt
            else:
                self.overload_s = 0.0
            self.heat += (HEAT_RISE_C * self.effort * self.effort - self.heat) * (
                1.0 - math.exp(-dt / COOL_TAU_S)
            )
        elif last is None:
            self.effort = demand
        stalled = torque and clamped and abs(d) >= 1.0
        return Shaft(shaft, velocity, stalled)
