"""Motor model on a fake clock: registers the servo core reads, checked against the e-manual."""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Any

from firmware_sim.dxl.motor import (
    EXTENDED_POSITION_MODE,
    IN_POSITION,
    POSITION_MODE,
    PROFILE_ONGOING,
    VELOCITY_MODE,
    MotionSettings,
    Motor,
    MotorState,
)
from firmware_sim.dxl.profile import velocity_based_times
from hypothesis import given, settings
from hypothesis import strategies as st

MS = 1e-3


def cfg(**kw: Any) -> MotionSettings:
    base = MotionSettings(
        operating_mode=POSITION_MODE,
        time_based=False,
        reverse=False,
        profile_acceleration=10,
        profile_velocity=100,
        homing_offset=0,
        min_position_limit=0,
        max_position_limit=4095,
        velocity_limit=265,
        moving_threshold=10,
    )
    return dataclasses.replace(base, **kw)


def run(
    m: Motor, s: MotionSettings, t0: float, t1: float, step: float = MS
) -> list[tuple[float, MotorState]]:
    n = round((t1 - t0) / step)
    return [(t0 + k * step, m.sample(t0 + k * step, s)) for k in range(n + 1)]


def first_arrival_ms(m: Motor, s: MotionSettings, t0: float, limit_s: float = 60.0) -> float:
    for k in range(round(limit_s / MS)):
        st_ = m.sample(t0 + k * MS, s)
        if st_.moving_status & IN_POSITION:
            return k * 1.0
    raise AssertionError("never arrived")


def test_torque_on_holds_at_power_on_position() -> None:
    m = Motor()
    s = cfg()
    m.set_torque(True, 0.0)
    assert m.sample(0.5, s) == MotorState(2048, 0, False, IN_POSITION, 0, 2048)


def test_trapezoid_arrival_and_status_bits() -> None:
    m, s = Motor(), cfg()
    m.set_torque(True, 0.0)
    m.command_position(4048, s, 1.0)
    t = velocity_based_times(2000, 100, 10)
    mid = m.sample(1.0 + 0.9, s)
    assert mid.moving and mid.moving_status == 0x30 | PROFILE_ONGOING
    assert mid.present_velocity == 100 and mid.velocity_trajectory == 100
    assert mid.present_position == mid.position_trajectory == 2048 + 500 + round(100 * 15.625 * 0.26)
    arrival = first_arrival_ms(m, s, 1.0)
    assert t.t3 <= arrival < t.t3 + 1
    done = m.sample(1.0 + arrival * MS, s)
    assert done == MotorState(4048, 0, False, 0x30 | IN_POSITION, 0, 4048)


def test_moving_is_one_while_profile_runs_even_below_threshold() -> None:
    m, s = Motor(), cfg(profile_velocity=5, profile_acceleration=0, moving_threshold=10)
    m.set_torque(True, 0.0)
    m.command_position(2148, s, 0.0)
    st_ = m.sample(0.5, s)
    assert st_.present_velocity == 5 and st_.moving  # "always 1 while Profile is in progress"
    assert st_.moving_status == 0x10 | PROFILE_ONGOING


def test_triangle_status_and_peak() -> None:
    m, s = Motor(), cfg()
    m.set_torque(True, 0.0)
    m.command_position(2548, s, 0.0)  # 500 * 10 < 100^2: triangle
    t = velocity_based_times(500, 100, 10)
    peak = m.sample(t.t1 * MS, s)
    assert peak.moving_status == 0x20 | PROFILE_ONGOING
    assert peak.present_velocity == round(math.sqrt(5000))
    assert t.t3 <= first_arrival_ms(m, s, 0.0) < t.t3 + 1
    assert m.sample(1.0, s).moving_status == 0x20 | IN_POSITION


