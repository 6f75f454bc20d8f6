"""Satellites against skyfield on the same TLE at the same instant (our SGP4 frames are our own); the sun
and the moon against astropy (its own ERFA ephemeris); the ISS straight overhead goes over the top."""

from __future__ import annotations

import math
import sys
from datetime import UTC, datetime, timedelta, timezone

import pytest
from astropy import units as u
from astropy.coordinates import AltAz, EarthLocation, get_body, solar_system_ephemeris
from astropy.time import Time
from astropy.utils import iers
from skyfield.api import EarthSatellite, load, wgs84
from skyfield.sgp4lib import theta_GMST1982

from bridge.errors import InputError
from bridge.pointing import MotionLimits, PanTiltLimits, Pose, Site, direct_pose, plan_pass, sample_track
from bridge.pointing.planner import KEYHOLE_TOLERANCE
from bridge.pointing.sky import INSTALL_HINT, Sky, gmst82, julian_date, satellite, satellite_azel
from bridge.pointing.tle import parse_tle

iers.conf.auto_download = False  # astropy: the IERS tables of astropy-iers-data, no download

ISS_TLE = (
    "ISS (ZARYA)"
    + " " * 13
    + """
1 25544U 98067A   18135.61844383  .00002728  00000-0  48567-4 0  9998
2 25544  51.6402 181.0633 0004018  88.8954  22.2246 15.54059185113452
"""
)
EPOCH = datetime(2018, 5, 15, 14, 50, 33, tzinfo=UTC)
R = math.radians
D = math.degrees


@pytest.fixture(scope="module")
def sky() -> Sky:
    return Sky.load()


def separation(az1: float, el1: float, az2: float, el2: float) -> float:
    c = math.sin(el1) * math.sin(el2) + math.cos(el1) * math.cos(el2) * math.cos(az1 - az2)
    s = math.hypot(
        math.cos(el2) * math.sin(az2 - az1),
        math.cos(el1) * math.sin(el2) - math.sin(el1) * math.cos(el2) * math.cos(az2 - az1),
    )
    return math.atan2(s, c)


def test_julian_date_and_gmst() -> None:
    assert julian_date(datetime(2000, 1, 1, 12, 0, tzinfo=UTC)) == (2451544.5, 0.5)
    assert julian_date(datetime(2018, 5, 15, 2, 0, tzinfo=timezone(timedelta(hours=2)))) == (2458253.5, 0.0)
    with pytest.raises(InputError, match=r"^2018-05-15T00:00:00: a time without a time zone \(give UTC\)$"):
        julian_date(datetime(2018, 5, 15))
    for jd, fr in ((2451545.0, 0.0), (2458253.5, 0.3141), (2470000.5, 0.999)):
        assert gmst82(jd, fr) == pytest.approx(theta_GMST1982(jd, fr)[0], abs=1e-12)


@pytest.mark.parametrize(
    ("lat", "lon", "alt"), [(48.1375, 11.5755, 520.0), (-33.8568, 151.2153, 25.0), (64.1, -21.9, 0.0)]
)
def test_satellites_match_skyfield_on_the_same_tle_at_the_same_instant(
    sky: Sky, lat: float, lon: float, alt: float
) -> None:
    tle = parse_tle(ISS_TLE, "iss.txt")[0]
    sat = satellite(tle)
    site = Site(R(lat), R(lon), alt)
    ts = load.timescale(builtin=True)
    theirs = EarthSatellite(tle.line1, tle.line2, tle.name, ts)
    topos = wgs84.latlon(lat, lon, alt)
    # from the epoch to three weeks after it: any epoch is propagated
    for minutes in (*range(0, 24 * 60, 37), 7 * 24 * 60, 21 * 24 * 60 + 5):
        when = EPOCH + timedelta(minutes=minutes)
        ours = sky.satellite(sat, site, when)
        el, az, dist = (theirs - topos).at(ts.from_datetime(when)).altaz()
        assert D(separation(ours.az, ours.el, az.radians, el.radians)) < 1e-5
        assert ours.range_m == pytest.approx(dist.m, abs=1.0)


def test_ut1_comes_from_the_built_in_time_scale(sky: Sky) -> None:
    # UT1 - UTC against astropy's IERS Bulletin B (astropy-iers-data), to a millisecond
    for when in (EPOCH, datetime(2021, 3, 1, tzinfo=UTC), datetime(2024, 11, 5, 6, tzinfo=UTC)):
        assert sky.dut1(when) == pytest.approx(float(Time(when).delta_ut1_utc), abs=1e-3)
    sat = satellite(parse_tle(ISS_TLE)[0])
    site = Site(R(48.1375), R(11.5755), 520.0)
    with_dut1 = sky.satellite(sat, site, EPOCH)
    assert with_dut1 == satellite_azel(sat, site, EPOCH, sky.dut1(EPOCH))
    assert with_dut1 != satellite_azel(sat, site, EPOCH, 0.0)


