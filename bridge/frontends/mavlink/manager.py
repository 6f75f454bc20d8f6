"""The gimbal manager of MAVLink's Gimbal Protocol v2, as a pure state machine.

:meth:`GimbalManager.handle` takes one decoded message (a pymavlink message object: ``get_type()``,
``get_srcSystem()``, ``get_srcComponent()`` and its fields), the rig's pose and the time since boot, and
returns a :class:`Reaction`: what to ask the command layer for (``steer``) and what to send back
(:meth:`Reaction.messages`, once the command layer took or refused it). :meth:`GimbalManager.periodic`
returns the broadcasts that are due at a time. Nothing here opens a link or reads a clock.

What it does (``docs/mavlink.md``):

- Messages for another system or component (``target_system`` / ``target_component`` neither 0 nor
  the rig's) are not for the rig: ignored, no ACK.
- MAV_CMD_REQUEST_MESSAGE (512) for GIMBAL_MANAGER_INFORMATION (280), GIMBAL_MANAGER_STATUS (281),
  GIMBAL_DEVICE_INFORMATION (283), GIMBAL_DEVICE_ATTITUDE_STATUS (285), HEARTBEAT (0) or SYS_STATUS (1,
  the link's error counters, :attr:`GimbalManager.link_counts`): COMMAND_ACK ACCEPTED, then the
  message; another message id: DENIED. Anyone may ask (it moves nothing).
- MAV_CMD_SET_MESSAGE_INTERVAL (511, as QGroundControl sends it) for 281 or 285: param2 the interval in
  us (0: the configured rate, -1: off, else 0.1-50 Hz), ACCEPTED; another message or interval: DENIED.
- Control: GIMBAL_MANAGER_STATUS reports the primary and secondary controller ``(sysid, compid)``, 0/0
  at start. MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE (1001) sets them, each of the four params: -1
  unchanged, -2 the sender's own id, -3 released (0) if the sender holds that role, 0-255 that id;
  anything else: DENIED. While nobody is in control anyone steers; once someone is (primary or
  secondary), commands from others -- CONFIGURE included -- get DENIED and their setpoint messages are
  ignored. A role with compid 0 is held by every component of its system.
- Steering: MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW (1000, degrees; ACK ACCEPTED when the command layer
  took the setpoint, not on arrival), GIMBAL_MANAGER_SET_PITCHYAW (287, radians) and
  GIMBAL_MANAGER_SET_ATTITUDE (282, a quaternion; a NaN one with angular_velocity_y/z means rates) do
  the same without an ACK. If an angle is given (the other one NaN keeps its current target), the rig
  glides there (a rate given beside an angle caps the speed); else the rates turn it steadily
  (``Rate`` with the command layer's deadman; both 0: ``Stop``); all NaN: nothing. Frame: yaw right,
  pitch up, so pan = -yaw. The device (param7 / ``gimbal_device_id``) is 0 (all), 1 or the rig's
  component id, else DENIED / ignored. Flags: NEUTRAL or RETRACT glide home; YAW_LOCK or
  YAW_IN_EARTH_FRAME are DENIED (a fixed base has no earth frame); the other flags change nothing.
- A target outside the joint limits or a value that is not finite (but NaN) gets DENIED (a message
  with one is ignored); nothing is ever clamped. Unknown commands get UNSUPPORTED. The command layer
  refusing the setpoint (the lease held elsewhere, a fault hold) turns ACCEPTED into DENIED.
- COMMAND_INT (75) carries the same commands as COMMAND_LONG (params 5-7 from x, y, z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from bridge.frontends.mavlink import messages as out
from bridge.frontends.mavlink.frames import pan_tilt_from_quaternion
from bridge.frontends.steering import Goto, Home, Limits, Pose, Rate, Steering, Stop

__all__ = [
    "MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE",
    "MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW",
    "MAV_CMD_REQUEST_MESSAGE",
    "MAV_CMD_SET_MESSAGE_INTERVAL",
    "MAV_RESULT_ACCEPTED",
    "MAV_RESULT_DENIED",
    "MAV_RESULT_TEMPORARILY_REJECTED",
    "MAV_RESULT_UNSUPPORTED",
    "Cadence",
    "GimbalManager",
    "Reaction",
]

MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW = 1000
MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE = 1001
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3

MSG_HEARTBEAT = 0
MSG_SYS_STATUS = 1
MSG_GIMBAL_MANAGER_INFORMATION = 280
MSG_GIMBAL_MANAGER_STATUS = 281
MSG_GIMBAL_DEVICE_INFORMATION = 283
MSG_GIMBAL_DEVICE_ATTITUDE_STATUS = 285

FLAG_RETRACT = 1
FLAG_NEUTRAL = 2
FLAG_YAW_LOCK = 16
FLAG_YAW_IN_EARTH_FRAME = 64

_UNCHANGED, _SELF, _RELEASE = -1, -2, -3

#: The broadcast rates a ground station may ask for with MAV_CMD_SET_MESSAGE_INTERVAL (Hz).
INTERVAL_HZ = (0.1, 50.0)


@dataclass(frozen=True)
class Reaction:
    """What one message asks for.

    ``steer``: the command layer's command (``None``: nothing to command). ``ack``: the command to
    acknowledge ``(command, target_system, target_component)`` (``None``: a message without ACK, or
    one that was ignored), with ``result`` when nothing needs to be commanded or the manager decided
    alone (DENIED, UNSUPPORTED). ``then``: the messages to send after an ACCEPTED ack. ``why``: what
    happened, for the log and the counters."""

    steer: Steering | None = None
    ack: tuple[int, int, int] | None = None
    result: int = MAV_RESULT_ACCEPTED
    then: tuple[Any, ...] = ()
    why: str = ""

    @property
    def ignored(self) -> bool:
        return self.steer is None and self.ack is None and not self.then

    def messages(self, taken: bool = True) -> list[Any]:
        """The messages to send: the COMMAND_ACK (ACCEPTED, or DENIED when the command layer refused
        ``steer`` -- ``taken`` False), then ``then`` after an ACCEPTED one."""
        result = self.result
        if self.steer is not None and not taken and result == MAV_RESULT_ACCEPTED:
            result = MAV_RESULT_DENIED
        sent: list[Any] = []
        if self.ack is not None:
            sent.append(out.command_ack(self.ack[0], result, self.ack[1], self.ack[2]))
        if result == MAV_RESULT_ACCEPTED:
            sent.extend(self.then)
        return sent


@dataclass
class Cadence:
    """A periodic broadcast at ``hz`` (0: off): :meth:`due` is true once per period (pure: the caller
    gives the time). The first call is due at once."""

    hz: float
    next_at: float | None = None

    def due(self, now: float) -> bool:
        if self.hz <= 0.0:
            return False
        if self.next_at is not None and now < self.next_at:
            return False
        period = 1.0 / self.hz
        # keep the phase, but never owe a burst after a pause
        self.next_at = (
            now + period if self.next_at is None or now - self.next_at > period else self.next_at + period
        )
        return True


@dataclass
class GimbalManager:
    """The state machine (see the module's text). ``system_id`` / ``component_id`` are the rig's own;
    ``limits`` the joint limits (rad)."""

    system_id: int
    component_id: int
    limits: Limits
    heartbeat_hz: float = 1.0
    attitude_status_hz: float = 10.0
    manager_status_hz: float = 5.0
    identity: out.GimbalIdentity = field(default_factory=out.GimbalIdentity)
    primary: tuple[int, int] = (0, 0)
    secondary: tuple[int, int] = (0, 0)
    link_counts: out.LinkCounts = field(default_factory=out.LinkCounts)

    def __post_init__(self) -> None:
        self._heartbeat = Cadence(self.heartbeat_hz)
        self._attitude = Cadence(self.attitude_status_hz)
        self._status = Cadence(self.manager_status_hz)

    # --- control ---------------------------------------------------------------------------------

    def in_control(self) -> bool:
        """Whether someone holds primary or secondary control."""
        return self.primary[0] != 0 or self.secondary[0] != 0

    def may_steer(self, sysid: int, compid: int) -> bool:
        """Whether ``(sysid, compid)`` may steer now: nobody is in control, or it is."""
        if not self.in_control():
            return True
        return _holds(self.primary, sysid, compid) or _holds(self.secondary, sysid, compid)

    # --- the messages ----------------------------------------------------------------------------

    def handle(self, msg: Any, pose: Pose | None, time_boot_ms: int) -> Reaction:
        """React to one decoded message (see the module's text)."""
        kind = msg.get_type()
        sysid, compid = int(msg.get_srcSystem()), int(msg.get_srcComponent())
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            if not self._for_me(msg.target_system, msg.target_component):
                return Reaction(why="for another system or component")
            if kind == "COMMAND_LONG":
                params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
            else:
                params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
            return self._command(
                int(msg.command), [float(p) for p in params], sysid, compid, pose, time_boot_ms
            )
        if kind == "GIMBAL_MANAGER_SET_PITCHYAW":
            if not self._setpoint_for_me(msg, sysid, compid):
                return Reaction(why="not for this gimbal, or from a client not in control")
            result, steer, why = self._pitch_yaw(
                msg.pitch, msg.yaw, msg.pitch_rate, msg.yaw_rate, int(msg.flags), pose, degrees=False
            )
            return Reaction(steer, why=why) if result == MAV_RESULT_ACCEPTED else Reaction(why=why)
        if kind == "GIMBAL_MANAGER_SET_ATTITUDE":
            if not self._setpoint_for_me(msg, sysid, compid):
                return Reaction(why="not for this gimbal, or from a client not in control")
            result, steer, why = self._attitude_setpoint(msg, pose)
            return Reaction(steer, why=why) if result == MAV_RESULT_ACCEPTED else Reaction(why=why)
        return Reaction(why=f"{kind} is not for the gimbal manager")

    def _for_me(self, target_system: int, target_component: int) -> bool:
        return target_system in (0, self.system_id) and target_component in (0, self.component_id)

    def _device_ok(self, device: float) -> bool:
        return device in (0, out.DEVICE_ID, self.component_id)

    def _setpoint_for_me(self, msg: Any, sysid: int, compid: int) -> bool:
        return (
            self._for_me(msg.target_system, msg.target_component)
            and self._device_ok(msg.gimbal_device_id)
            and self.may_steer(sysid, compid)
        )

    def _command(
        self, command: int, p: list[float], sysid: int, compid: int, pose: Pose | None, time_boot_ms: int
    ) -> Reaction:
        ack = (command, sysid, compid)
        if command == MAV_CMD_REQUEST_MESSAGE:
            return self._request_message(p[0], ack, pose, time_boot_ms)
        if command == MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._message_interval(p[0], p[1], ack)
        if command not in (MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE):
            return Reaction(ack=ack, result=MAV_RESULT_UNSUPPORTED, why=f"command {command} unsupported")
        if not self.may_steer(sysid, compid):
            return Reaction(ack=ack, result=MAV_RESULT_DENIED, why=f"{sysid}/{compid} is not in control")
        if not self._device_ok(p[6]):
            return Reaction(ack=ack, result=MAV_RESULT_DENIED, why=f"no gimbal device {p[6]:g}")
        if command == MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE:
            return self._configure(p[:4], sysid, compid, ack, time_boot_ms)
        flags = p[4]
        if not (math.isfinite(flags) and flags == int(flags) and 0 <= flags < 2**32):
            return Reaction(ack=ack, result=MAV_RESULT_DENIED, why=f"flags {flags!r}")
        result, steer, why = self._pitch_yaw(p[0], p[1], p[2], p[3], int(flags), pose, degrees=True)
        return Reaction(steer, ack=ack, result=result, why=why)

    def _request_message(
        self, wanted: float, ack: tuple[int, int, int], pose: Pose | None, time_boot_ms: int
    ) -> Reaction:
        msg: Any = None
        if wanted == MSG_GIMBAL_MANAGER_INFORMATION:
            msg = out.manager_information(self.limits, time_boot_ms)
        elif wanted == MSG_GIMBAL_MANAGER_STATUS:
            msg = self.status_message(time_boot_ms)
        elif wanted == MSG_GIMBAL_DEVICE_INFORMATION:
            msg = out.device_information(self.limits, time_boot_ms, self.identity)
        elif wanted == MSG_GIMBAL_DEVICE_ATTITUDE_STATUS:
            if pose is None:
                return Reaction(ack=ack, result=MAV_RESULT_TEMPORARILY_REJECTED, why="no reading yet")
            msg = out.attitude_status(pose, time_boot_ms)
        elif wanted == MSG_HEARTBEAT:
            msg = out.heartbeat()
        elif wanted == MSG_SYS_STATUS:
            msg = out.sys_status(self.link_counts)
        else:
            return Reaction(ack=ack, result=MAV_RESULT_DENIED, why=f"message {wanted!r} not offered")
        return Reaction(ack=ack, then=(msg,), why=f"message {int(wanted)}")

    def _message_interval(self, wanted: float, interval_us: float, ack: tuple[int, int, int]) -> Reaction:
        if wanted == MSG_GIMBAL_MANAGER_STATUS:
            cadence, default = self._status, self.manager_status_hz
        elif wanted == MSG_GIMBAL_DEVICE_ATTITUDE_STATUS:
            cadence, default = self._attitude, self.attitude_status_hz
        else:
            return Reaction(ack=ack, result=MAV_RESULT_DENIED, why=f"no interval for message {wanted!r}")
        if interval_us == 0.0:
            hz = default
        elif interval_us == -1.0:
            hz = 0.0
        elif (
            math.isfinite(interval_us)
            and interval_us > 0.0
            and (INTERVAL_HZ[0] <= 1e6 / interval_us <= INTERVAL_HZ[1])
        ):
            hz = 1e6 / interval_us
        else:
            return Reaction(ack=ack, result=MAV_RESULT_DENIED, why=f"interval {interval_us!r} us")
        cadence.hz = hz
        return Reaction(ack=ack, why=f"message {int(wanted)} at {hz:g} Hz")

    def _configure(
        self, p: list[float], sysid: int, compid: int, ack: tuple[int, int, int], time_boot_ms: int
    ) -> Reaction:
        values: list[int] = []
        for v in p:
            if not (math.isfinite(v) and v == int(v) and -3 <= v <= 255):
                return Reaction(ack=ack, result=MAV_RESULT_DENIED, why=f"configure value {v!r}")
            values.append(int(v))

        def role(current: tuple[int, int], s: int, c: int) -> tuple[int, int]:
            held = _holds(current, sysid, compid)
            new_s = {_UNCHANGED: current[0], _SELF: sysid, _RELEASE: 0 if held else current[0]}.get(s, s)
            new_c = {_UNCHANGED: current[1], _SELF: compid, _RELEASE: 0 if held else current[1]}.get(c, c)
            return (new_s, 0) if new_s == 0 else (new_s, new_c)

        self.primary = role(self.primary, values[0], values[1])
        self.secondary = role(self.secondary, values[2], values[3])
        return Reaction(ack=ack, then=(self.status_message(time_boot_ms),), why="configured")

    def _pitch_yaw(
        self,
        pitch: float,
        yaw: float,
        pitch_rate: float,
        yaw_rate: float,
        flags: int,
        pose: Pose | None,
        *,
        degrees: bool,
    ) -> tuple[int, Steering | None, str]:
        values = [float(v) for v in (pitch, yaw, pitch_rate, yaw_rate)]
        if any(math.isinf(v) for v in values):
            return MAV_RESULT_DENIED, None, "an infinite value"
        if degrees:
            values = [math.radians(v) for v in values]
        pitch, yaw, pitch_rate, yaw_rate = values
        return self._steer(pitch, yaw, pitch_rate, yaw_rate, flags, pose)

    def _attitude_setpoint(self, msg: Any, pose: Pose | None) -> tuple[int, Steering | None, str]:
        q = tuple(float(c) for c in msg.q)
        wy, wz = float(msg.angular_velocity_y), float(msg.angular_velocity_z)
        if any(math.isinf(v) for v in (*q, wy, wz)):
            return MAV_RESULT_DENIED, None, "an infinite value"
        if any(math.isnan(c) for c in q):
            return self._steer(math.nan, math.nan, wy, wz, int(msg.flags), pose)
        angles = pan_tilt_from_quaternion((q[0], q[1], q[2], q[3]))
        if angles is None:
            return MAV_RESULT_DENIED, None, "a quaternion of no length"
        pan, tilt = angles
        return self._steer(tilt, -pan, wy, wz, int(msg.flags), pose)

    def _steer(
        self, pitch: float, yaw: float, pitch_rate: float, yaw_rate: float, flags: int, pose: Pose | None
    ) -> tuple[int, Steering | None, str]:
        if flags & (FLAG_YAW_LOCK | FLAG_YAW_IN_EARTH_FRAME):
            return MAV_RESULT_DENIED, None, "yaw in the earth frame: a fixed base has none"
        if flags & (FLAG_NEUTRAL | FLAG_RETRACT):
            return MAV_RESULT_ACCEPTED, Home(), "neutral"
        if not (math.isnan(pitch) and math.isnan(yaw)):
            if pose is None:
                return MAV_RESULT_TEMPORARILY_REJECTED, None, "no target yet to keep an axis of"
            pan = pose.target_pan if math.isnan(yaw) else -yaw
            tilt = pose.target_tilt if math.isnan(pitch) else pitch
            if not self.limits.admits(pan, tilt):
                return MAV_RESULT_DENIED, None, "outside the joint limits"
            pan = min(max(pan, self.limits.pan_min), self.limits.pan_max)
            tilt = min(max(tilt, self.limits.tilt_min), self.limits.tilt_max)
            rates = [abs(r) for r in (pitch_rate, yaw_rate) if not math.isnan(r)]
            speed = max(rates) if rates and max(rates) > 0.0 else None
            return MAV_RESULT_ACCEPTED, Goto(pan, tilt, speed), "angle"
        if math.isnan(pitch_rate) and math.isnan(yaw_rate):
            return MAV_RESULT_ACCEPTED, None, "nothing set"
        tilt_rate = 0.0 if math.isnan(pitch_rate) else pitch_rate
        pan_rate = 0.0 if math.isnan(yaw_rate) else -yaw_rate
        if pan_rate == 0.0 and tilt_rate == 0.0:
            return MAV_RESULT_ACCEPTED, Stop(), "rate 0"
        return MAV_RESULT_ACCEPTED, Rate(pan_rate + 0.0, tilt_rate + 0.0, deadman=True), "rate"

    # --- broadcasts ------------------------------------------------------------------------------

    def status_message(self, time_boot_ms: int) -> Any:
        """GIMBAL_MANAGER_STATUS now."""
        return out.manager_status(time_boot_ms, self.primary, self.secondary)

    def next_due(self) -> float:
        """When :meth:`periodic` has a broadcast due next (``-inf``: at once)."""
        due = math.inf
        for cadence in (self._heartbeat, self._status, self._attitude):
            if cadence.hz > 0.0:
                due = min(due, -math.inf if cadence.next_at is None else cadence.next_at)
        return due

    def periodic(
        self,
        now: float,
        pose: Pose | None,
        time_boot_ms: int,
        failure_flags: int = 0,
        system_status: int = out.MAV_STATE_ACTIVE,
    ) -> list[Any]:
        """The broadcasts due at ``now`` (s, any monotonic origin): HEARTBEAT at ``heartbeat_hz`` (with
        ``system_status``, MAV_STATE_*), GIMBAL_MANAGER_STATUS at ``manager_status_hz``,
        GIMBAL_DEVICE_ATTITUDE_STATUS at ``attitude_status_hz`` (with ``failure_flags``). Nothing before
        the rig can answer (``pose`` None)."""
        if pose is None:
            return []
        sent: list[Any] = []
        if self._heartbeat.due(now):
            sent.append(out.heartbeat(system_status))
        if self._status.due(now):
            sent.append(self.status_message(time_boot_ms))
        if self._attitude.due(now):
            sent.append(out.attitude_status(pose, time_boot_ms, failure_flags))
        return sent


def _holds(role: tuple[int, int], sysid: int, compid: int) -> bool:
    return role[0] != 0 and role[0] == sysid and role[1] in (0, compid)