def test_step_jumps_the_trajectory_and_moves_the_shaft_at_velocity_limit() -> None:
    m, s = Motor(), cfg(profile_velocity=0, velocity_limit=200)
    m.set_torque(True, 0.0)
    m.command_position(48, s, 0.0)
    st_ = m.sample(0.1, s)
    assert st_.position_trajectory == 48 and st_.velocity_trajectory == 0
    assert st_.present_velocity == -200 and st_.moving
    assert st_.present_position == 2048 - round(200 * 15.625 * 0.1)
    assert st_.moving_status == PROFILE_ONGOING  # type bits 00: profile not used
    arrival = first_arrival_ms(m, s, 0.0)
    assert arrival == math.ceil(2000 / (200 * 15.625) * 1000)
    assert m.sample(arrival * MS, s).present_position == 48


def test_time_based_profile_arrives_after_profile_velocity_ms() -> None:
    m, s = Motor(), cfg(time_based=True, profile_velocity=1500, profile_acceleration=400)
    m.set_torque(True, 0.0)
    m.command_position(100, s, 2.0)
    assert first_arrival_ms(m, s, 2.0) == 1500
    assert m.sample(2.0 + 0.75, s).moving_status == 0x30 | PROFILE_ONGOING
    s2 = dataclasses.replace(s, profile_acceleration=1000)  # > 50 %: triangle
    m.command_position(3000, s2, 5.0)
    assert m.sample(5.1, s2).moving_status == 0x20 | PROFILE_ONGOING
    assert first_arrival_ms(m, s2, 5.0) == 1500


def test_replanning_mid_move_has_no_jump() -> None:
    m, s = Motor(), cfg(profile_velocity=200, profile_acceleration=20)
    m.set_torque(True, 0.0)
    m.command_position(4095, s, 0.0)
    before = m.sample(0.7, s)
    m.command_position(0, s, 0.7)  # reverse while at speed: velocity override
    after = m.sample(0.7, s)
    assert after.present_position == before.present_position
    assert after.present_velocity == before.present_velocity
    states = run(m, s, 0.7, 6.0)
    for (_, a), (_, b) in itertools.pairwise(states):
        assert abs(b.present_position - a.present_position) <= 200 * 15.625 * MS + 1
        assert abs(b.present_velocity - a.present_velocity) <= 2  # 20 units/64 ms -> 0.31/ms
    assert states[-1][1].present_position == 0 and states[-1][1].moving_status & IN_POSITION


def test_velocity_mode_ramps_at_profile_acceleration() -> None:
    m, s = Motor(), cfg(operating_mode=VELOCITY_MODE, profile_acceleration=10, moving_threshold=10)
    m.set_torque(True, 0.0)
    m.command_velocity(200, s, 0.0)
    assert m.sample(0.032, s).present_velocity == 5 and not m.sample(0.032, s).moving
    ramp = m.sample(0.64, s)
    assert ramp.present_velocity == 100 and ramp.moving
    assert ramp.moving_status == 0x30 | PROFILE_ONGOING  # no In-Position in velocity mode
    assert m.sample(1.28, s).moving_status == 0x30  # t1 = 64 * 200 / 10 ms: ramp done
    cruise = m.sample(2.28, s)
    assert cruise.present_velocity == 200
    assert cruise.present_position == 2048 + round(0.5 * 200 * 15.625 * 1.28 + 200 * 15.625)
    m.command_velocity(-100, s, 3.0)  # override from +200 to -100
    assert m.sample(3.0 + 0.96, s).present_velocity == 50
    assert m.sample(3.0 + 1.92, s).present_velocity == -100


def test_velocity_mode_step_and_time_based() -> None:
    m, s = Motor(), cfg(operating_mode=VELOCITY_MODE, profile_acceleration=0)
    m.set_torque(True, 0.0)
    m.command_velocity(-50, s, 0.0)
    assert m.sample(0.0, s).present_velocity == -50
    assert m.sample(0.0, s).moving_status == 0
    tb = cfg(operating_mode=VELOCITY_MODE, time_based=True, profile_acceleration=250)
    m.command_velocity(150, tb, 1.0)
    assert m.sample(1.125, tb).present_velocity == 50
    assert m.sample(1.25, tb).present_velocity == 150


