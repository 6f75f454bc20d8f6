"""Ground stations (pymavlink, system 255) steer ``bridge run --mavlink udpin:...`` over UDP against
``firmware-sim dxl``; every answer is checked against the servos' registers.

One rig for the module (system 1, the default joint limits, lease TTL 1 s, deadman 0.3 s, controller
timeout 1 s); each test gets a ground station of its own and leaves the rig as it found it (nobody in
control, the lease free). SIGTERM at the end must exit 0 (:func:`gcs.running_rig`).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Iterator
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as c

from bridge.frontends.mavlink.frames import quaternion_from_pan_tilt
from tests.frontends.mavlink.gcs import NAN, TICK, Gcs, Rig, running_rig, wait_for

R = math.radians
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED = 0, 1, 2, 3
CLIENT = "mavlink:udpin:127.0.0.1:0"  # the link's lease client: the URL as given


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Rig]:
    with running_rig(tmp_path_factory.mktemp("mavudp"), "udpin:127.0.0.1:0") as r:
        yield r


def ground_station(rig: Rig, sysid: int = 255, compid: int = 190) -> Gcs:
    g = Gcs(f"udpout:127.0.0.1:{rig.port}", sysid, compid)
    g.heartbeat()  # the rig answers a UDP peer once it has heard it
    return g


@pytest.fixture
def gcs(rig: Rig) -> Iterator[Gcs]:
    g = ground_station(rig)
    yield g
    g.configure(-3, -3, -3, -3)  # release what it holds
    g.close()
    rig.wait_lease_free()


def beat(g: Gcs, until: Any, what: str) -> Any:
    """Keep ``g``'s heartbeats coming (it is alive) until ``until()`` gives something."""

    def check() -> Any:
        g.heartbeat()
        return until()

    return wait_for(check, what, every=0.2)


def test_discovery_as_a_ground_station_does_it(rig: Rig, gcs: Gcs) -> None:
    hb = gcs.recv("HEARTBEAT", lambda m: m.get_srcComponent() == 154)
    assert (hb.type, hb.autopilot, hb.get_srcSystem(), hb.system_status) == (26, 8, 1, 4)
    info = gcs.request(280, "GIMBAL_MANAGER_INFORMATION")
    caps = c.GIMBAL_MANAGER_CAP_FLAGS_HAS_PITCH_AXIS | c.GIMBAL_MANAGER_CAP_FLAGS_HAS_YAW_AXIS
    assert (info.get_srcSystem(), info.get_srcComponent(), info.gimbal_device_id, info.cap_flags) == (
        1,
        154,
        1,
        caps,
    )
    assert (info.pitch_min, info.pitch_max) == pytest.approx((R(-60.0), R(85.0)))
    assert (info.yaw_min, info.yaw_max) == pytest.approx((R(-170.0), R(170.0)))
    dev = gcs.request(283, "GIMBAL_DEVICE_INFORMATION")
    assert (dev.gimbal_device_id, dev.cap_flags, dev.vendor_name) == (1, 32 | 256, "bridge")
    assert (dev.yaw_min, dev.yaw_max) == pytest.approx((R(-170.0), R(170.0)))
    status = gcs.request(281, "GIMBAL_MANAGER_STATUS")
    assert (status.gimbal_device_id, status.primary_control_sysid, status.secondary_control_sysid) == (
        1,
        0,
        0,
    )
    att = gcs.request(285, "GIMBAL_DEVICE_ATTITUDE_STATUS")
    assert (att.gimbal_device_id, att.flags & c.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME) == (1, 32)
    assert gcs.command(512, 33) == DENIED  # not a message the rig offers
    assert gcs.command(205, 1, 2, 3) == UNSUPPORTED  # MAV_CMD_DO_MOUNT_CONTROL: gimbal protocol v1
    assert gcs.command(511, 285, 0) == ACCEPTED  # QGroundControl asks for the default rate
    assert gcs.command(511, 285, 100) == DENIED  # 10 kHz


