"""The server's pure parts: the steering as command-layer messages, SYS_STATUS's counters,
SET_MESSAGE_INTERVAL, the broadcasts' schedule and health, and the signature check that a forged
frame cannot turn against a genuine stream (as pymavlink's own check can)."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as c

from bridge.frontends.mavlink import messages as out
from bridge.frontends.mavlink.commands import command_message
from bridge.frontends.mavlink.manager import GimbalManager
from bridge.frontends.mavlink.signing import check_signature, signing_key, signing_timestamp
from bridge.frontends.steering import Goto, Home, Limits, Pose, Rate, Stop

R = math.radians
LIMITS = Limits.from_degrees((-170.0, 120.0), (-60.0, 85.0))
POSE = Pose(0.0, 0.0, 0.0, 0.0)


def wire(msg: Any, src: tuple[int, int] = (255, 190)) -> Any:
    data = msg.pack(c.MAVLink(None, src[0], src[1]))
    return c.MAVLink(None).parse_char(bytearray(data))


def cmd(command: int, *p: float) -> Any:
    return wire(c.MAVLink_command_long_message(1, 154, command, 0, *p, *([0.0] * (7 - len(p)))))


def test_steering_as_command_layer_messages() -> None:
    top = R(180.0)
    assert command_message(Goto(R(30.0), R(-10.0)), top) == {
        "cmd": "goto",
        "pan_deg": pytest.approx(30.0),
        "tilt_deg": pytest.approx(-10.0),
    }
    assert command_message(Goto(0.0, 0.0, R(20.0)), top)["speed_deg_s"] == pytest.approx(20.0)  # type: ignore[index]
    # a cap above the rig's own speed asks for no more than it: the rig's speed
    assert command_message(Goto(0.0, 0.0, R(500.0)), top)["speed_deg_s"] == pytest.approx(180.0)  # type: ignore[index]
    assert command_message(Rate(R(20.0), R(-5.0)), top) == {
        "cmd": "rate",
        "pan_deg_s": pytest.approx(20.0),
        "tilt_deg_s": pytest.approx(-5.0),
    }
    assert command_message(Rate(R(500.0), 0.0), top)["pan_deg_s"] == pytest.approx(500.0)  # type: ignore[index]  # refused there
    assert command_message(Stop(), top) == {"cmd": "stop"}
    assert command_message(Home(), top) == {"cmd": "home"}
    assert command_message(object(), top) is None


def test_sys_status_carries_the_link_counters() -> None:
    m = wire(out.sys_status(out.LinkCounts(received=90, malformed=10, refused_signature=3, over_rate=70000)))
    assert (m.errors_comm, m.errors_count1, m.errors_count2) == (10, 3, 65535)
    assert m.drop_rate_comm == round(10000 * 10 / 103)
    assert (m.voltage_battery, m.current_battery, m.battery_remaining) == (65535, -1, -1)
    g = GimbalManager(1, 154, LIMITS)
    g.link_counts = out.LinkCounts(5, 2, 0, 0)
    sent = g.handle(cmd(512, 1), POSE, 0).messages()
    assert [m.get_type() for m in sent] == ["COMMAND_ACK", "SYS_STATUS"] and sent[1].errors_comm == 2


def kinds(g: GimbalManager, seconds: float, pose: Pose | None = POSE) -> list[str]:
    got: list[str] = []
    for k in range(round(seconds * 100) + 1):
        got += [m.get_type() for m in g.periodic(k * 0.01, pose, k * 10)]
    return got


def test_set_message_interval() -> None:
    g = GimbalManager(1, 154, LIMITS)

    def result(*p: float) -> int:
        [ack] = g.handle(cmd(511, *p), POSE, 0).messages()
        return int(ack.result)

    assert result(285, -1) == 0  # off
    assert result(281, 1e6) == 0  # 1 Hz
    sent = kinds(g, 1.5)
    assert (sent.count("GIMBAL_DEVICE_ATTITUDE_STATUS"), sent.count("GIMBAL_MANAGER_STATUS")) == (0, 2)
    assert result(285, 0) == 0  # the configured rate again (10 Hz)
    g2 = GimbalManager(1, 154, LIMITS)
    assert g2.handle(cmd(511, 285, 0), POSE, 0).messages()[0].result == 0
    assert kinds(g2, 1.0).count("GIMBAL_DEVICE_ATTITUDE_STATUS") == 11
    for bad in [(285, 1.0), (285, 2e7), (285, -2), (285, math.nan), (280, 0), (0, 0)]:
        assert result(*bad) == 2, bad


def test_next_due_and_the_heartbeats_health() -> None:
    g = GimbalManager(1, 154, LIMITS)
    assert g.next_due() == -math.inf  # nothing sent yet: due now
    sent = g.periodic(5.0, POSE, 0, failure_flags=128, system_status=out.MAV_STATE_CRITICAL)
    hb = next(m for m in sent if m.get_type() == "HEARTBEAT")
    att = next(m for m in sent if m.get_type() == "GIMBAL_DEVICE_ATTITUDE_STATUS")
    assert (hb.system_status, att.failure_flags) == (out.MAV_STATE_CRITICAL, 128)
    assert g.next_due() == pytest.approx(5.1)  # the attitude's 10 Hz is the soonest
    assert g.periodic(5.05, POSE, 0) == [] and g.periodic(5.1, POSE, 0)[0].get_type() == (
        "GIMBAL_DEVICE_ATTITUDE_STATUS"
    )


def signed_frame(key: bytes, timestamp: int, link_id: int = 0, seq: int = 0) -> bytearray:
    mav = c.MAVLink(None, 255, 190)
    mav.signing.secret_key, mav.signing.sign_outgoing = key, True
    mav.signing.timestamp, mav.signing.link_id, mav.seq = timestamp, link_id, seq
    return bytearray(c.MAVLink_command_long_message(1, 154, 512, 0, 281, 0, 0, 0, 0, 0, 0).pack(mav))


def receiver(key: bytes, now: int, ours: bool) -> Any:
    rx = c.MAVLink(None)
    rx.robust_parsing = True
    rx.signing.secret_key, rx.signing.timestamp = key, now
    if ours:
        rx.check_signature = lambda buf, s, comp: check_signature(rx.signing, buf, s, comp)
    return rx


def test_a_forged_frame_cannot_make_a_genuine_stream_look_replayed() -> None:
    key, now = signing_key("key"), signing_timestamp(1.7e9)
    forged = signed_frame(signing_key("not the key"), now + 10**12)  # far ahead, same stream
    genuine = signed_frame(key, now + 5)
    theirs = receiver(key, now, ours=False)
    assert theirs.parse_char(forged).get_type() == "BAD_DATA"
    assert theirs.parse_char(genuine).get_type() == "BAD_DATA"  # pymavlink's check: poisoned
    ours = receiver(key, now, ours=True)
    assert ours.parse_char(forged).get_type() == "BAD_DATA"
    assert ours.parse_char(genuine).get_type() == "COMMAND_LONG"
    assert ours.parse_char(genuine).get_type() == "BAD_DATA"  # a replay is refused
    assert ours.parse_char(signed_frame(key, now + 6, seq=1)).get_type() == "COMMAND_LONG"
    old = receiver(key, now, ours=True)
    assert old.parse_char(signed_frame(key, now - 6_000_001)).get_type() == "BAD_DATA"  # a minute behind


@given(st.binary(min_size=0, max_size=300), st.integers(0, 255), st.integers(0, 255))
def test_the_signature_check_takes_any_bytes(buf: bytes, s: int, comp: int) -> None:
    rx = c.MAVLink(None)
    rx.signing.secret_key = signing_key("k")
    assert check_signature(rx.signing, buf, s, comp) is False
    assert rx.signing.stream_timestamps == {}


def test_the_signing_timestamp() -> None:
    assert signing_timestamp(1420070400.0) == 0
    assert signing_timestamp(1420070401.5) == 150_000
    assert signing_timestamp(0.0) == 0
