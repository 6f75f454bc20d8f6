"""Motion model of one simulated Dynamixel X-series servo (what the servo core calls).

Pure code: no I/O, no clock; every call passes ``now`` (seconds, any monotonic origin).

The shaft is an *ideal, perfectly tuned servo*: Present Position follows the profile's Position Trajectory
exactly (no following error, no load, no backlash), rounded to whole pulses. One exception: with the
profile off (Profile Velocity(112) = 0, "Step Instruction") the desired trajectory jumps to the goal and
the shaft follows it at Velocity Limit(44) with instant acceleration, so a step move takes a plausible,
finite time and Moving(122) can be seen (a real servo saturates at its no-load speed).

Register mapping (``_includes/en/dxl/control_table_homingoffset.md``, ``control_table_drivemode.md``):
"Present Position(132) = Actual Position + Homing Offset(20)"; with Drive Mode bit 0 (reverse) the
direction of Goal/Present Position is inverted, and "the sign of Homing Offset value will not be
reversed". So ``present = dir * actual + homing_offset`` with ``dir = -1`` in reverse mode, and the same
``dir`` flips velocities (Present Velocity keeps the sign of the change of Present Position). "In case of
the Position Control Mode (Joint Mode) that rotates less than 360 degrees, any invalid Homing Offset(20)
values will be ignored (valid range : -1,024 ~ 1,024)": in mode 3 an offset outside that range counts as 0.

Multi-turn (``control_table_opmode_note.md``): Present Position is a continuous int32 "when Torque is
turned off regardless of Operating Mode(11)", and is reset "to an absolute position value within one full
rotation" when the Operating Mode changes to Position Control Mode, when torque is turned on in Position
Control Mode, and at power-on / reboot; the re-based value "will still be affected by the configured
Homing Offset(20)". Here: ``dir * actual`` is brought into ``[0, pulses_per_rev)``, then the offset added.

Moving(122) (``control_table_moving_2.md``): 1 if |Present Velocity| > Moving Threshold(24), and always
1 "while Profile is in progress with Goal Position(116) instruction". Moving Status(123)
(``control_table_moving_status.md``): bit 0 In-Position, bit 1 Profile Ongoing, bit 3 Following Error,
bits 5:4 profile type; In-Position and Following Error only in the position modes.

What this module does NOT decide (the servo core does): refusing a Goal Position outside Min/Max Position
Limit(52/48) or a Goal Velocity above Velocity Limit(44) (the motor plans to whatever goal it is given and
clamps nothing), the EEPROM lock, the watchdog, and resetting the profile registers on a mode change.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

from firmware_sim.dxl.forces import Forces
from firmware_sim.dxl.profile import (
    Profile,
    ProfileType,
    acceleration_unit,
    hold,
    plan_goal_position,
    plan_rectangle,
    plan_step,
    plan_velocity_ramp,
    velocity_unit,
)

log = logging.getLogger(__name__)

VELOCITY_MODE = 1
POSITION_MODE = 3
EXTENDED_POSITION_MODE = 4
CURRENT_BASED_POSITION_MODE = 5  # multi-turn like mode 4; current limiting is not modelled
_POSITION_MODES = (POSITION_MODE, EXTENDED_POSITION_MODE, CURRENT_BASED_POSITION_MODE)

#: "valid range : -1,024 ~ 1,024" of Homing Offset(20) in Position Control Mode.
HOMING_OFFSET_POSITION_MODE_MAX = 1024

IN_POSITION = 0x01
PROFILE_ONGOING = 0x02
FOLLOWING_ERROR = 0x08


@dataclass(frozen=True)
class MotionSettings:
    """The control-table items the motion model reads (raw register values)."""

    operating_mode: int  # 1 velocity, 3 position, 4 extended position (5 current-based position: as 4)
    time_based: bool  # Drive Mode bit 2
    reverse: bool  # Drive Mode bit 0
    profile_acceleration: int  # raw register value (unit 214.577 rev/min^2, or ms when time_based)
    profile_velocity: int  # raw register value (unit 0.229 rpm, or ms when time_based)
    homing_offset: int  # raw
    min_position_limit: int
    max_position_limit: int
    velocity_limit: int
    moving_threshold: int


@dataclass(frozen=True)
class MotorState:
    """What the control table shows at one instant."""

    present_position: int  # raw register value (homing offset and reverse applied), signed
    present_velocity: int  # raw signed
    moving: bool
    moving_status: int  # bitfield as in the e-manual (in-position, profile ongoing, profile type bits)
    velocity_trajectory: int
    position_trajectory: int
    stalled: bool = False  # driven into a hard stop (forces): Moving stays 1, Following Error is set


def _wrap32(value: int) -> int:
    return (value + 0x8000_0000) % 0x1_0000_0000 - 0x8000_0000


def _offset(settings: MotionSettings) -> int:
    """Homing Offset(20) as applied: ignored in Position Control Mode outside -1024..1024."""
    off = settings.homing_offset
    if settings.operating_mode == POSITION_MODE and not -HOMING_OFFSET_POSITION_MODE_MAX <= off <= (
        HOMING_OFFSET_POSITION_MODE_MAX
    ):
        return 0
    return off


def _round(x: float) -> int:
    return math.floor(x + 0.5)


class Motor:
    """The shaft of one servo: holds, follows position profiles, or ramps velocity.

    Internally positions are pulses in the physical frame (encoder, before Homing Offset and reverse).
    """

    def __init__(self, position_unit_per_rev: int = 4096, initial_raw_position: float = 2048.0) -> None:
        self._upr = position_unit_per_rev
        self._vel_unit = velocity_unit(position_unit_per_rev)
        self._acc_unit = acceleration_unit(position_unit_per_rev)
        self._torque = False
        # _trajectory: the profile's desired values (136/140); _motion: what the shaft does.
        self._trajectory: Profile = hold(0.0, float(initial_raw_position))
        self._motion: Profile = self._trajectory
        self._position_goal = False  # the active profile came from a Goal Position(116) instruction
        self._rebase_power_on = True
        self._rebase_torque_on = False
        self._clear_pending = False
        self._last_mode: int | None = None
        #: the world around the shaft (hard stops, a hand, a load); None: the ideal shaft alone
        self.forces: Forces | None = None
        #: the fraction of its stall output the drive may give (the servo sets it from its limits)
        self.available = 1.0
        self._shift = 0.0  # sum of the re-basings: internal position - world position

    # -- commands -------------------------------------------------------------------------------------

    def set_torque(self, on: bool, now: float) -> None:
        """Torque Enable(64). Either way the shaft stops where it is now and holds (torque on) or stays
        put (torque off: nothing turns it, Present Velocity 0). Torque on in Position Control Mode
        re-bases Present Position into one turn (applied at the next call that brings the settings)."""
        p, _ = self._motion.sample(now)
        self._hold(now, p)
        self._torque = on
        self._rebase_torque_on = on

    def command_position(self, goal: int, settings: MotionSettings, now: float) -> None:
        """Goal Position(116) written: plan, or re-plan from the present position and velocity.

        Ignored (logged) while torque is off: the servo core enables torque first when Drive Mode bit 3
        asks for it. The goal is used as given; the core refuses goals outside the position limits."""
        self._apply_pending(settings, now)
        if not self._torque:
            log.debug("goal position %d ignored: torque off", goal)
            return
        p, v = self._motion.sample(now)
        sign = -1.0 if settings.reverse else 1.0
        target = sign * (goal - _offset(settings))
        step = settings.profile_velocity == 0
        if step:
            self._trajectory = plan_step(now, target)
            limit = settings.velocity_limit * self._vel_unit
            self._motion = plan_rectangle(now, p, target, limit) if limit > 0.0 else self._trajectory
        else:
            self._trajectory = plan_goal_position(
                now,
                p,
                v,
                target,
                settings.profile_velocity,
                settings.profile_acceleration,
                settings.time_based,
                self._upr,
            )
            self._motion = self._trajectory
        self._position_goal = True

    def command_velocity(self, goal_velocity: int, settings: MotionSettings, now: float) -> None:
        """Goal Velocity(104) written in Velocity Control Mode: ramp at Profile Acceleration(108)
        (velocity-based: 1/4096 pulse/ms^2 per unit; time-based: ramp lasts that many ms; 0 = step)."""
        self._apply_pending(settings, now)
        if not self._torque:
            log.debug("goal velocity %d ignored: torque off", goal_velocity)
            return
        p, v = self._motion.sample(now)
        sign = -1.0 if settings.reverse else 1.0
        target = sign * goal_velocity * self._vel_unit
        if settings.time_based:
            prof = plan_velocity_ramp(now, p, v, target, ramp_time=settings.profile_acceleration / 1000.0)
        else:
            prof = plan_velocity_ramp(
                now, p, v, target, acceleration=settings.profile_acceleration * self._acc_unit
            )
        self._trajectory = self._motion = prof
        self._position_goal = False

    def stop(self, now: float) -> None:
        """Hold where the shaft is now, at once (Bus Watchdog expiry, shutdown)."""
        p, _ = self._motion.sample(now)
        self._hold(now, p)

    def clear_multi_turn(self, now: float) -> None:
        """Clear instruction (0x10, option 0x01): re-base Present Position into one turn.

        The firmware only accepts it when the servo is stopped (else Result Fail); the servo core checks
        ``sample(...).moving`` first. Applied at the next call that brings the settings (it needs the
        Drive Mode); a profile in progress is shifted with the shaft, so nothing jumps physically."""
        self._clear_pending = True

    def displace(self, delta: float) -> None:
        """The shaft was moved by ``delta`` pulses from outside (a displacement the forces held, folded
        into the motor at a torque change): the motor now stands (or moves) from there."""
        if delta == 0.0:
            return
        same = self._trajectory is self._motion
        self._motion = self._motion.shifted(delta)
        self._trajectory = self._motion if same else self._trajectory.shifted(delta)

    def reboot(self, now: float) -> None:
        """Reboot / power cycle: torque off, shaft stays, Present Position re-based into one turn."""
        self.set_torque(False, now)
        self._rebase_power_on = True

    # -- state ----------------------------------------------------------------------------------------

    @property
    def torque(self) -> bool:
        return self._torque

    def sample(self, now: float, settings: MotionSettings) -> MotorState:
        """The control table's motion items at ``now``."""
        self._apply_pending(settings, now)
        p, v = self._motion.sample(now)
        stalled = False
        forces = self.forces
        if forces is not None and forces.active:
            shaft = forces.step(now, p - self._shift, v, self._torque, self.available)
            p, v, stalled = shaft.position + self._shift, shaft.velocity, shaft.stalled
        sign = -1 if settings.reverse else 1
        offset = _offset(settings)
        present = _wrap32(_round(sign * p + offset))
        velocity = _round(sign * v / self._vel_unit)
        if not self._torque:
            return MotorState(present, velocity, abs(velocity) > settings.moving_threshold, 0, 0, present)
        pt, vt = self._trajectory.sample(now)
        ongoing = now < self._trajectory.end_time or now < self._motion.end_time
        status = int(self._trajectory.kind) << 4
        moving = abs(velocity) > settings.moving_threshold
        if settings.operating_mode in _POSITION_MODES:
            if ongoing and self._position_goal:
                status |= PROFILE_ONGOING
                moving = True
            elif not ongoing:
                status |= IN_POSITION
        elif ongoing:
            status |= PROFILE_ONGOING
        if stalled:
            status = (status & ~IN_POSITION) | FOLLOWING_ERROR
            moving = True
        return MotorState(
            present,
            velocity,
            moving,
            status,
            _round(sign * vt / self._vel_unit),
            _wrap32(_round(sign * pt + offset)),
            stalled,
        )

    # -- internals ------------------------------------------------------------------------------------

    def _hold(self, now: float, position: float) -> None:
        self._trajectory = self._motion = hold(now, position)
        self._position_goal = False

    def _apply_pending(self, settings: MotionSettings, now: float) -> None:
        mode = settings.operating_mode
        rebase = self._rebase_power_on or self._clear_pending
        if mode == POSITION_MODE and (self._rebase_torque_on or self._last_mode != POSITION_MODE):
            rebase = True
        if rebase:
            self._rebase(settings.reverse, now)
        self._rebase_power_on = self._rebase_torque_on = self._clear_pending = False
        self._last_mode = mode

    def _rebase(self, reverse: bool, now: float) -> None:
        sign = -1.0 if reverse else 1.0
        shown = sign * self._motion.sample(now)[0]
        delta = sign * (shown % self._upr - shown)
        if delta == 0.0:
            return
        self._shift += delta
        self._motion = self._motion.shifted(delta)
        self._trajectory = (
            self._motion if self._trajectory is self._motion else self._trajectory.shifted(delta)
        )


__all__ = [
    "CURRENT_BASED_POSITION_MODE",
    "EXTENDED_POSITION_MODE",
    "FOLLOWING_ERROR",
    "IN_POSITION",
    "POSITION_MODE",
    "PROFILE_ONGOING",
    "VELOCITY_MODE",
    "MotionSettings",
    "Motor",
    "MotorState",
    "ProfileType",
]