SUN_MOON_CASES = [
    (48.1375, 11.5755, 520.0, datetime(2024, 6, 21, 12, 0, tzinfo=UTC)),
    (-33.8568, 151.2153, 25.0, datetime(2023, 1, 5, 3, 30, tzinfo=UTC)),
    (64.1466, -21.9426, 0.0, datetime(2020, 12, 21, 13, 0, tzinfo=UTC)),
    (0.0, 0.0, 0.0, datetime(2019, 3, 20, 21, 58, tzinfo=UTC)),
]


@pytest.mark.parametrize(("lat", "lon", "alt", "when"), SUN_MOON_CASES)
@pytest.mark.parametrize("body", ["sun", "moon"])
def test_sun_and_moon_match_astropy(
    sky: Sky, body: str, lat: float, lon: float, alt: float, when: datetime
) -> None:
    ours = sky.body(body, Site(R(lat), R(lon), alt), when)  # type: ignore[arg-type]
    loc = EarthLocation.from_geodetic(lon * u.deg, lat * u.deg, alt * u.m)
    t = Time(when)
    with solar_system_ephemeris.set("builtin"):
        theirs = get_body(body, t, loc).transform_to(
            AltAz(obstime=t, location=loc)
        )  # pressure 0: no refraction
    sep = D(separation(ours.az, ours.el, float(theirs.az.rad), float(theirs.alt.rad)))
    # DE421 against ERFA's own series: the sun's within 2 arcseconds, the moon's (ERFA's moon98 is good to
    # about 10) within 18
    assert sep < (0.0005 if body == "sun" else 0.005)
    assert ours.range_m == pytest.approx(float(theirs.distance.to(u.m).value), rel=1e-4)


def test_the_ephemeris_ships_in_a_package(sky: Sky) -> None:
    import importlib.resources

    import skyfield_data

    data = importlib.resources.files(skyfield_data) / "data" / "de421.bsp"
    assert data.is_file() and data.stat().st_size > 16_000_000  # type: ignore[attr-defined]
    with pytest.raises(InputError, match=r"outside the ephemeris DE421"):
        sky.body("sun", Site(0.0, 0.0), datetime(2060, 1, 1, tzinfo=UTC))
    with pytest.raises(InputError, match=r"^body: 'mars' is not one of sun, moon$"):
        sky.body("mars", Site(0.0, 0.0), datetime(2020, 1, 1, tzinfo=UTC))  # type: ignore[arg-type]


def test_missing_libraries_say_how_to_install_them(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "sgp4.api", None)
    with pytest.raises(InputError) as err:
        satellite(parse_tle(ISS_TLE)[0])
    assert str(err.value) == f"{INSTALL_HINT} (sgp4.api is not installed)"
    assert (
        INSTALL_HINT
        == 'tracking needs the "track" extra: uv sync --extra track (or pip install "bridge[track]")'
    )
    monkeypatch.setitem(sys.modules, "skyfield_data", None)
    with pytest.raises(InputError, match=r"\(skyfield_data is not installed\)$"):
        Sky.load()


def test_the_iss_straight_overhead_goes_over_the_top(sky: Sky) -> None:
    sat = satellite(parse_tle(ISS_TLE)[0])
    ts = load.timescale(builtin=True)
    overhead = EPOCH + timedelta(hours=3, minutes=2)
    below = wgs84.subpoint_of(
        EarthSatellite(*ISS_TLE.splitlines()[1:3], "ISS", ts).at(ts.from_datetime(overhead))
    )
    site = Site(below.latitude.radians, below.longitude.radians, 0.0)
    track = sample_track(
        lambda w: sky.satellite(sat, site, w), overhead - timedelta(minutes=6), t0=0.0, duration_s=720.0
    )
    visible = [s for s in track if s[2] > 0.0]
    assert D(max(s[2] for s in visible)) > 89.9  # straight overhead
    first = direct_pose(visible[0][1], visible[0][2])
    over = PanTiltLimits.from_degrees(-170.0, 170.0, 0.0, 180.0)
    plan = plan_pass(
        visible, current=Pose(first.pan, 0.0), limits=over, motion=MotionLimits(R(90.0), R(360.0))
    )
    pans = [D(p.pan) for p in plan.poses]
    assert max(pans) - min(pans) < 3.0  # the pan steady, no half-turn swing
    assert D(max(p.tilt for p in plan.poses)) > 170.0  # over the top
    assert max(p.error for p in plan.poses) <= KEYHOLE_TOLERANCE
    assert plan.overruns == ()
    # a head whose tilt stops at 90 swings the pan by a half-turn at the zenith, faster than 90 deg/s
    plain = PanTiltLimits.from_degrees(-270.0, 270.0, 0.0, 90.0)
    swing = plan_pass(
        visible, current=Pose(first.pan, 0.0), limits=plain, motion=MotionLimits(R(90.0), R(360.0))
    )
    assert abs(D(swing.poses[-1].pan - swing.poses[0].pan)) > 170.0
    assert any(o.kind == "speed" and o.joint == "pan" for o in swing.overruns)
