"""MAVLink Gimbal Protocol v2: URLs, the FRD frame against pymavlink's own conventions, the messages
round-tripped through pymavlink's encoder and decoder, and the gimbal manager's state machine."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink import quaternion as pq
from pymavlink.dialects.v20 import common as c

from bridge.errors import InputError
from bridge.frontends.mavlink import messages as out
from bridge.frontends.mavlink.frames import (
    angular_velocity_frd,
    pan_tilt_from_quaternion,
    quaternion_from_pan_tilt,
)
from bridge.frontends.mavlink.manager import GimbalManager, Reaction
from bridge.frontends.mavlink.url import MavlinkUrl, parse_mavlink_url
from bridge.frontends.steering import Goto, Home, Limits, Pose, Rate, Stop

R = math.radians
NAN = math.nan
LIMITS = Limits.from_degrees((-170.0, 120.0), (-60.0, 85.0))  # asymmetric pan limits
POSE = Pose(R(20.0), R(-5.0), R(-30.0), R(10.0), R(5.0), R(-2.0))
GCS = (255, 190)


# --- the wire: pymavlink's codec -------------------------------------------------------------------------


def wire(msg: Any, src: tuple[int, int] = GCS) -> Any:
    """``msg`` packed by a pymavlink MAVLink 2 sender and decoded by a receiver (a round trip)."""
    sender = c.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
    data = msg.pack(sender)
    receiver = c.MAVLink(None)
    decoded = receiver.parse_char(bytearray(data))
    assert decoded is not None and decoded.get_type() == msg.get_type()
    return decoded


def command_long(cmd: int, *p: float, target: tuple[int, int] = (1, 154), src: tuple[int, int] = GCS) -> Any:
    params = [*p, *([0.0] * (7 - len(p)))]
    return wire(c.MAVLink_command_long_message(target[0], target[1], cmd, 0, *params), src)


def acks(reaction: Reaction, taken: bool = True) -> list[tuple[int, int]]:
    return [(m.command, m.result) for m in reaction.messages(taken) if m.get_type() == "COMMAND_ACK"]


def manager(**kw: Any) -> GimbalManager:
    return GimbalManager(kw.pop("system_id", 1), kw.pop("component_id", 154), kw.pop("limits", LIMITS), **kw)


# --- URLs ----------------------------------------------------------------------------------------------


def test_urls() -> None:
    assert parse_mavlink_url("udpin:0.0.0.0:14550") == MavlinkUrl("udpin", host="0.0.0.0", port=14550)
    assert parse_mavlink_url("udpout:192.168.1.10:14550").pymavlink_device() == "udpout:192.168.1.10:14550"
    assert parse_mavlink_url("tcp:localhost:5760") == MavlinkUrl("tcp", host="localhost", port=5760)
    assert parse_mavlink_url("tcpin:127.0.0.1:0").listening
    assert parse_mavlink_url("/dev/ttyUSB0") == MavlinkUrl("serial", device="/dev/ttyUSB0", baud=115200)
    assert parse_mavlink_url("/dev/ttyACM0,57600") == MavlinkUrl("serial", device="/dev/ttyACM0", baud=57600)
    assert (
        str(parse_mavlink_url("/dev/serial/by-id/usb-x:if00,921600")) == "/dev/serial/by-id/usb-x:if00,921600"
    )


@pytest.mark.parametrize(
    "text",
    ["", " udpin:0.0.0.0:1", "udp:0.0.0.0:14550", "udpin:14550", "udpin:0.0.0.0:", "udpin::14550",
     "udpout:host:0", "tcp:host:65536", "tcp:host:x", "tcpin:[::1]:5760", "tcp:a:b:5760", "ws:host:1",
     "/dev/ttyUSB0,", "/dev/ttyUSB0,fast", "/dev/ttyUSB0,57600,8N1", "/dev/ttyUSB0,10", "dev ice"],
)  # fmt: skip
def test_bad_urls_are_input_errors(text: str) -> None:
    with pytest.raises(InputError) as info:
        parse_mavlink_url(text)
    assert str(info.value).startswith(f"--mavlink: {text!r}: ") and "\n" not in str(info.value)


# --- the frame -----------------------------------------------------------------------------------------


@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-1.0, 1.0))
def test_the_quaternion_is_pymavlinks_euler_321_with_yaw_minus_pan(
    pan: float, tilt: float, roll: float
) -> None:
    q = quaternion_from_pan_tilt(pan, tilt, roll)
    theirs = pq.Quaternion([roll, tilt, -pan])  # pymavlink: Euler [roll, pitch, yaw], 3-2-1
    assert q == pytest.approx(list(theirs.q), abs=1e-12) or q == pytest.approx(
        [-x for x in theirs.q], abs=1e-12
    )
    roll2, pitch2, yaw2 = pq.Quaternion(list(q)).euler
    assert (roll2, pitch2, -yaw2) == pytest.approx((roll, tilt, pan), abs=1e-9)
    assert pan_tilt_from_quaternion(q) == pytest.approx((pan, tilt), abs=1e-9)


def test_frame_signs() -> None:
    # pan left (positive in the project) is yaw left (negative in FRD); tilt up is pitch up
    w, x, y, z = quaternion_from_pan_tilt(R(30.0), 0.0)
    assert (w, x, y) == pytest.approx((math.cos(R(15.0)), 0.0, 0.0)) and z < 0
    w, x, y, z = quaternion_from_pan_tilt(0.0, R(30.0))
    assert y > 0 and x == z == 0.0
    # FRD is FLU turned half a turn about x: (w, x, y, z) -> (w, x, -y, -z)
    pan, tilt = R(40.0), R(25.0)
    flu = _mul(
        (math.cos(pan / 2), 0.0, 0.0, math.sin(pan / 2)), (math.cos(-tilt / 2), 0.0, math.sin(-tilt / 2), 0.0)
    )
    frd = quaternion_from_pan_tilt(pan, tilt)
    assert frd == pytest.approx((flu[0], flu[1], -flu[2], -flu[3]))
    assert pan_tilt_from_quaternion((2.0, 0.0, 0.0, 0.0)) == (0.0, 0.0)  # normalised first
    assert pan_tilt_from_quaternion((0.0, 0.0, 0.0, 0.0)) is None
    assert pan_tilt_from_quaternion((NAN, 0.0, 0.0, 0.0)) is None


def _mul(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)  # fmt: skip


@given(st.floats(-3.0, 3.0), st.floats(-1.4, 1.4), st.floats(-2.0, 2.0), st.floats(-2.0, 2.0))
def test_angular_velocity_is_the_derivative_of_the_attitude(
    pan: float, tilt: float, pr: float, tr: float
) -> None:
    h = 1e-6
    q0 = pq.Quaternion(list(quaternion_from_pan_tilt(pan, tilt)))
    q1 = pq.Quaternion(list(quaternion_from_pan_tilt(pan + pr * h, tilt + tr * h)))
    # dq = q1 * q0^-1 in the vehicle frame: its rotation vector / h is the angular velocity
    dq = q1 * q0.inversed
    w = dq.q
    s = 1.0 if w[0] >= 0 else -1.0
    numeric = [2.0 * s * v / h for v in w[1:]]
    assert angular_velocity_frd(pan, pr, tilt, tr) == pytest.approx(numeric, abs=1e-4)


# --- the messages, through pymavlink --------------------------------------------------------------------


def test_heartbeat() -> None:
    hb = wire(out.heartbeat(), (1, 154))
    assert (hb.type, hb.autopilot, hb.base_mode, hb.system_status, hb.mavlink_version) == (26, 8, 0, 4, 3)
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 154)


def test_the_information_messages_carry_the_limits_in_frd() -> None:
    for msg in (out.manager_information(LIMITS, 1234), out.device_information(LIMITS, 1234)):
        m = wire(msg)
        assert m.cap_flags == 32 | 256 and m.gimbal_device_id == 1 and m.time_boot_ms == 1234
        assert (m.pitch_min, m.pitch_max) == pytest.approx((R(-60.0), R(85.0)))
        assert (m.yaw_min, m.yaw_max) == pytest.approx((R(-120.0), R(170.0)))  # -(pan max), -(pan min)
        assert (m.roll_min, m.roll_max) == (0.0, 0.0)
    dev = wire(out.device_information(LIMITS, 0, out.GimbalIdentity(custom_name="mast 1", uid=7)))
    assert (dev.vendor_name, dev.model_name, dev.custom_name, dev.uid) == (
        "bridge",
        "Dynamixel pan-tilt",
        "mast 1",
        7,
    )
    assert dev.cap_flags2 == 32 | 256
    three = Limits.from_degrees((-170.0, 170.0), (-60.0, 85.0), (-45.0, 30.0))
    m3 = wire(out.manager_information(three, 0))
    assert m3.cap_flags == 4 | 32 | 256 and (m3.roll_min, m3.roll_max) == pytest.approx((R(-45.0), R(30.0)))


def test_attitude_status_is_the_present_position() -> None:
    m = wire(out.attitude_status(POSE, 99))
    assert (m.target_system, m.target_component, m.gimbal_device_id, m.time_boot_ms) == (0, 0, 1, 99)
    assert m.flags == c.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
    assert pan_tilt_from_quaternion(tuple(m.q)) == pytest.approx((R(-30.0), R(10.0)), abs=1e-6)  # not target
    assert (m.angular_velocity_x, m.angular_velocity_y, m.angular_velocity_z) == pytest.approx(
        angular_velocity_frd(R(-30.0), R(5.0), R(10.0), R(-2.0)), abs=1e-6
    )
    assert math.isnan(m.delta_yaw) and math.isnan(m.delta_yaw_velocity)
    unknown = wire(out.attitude_status(Pose(0.0, 0.0, 0.0, 0.0), 0, failure_flags=32))
    assert math.isnan(unknown.angular_velocity_z) and unknown.failure_flags == 32


def test_command_ack_and_manager_status() -> None:
    ack = wire(out.command_ack(1000, 2, 255, 190))
    assert (ack.command, ack.result, ack.target_system, ack.target_component) == (1000, 2, 255, 190)
    st_ = wire(out.manager_status(5, (255, 190), (0, 0)))
    assert (st_.primary_control_sysid, st_.primary_control_compid, st_.secondary_control_sysid) == (
        255,
        190,
        0,
    )
    assert st_.flags == 32 and st_.gimbal_device_id == 1


# --- the manager ----------------------------------------------------------------------------------------


def test_request_message_acks_then_sends_the_message() -> None:
    g = manager()
    for wanted, kind in [(280, "GIMBAL_MANAGER_INFORMATION"), (281, "GIMBAL_MANAGER_STATUS"),
                         (283, "GIMBAL_DEVICE_INFORMATION"), (285, "GIMBAL_DEVICE_ATTITUDE_STATUS"),
                         (0, "HEARTBEAT")]:  # fmt: skip
        r = g.handle(command_long(512, wanted), POSE, 10)
        sent = r.messages()
        assert [m.get_type() for m in sent] == ["COMMAND_ACK", kind]
        assert (sent[0].command, sent[0].result, sent[0].target_system, sent[0].target_component) == (
            512,
            0,
            255,
            190,
        )
        assert r.steer is None
        wire(sent[1], (1, 154))  # packs and decodes
    assert acks(g.handle(command_long(512, 33), POSE, 10)) == [(512, 2)]
    assert acks(g.handle(command_long(512, 285), None, 10)) == [(512, 1)]


def test_commands_for_others_are_ignored_and_unknown_ones_unsupported() -> None:
    g = manager()
    assert g.handle(command_long(512, 280, target=(2, 154)), POSE, 0).ignored
    assert g.handle(command_long(512, 280, target=(1, 1)), POSE, 0).ignored
    assert acks(g.handle(command_long(512, 280, target=(0, 0)), POSE, 0)) == [(512, 0)]
    assert acks(g.handle(command_long(205, 1, 2, 3), POSE, 0)) == [(205, 3)]  # DO_MOUNT_CONTROL
    assert acks(g.handle(command_long(511, 285, 1e5), POSE, 0)) == [(511, 0)]  # SET_MESSAGE_INTERVAL 10 Hz
    assert g.handle(wire(c.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)), POSE, 0).ignored


def test_another_system_id() -> None:
    g = manager(system_id=42, component_id=171)
    assert g.handle(command_long(512, 280), POSE, 0).ignored
    assert acks(g.handle(command_long(512, 280, target=(42, 171)), POSE, 0)) == [(512, 0)]
    assert acks(g.handle(command_long(1000, 10, 20, NAN, NAN, 0, 0, 171, target=(42, 171)), POSE, 0)) == [
        (1000, 0)
    ]


def test_pitchyaw_command_glides_to_the_angle() -> None:
    g = manager()
    r = g.handle(command_long(1000, 10.0, 30.0, NAN, NAN, 0, 0, 1), POSE, 0)
    assert r.steer == Goto(pytest.approx(R(-30.0)), pytest.approx(R(10.0)), None)  # type: ignore[arg-type]
    assert acks(r) == [(1000, 0)]
    assert acks(r, taken=False) == [(1000, 2)]  # the command layer refused: lease elsewhere
    keep = g.handle(command_long(1000, NAN, -100.0, NAN, NAN, 0, 0, 0), POSE, 0)  # pitch NaN: keep target
    assert keep.steer == Goto(pytest.approx(R(100.0)), pytest.approx(R(-5.0)), None)  # type: ignore[arg-type]
    capped = g.handle(command_long(1000, 10.0, 30.0, 5.0, NAN, 0, 0, 1), POSE, 0)
    assert isinstance(capped.steer, Goto) and capped.steer.speed == pytest.approx(R(5.0))


@pytest.mark.parametrize("params", [(86.0, 0.0), (-61.0, 0.0), (0.0, -121.0), (0.0, 171.0), (math.inf, 0.0)])
def test_beyond_the_limits_is_denied_never_clamped(params: tuple[float, float]) -> None:
    r = manager().handle(command_long(1000, *params, NAN, NAN, 0, 0, 1), POSE, 0)
    assert (r.steer, acks(r)) == (None, [(1000, 2)])


def test_the_asymmetric_pan_limits_in_yaw() -> None:
    g = manager()
    assert acks(g.handle(command_long(1000, 0.0, -120.0, NAN, NAN, 0, 0, 1), POSE, 0)) == [
        (1000, 0)
    ]  # pan 120
    assert acks(g.handle(command_long(1000, 0.0, -120.5, NAN, NAN, 0, 0, 1), POSE, 0)) == [(1000, 2)]
    assert acks(g.handle(command_long(1000, 0.0, 170.0, NAN, NAN, 0, 0, 1), POSE, 0)) == [
        (1000, 0)
    ]  # pan -170


def test_rates_turn_until_zero() -> None:
    g = manager()
    r = g.handle(command_long(1000, NAN, NAN, 10.0, -20.0, 0, 0, 1), POSE, 0)
    assert r.steer == Rate(pytest.approx(R(20.0)), pytest.approx(R(10.0)), deadman=True)  # type: ignore[arg-type]
    assert g.handle(command_long(1000, NAN, NAN, 0.0, 0.0, 0, 0, 1), POSE, 0).steer == Stop()
    nothing = g.handle(command_long(1000, NAN, NAN, NAN, NAN, 0, 0, 1), POSE, 0)
    assert (nothing.steer, acks(nothing)) == (None, [(1000, 0)])


def test_flags_and_devices() -> None:
    g = manager()
    qgc = 4 | 8 | 32  # ROLL_LOCK | PITCH_LOCK | YAW_IN_VEHICLE_FRAME, as QGroundControl sends
    assert isinstance(g.handle(command_long(1000, 1, 2, NAN, NAN, qgc, 0, 1), POSE, 0).steer, Goto)
    assert acks(g.handle(command_long(1000, 1, 2, NAN, NAN, 16, 0, 1), POSE, 0)) == [(1000, 2)]  # YAW_LOCK
    assert acks(g.handle(command_long(1000, 1, 2, NAN, NAN, 64, 0, 1), POSE, 0)) == [(1000, 2)]
    assert g.handle(command_long(1000, 1, 2, NAN, NAN, 2, 0, 1), POSE, 0).steer == Home()  # NEUTRAL
    assert acks(g.handle(command_long(1000, 1, 2, NAN, NAN, 0, 0, 2), POSE, 0)) == [(1000, 2)]  # device 2
    assert acks(g.handle(command_long(1000, 1, 2, NAN, NAN, 0, 0, 154), POSE, 0)) == [(1000, 0)]
    assert acks(g.handle(command_long(1000, 1, 2, NAN, NAN, -1, 0, 1), POSE, 0)) == [(1000, 2)]


def set_pitchyaw(pitch: float, yaw: float, pr: float = NAN, yr: float = NAN, **kw: Any) -> Any:
    msg = c.MAVLink_gimbal_manager_set_pitchyaw_message(
        kw.get("ts", 1), kw.get("tc", 154), kw.get("flags", 0), kw.get("dev", 1), pitch, yaw, pr, yr
    )
    return wire(msg, kw.get("src", GCS))


def set_attitude(q: list[float], wy: float = NAN, wz: float = NAN, **kw: Any) -> Any:
    msg = c.MAVLink_gimbal_manager_set_attitude_message(
        kw.get("ts", 1), kw.get("tc", 154), kw.get("flags", 0), kw.get("dev", 1), q, NAN, wy, wz
    )
    return wire(msg, kw.get("src", GCS))


def test_set_pitchyaw_and_set_attitude_steer_without_an_ack() -> None:
    g = manager()
    r = g.handle(set_pitchyaw(R(10.0), R(30.0)), POSE, 0)
    assert r.steer == Goto(pytest.approx(R(-30.0)), pytest.approx(R(10.0)), None)  # type: ignore[arg-type]
    assert r.messages() == []
    rate = g.handle(set_pitchyaw(NAN, NAN, R(3.0), R(4.0)), POSE, 0).steer
    assert rate == Rate(pytest.approx(R(-4.0)), pytest.approx(R(3.0)), deadman=True)  # type: ignore[arg-type]
    assert g.handle(set_pitchyaw(R(90.0), 0.0), POSE, 0).ignored  # beyond: ignored
    assert g.handle(set_pitchyaw(0.0, 0.0, dev=3), POSE, 0).ignored
    assert g.handle(set_pitchyaw(0.0, 0.0, ts=9), POSE, 0).ignored
    q = list(quaternion_from_pan_tilt(R(50.0), R(-20.0), R(5.0)))
    att = g.handle(set_attitude(q), POSE, 0).steer
    assert att == Goto(pytest.approx(R(50.0)), pytest.approx(R(-20.0)), None)  # type: ignore[arg-type]
    nan_q = g.handle(set_attitude([NAN, NAN, NAN, NAN], wy=R(2.0), wz=R(-6.0)), POSE, 0).steer
    assert nan_q == Rate(pytest.approx(R(6.0)), pytest.approx(R(2.0)), deadman=True)  # type: ignore[arg-type]
    assert g.handle(set_attitude([NAN, 0, 0, 0], wy=0.0, wz=0.0), POSE, 0).steer == Stop()
    assert g.handle(set_attitude([0.0, 0.0, 0.0, 0.0]), POSE, 0).ignored
    far = list(quaternion_from_pan_tilt(R(150.0), 0.0))  # beyond pan max 120
    assert g.handle(set_attitude(far), POSE, 0).ignored


def test_control_ownership() -> None:
    g = manager()
    other = (200, 1)
    status = g.status_message(0)
    assert (status.primary_control_sysid, status.primary_control_compid) == (0, 0)
    # nobody in control: anyone steers
    assert isinstance(g.handle(command_long(1000, 1, 2, NAN, NAN, 0, 0, 1, src=other), POSE, 0).steer, Goto)
    # 255/190 takes primary control with -2 -2 (itself) and leaves secondary unchanged
    r = g.handle(command_long(1001, -2, -2, -1, -1, 0, 0, 1), POSE, 0)
    assert acks(r) == [(1001, 0)] and (g.primary, g.secondary) == ((255, 190), (0, 0))
    assert [m.get_type() for m in r.messages()] == ["COMMAND_ACK", "GIMBAL_MANAGER_STATUS"]
    assert r.messages()[1].primary_control_sysid == 255
    # others are denied and their messages ignored; configure included
    assert acks(g.handle(command_long(1000, 1, 2, NAN, NAN, 0, 0, 1, src=other), POSE, 0)) == [(1000, 2)]
    assert g.handle(set_pitchyaw(0.0, 0.0, src=other), POSE, 0).ignored
    assert acks(g.handle(command_long(1001, -2, -2, -1, -1, 0, 0, 1, src=other), POSE, 0)) == [(1001, 2)]
    assert acks(g.handle(command_long(512, 281, src=other), POSE, 0)) == [(512, 0)]  # asking is fine
    # the controller names a secondary; that one may steer too
    assert acks(g.handle(command_long(1001, -1, -1, 200, 1, 0, 0, 1), POSE, 0)) == [(1001, 0)]
    assert g.secondary == (200, 1)
    assert isinstance(g.handle(set_pitchyaw(0.0, 0.0, src=other), POSE, 0).steer, Goto)
    # -3 releases only a role the sender holds
    g.handle(command_long(1001, -3, -3, -1, -1, 0, 0, 1, src=other), POSE, 0)
    assert g.primary == (255, 190)
    g.handle(command_long(1001, -3, -3, -3, -3, 0, 0, 1, src=other), POSE, 0)
    assert (g.primary, g.secondary) == ((255, 190), (0, 0))
    g.handle(command_long(1001, -3, -3, -1, -1, 0, 0, 1), POSE, 0)
    assert (g.primary, g.secondary, g.in_control()) == ((0, 0), (0, 0), False)
    for bad in [(-4, 0, -1, -1), (256, 0, -1, -1), (1.5, 0, -1, -1), (NAN, 0, -1, -1)]:
        assert acks(g.handle(command_long(1001, *bad, 0, 0, 1), POSE, 0)) == [(1001, 2)], bad


def test_command_int_carries_the_same_commands() -> None:
    msg = wire(c.MAVLink_command_int_message(1, 154, 0, 1000, 0, 0, 10.0, 30.0, NAN, NAN, 0, 0, 1.0))
    r = manager().handle(msg, POSE, 0)
    assert isinstance(r.steer, Goto) and acks(r) == [(1000, 0)]


def test_the_periodic_broadcasts() -> None:
    g = manager(heartbeat_hz=1.0, attitude_status_hz=10.0, manager_status_hz=5.0)
    assert g.periodic(0.0, None, 0) == []  # nothing before the rig can answer
    kinds: list[str] = []
    for k in range(101):
        kinds += [m.get_type() for m in g.periodic(k * 0.01, POSE, k * 10)]
    assert kinds.count("HEARTBEAT") == 2  # at 0 and 1 s
    assert kinds.count("GIMBAL_MANAGER_STATUS") == 6  # every 0.2 s
    assert kinds.count("GIMBAL_DEVICE_ATTITUDE_STATUS") == 11  # every 0.1 s


@given(
    st.sampled_from([512, 1000, 1001, 205, 0]),
    st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32), st.integers(-5, 300)),
             min_size=7, max_size=7),
    st.tuples(st.integers(0, 255), st.integers(0, 255)),
)  # fmt: skip
def test_any_command_is_answered_and_never_leaves_the_limits(
    cmd: int, p: list[float], src: tuple[int, int]
) -> None:
    g = manager()
    r = g.handle(command_long(cmd, *[float(v) for v in p], src=src), POSE, 0)
    assert len(acks(r)) == 1
    for m in r.messages():
        wire(m, (1, 154))
    if isinstance(r.steer, Goto):
        assert LIMITS.admits(r.steer.pan, r.steer.tilt)
    if isinstance(r.steer, Rate):
        assert math.isfinite(r.steer.pan) and math.isfinite(r.steer.tilt)


def test_the_signing_key_is_mavproxys() -> None:
    from bridge.frontends.mavlink.signing import signing_key, signing_key_from_file_text

    # MAVProxy's `signing setup PASSPHRASE`: hashlib.sha256(passphrase.encode()).digest()
    assert signing_key("correct horse").hex() == (
        "4104d36f8da2c254349f85836793ebe029e0c957063a34c91c2e9203187b5631"
    )
    assert signing_key_from_file_text("correct horse\n", "key.txt") == signing_key("correct horse")
    for bad in ("", "\n", "a\nb\n"):
        with pytest.raises(InputError, match=r"^key\.txt: "):
            signing_key_from_file_text(bad, "key.txt")
    # pymavlink signs and checks with it
    sender = c.MAVLink(None, srcSystem=255, srcComponent=190)
    sender.signing.secret_key = signing_key("correct horse")
    sender.signing.sign_outgoing = True
    sender.signing.link_id = 1
    data = c.MAVLink_command_long_message(1, 154, 512, 0, 281, 0, 0, 0, 0, 0, 0).pack(sender)
    receiver = c.MAVLink(None)
    receiver.signing.secret_key = signing_key("correct horse")
    assert receiver.parse_char(bytearray(data)).get_type() == "COMMAND_LONG"
    stranger = c.MAVLink(None)
    stranger.signing.secret_key = signing_key("wrong")
    stranger.robust_parsing = True
    assert stranger.parse_char(bytearray(data)).get_type() == "BAD_DATA"


@given(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=8, max_size=8),
    st.integers(0, 2**32 - 1),
    st.integers(0, 255),
)
def test_any_setpoint_message_is_handled_within_the_limits(v: list[float], flags: int, dev: int) -> None:
    g = manager()
    for msg in (set_pitchyaw(*v[:4], flags=flags, dev=dev), set_attitude(v[:4], v[4], v[5], flags=flags)):
        r = g.handle(msg, POSE, 0)
        assert r.messages() == []
        if isinstance(r.steer, Goto):
            assert LIMITS.admits(r.steer.pan, r.steer.tilt)
        if isinstance(r.steer, Rate):
            assert math.isfinite(r.steer.pan) and math.isfinite(r.steer.tilt)
