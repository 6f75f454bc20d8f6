"""WGS84 geodesy against pymap3d (an independent implementation), and its round trips."""

from __future__ import annotations

import math

import pymap3d
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bridge.errors import InputError
from bridge.pointing.geodesy import (
    azel_to_enu,
    ecef_to_enu,
    ecef_to_geodetic,
    enu_to_azel,
    enu_to_ecef,
    geodetic_to_ecef,
    geodetic_to_enu,
)
from bridge.pointing.site import Site

lats = st.floats(-90.0, 90.0)
lons = st.floats(-180.0, 180.0)
alts = st.floats(-10_000.0, 40_000_000.0)  # the deep sea to beyond geostationary orbit
R = math.radians


@given(lats, lons, alts)
def test_geodetic_to_ecef_is_pymap3d(lat: float, lon: float, alt: float) -> None:
    ours = geodetic_to_ecef(R(lat), R(lon), alt)
    theirs = pymap3d.geodetic2ecef(lat, lon, alt)
    assert ours == pytest.approx(tuple(float(v) for v in theirs), abs=1e-6)


@given(lats, lons, alts, lats, lons, st.floats(-500.0, 5000.0))
def test_geodetic_to_enu_and_azel_are_pymap3d(
    lat: float, lon: float, alt: float, lat0: float, lon0: float, alt0: float
) -> None:
    ours = geodetic_to_enu(R(lat), R(lon), alt, R(lat0), R(lon0), alt0)
    theirs = tuple(float(v) for v in pymap3d.geodetic2enu(lat, lon, alt, lat0, lon0, alt0))
    assert ours == pytest.approx(theirs, abs=1e-6, rel=1e-12)
    if math.hypot(*ours) < 1.0:
        return
    az, el, rng = enu_to_azel(*ours)
    t_az, t_el, t_rng = (float(v) for v in pymap3d.enu2aer(*theirs))
    # both subtract ECEF vectors of 6e6 m: a few 1e-9 m of rounding, an angle of that over the range;
    # and pymap3d's enu2aer sets a component under 1 mm to 0 ("for singularity stability"): its angles
    # are then off by up to that over the range (found: 0.1 mm east of a point 1 m below, -90 exactly)
    rounding = 1e-8 + (2e-3 if any(abs(c) < 1e-3 for c in theirs) else 0.0)
    assert math.degrees(el) == pytest.approx(t_el, abs=1e-9 + math.degrees(rounding / rng))
    assert rng == pytest.approx(t_rng, rel=1e-12, abs=rounding)
    horizontal = math.hypot(ours[0], ours[1])
    if horizontal > 1e-6 * rng:  # azimuth is defined off the vertical
        assert abs(math.remainder(math.degrees(az) - t_az, 360.0)) < 1e-7 + math.degrees(
            rounding / horizontal
        )


@given(lats, lons, alts)
def test_ecef_to_geodetic_round_trip_and_pymap3d(lat: float, lon: float, alt: float) -> None:
    xyz = geodetic_to_ecef(R(lat), R(lon), alt)
    lat2, lon2, alt2 = ecef_to_geodetic(*xyz)
    assert math.degrees(lat2) == pytest.approx(lat, abs=1e-9)
    if abs(lat) < 89.9999:
        assert abs(math.remainder(math.degrees(lon2) - lon, 360.0)) < 1e-9
    assert alt2 == pytest.approx(alt, abs=1e-6)
    # pymap3d stops its iteration early far from the ellipsoid (1e-7 deg off at 1500 km up): compared
    # where it converges; the round trip above is the tight test at every height
    if alt <= 100_000.0:
        t_lat, _t_lon, t_alt = (float(v) for v in pymap3d.ecef2geodetic(*xyz))
        assert math.degrees(lat2) == pytest.approx(t_lat, abs=1e-9)
        assert alt2 == pytest.approx(t_alt, abs=1e-4)


@given(st.floats(-1e7, 1e7), st.floats(-1e7, 1e7), st.floats(-1e7, 1e7), lats, lons, alts)
def test_enu_ecef_round_trip(e: float, n: float, u: float, lat: float, lon: float, alt: float) -> None:
    back = ecef_to_enu(enu_to_ecef((e, n, u), R(lat), R(lon), alt), R(lat), R(lon), alt)
    assert back == pytest.approx((e, n, u), abs=1e-6 + 1e-15 * 4e7)


@given(st.floats(0.0, 360.0, exclude_max=True), st.floats(-89.9, 89.9), st.floats(1e-3, 1e9))
def test_azel_enu_round_trip_and_pymap3d(az: float, el: float, rng: float) -> None:
    enu = azel_to_enu(R(az), R(el), rng)
    assert enu == pytest.approx(tuple(float(v) for v in pymap3d.aer2enu(az, el, rng)), abs=1e-9 * rng)
    a, e, r = enu_to_azel(*enu)
    assert abs(math.remainder(math.degrees(a) - az, 360.0)) < 1e-9
    assert math.degrees(e) == pytest.approx(el, abs=1e-9)
    assert r == pytest.approx(rng, rel=1e-12)
    assert 0.0 <= a < math.tau


def test_the_directions_of_the_compass() -> None:
    assert enu_to_azel(0.0, 10.0, 0.0) == (0.0, 0.0, 10.0)
    assert enu_to_azel(10.0, 0.0, 0.0) == (math.pi / 2, 0.0, 10.0)
    assert enu_to_azel(0.0, -10.0, 0.0)[0] == pytest.approx(math.pi)
    assert enu_to_azel(-10.0, 0.0, 0.0)[0] == pytest.approx(3 * math.pi / 2)
    assert enu_to_azel(0.0, 0.0, 5.0) == (0.0, math.pi / 2, 5.0)
    assert enu_to_azel(-1e-300, 1.0, 0.0)[0] == 0.0  # a tiny negative azimuth is 0, not 2 pi


def test_no_flat_earth_a_far_mountain_sinks_below_the_horizon() -> None:
    # a point 100 km due north at the site's own height is below the horizon by the Earth's curvature
    # (about 0.45 deg), which a flat-earth shortcut would put at elevation 0
    site = Site(R(46.0), R(8.0), 1000.0)
    lat_north = 46.0 + 100_000.0 / 111_150.0
    az, el, rng = site.azel_of_geodetic(R(lat_north), R(8.0), 1000.0)
    t_az, t_el, t_rng = (float(v) for v in pymap3d.geodetic2aer(lat_north, 8.0, 1000.0, 46.0, 8.0, 1000.0))
    assert abs(math.remainder(math.degrees(az) - t_az, 360.0)) < 1e-9
    assert math.degrees(el) == pytest.approx(t_el, abs=1e-9)
    assert -0.46 < math.degrees(el) < -0.44
    assert rng == pytest.approx(t_rng, rel=1e-12)


def test_the_rig_itself_has_no_direction() -> None:
    with pytest.raises(
        InputError, match=r"^enu: \(0, 0, 0\) is the rig's own position and has no direction$"
    ):
        enu_to_azel(0.0, 0.0, 0.0)
    with pytest.raises(InputError, match=r"^enu: up nan is not a finite number of metres$"):
        enu_to_azel(1.0, 0.0, math.nan)
