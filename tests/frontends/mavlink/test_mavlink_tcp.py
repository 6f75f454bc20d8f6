"""A ground station (pymavlink, system 255) over TCP against ``bridge run --mavlink tcpin:...`` on
``firmware-sim dxl``, with another system id (7) and asymmetric pan limits (-100, 160 degrees): the
ids, the limits in MAVLink's FRD frame, a rate held at a joint limit, more than one connection, a
reconnection, and garbage in the stream."""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest
from pymavlink.dialects.v20 import common as c

from tests.frontends.mavlink.gcs import NAN, TICK, Gcs, Rig, running_rig, wait_for

R = math.radians
ACCEPTED, DENIED = 0, 2
SYSTEM = 7
PAN = (-100.0, 160.0)


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Rig]:
    tmp = tmp_path_factory.mktemp("mavtcp")
    with running_rig(tmp, "tcpin:127.0.0.1:0", system=SYSTEM, joints=(PAN, (-60.0, 85.0))) as r:
        yield r


@pytest.fixture
def gcs(rig: Rig) -> Iterator[Gcs]:
    g = Gcs(f"tcp:127.0.0.1:{rig.port}", target=(SYSTEM, 154))
    g.heartbeat()
    yield g
    g.close()
    rig.wait_lease_free()


def test_another_system_id_and_asymmetric_pan_limits(rig: Rig, gcs: Gcs) -> None:
    hb = gcs.recv("HEARTBEAT", lambda m: m.get_srcComponent() == 154)
    assert (hb.get_srcSystem(), hb.type) == (SYSTEM, 26)
    # for system 1: not the rig's, no answer
    gcs.mav.command_long_send(1, 154, 512, 0, 280, 0, 0, 0, 0, 0, 0)
    gcs.none("COMMAND_ACK", span=1.0)
    info = gcs.request(280, "GIMBAL_MANAGER_INFORMATION")
    assert info.get_srcSystem() == SYSTEM
    # yaw_min = -(pan max), yaw_max = -(pan min)
    assert (info.yaw_min, info.yaw_max) == pytest.approx((R(-160.0), R(100.0)))
    assert (info.pitch_min, info.pitch_max) == pytest.approx((R(-60.0), R(85.0)))
    assert gcs.pitchyaw(0.0, -160.0) == ACCEPTED
    rig.wait_servo(160.0, 0.0)
    assert gcs.pitchyaw(0.0, 100.0) == ACCEPTED
    rig.wait_servo(-100.0, 0.0)
    assert gcs.pitchyaw(0.0, -161.0) == DENIED
    assert gcs.pitchyaw(0.0, 101.0) == DENIED
    assert rig.still() == pytest.approx((-100.0, 0.0), abs=1.5 * TICK)


def test_a_rate_holds_at_the_joint_limit(rig: Rig, gcs: Gcs) -> None:
    assert gcs.pitchyaw(0.0, -150.0) == ACCEPTED
    rig.wait_servo(150.0, 0.0)
    assert gcs.pitchyaw(NAN, NAN, 0.0, -40.0) == ACCEPTED  # pan +40 deg/s: into the limit at 160

    def at_limit() -> bool:
        gcs.heartbeat()
        return abs(rig.servo()[0] - PAN[1]) <= 1.5 * TICK

    wait_for(at_limit, "pan at its limit", every=0.2)
    m = gcs.recv(
        "GIMBAL_DEVICE_ATTITUDE_STATUS", lambda m: m.failure_flags & c.GIMBAL_DEVICE_ERROR_FLAGS_AT_YAW_LIMIT
    )
    assert not m.failure_flags & c.GIMBAL_DEVICE_ERROR_FLAGS_AT_PITCH_LIMIT
    assert gcs.pitchyaw(NAN, NAN, 0.0, 0.0) == ACCEPTED
    assert rig.still() == pytest.approx((160.0, 0.0), abs=1.5 * TICK)
    assert rig.goal()[0] <= PAN[1] + 1e-9


def test_two_connections_and_a_reconnection(rig: Rig, gcs: Gcs) -> None:
    second = Gcs(f"tcp:127.0.0.1:{rig.port}", 254, 190, target=(SYSTEM, 154))
    try:
        for g in (gcs, second):
            g.recv("GIMBAL_MANAGER_STATUS")  # broadcasts go to every connection
        assert second.pitchyaw(0.0, -20.0) == ACCEPTED
        rig.wait_servo(20.0, 0.0)
    finally:
        second.close()
    again = Gcs(f"tcp:127.0.0.1:{rig.port}", 253, 190, target=(SYSTEM, 154))
    try:
        assert again.request(281, "GIMBAL_MANAGER_STATUS").gimbal_device_id == 1
        assert again.pitchyaw(5.0, -25.0) == ACCEPTED
        rig.wait_servo(25.0, 5.0)
    finally:
        again.close()


def test_garbage_in_the_stream_is_dropped_and_counted(rig: Rig, gcs: Gcs) -> None:
    errors0 = gcs.request(1, "SYS_STATUS").errors_comm
    for yaw in (-30.0, -40.0):
        frame = c.MAVLink_gimbal_manager_set_pitchyaw_message(SYSTEM, 154, 0, 1, 0.0, R(yaw), NAN, NAN)
        data = frame.pack(gcs.mav)
        gcs.mav.seq = (gcs.mav.seq + 1) % 256
        wrong = bytearray(data)
        wrong[-1] ^= 0xFF
        gcs.link.write(b"\x00\x11 noise \x7f" + bytes(wrong) + data)
        rig.wait_servo(-yaw, 0.0)
    assert gcs.request(1, "SYS_STATUS").errors_comm - errors0 == 4  # per round: the noise, the bad frame