def test_a_pitchyaw_command_glides_there_and_the_attitude_is_the_present_position(rig: Rig, gcs: Gcs) -> None:
    assert gcs.pitchyaw(0.0, 0.0) == ACCEPTED
    rig.wait_servo(0.0, 0.0)
    # pitch 10 up, yaw 40 left (pan +40), at 20 deg/s (the rates cap the glide): two seconds
    assert gcs.pitchyaw(10.0, -40.0, 20.0, 20.0) == ACCEPTED
    assert rig.ctl(cmd="state")["state"]["target"] == pytest.approx({"pan_deg": 40.0, "tilt_deg": 10.0})
    gcs.drain()
    msgs = [gcs.recv("GIMBAL_DEVICE_ATTITUDE_STATUS") for _ in range(6)]
    pans = [math.degrees(-2.0 * math.atan2(m.q[3], m.q[0])) for m in msgs]  # no roll: yaw from w, z
    # the servos' present position on its way, never the target
    assert all(p < 36.0 for p in pans) and pans == sorted(pans) and pans[-1] > pans[0] + 3.0
    speed = (pans[-1] - pans[0]) / ((msgs[-1].time_boot_ms - msgs[0].time_boot_ms) / 1000.0)
    assert speed == pytest.approx(20.0, rel=0.25)
    yaw_rate = statistics.median(m.angular_velocity_z for m in msgs[1:])
    assert yaw_rate == pytest.approx(R(-20.0), rel=0.25)  # yaw right is positive: pan left is negative
    present = rig.wait_servo(40.0, 10.0)
    pan, tilt = gcs.attitude(lambda pt: abs(pt[0] - present[0]) <= TICK and abs(pt[1] - present[1]) <= TICK)
    assert (pan, tilt) == pytest.approx(present, abs=TICK)


def test_nan_keeps_the_other_axis(rig: Rig, gcs: Gcs) -> None:
    assert gcs.pitchyaw(15.0, -30.0) == ACCEPTED
    rig.wait_servo(30.0, 15.0)
    assert gcs.pitchyaw(NAN, 20.0) == ACCEPTED  # yaw only: pan -20, tilt stays
    rig.wait_servo(-20.0, 15.0)
    assert gcs.pitchyaw(-10.0, NAN) == ACCEPTED
    rig.wait_servo(-20.0, -10.0)
    assert gcs.pitchyaw(NAN, NAN) == ACCEPTED  # nothing set: nothing moves
    assert rig.still() == pytest.approx((-20.0, -10.0), abs=1.5 * TICK)


def test_a_rate_turns_until_a_rate_of_zero(rig: Rig, gcs: Gcs) -> None:
    assert gcs.pitchyaw(0.0, 30.0) == ACCEPTED
    rig.wait_servo(-30.0, 0.0)
    assert gcs.pitchyaw(NAN, NAN, 0.0, -30.0) == ACCEPTED  # yaw left at 30 deg/s: pan +30 deg/s
    # far beyond the command layer's deadman (0.3 s): the rig keeps the rate while the sender is alive
    beat(gcs, lambda: rig.servo()[0] > 0.0, "the rate to carry pan past 0")
    assert gcs.pitchyaw(NAN, NAN, 0.0, 0.0) == ACCEPTED
    pan, tilt = rig.still()
    assert 0.0 < pan < 120.0 and tilt == pytest.approx(0.0, abs=1.5 * TICK)
    # an angle ends a rate too
    assert gcs.pitchyaw(NAN, NAN, 20.0, 0.0) == ACCEPTED
    beat(gcs, lambda: rig.servo()[1] > 5.0, "tilt rising")
    assert gcs.pitchyaw(0.0, 0.0) == ACCEPTED
    rig.wait_servo(0.0, 0.0)
    assert rig.still() == pytest.approx((0.0, 0.0), abs=1.5 * TICK)


def test_a_rate_ends_when_its_sender_falls_silent(rig: Rig, gcs: Gcs) -> None:
    assert gcs.pitchyaw(0.0, 60.0) == ACCEPTED
    rig.wait_servo(-60.0, 0.0)
    quiet = ground_station(rig, 255, 191)  # one command, then nothing: no heartbeats
    try:
        assert quiet.pitchyaw(NAN, NAN, 0.0, -30.0) == ACCEPTED
        wait_for(lambda: rig.servo()[0] > -55.0, "the rate to start")
        pan, _ = rig.still(span=0.6)
        # controller timeout 1 s + deadman 0.3 s at 30 deg/s: about 40 degrees, far from the limit
        assert -55.0 < pan < 60.0
    finally:
        quiet.close()