def test_extended_position_counts_turns_and_position_mode_rebases() -> None:
    m = Motor(initial_raw_position=100.0)
    ext = cfg(operating_mode=EXTENDED_POSITION_MODE, profile_velocity=1000, profile_acceleration=1000)
    m.set_torque(True, 0.0)
    goal = 3 * 4096 + 100
    m.command_position(goal, ext, 0.0)
    assert m.sample(30.0, ext).present_position == goal
    m.set_torque(False, 30.0)
    m.set_torque(True, 31.0)
    assert m.sample(31.0, ext).present_position == goal  # torque on in extended mode: no re-base
    m.command_position(-2 * 4096 - 5, ext, 32.0)
    assert m.sample(60.0, ext).present_position == -2 * 4096 - 5
    m.set_torque(False, 60.0)
    assert m.sample(60.0, ext).present_position == -2 * 4096 - 5  # torque off: continuous int32
    pos = cfg()
    assert m.sample(61.0, pos).present_position == 4091  # switched to Position Control Mode: one turn


def test_torque_on_in_position_mode_rebases_into_one_turn() -> None:
    m = Motor()
    vel = cfg(operating_mode=VELOCITY_MODE, profile_acceleration=0)
    m.set_torque(True, 0.0)
    m.command_velocity(100, vel, 0.0)
    assert m.sample(10.0, vel).present_position == 2048 + 15625
    m.set_torque(False, 10.0)
    assert m.sample(11.0, vel).present_position == 2048 + 15625
    m.set_torque(True, 12.0)
    assert m.sample(12.0, cfg()).present_position == (2048 + 15625) % 4096


def test_clear_multi_turn_and_reboot() -> None:
    m = Motor()
    ext = cfg(operating_mode=EXTENDED_POSITION_MODE, homing_offset=7, profile_velocity=1000)
    m.set_torque(True, 0.0)
    m.command_position(5 * 4096 + 1007, ext, 0.0)
    assert m.sample(20.0, ext).present_position == 5 * 4096 + 1007
    m.clear_multi_turn(20.0)
    assert m.sample(20.0, ext).present_position == 1007  # one turn, still offset by Homing Offset
    m.command_position(-3 * 4096 + 7 + 10, ext, 21.0)
    assert m.sample(40.0, ext).present_position == -3 * 4096 + 17
    m.reboot(40.0)
    assert m.sample(40.0, ext).present_position == 17  # 10 within the turn, plus the offset
    assert not m.torque


def test_homing_offset_is_added_to_present_position() -> None:
    m = Motor()
    s = cfg(homing_offset=-1000)
    m.set_torque(True, 0.0)
    assert m.sample(0.0, s).present_position == 1048
    m.command_position(3000, s, 0.0)
    end = m.sample(10.0, s)
    assert end.present_position == end.position_trajectory == 3000
    assert m.sample(10.0, cfg(homing_offset=0)).present_position == 4000  # the shaft is at 4000


def test_homing_offset_outside_1024_is_ignored_in_position_mode_only() -> None:
    m = Motor()
    assert m.sample(0.0, cfg(homing_offset=1024)).present_position == 2048 + 1024
    assert m.sample(0.0, cfg(homing_offset=1025)).present_position == 2048
    assert m.sample(0.0, cfg(homing_offset=-1025)).present_position == 2048
    ext = cfg(operating_mode=EXTENDED_POSITION_MODE, homing_offset=5000)
    assert m.sample(0.0, ext).present_position == 2048 + 5000
    m.set_torque(True, 0.0)
    m.command_position(100, cfg(homing_offset=3000), 0.0)
    assert m.sample(10.0, cfg(homing_offset=3000)).present_position == 100


def test_reverse_flips_direction_and_not_the_offset_sign() -> None:
    m = Motor(initial_raw_position=1000.0)
    rev = cfg(reverse=True, homing_offset=10)
    assert m.sample(0.0, rev).present_position == 4096 - 1000 + 10  # power-on: mirrored, within a turn
    normal_before = m.sample(0.0, cfg()).present_position  # torque off: same shaft, normal frame
    assert normal_before % 4096 == 1000
    m.set_torque(True, 0.0)
    m.command_position(3500, rev, 0.0)  # +394 in the register frame
    mid = m.sample(0.3, rev)
    assert mid.present_velocity > 0 and mid.present_position > 3106
    assert m.sample(10.0, rev).present_position == 3500
    m.set_torque(False, 10.0)
    assert m.sample(10.0, cfg()).present_position == normal_before - 394  # the shaft turned the other way


