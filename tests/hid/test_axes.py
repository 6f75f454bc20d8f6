"""Deflection, hat directions, dead zone, expo and the rates a deflection commands (bridge.hid.axes)."""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from bridge.hid.axes import (
    HAT_NAMES,
    AngularRates,
    AxisShaping,
    axis_rates,
    dead_zone,
    deflection,
    expo,
    hat_direction,
    hat_vector,
)
from bridge.hid.kind import DeviceKind

unit = st.floats(-1.0, 1.0, allow_nan=False)
zones = st.floats(0.0, 0.95, allow_nan=False)
expos = st.floats(0.0, 1.0, allow_nan=False)
ranges = st.tuples(st.integers(-(2**31), 2**31), st.integers(1, 2**32)).map(lambda t: (t[0], t[0] + t[1]))


# -- deflection -------------------------------------------------------------------------------------------


def test_deflection_exact_values() -> None:
    assert deflection(350, -350, 350) == 1.0
    assert deflection(-350, -350, 350) == -1.0
    assert deflection(175, -350, 350) == 0.5
    assert deflection(0, -350, 350) == 0.0
    assert deflection(128, 0, 255) == 0.5 / 127.5  # no value is exactly centred on 0..255
    assert deflection(127, 0, 255) == -0.5 / 127.5
    assert deflection(1023, 0, 2047) == -0.5 / 1023.5
    assert deflection(32767, -350, 350) == 1.0  # clamped: a value beyond the logical range
    assert deflection(-32768, -350, 350) == -1.0
    assert deflection(5, 5, 5) == 0.0  # a one-value range deflects nothing


@given(ranges, st.data())
def test_deflection_is_the_logical_ranges_share(r: tuple[int, int], data: st.DataObject) -> None:
    lo, hi = r
    v = data.draw(st.integers(lo - 10, hi + 10))
    d = deflection(v, lo, hi)
    assert -1.0 <= d <= 1.0
    assert deflection(lo, lo, hi) == -1.0 and deflection(hi, lo, hi) == 1.0
    if lo <= v <= hi:
        assert math.isclose(d, (v - (lo + hi) / 2) / ((hi - lo) / 2), rel_tol=1e-12, abs_tol=1e-12)
        assert math.isclose(deflection(lo + hi - v, lo, hi), -d, abs_tol=1e-12)  # symmetric about the centre
    w = data.draw(st.integers(lo - 10, hi + 10))
    if w >= v:
        assert deflection(w, lo, hi) >= d  # monotone


# -- hat --------------------------------------------------------------------------------------------------


def test_hat_directions_as_linux_reads_them() -> None:
    assert [hat_direction(v, 0, 8) for v in range(-1, 10)] == [0, 1, 2, 3, 4, 5, 6, 7, 8, 0, 0]
    assert [hat_direction(v, 0, 4) for v in range(0, 5)] == [1, 3, 5, 7, 0]  # up, right, down, left
    assert [hat_direction(v, 1, 8) for v in (0, 1, 8, 9)] == [0, 1, 8, 0]  # a hat numbered 1..8
    assert hat_direction(60, 0, 240) == 3  # Raptor MACH 2: 0..239 over 0..360 degrees, 60 = 90 degrees
    assert hat_direction(240, 0, 240) == 0
    assert HAT_NAMES[hat_direction(2, 0, 8)] == "right"
    assert [hat_vector(d) for d in range(9)] == [
        (0, 0), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)
    ]  # fmt: skip
    assert hat_vector(99) == (0, 0)


@given(st.integers(-5, 5), st.integers(1, 400), st.integers(-500, 500))
def test_hat_direction_is_centred_outside_its_range(lmin: int, positions: int, v: int) -> None:
    d = hat_direction(v, lmin, positions)
    assert 0 <= d <= 8
    assert (d == 0) == (not lmin <= v < lmin + positions)


# -- dead zone and expo -----------------------------------------------------------------------------------


def test_dead_zone_and_expo_exact() -> None:
    assert dead_zone(0.1, 0.1) == 0.0
    assert dead_zone(-0.1, 0.1) == 0.0
    assert dead_zone(0.55, 0.1) == pytest.approx(0.5)
    assert dead_zone(-1.0, 0.1) == -1.0
    assert dead_zone(0.3, 0.0) == 0.3
    assert expo(0.5, 0.3) == pytest.approx(0.7 * 0.5 + 0.3 * 0.125)
    assert expo(0.5, 0.0) == 0.5 and expo(0.5, 1.0) == 0.125
    assert AxisShaping()(0.1) == 0.0 and AxisShaping()(1.0) == 1.0
    assert AxisShaping(0.1, 0.3)(0.55) == pytest.approx(0.7 * 0.5 + 0.3 * 0.125)
    for bad in (-0.01, 1.0, math.nan):
        with pytest.raises(ValueError, match="dead zone"):
            dead_zone(0.5, bad)
        with pytest.raises(ValueError, match="dead zone"):
            AxisShaping(deadzone=bad)
    for bad in (-0.01, 1.01, math.nan):
        with pytest.raises(ValueError, match="expo"):
            expo(0.5, bad)
        with pytest.raises(ValueError, match="expo"):
            AxisShaping(expo=bad)


