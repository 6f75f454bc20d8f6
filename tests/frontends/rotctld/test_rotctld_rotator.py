"""The rig as a hamlib rotator: azimuth and pan, P's choice of pan, M's rates, the refusals."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bridge.frontends.rotctld.protocol import CommandReader, Request
from bridge.frontends.rotctld.rotator import (
    RotatorRig,
    azimuth_deg,
    c_float,
    c_int,
    handle,
    move_rates,
    pan_for_azimuth,
)
from bridge.frontends.steering import Goto, Home, Limits, Pose, Rate, Stop

LIMITS = Limits.from_degrees((-170.0, 170.0), (-60.0, 85.0))
RIG = RotatorRig(LIMITS)
POSE = Pose(math.radians(10.0), 0.0, math.radians(-30.0), math.radians(12.5))
R = math.radians


def req(text: str) -> Request:
    [r] = CommandReader().feed(text.encode())
    assert isinstance(r, Request)
    return r


def test_azimuth_is_clockwise_from_north() -> None:
    assert azimuth_deg(0.0, 0.0) == 0.0
    assert azimuth_deg(R(-90.0), 0.0) == pytest.approx(90.0)  # pan right = east
    assert azimuth_deg(R(90.0), 0.0) == pytest.approx(270.0)
    assert azimuth_deg(R(20.0), R(20.0)) == 0.0
    assert azimuth_deg(R(-170.0), R(30.0)) == pytest.approx(200.0)
    assert 0.0 <= azimuth_deg(-1e-17, 0.0) < 360.0


def test_set_pos_picks_the_reachable_pan_nearest_the_current_target() -> None:
    assert pan_for_azimuth(90.0, 0.0, LIMITS, 0.0) == pytest.approx(R(-90.0))
    assert pan_for_azimuth(450.0, 0.0, LIMITS, 0.0) == pytest.approx(R(-90.0))
    assert pan_for_azimuth(-90.0, 0.0, LIMITS, 0.0) == pytest.approx(R(90.0))
    assert pan_for_azimuth(185.0, 0.0, LIMITS, 0.0) is None  # pan -185 / +175: both beyond 170
    at_limit = pan_for_azimuth(190.0, 0.0, LIMITS, 0.0)  # exactly at the limit: not refused
    assert at_limit is not None and at_limit <= LIMITS.pan_max
    assert at_limit == pytest.approx(R(170.0), abs=1e-15)
    wide = Limits.from_degrees((-270.0, 270.0), (-60.0, 85.0))
    assert pan_for_azimuth(100.0, 0.0, wide, R(200.0)) == pytest.approx(R(260.0))
    assert pan_for_azimuth(100.0, 0.0, wide, R(-50.0)) == pytest.approx(R(-100.0))
    assert pan_for_azimuth(180.0, 0.0, wide, 0.0) == pytest.approx(R(-180.0))  # tie: -180 / 180: lower
    assert pan_for_azimuth(math.nan, 0.0, LIMITS, 0.0) is None


@given(
    st.floats(-720.0, 720.0),
    st.floats(-180.0, 180.0),
    st.floats(-400.0, 0.0),
    st.floats(1.0, 800.0),
    st.floats(-400.0, 400.0),
)
def test_the_chosen_pan_faces_the_azimuth_within_the_limits(
    az: float, north: float, lo: float, span: float, current: float
) -> None:
    limits = Limits.from_degrees((lo, lo + span), (-10.0, 10.0))
    pan = pan_for_azimuth(az, R(north), limits, R(current))
    if pan is None:
        # no pan within the limits faces az: no candidate lies inside them (by more than rounding)
        base = north - az % 360.0
        assert not any(lo + 1e-7 <= base + 360.0 * k <= lo + span - 1e-7 for k in range(-5, 6))
        return
    assert limits.pan_min <= pan <= limits.pan_max
    err = (azimuth_deg(pan, R(north)) - az % 360.0 + 180.0) % 360.0 - 180.0
    assert abs(err) < 1e-9
    for other in (pan - 2 * math.pi, pan + 2 * math.pi):
        if limits.pan_min <= other <= limits.pan_max:
            assert abs(pan - R(current)) <= abs(other - R(current)) + 1e-12


def test_P_glides_there() -> None:
    h = handle(req("P 100 20\n"), RIG, POSE)
    assert h.steer == Goto(pytest.approx(R(-100.0)), pytest.approx(R(20.0)))  # type: ignore[arg-type]
    assert h.reply() == b"RPRT 0\n"
    assert h.reply(accepted=False) == b"RPRT -9\n"
    assert handle(req("+P 100 20\n"), RIG, POSE).reply(accepted=False) == b"set_pos: 100 20\nRPRT -9\n"


@pytest.mark.parametrize("text", ["P 185 0\n", "P 10 86\n", "P 10 -61\n", "P x 0\n", "P 0 y\n", "P nan 0\n",
                                  "P inf 0\n", "P 1e99 0\n", "P ? \n"])  # fmt: skip
def test_P_refuses_what_it_cannot_reach_and_moves_nothing(text: str) -> None:
    h = handle(req(text), RIG, POSE)
    assert (h.steer, h.reply()) == (None, b"RPRT -1\n")


def test_p_reports_where_the_servos_are() -> None:
    assert handle(req("p\n"), RIG, POSE).reply() == b"30.00\n12.50\n"
    north = RotatorRig(LIMITS, north_pan=R(-40.0))
    ext = b"get_pos:\nAzimuth: 350.00\nElevation: 12.50\nRPRT 0\n"
    assert handle(req("+p\n"), north, POSE).reply() == ext
    assert handle(req("p\n"), RIG, None).reply() == b"RPRT -6\n"


def test_stop_park_info_state() -> None:
    assert handle(req("S\n"), RIG, POSE).steer == Stop()
    assert handle(req("K\n"), RIG, POSE).steer == Home()
    assert handle(req("_\n"), RIG, POSE).reply() == b"bridge pan-tilt gimbal\n"
    assert handle(req("\\dump_state\n"), RIG, POSE).reply() == (
        b"1\n2\nmin_az=-180.000000\nmax_az=360.000000\nmin_el=-60.000000\nmax_el=85.000000\n"
        b"south_zero=0\nrot_type=AzEl\ndone\n"
    )


def test_move_rates() -> None:
    v = math.radians(30.0)
    assert move_rates(2, 100, v) == (0.0, v)
    assert move_rates(4, 50, v) == (0.0, -v / 2)
    assert move_rates(8, -1, v) == (v / 2, 0.0)  # left is CCW, positive pan
    assert move_rates(16, 10, v) == pytest.approx((-v / 10, 0.0))
    assert move_rates(64, 100, v) == (-v, v)
    for bad in [(3, 50), (0, 50), (2, 0), (2, 101), (2, -2), (1, 50)]:
        assert move_rates(*bad, v) is None, bad


def test_M_turns_until_stopped_without_deadman() -> None:
    h = handle(req("M 8 50\n"), RIG, POSE)
    assert h.steer == Rate(math.radians(15.0), 0.0, deadman=False)
    assert h.reply() == b"RPRT 0\n"
    assert handle(req("M CW 100\n"), RIG, POSE).steer == Rate(-math.radians(30.0), 0.0, deadman=False)
    assert handle(req("\\move DOWN_LEFT -1\n"), RIG, POSE).steer == Rate(R(15.0), -R(15.0), deadman=False)
    for text in ("M 3 50\n", "M x 50\n", "M 2 x\n", "M 2 0\n", "M 2 200\n", "M up 50\n"):
        assert handle(req(text), RIG, POSE).reply() == b"RPRT -1\n", text


def test_commands_of_hamlibs_table_the_rig_lacks_answer_rprt_minus_11() -> None:
    for text in ("R 1\n", "V SPEED 5\n", "s\n", "w hello\n", "1\n", "L 1 2 3\n"):
        h = handle(req(text), RIG, POSE)
        assert (h.steer, h.reply()) == (None, b"RPRT -11\n"), text
    assert handle(req("+R 1\n"), RIG, POSE).reply() == b"reset: 1\nRPRT -11\n"


def test_numbers_as_c_reads_them() -> None:
    assert c_float("10") == 10.0
    assert c_float("  -2.5e1xyz") == -25.0
    assert c_float("0x1.8p3") == 12.0
    assert c_float(".5") == 0.5
    assert c_float("INF") == math.inf
    assert math.isnan(c_float("nan(123)") or 0.0)
    assert c_float("1e39") == math.inf  # beyond a C float
    assert c_float("10.123456789") == pytest.approx(10.123456789, abs=1e-6)
    assert c_float("abc") is None and c_float("") is None and c_float("-") is None
    assert c_int("2") == 2 and c_int("-1") == -1 and c_int("16abc") == 16 and c_int("0x10") == 0
    assert c_int("x") is None and c_int("99999999999") is None


@given(st.binary(max_size=300))
def test_any_request_is_handled_without_a_crash(data: bytes) -> None:
    for event in CommandReader().feed(data):
        if isinstance(event, Request):
            h = handle(event, RIG, POSE)
            assert h.reply().endswith(b"\n")
            if isinstance(h.steer, Goto):
                assert LIMITS.admits(h.steer.pan, h.steer.tilt)
