"""``look`` and ``track`` on the daemon (the fake servo bus, the fake clock with a UTC mapping, the
inline preparer), checked against independent oracles: pymap3d for the geodesy, skyfield's own SGP4 and
frames on the same TLE at the same instant for a satellite, astropy for the sun.

The passes are those of ``tests/pointing/test_sky.py``'s ISS element set: straight overhead of the point
below it at EPOCH + 3 h 02 min (the zenith pass), and from a site 2 deg north of it (a pass that rises in
the west, culminates at 60 deg in the south and sets in the east-south-east: the cable-wrap case).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pymap3d
import pytest
from skyfield.api import EarthSatellite, load, wgs84

import bridge.daemon.track as track_mod
from bridge.config import Config, parse_config
from bridge.daemon.loop import TickInfo
from bridge.pointing.poses import angle_between, azel_of_pose, enu_of_pose
from tests.daemon.conftest import Rig, make_rig

R = math.radians
D = math.degrees
ISS = [
    "ISS (ZARYA)             ",
    "1 25544U 98067A   18135.61844383  .00002728  00000-0  48567-4 0  9998",
    "2 25544  51.6402 181.0633 0004018  88.8954  22.2246 15.54059185113452",
]
HUBBLE = [
    "HST",
    "1 20580U 90037B   18135.52219806  .00000551  00000-0  19149-4 0  9994",
    "2 20580  28.4701 151.2483 0002666 205.0434 275.7009 15.09139463333832",
]
EPOCH = datetime(2018, 5, 15, 14, 50, 33, tzinfo=UTC)
OVERHEAD = EPOCH + timedelta(hours=3, minutes=2)
TS = load.timescale(builtin=True)
SKY_ISS = EarthSatellite(ISS[1], ISS[2], "ISS", TS)
BELOW = wgs84.subpoint_of(SKY_ISS.at(TS.from_datetime(OVERHEAD)))
MUNICH = (48.1375, 11.5755, 567.0)


@pytest.fixture(autouse=True)
def rare_replans(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """A re-plan a minute of fake time, not every 5 s: the same code, fewer 50 ms plans per test."""
    monkeypatch.setattr(track_mod, "REPLAN_S", 60.0)
    yield


def rig_toml(
    *,
    site: tuple[float, float, float] | None = None,
    north: float = 0.0,
    pan: tuple[float, float] = (-170.0, 170.0),
    tilt: tuple[float, float] = (-60.0, 85.0),
    rate_hz: float = 200.0,
    speed: float = 180.0,
) -> Config:
    mode = "extended_position" if pan[1] - pan[0] > 360.0 else "position"
    zero = 1024 if tilt[0] >= 0.0 else 2048
    text = f"""