def test_beyond_the_limits_is_denied_and_nothing_moves(rig: Rig, gcs: Gcs) -> None:
    assert gcs.pitchyaw(5.0, -5.0) == ACCEPTED
    rig.wait_servo(5.0, 5.0)
    for pitch, yaw in [(86.0, 0.0), (-61.0, 0.0), (0.0, 171.0), (0.0, -171.0), (math.inf, 0.0)]:
        assert gcs.pitchyaw(pitch, yaw) == DENIED, (pitch, yaw)
    assert gcs.pitchyaw(NAN, NAN, 0.0, 500.0) == DENIED  # faster than motion.max_speed_deg_s: refused
    assert gcs.pitchyaw(1.0, 2.0, flags=c.GIMBAL_MANAGER_FLAGS_YAW_LOCK) == DENIED  # no earth frame
    assert gcs.pitchyaw(1.0, 2.0, device=2) == DENIED  # no such gimbal device
    assert rig.still() == pytest.approx((5.0, 5.0), abs=1.5 * TICK)
    assert rig.goal() == pytest.approx((5.0, 5.0), abs=1.5 * TICK)


def test_set_pitchyaw_steers_without_an_ack(rig: Rig, gcs: Gcs) -> None:
    gcs.drain()
    gcs.mav.gimbal_manager_set_pitchyaw_send(1, 154, 0, 1, R(12.0), R(-25.0), NAN, NAN)
    rig.wait_servo(25.0, 12.0)
    gcs.mav.gimbal_manager_set_pitchyaw_send(1, 154, 0, 1, R(0.0), R(-175.0), NAN, NAN)  # beyond: ignored
    gcs.mav.gimbal_manager_set_pitchyaw_send(2, 154, 0, 1, R(0.0), R(0.0), NAN, NAN)  # another system's
    gcs.none("COMMAND_ACK", span=0.5)
    assert rig.still() == pytest.approx((25.0, 12.0), abs=1.5 * TICK)
    gcs.mav.gimbal_manager_set_pitchyaw_send(1, 154, 0, 0, NAN, NAN, R(-15.0), NAN)  # pitch rate, device 0
    beat(gcs, lambda: rig.servo()[1] < 0.0, "tilt falling")
    gcs.mav.gimbal_manager_set_pitchyaw_send(1, 154, 0, 1, NAN, NAN, 0.0, 0.0)
    pan, tilt = rig.still()
    assert pan == pytest.approx(25.0, abs=1.5 * TICK) and -60.0 < tilt < 0.0


def test_set_attitude_steers_by_quaternion_and_by_rates(rig: Rig, gcs: Gcs) -> None:
    q = list(quaternion_from_pan_tilt(R(-35.0), R(5.0)))
    gcs.mav.gimbal_manager_set_attitude_send(1, 154, 0, 1, q, NAN, NAN, NAN)
    rig.wait_servo(-35.0, 5.0)
    # a NaN quaternion with angular_velocity_y/z: rates (pitch up 10 deg/s, yaw right 10 deg/s)
    gcs.mav.gimbal_manager_set_attitude_send(1, 154, 0, 1, [NAN] * 4, NAN, R(10.0), R(10.0))
    beat(gcs, lambda: (p := rig.servo())[1] > 12.0 and p[0] < -42.0, "tilt up and pan right")
    gcs.mav.gimbal_manager_set_attitude_send(1, 154, 0, 1, [NAN] * 4, NAN, 0.0, 0.0)
    pan, tilt = rig.still()
    assert -170.0 < pan < -42.0 and 12.0 < tilt < 85.0
    gcs.none("COMMAND_ACK", span=0.3)