@given(unit, zones)
def test_dead_zone_properties(d: float, z: float) -> None:
    r = dead_zone(d, z)
    assert -1.0 <= r <= 1.0
    assert dead_zone(-d, z) == -r  # odd
    if abs(d) <= z:
        assert r == 0.0
    else:
        assert r != 0.0 or abs(d) - z < 1e-300  # beyond the zone it moves (up to underflow)
        assert math.copysign(1.0, r) == math.copysign(1.0, d)
    assert dead_zone(1.0, z) == 1.0 and dead_zone(-1.0, z) == -1.0  # full deflection still reaches 1


@given(unit, unit, zones)
def test_dead_zone_is_monotone_and_continuous_at_the_edge(a: float, b: float, z: float) -> None:
    if a <= b:
        assert dead_zone(a, z) <= dead_zone(b, z)
    edge = min(1.0, z + 1e-9)
    assert dead_zone(edge, z) <= 1e-8 / (1.0 - z) + 1e-12  # no jump where the zone ends


@given(unit, expos)
def test_expo_properties(d: float, e: float) -> None:
    r = expo(d, e)
    assert -1.0 <= r <= 1.0
    assert expo(-d, e) == -r
    assert abs(r) <= abs(d) + 1e-15  # softens, never amplifies
    assert expo(1.0, e) == pytest.approx(1.0) and expo(0.0, e) == 0.0


@given(unit, unit, expos)
def test_expo_is_monotone(a: float, b: float, e: float) -> None:
    assume(a <= b)
    assert expo(a, e) <= expo(b, e) + 1e-15


# -- rates ------------------------------------------------------------------------------------------------

MAX = math.radians(90.0)


def test_multi_axis_signs() -> None:
    lin = AxisShaping(0.0, 0.0)
    twist_cw = axis_rates(DeviceKind.MULTI_AXIS, {"rz": 0.5}, MAX, lin)  # +Rz: clockwise from above
    assert twist_cw == AngularRates(pan=-0.5 * MAX, tilt=0.0, roll=0.0)  # pans RIGHT (pan + is left)
    front_down = axis_rates(DeviceKind.MULTI_AXIS, {"rx": -0.5}, MAX, lin)
    assert front_down == AngularRates(0.0, -0.5 * MAX, 0.0)  # tilts DOWN
    right_down = axis_rates(DeviceKind.MULTI_AXIS, {"ry": -0.5}, MAX, lin)
    assert right_down == AngularRates(0.0, 0.0, 0.5 * MAX)  # rolls right (roll +)
    translation = axis_rates(DeviceKind.MULTI_AXIS, {"x": 1.0, "y": -1.0, "z": 1.0}, MAX, lin)
    assert translation == AngularRates() and translation.is_zero  # translation steers nothing


@pytest.mark.parametrize("kind", [DeviceKind.JOYSTICK, DeviceKind.GAMEPAD])
def test_stick_signs(kind: DeviceKind) -> None:
    lin = AxisShaping(0.0, 0.0)
    assert axis_rates(kind, {"x": 1.0}, MAX, lin) == AngularRates(-MAX, 0.0, 0.0)  # right: pans right
    assert axis_rates(kind, {"y": -1.0}, MAX, lin) == AngularRates(0.0, MAX, 0.0)  # pushed up: tilts up
    assert axis_rates(kind, {"z": 1.0, "rz": -1.0, "rx": 1.0, "slider": 1.0}, MAX, lin).is_zero
    inverted = axis_rates(kind, {"x": 1.0, "y": -1.0}, MAX, lin, invert_pan=True, invert_tilt=True)
    assert inverted == AngularRates(MAX, -MAX, 0.0)


def test_rates_with_the_default_shaping() -> None:
    # d = 0.55, dead zone 0.1 -> 0.5, expo 0.3 -> 0.3875: pan' = -0.3875 * max
    got = axis_rates(DeviceKind.GAMEPAD, {"x": 0.55}, MAX)
    assert got.pan == pytest.approx(-0.3875 * MAX) and got.tilt == 0.0
    centred = axis_rates(DeviceKind.GAMEPAD, {"x": 0.5 / 127.5, "y": -0.5 / 127.5}, MAX)  # 128, 127
    assert centred == AngularRates(0.0, 0.0, 0.0)  # the stick at rest: exactly no motion, no drift
    with pytest.raises(ValueError, match="a pointer device has no absolute axes"):
        axis_rates(DeviceKind.POINTER, {"x": 1.0}, MAX)


axes_maps = st.dictionaries(st.sampled_from(["x", "y", "z", "rx", "ry", "rz", "slider"]), unit)


@given(axes_maps, st.sampled_from(list(DeviceKind)[1:]), zones, expos, st.floats(0.0, 10.0))
def test_rates_are_bounded_odd_and_still_in_the_dead_zone(
    axes: dict[str, float], kind: DeviceKind, z: float, e: float, max_rate: float
) -> None:
    shaping = AxisShaping(z, e)
    r = axis_rates(kind, axes, max_rate, shaping)
    for v in (r.pan, r.tilt, r.roll):
        assert abs(v) <= max_rate + 1e-12
    neg = axis_rates(kind, {k: -v for k, v in axes.items()}, max_rate, shaping)
    assert (neg.pan, neg.tilt, neg.roll) == (-r.pan, -r.tilt, -r.roll)
    still = axis_rates(kind, {k: max(-z, min(z, v)) for k, v in axes.items()}, max_rate, shaping)
    assert still.is_zero
    if kind is not DeviceKind.MULTI_AXIS:
        assert r.roll == 0.0