[motion]
rate_hz = {rate_hz}
max_speed_deg_s = {speed}
[[joints]]
name = "pan"
id = 1
axis = "pan"
min_deg = {pan[0]}
max_deg = {pan[1]}
mode = "{mode}"
[[joints]]
name = "tilt"
id = 2
axis = "tilt"
min_deg = {tilt[0]}
max_deg = {tilt[1]}
zero_tick = {zero}
"""
    if site is not None:
        text += (
            f"[site]\nlat_deg = {site[0]}\nlon_deg = {site[1]}\nalt_m = {site[2]}\nnorth_pan_deg = {north}\n"
        )
    return parse_config(text, "rig.toml")


def rig_at(cfg: Config, utc: datetime, start_deg: tuple[float, float] = (0.0, 0.0)) -> Rig:
    rig = make_rig(cfg, start=(R(start_deg[0]), R(start_deg[1])))
    rig.clock.utc_at_zero = utc.timestamp() - rig.clock.monotonic()
    return rig


def ask(rig: Rig, msg: dict[str, object], client: str = "test") -> dict[str, object]:
    ticket = rig.daemon.service.submit(msg, client)
    rig.run(3 * rig.daemon.period)
    reply = ticket.wait(0)
    assert reply is not None
    return reply


def utc_of(rig: Rig, t: float) -> datetime:
    return datetime.fromtimestamp(rig.clock.utc_at_zero + t, UTC)


def joints_deg(rig: Rig) -> tuple[float, float]:
    c = rig.daemon.state.command
    return (D(c[0]), D(c[1]))


def sky_azel(sat: EarthSatellite, site: tuple[float, float], when: datetime) -> tuple[float, float]:
    place = wgs84.latlon(site[0], site[1])
    alt, az, _ = (sat - place).at(TS.from_datetime(when)).altaz()
    return (az.radians, alt.radians)


def off(pan: float, tilt: float, north: float, az: float, el: float) -> float:
    """The angle (rad) between where the joints point and the direction ``az``, ``el``."""
    target = (math.cos(el) * math.sin(az), math.cos(el) * math.cos(az), math.sin(el))
    return angle_between(enu_of_pose(pan, tilt, north), target)


def write_tle(tmp_path: Path, *sets: list[str]) -> Path:
    path = tmp_path / "stations.txt"
    path.write_text("".join("\n".join(s) + "\n" for s in sets))
    return path


# --- look ---------------------------------------------------------------------------------------------


def test_look_at_an_azimuth_and_elevation_needs_no_site_and_takes_the_direct_pose() -> None:
    rig = rig_at(rig_toml(), OVERHEAD)
    reply = ask(rig, {"cmd": "look", "azel": [30.0, 20.0]})
    assert reply == {
        "ok": True,
        "az_deg": 30.0,
        "el_deg": 20.0,
        "pan_deg": -30.0,
        "tilt_deg": 20.0,
        "flipped": False,
    }
    rig.run(2.0)
    assert joints_deg(rig) == pytest.approx((-30.0, 20.0), abs=1e-9)
    assert rig.bus.goals == pytest.approx([R(-30.0), R(20.0)], abs=1e-12)  # on the wire


def test_look_at_enu_metres_matches_pymap3d() -> None:
    rig = rig_at(rig_toml(), OVERHEAD)
    enu = (-120.0, 250.0, 40.0)
    reply = ask(rig, {"cmd": "look", "enu": list(enu)})
    az, el, rng = pymap3d.enu2aer(*enu)
    assert reply["az_deg"] == pytest.approx(az, abs=1e-9) and reply["el_deg"] == pytest.approx(el, abs=1e-9)
    assert reply["range_m"] == pytest.approx(rng, abs=1e-3)
    assert reply["pan_deg"] == pytest.approx(-az + 360.0, abs=1e-9)  # north_pan 0: pan = -az (+360 here)


def test_look_at_a_landmark_is_exact_on_the_ellipsoid_and_uses_north_pan() -> None:
    rig = rig_at(rig_toml(site=MUNICH, north=25.0), OVERHEAD)
    tower = (48.13857, 11.57341, 618.0)  # 200 m north-west, 51 m up
    reply = ask(rig, {"cmd": "look", "geo": list(tower)})
    az, el, rng = pymap3d.geodetic2aer(*tower, *MUNICH)
    assert reply["az_deg"] == pytest.approx(az, abs=1e-8) and reply["el_deg"] == pytest.approx(el, abs=1e-8)
    assert reply["range_m"] == pytest.approx(rng, abs=1e-3)
    pan = 25.0 - az + 360.0  # pan = north_pan - az (+ k 360, nearest the current pan 0)
    assert reply["pan_deg"] == pytest.approx(pan, abs=1e-8) and reply["tilt_deg"] == pytest.approx(
        el, abs=1e-8
    )
    rig.run(2.0)
    pan_now, tilt_now = rig.daemon.state.command[:2]
    assert D(off(pan_now, tilt_now, R(25.0), R(az), R(el))) < 1e-9
    # a point 100 km north at the rig's own height is below the horizon: no flat-earth shortcut
    far = ask(rig, {"cmd": "look", "geo": [MUNICH[0] + 100 / 111.2, MUNICH[1], MUNICH[2]]})
    _, el_far, _ = pymap3d.geodetic2aer(MUNICH[0] + 100 / 111.2, MUNICH[1], MUNICH[2], *MUNICH)
    assert far["el_deg"] == pytest.approx(el_far, abs=1e-9) and el_far < -0.4


def test_look_geo_and_track_without_a_site_are_refused_and_nothing_moves(tmp_path: Path) -> None:
    rig = rig_at(rig_toml(), OVERHEAD)
    before = rig.daemon.state.target
    assert ask(rig, {"cmd": "look", "geo": [48.0, 11.0, 500.0]}) == {
        "ok": False,
        "error": "look: no [site] in the config",
    }
    tle = write_tle(tmp_path, ISS)
    assert ask(rig, {"cmd": "track", "tle": str(tle)}) == {
        "ok": False,
        "error": "track: no [site] in the config",
    }
    assert ask(rig, {"cmd": "track", "body": "sun"}) == {
        "ok": False,
        "error": "track: no [site] in the config",
    }
    rig.run(1.0)
    assert rig.daemon.state.target == before and rig.daemon.snapshot()["track"] is None


def test_an_unreachable_target_is_refused_naming_the_joint_limits() -> None:
    rig = rig_at(rig_toml(), OVERHEAD)
    reply = ask(rig, {"cmd": "look", "azel": [180.0, 10.0]})
    assert reply == {
        "ok": False,
        "error": "look: azimuth 180, elevation 10 is outside the joint limits "
        "(pan -170..170 deg, tilt -60..85 deg)",
    }
    reply = ask(rig, {"cmd": "look", "enu": [0.0, 0.0, 1.0]})  # straight up, beyond the tilt's 85
    assert reply["error"] == (
        "look: azimuth 0, elevation 90 is outside the joint limits (pan -170..170 deg, tilt -60..85 deg)"
    )
    rig.run(1.0)
    assert joints_deg(rig) == (0.0, 0.0)


ONE_OF = "look: give one of 'enu': [E, N, U], 'geo': [lat_deg, lon_deg, alt_m] or 'azel': [az_deg, el_deg]"


@pytest.mark.parametrize(
    ("msg", "error"),
    [
        (
            {"cmd": "look"},
            ONE_OF,
        ),
        (
            {"cmd": "look", "azel": [1.0, 2.0], "enu": [1, 2, 3]},
            ONE_OF,
        ),
        ({"cmd": "look", "azel": [1.0]}, "look: field 'azel' must be [az_deg, el_deg], got [1.0]"),
        ({"cmd": "look", "azel": [1.0, 95.0]}, "look: field 'azel[1]': elevation 95 is outside [-90, 90]"),
        ({"cmd": "look", "enu": [1, "x", 3]}, "look: field 'enu[1]' must be a finite number, got \"x\""),
        (
            {"cmd": "look", "enu": [0, 0, 0]},
            "look: field 'enu': [0.0, 0.0, 0.0] is the rig's own position and has no direction",
        ),
        ({"cmd": "look", "geo": [95.0, 11.0, 0.0]}, "look: field 'geo[0]': latitude 95 is outside [-90, 90]"),
        ({"cmd": "look", "azel": [1, 2], "up": 1}, "look: unknown field 'up'"),
        (
            {"cmd": "track", "tle": "/x", "body": "sun"},
            "track: give either 'tle' (a TLE file, with an optional 'name') or 'body'",
        ),
        ({"cmd": "track", "body": "mars"}, "track: field 'body' must be sun or moon, got \"mars\""),
        (
            {"cmd": "track", "body": "sun", "name": "x"},
            "track: field 'name' goes with 'tle' (a satellite of the file), not 'body'",
        ),
        ({"cmd": "track_stop", "now": True}, "track_stop: unknown field 'now'"),
    ],
)
def test_bad_look_and_track_messages_name_the_field(msg: dict[str, object], error: str) -> None:
    rig = rig_at(rig_toml(site=MUNICH), OVERHEAD)
    assert ask(rig, msg) == {"ok": False, "error": error}


def test_the_flip_on_a_0_to_180_tilt_reaches_behind_a_pan_limit() -> None:
    rig = rig_at(rig_toml(tilt=(0.0, 180.0)), OVERHEAD)
    reply = ask(rig, {"cmd": "look", "azel": [180.0, 10.0]})  # direct: pan -180, outside -170..170
    assert reply == {
        "ok": True,
        "az_deg": 180.0,
        "el_deg": 10.0,
        "pan_deg": 0.0,
        "tilt_deg": 170.0,
        "flipped": True,
    }
    rig.run(2.0)
    assert joints_deg(rig) == pytest.approx((0.0, 170.0), abs=1e-9)  # the joints, not clamped to 90
    assert rig.bus.positions == pytest.approx([0.0, R(170.0)], abs=1e-12)
    # a nudge of the ball from there stays over the top (the projection keeps the flipped branch)
    rec = rig.daemon.snapshot()
    assert rec["target"]["tilt_deg"] == pytest.approx(170.0) and rec["limits"]["tilt_deg"] == [0.0, 180.0]


def test_a_multi_turn_pan_takes_the_nearest_equivalent_never_a_full_turn() -> None:
    rig = rig_at(rig_toml(pan=(-270.0, 270.0)), OVERHEAD, start_deg=(265.0, 0.0))
    reply = ask(rig, {"cmd": "look", "azel": [94.0, 10.0]})
    assert reply["pan_deg"] == pytest.approx(266.0) and not reply["flipped"]  # -94 + 360, not -94
    rig.run(1.0)
    assert joints_deg(rig) == pytest.approx((266.0, 10.0), abs=1e-9)


# --- track ---------------------------------------------------------------------------------------------


def run_recording(rig: Rig, seconds: float) -> list[TickInfo]:
    start = len(rig.ticks)
    rig.run(seconds)
    return rig.ticks[start:]


def test_the_iss_straight_overhead_goes_over_the_top_with_the_pan_steady(tmp_path: Path) -> None:
    site = (BELOW.latitude.degrees, BELOW.longitude.degrees, 0.0)
    cfg = rig_toml(site=site, tilt=(0.0, 180.0), rate_hz=10.0)
    rig = rig_at(cfg, OVERHEAD - timedelta(seconds=400))
    reply = ask(rig, {"cmd": "track", "tle": str(write_tle(tmp_path, HUBBLE, ISS)), "name": "ISS (ZARYA)"})
    assert reply == {"ok": True, "name": "ISS (ZARYA)", "target": "satellite"}
    rig.run(30.0)
    state = rig.daemon.snapshot()["track"]  # not risen yet: waiting at the pose where it will rise
    assert state["name"] == "ISS (ZARYA)" and state["pose"] == "hold"
    assert state["hold"] == "below every reachable pose" and state["el_deg"] < 0.0
    az, el = sky_azel(SKY_ISS, site, utc_of(rig, rig.clock.monotonic()))
    assert state["az_deg"] == pytest.approx(D(az), abs=0.01) and state["el_deg"] == pytest.approx(
        D(el), abs=0.01
    )
    ticks = run_recording(rig, 740.0)
    pans, tilts, worst = [], [], 0.0
    for info in ticks:
        az, el = sky_azel(SKY_ISS, site, utc_of(rig, info.t)) if int(info.t * 10) % 10 == 0 else (0.0, -1.0)
        if el < R(1.0):
            continue
        pan, tilt = info.state.command[:2]
        pans.append(D(pan))
        tilts.append(D(tilt))
        worst = max(worst, off(pan, tilt, 0.0, az, el))
    assert D(worst) < 0.2  # on the satellite all through the pass (skyfield's own SGP4 and frames)
    assert max(pans) - min(pans) < 3.0  # no half-turn swing at the zenith
    assert max(tilts) > 170.0 and min(tilts) < 10.0  # up from the horizon, over the top, down behind
    assert rig.daemon.stats.limit_violations == 0
    assert ask(rig, {"cmd": "track_stop"}) == {"ok": True, "stopped": True}


def test_a_wound_multi_turn_pan_unwinds_before_the_pass_not_during_it(tmp_path: Path) -> None:
    site = (BELOW.latitude.degrees + 2.0, BELOW.longitude.degrees, 0.0)
    # rises at azimuth 275 and sets at 108 (the pan turning +167 deg); north_pan 114.7 puts the rise at
    # pan 200 (or -160): from the wound pan 250 the nearer 200 would run into the limit at 270
    cfg = rig_toml(site=site, north=114.7, pan=(-270.0, 270.0), tilt=(0.0, 90.0), rate_hz=10.0)
    rig = rig_at(cfg, OVERHEAD - timedelta(seconds=400), start_deg=(250.0, 0.0))
    assert ask(rig, {"cmd": "track", "tle": str(write_tle(tmp_path, ISS))})["ok"]
    ticks = run_recording(rig, 730.0)
    rise = next(i for i, info in enumerate(ticks) if sky_azel(SKY_ISS, site, utc_of(rig, info.t))[1] > 0.0)
    assert D(ticks[rise].state.command[0]) == pytest.approx(-160.3, abs=1.0)  # unwound by 410 deg
    assert D(ticks[rise - 100].state.command[0]) == pytest.approx(D(ticks[rise].state.command[0]), abs=0.1)
    pans = [D(info.state.command[0]) for info in ticks[rise:]]
    assert all(b >= a - 1e-9 for a, b in itertools.pairwise(pans))  # one way, no unwinding
    assert min(pans) > -170.0 and max(pans) < 20.0
    worst = 0.0
    for info in ticks[rise::10]:
        az, el = sky_azel(SKY_ISS, site, utc_of(rig, info.t))
        if el > R(0.5):
            worst = max(worst, off(*info.state.command[:2], R(114.7), az, el))
    assert D(worst) < 0.1
    assert rig.daemon.stats.limit_violations == 0


def test_the_sun_matches_astropy_and_a_night_sun_holds_saying_so() -> None:
    from astropy import units as u
    from astropy.coordinates import AltAz, EarthLocation, get_body
    from astropy.time import Time
    from astropy.utils import iers

    iers.conf.auto_download = False
    noon = datetime(2018, 5, 15, 11, 40, tzinfo=UTC)
    rig = rig_at(rig_toml(site=MUNICH, tilt=(0.0, 90.0)), noon)
    assert ask(rig, {"cmd": "track", "body": "sun"}) == {"ok": True, "name": "sun", "target": "body"}
    rig.run(25.0)
    now = rig.clock.monotonic()
    state = rig.daemon.snapshot()["track"]
    where = EarthLocation(lat=MUNICH[0] * u.deg, lon=MUNICH[1] * u.deg, height=MUNICH[2] * u.m)
    frame = AltAz(obstime=Time(utc_of(rig, now)), location=where, pressure=0 * u.hPa)
    sun = get_body("sun", Time(utc_of(rig, now)), where).transform_to(frame)
    assert state["az_deg"] == pytest.approx(sun.az.deg, abs=2e-3) and state["el_deg"] == pytest.approx(
        sun.alt.deg, abs=2e-3
    )
    assert state["pose"] == "direct" and state["hold"] is None and state["overrun"] is None
    pan, tilt = rig.daemon.state.command[:2]
    assert D(off(pan, tilt, 0.0, sun.az.rad, sun.alt.rad)) < 0.01
    # at midnight the sun is below every pose of a 0..90 tilt: the track holds and says so
    night = rig_at(rig_toml(site=MUNICH, tilt=(0.0, 90.0)), datetime(2018, 5, 15, 23, 0, tzinfo=UTC))
    assert ask(night, {"cmd": "track", "body": "sun"})["ok"]
    night.run(2.0)
    state = night.daemon.snapshot()["track"]
    assert (
        state["pose"] == "hold" and state["hold"] == "below every reachable pose" and state["el_deg"] < -10.0
    )
    assert joints_deg(night) == (0.0, 0.0)


def test_a_fast_pass_that_outruns_the_speed_limit_is_reported(tmp_path: Path) -> None:
    site = (BELOW.latitude.degrees, BELOW.longitude.degrees, 0.0)
    # no flip (tilt 0..90) at 20 deg/s: the half-turn of the pan at the zenith outruns it
    cfg = rig_toml(site=site, tilt=(0.0, 90.0), speed=20.0, rate_hz=10.0)
    rig = rig_at(cfg, OVERHEAD - timedelta(seconds=200))
    assert ask(rig, {"cmd": "track", "tle": str(write_tle(tmp_path, ISS))})["ok"]
    rig.run(1.0)
    over = rig.daemon.snapshot()["track"]["overrun"]
    assert over is not None and over.startswith("pan needs ") and "(limit 20 deg/s)" in over
    rec = rig.daemon.record()
    assert rec["track"]["overrun"] == over  # telemetry carries it too


def test_a_track_is_superseded_by_a_goto_a_look_or_another_track_and_stopped_by_track_stop(
    tmp_path: Path,
) -> None:
    rig = rig_at(rig_toml(site=MUNICH), datetime(2018, 5, 15, 11, 40, tzinfo=UTC))
    assert ask(rig, {"cmd": "track", "body": "sun"})["ok"]
    rig.run(1.0)
    assert rig.daemon.snapshot()["track"]["name"] == "sun"
    assert ask(rig, {"cmd": "goto", "pan_deg": 5.0, "tilt_deg": 0.0})["ok"]
    rig.run(3.0)
    assert rig.daemon.snapshot()["track"] is None and joints_deg(rig) == pytest.approx((5.0, 0.0))
    assert ask(rig, {"cmd": "track", "body": "moon"})["ok"]
    assert ask(rig, {"cmd": "track", "body": "sun"})["ok"]
    rig.run(1.0)
    assert rig.daemon.snapshot()["track"]["name"] == "sun"
    assert ask(rig, {"cmd": "look", "azel": [0.0, 0.0]})["ok"]
    rig.run(2.0)
    assert rig.daemon.snapshot()["track"] is None and joints_deg(rig) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert ask(rig, {"cmd": "track", "body": "sun"})["ok"]
    rig.run(0.5)  # stopped mid-slew: it holds where it is then
    moving = rig.daemon.state.velocity != (0.0, 0.0, 0.0)
    assert ask(rig, {"cmd": "track_stop"}) == {"ok": True, "stopped": True}
    rig.run(1.0)
    held = rig.daemon.state.command
    rig.run(5.0)
    assert moving and rig.daemon.state.command == held and rig.daemon.snapshot()["track"] is None
    assert ask(rig, {"cmd": "track_stop"}) == {"ok": True, "stopped": False}
    # it steers, so it needs the lease
    assert ask(rig, {"cmd": "lease", "action": "request", "force": True}, client="holder")["ok"]
    reply = ask(rig, {"cmd": "track", "body": "sun"}, client="other")
    assert reply == {"ok": False, "error": "track: control is held by holder; request the lease"}


def test_tle_problems_are_one_line_naming_the_file_and_line(tmp_path: Path) -> None:
    rig = rig_at(rig_toml(site=MUNICH), OVERHEAD)
    tle = write_tle(tmp_path, ISS)
    assert ask(rig, {"cmd": "track", "tle": str(tle), "name": "HST"}) == {
        "ok": False,
        "error": f"track: {tle}: no satellite named 'HST' (it has ISS (ZARYA))",
    }
    broken = tmp_path / "broken.txt"
    broken.write_text(ISS[0] + "\n" + ISS[1][:-1] + "7\n" + ISS[2] + "\n")
    assert ask(rig, {"cmd": "track", "tle": str(broken)}) == {
        "ok": False,
        "error": f"track: {broken}:2: TLE line 1 checksum '7' does not match its digits (8)",
    }
    assert ask(rig, {"cmd": "track", "tle": str(tmp_path / "none.txt")}) == {
        "ok": False,
        "error": f"track: {tmp_path / 'none.txt'}: no such file",
    }
    assert (
        ask(rig, {"cmd": "track", "tle": str(tmp_path)})["error"]
        == f"track: {tmp_path}: is a directory, not a TLE file"
    )
    assert rig.daemon.snapshot()["track"] is None


def test_a_track_azimuth_runs_from_the_sites_north_pan() -> None:
    rig = rig_at(rig_toml(site=MUNICH, north=40.0), datetime(2018, 5, 15, 11, 40, tzinfo=UTC))
    assert ask(rig, {"cmd": "track", "body": "sun"})["ok"]
    rig.run(3.0)
    state = rig.daemon.snapshot()["track"]
    pan, tilt = rig.daemon.state.command[:2]
    az, el = azel_of_pose(pan, tilt, R(40.0))
    assert D(az) == pytest.approx(state["az_deg"], abs=0.01) and D(el) == pytest.approx(
        state["el_deg"], abs=0.01
    )
    assert D(pan) == pytest.approx(40.0 - state["az_deg"], abs=0.01)  # pan = north_pan - az


def test_a_replay_of_azel_keyframes_over_the_socket_is_planned_for_the_rig(tmp_path: Path) -> None:
    rig = rig_at(rig_toml(site=MUNICH, north=5.0, tilt=(0.0, 180.0)), OVERHEAD)
    tour = tmp_path / "zenith.csv"
    tour.write_text("t,az_deg,el_deg\n0,20,30\n1,20,90\n2,200,30\n")
    reply = ask(rig, {"cmd": "replay", "file": str(tour)})
    assert reply == {"ok": True, "keyframes": 3, "duration_s": 2.0}
    rig.run(5.0)
    pan, tilt = rig.daemon.state.command[:2]
    assert D(pan) == pytest.approx(-15.0, abs=1e-9) and D(tilt) == pytest.approx(150.0, abs=1e-9)  # flipped
    assert D(off(pan, tilt, R(5.0), R(200.0), R(30.0))) < 1e-9
    bad = tmp_path / "bad.csv"
    bad.write_text("t,az_deg,el_deg\n0,20,30\n1,20,-10\n")  # below the 0..180 tilt
    assert ask(rig, {"cmd": "replay", "file": str(bad)}) == {
        "ok": False,
        "error": f"replay: {bad}:3: azimuth 20, elevation -10 is outside the joint limits "
        "(pan -170..170 deg, tilt 0..180 deg)",
    }


def test_a_live_track_is_re_planned_by_the_preparer_process(monkeypatch: pytest.MonkeyPatch) -> None:
    import time

    from bridge.daemon.prepare import ProcessPreparer
    from tests.live_daemon import live_daemon

    monkeypatch.setattr(track_mod, "REPLAN_S", 0.2)
    cfg = rig_toml(site=MUNICH, tilt=(-90.0, 180.0))
    with live_daemon(cfg, preparer=ProcessPreparer()) as live:
        assert live.service.ask({"cmd": "track", "body": "moon"}, "test", timeout=60.0) == {
            "ok": True,
            "name": "moon",
            "target": "body",
        }
        run = live.daemon.plan
        assert isinstance(run, track_mod.TrackRun)
        end = time.monotonic() + 30.0
        while run.plans < 3:  # three plans made in the child process and swapped in by the loop
            assert time.monotonic() < end, (run.plans, run.problem)
            time.sleep(0.02)
        state = live.service.view.state_reply()["track"]
        assert state["name"] == "moon" and state["problem"] is None
        assert state["pose"] in ("direct", "flipped", "keyhole")  # every direction is reachable here
        assert live.daemon.stats.limit_violations == 0