def test_gimbal_control_ownership(rig: Rig, gcs: Gcs) -> None:
    other = ground_station(rig, 254, 190)
    try:
        # nobody in control: anyone steers
        assert other.pitchyaw(0.0, 10.0) == ACCEPTED
        rig.wait_servo(-10.0, 0.0)
        assert gcs.configure(-2, -2, -1, -1) == ACCEPTED  # 255/190 takes primary control
        other.status(lambda m: (m.primary_control_sysid, m.primary_control_compid) == (255, 190))
        assert rig.ctl(cmd="state")["state"]["controller"] == CLIENT
        # others: commands DENIED, messages ignored, CONFIGURE denied too
        assert other.pitchyaw(0.0, 30.0) == DENIED
        other.mav.gimbal_manager_set_pitchyaw_send(1, 154, 0, 1, 0.0, R(30.0), NAN, NAN)
        assert other.configure(-2, -2, -1, -1) == DENIED
        assert other.request(281, "GIMBAL_MANAGER_STATUS").primary_control_sysid == 255  # asking is fine
        assert rig.still() == pytest.approx((-10.0, 0.0), abs=1.5 * TICK)
        # the other front ends are refused: the link holds the lease
        reply = rig.ctl(cmd="goto", pan_deg=20.0, tilt_deg=0.0)
        assert reply["ok"] is False and f"control is held by {CLIENT}" in reply["error"]
        # held beyond the lease's TTL (1 s) while the controller's heartbeats come
        until = time.monotonic() + 1.6
        beat(gcs, lambda: time.monotonic() > until, "1.6 s")
        assert rig.ctl(cmd="state")["state"]["controller"] == CLIENT
        assert gcs.pitchyaw(5.0, -10.0) == ACCEPTED
        rig.wait_servo(10.0, 5.0)
        # the controller names a secondary, as QGroundControl writes ids: explicitly
        assert gcs.configure(-1, -1, 254, 190) == ACCEPTED
        assert other.pitchyaw(0.0, 20.0) == ACCEPTED
        rig.wait_servo(-20.0, 0.0)
        # -3 releases only what the sender holds
        assert other.configure(-3, -3, -3, -3) == ACCEPTED
        s = gcs.status(lambda m: m.secondary_control_sysid == 0)
        assert (s.primary_control_sysid, s.primary_control_compid) == (255, 190)
        assert gcs.configure(-3, -3, -1, -1) == ACCEPTED
        other.status(lambda m: m.primary_control_sysid == 0 and m.secondary_control_sysid == 0)
        assert rig.ctl(cmd="state")["state"]["controller"] is None  # the lease went with the last role
        # now the socket takes the lease: MAVLink is DENIED, its CONFIGURE too
        assert rig.ctl(cmd="goto", pan_deg=0.0, tilt_deg=0.0) == {"ok": True}
        assert gcs.pitchyaw(0.0, 30.0) == DENIED
        assert gcs.configure(-2, -2, -1, -1) == DENIED
        assert rig.ctl(cmd="lease", action="release")["ok"] is True
        assert gcs.pitchyaw(0.0, 30.0) == ACCEPTED
        rig.wait_servo(-30.0, 0.0)
    finally:
        other.configure(-3, -3, -3, -3)
        other.close()


def test_control_expires_when_the_controller_falls_silent(rig: Rig, gcs: Gcs) -> None:
    boss = ground_station(rig, 250, 190)
    try:
        assert boss.configure(-2, -2, -1, -1) == ACCEPTED
        gcs.status(lambda m: m.primary_control_sysid == 250)
        assert gcs.pitchyaw(0.0, 0.0) == DENIED
    finally:
        boss.close()  # no heartbeats from here on
    # controller timeout (1 s): the role is released, and the lease with it
    gcs.status(lambda m: m.primary_control_sysid == 0)
    rig.wait_lease_free()
    assert gcs.pitchyaw(0.0, 0.0) == ACCEPTED


def test_the_socket_taking_the_lease_by_force_ends_mavlink_control(rig: Rig, gcs: Gcs) -> None:
    assert gcs.configure(-2, -2, -1, -1) == ACCEPTED
    assert rig.ctl(cmd="lease", action="request", force=True)["ok"] is True
    gcs.status(lambda m: m.primary_control_sysid == 0)  # the next renewal finds the lease gone
    assert gcs.pitchyaw(0.0, 0.0) == DENIED
    assert rig.ctl(cmd="lease", action="release")["ok"] is True


def test_bad_frames_are_dropped_and_counted_and_steering_goes_on(rig: Rig, gcs: Gcs) -> None:
    errors0 = gcs.request(1, "SYS_STATUS").errors_comm
    sent_bad = 0
    for k, yaw in enumerate((-10.0, -20.0, -30.0)):
        good = c.MAVLink_gimbal_manager_set_pitchyaw_message(1, 154, 0, 1, R(2.0 * k), R(yaw), NAN, NAN)
        frame = good.pack(gcs.mav)
        gcs.mav.seq = (gcs.mav.seq + 1) % 256
        wrong_crc = bytearray(frame)
        wrong_crc[-2] ^= 0x5A
        wrong_len = bytearray(frame)
        wrong_len[1] = 200  # says 200 payload bytes: cut short
        for bad in (bytes(wrong_crc), b"\x00\x01hello, gimbal\x02", frame[:9], bytes(wrong_len)):
            gcs.link.write(bad)
            sent_bad += 1
        gcs.link.write(frame)
        rig.wait_servo(-yaw, 2.0 * k)
    status = gcs.request(1, "SYS_STATUS")
    assert status.errors_comm - errors0 == sent_bad
    assert rig.bridge.has_log("MAVLink: dropped a frame from udp 127.0.0.1:")