def test_reverse_in_velocity_mode_keeps_the_register_sign() -> None:
    m = Motor()
    rev = cfg(operating_mode=VELOCITY_MODE, reverse=True, profile_acceleration=0)
    m.set_torque(True, 0.0)
    m.command_velocity(64, rev, 0.0)  # 64 units = 1000 pulses/s
    st_ = m.sample(1.0, rev)
    assert st_.present_velocity == 64 and st_.present_position == 2048 + 1000
    m.set_torque(False, 1.0)
    normal = dataclasses.replace(rev, reverse=False)
    assert m.sample(1.0, normal).present_position == -2048 - 1000  # the shaft turned backwards


def test_current_based_position_mode_is_a_multi_turn_position_mode() -> None:
    m, s = Motor(), cfg(operating_mode=5, profile_velocity=1000, profile_acceleration=200)
    m.set_torque(True, 0.0)
    m.command_position(10_000, s, 0.0)
    assert m.sample(0.2, s).moving_status & PROFILE_ONGOING
    done = m.sample(5.0, s)
    assert done.present_position == 10_000 and done.moving_status == 0x30 | IN_POSITION


def test_torque_off_mid_move_stops_the_shaft() -> None:
    m, s = Motor(), cfg()
    m.set_torque(True, 0.0)
    m.command_position(4000, s, 0.0)
    moving = m.sample(1.0, s)
    m.set_torque(False, 1.0)
    off = m.sample(5.0, s)
    assert off == MotorState(moving.present_position, 0, False, 0, 0, moving.present_position)
    m.command_position(0, s, 5.0)  # ignored: torque off
    assert m.sample(9.0, s).present_position == moving.present_position


def test_stop_holds_where_it_is() -> None:
    m, s = Motor(), cfg()
    m.set_torque(True, 0.0)
    m.command_position(4000, s, 0.0)
    at = m.sample(0.8, s).present_position
    m.stop(0.8)
    held = m.sample(3.0, s)
    assert held == MotorState(at, 0, False, IN_POSITION, 0, at)


def test_present_position_wraps_as_int32_in_velocity_mode() -> None:
    m = Motor(initial_raw_position=0.0)
    s = cfg(operating_mode=VELOCITY_MODE, profile_acceleration=0)
    m.set_torque(True, 0.0)
    m.command_velocity(1000, s, 0.0)
    t = (2**31 + 100) / 15625
    assert m.sample(t, s).present_position == -(2**31) + 100


@settings(max_examples=60, deadline=None)
@given(
    goals=st.lists(
        st.tuples(st.integers(0, 4095), st.integers(1, 1500)),
        min_size=1,
        max_size=5,
    ),
    vp=st.integers(1, 300),
    ap=st.integers(1, 300),
)
def test_random_goal_sequences_are_continuous_and_end_at_the_last_goal(
    goals: list[tuple[int, int]], vp: int, ap: int
) -> None:
    m, s = Motor(), cfg(profile_velocity=vp, profile_acceleration=ap)
    m.set_torque(True, 0.0)
    now = 0.0
    prev = m.sample(now, s)
    max_step = vp * 15.625 * 5 * MS + 1
    for goal, gap_ms in goals:
        m.command_position(goal, s, now)
        assert m.sample(now, s).present_position == prev.present_position
        for _ in range(0, gap_ms, 5):
            now += 5 * MS
            cur = m.sample(now, s)
            assert abs(cur.present_position - prev.present_position) <= max_step
            assert abs(cur.present_velocity) <= vp + 1
            prev = cur
    last = goals[-1][0]
    final = m.sample(now + 400.0, s)
    assert final.present_position == last and final.moving_status & IN_POSITION and not final.moving
