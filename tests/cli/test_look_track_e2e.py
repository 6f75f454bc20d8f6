"""End to end: ``bridge run`` against ``firmware-sim dxl`` (the real SDK on a pty) and ``bridge ctl look`` /
``bridge ctl track`` as processes. The servos reach the flipped pose past 90 deg of tilt; the sun's
position in the state agrees with astropy at the true UTC instant; a TLE's satellite with skyfield's
SGP4 on the same elements; refusals are one line and exit 2; no daemon is exit 1."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import pytest
from skyfield.api import EarthSatellite, load, wgs84

from bridge.config import Config, SiteConfig, dump_config
from bridge.pointing.poses import azel_of_pose
from tests.reliability.harness import TICK_DEG, Bridge, near, start_bridge
from tests.servo.conftest import Sim

BRIDGE = [sys.executable, "-m", "bridge"]
SITE = SiteConfig(lat_deg=48.1375, lon_deg=11.5755, alt_m=567.0, north_pan_deg=10.0)
ISS_2018 = [
    "ISS (ZARYA)",
    "1 25544U 98067A   18135.61844383  .00002728  00000-0  48567-4 0  9998",
    "2 25544  51.6402 181.0633 0004018  88.8954  22.2246 15.54059185113452",
]


def fresh_tle(now: datetime) -> str:
    """The ISS's 2018 elements with today's epoch (the daemon propagates to the true instant: elements
    years old would decay in SGP4 some day)."""
    day = now.timetuple().tm_yday + (now.hour * 3600 + now.minute * 60 + now.second) / 86400.0
    line1 = ISS_2018[1][:18] + f"{now.year % 100:02d}{day:012.8f}" + ISS_2018[1][32:68]
    check = sum(int(c) if c.isdigit() else 1 if c == "-" else 0 for c in line1) % 10
    return "\n".join((ISS_2018[0], line1 + str(check), ISS_2018[2])) + "\n"


def over_the_top_rig(tmp_path: Path, sim: Sim, *, site: bool) -> Path:
    """The default rig on the simulator, with a tilt that looks back over the top (-90..180 deg)."""
    cfg = Config()
    pan, tilt = cfg.joints
    cfg = dataclasses.replace(
        cfg,
        bus=dataclasses.replace(cfg.bus, port=str(sim.path), usb_latency_ms=10.0),
        socket=dataclasses.replace(cfg.socket, telemetry_hz=50.0),
        joints=[pan, dataclasses.replace(tilt, min_deg=-90.0, max_deg=180.0, zero_tick=1536)],
        site=SITE if site else None,
    )
    path = tmp_path / "rig.toml"
    path.write_text(dump_config(cfg))
    return path


def ctl(sock: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*BRIDGE, "ctl", "--socket", str(sock), *args],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def wait_track(b: Bridge, pred: object, timeout: float = 30.0) -> dict[str, object]:
    end = time.monotonic() + timeout
    while True:
        state = b.ctl(cmd="state")["state"]
        track = state["track"]
        if callable(pred) and pred(track, state):
            return state
        assert time.monotonic() < end, f"timed out; track {track}"
        time.sleep(0.05)


def test_look_and_track_from_the_command_line(tmp_path: Path, sim: Sim) -> None:
    b = start_bridge(tmp_path, over_the_top_rig(tmp_path, sim, site=True), watch=True)
    try:
        # behind the pan limit (azimuth 190 with north at pan 10: direct pan -180): the flip, tilt 170
        look = ctl(b.socket, "look", "--azel", "190", "10")
        assert look.returncode == 0, look.stderr
        assert json.loads(look.stdout) == {
            "ok": True,
            "az_deg": 190.0,
            "el_deg": 10.0,
            "pan_deg": 0.0,
            "tilt_deg": 170.0,
            "flipped": True,
        }
        rec = b.wait_record(lambda r: near(r.present, (0.0, 170.0)), "the servos at tilt 170", timeout=20.0)
        assert rec.target == pytest.approx((0.0, 170.0), abs=1e-9)
        # the sun, at the true UTC instant
        sun = ctl(b.socket, "track", "--body", "sun")
        assert sun.returncode == 0 and json.loads(sun.stdout) == {"ok": True, "name": "sun", "target": "body"}
        state = wait_track(b, lambda tr, st: tr is not None and tr["az_deg"] is not None)
        when = datetime.now(UTC)
        track = state["track"]
        assert isinstance(track, dict)
        az, el = astropy_sun(when)
        assert separation(track["az_deg"], track["el_deg"], az, el) < 0.01  # within 10 ms of the instant
        # the rig gets there (every direction is reachable with this tilt) and stays on it
        state = wait_track(b, lambda tr, st: st["present"] is not None and on(st, tr, TICK_DEG * 2), 30.0)
        stop = ctl(b.socket, "track", "--stop")
        assert stop.returncode == 0 and json.loads(stop.stdout) == {"ok": True, "stopped": True}
        assert b.ctl(cmd="state")["state"]["track"] is None
        # a satellite: skyfield on the same elements at the same instant
        tle = tmp_path / "stations.txt"
        elements = fresh_tle(datetime.now(UTC))
        tle.write_text(elements)
        iss = ctl(b.socket, "track", "--tle", str(tle), "--name", "ISS (ZARYA)")
        assert iss.returncode == 0 and json.loads(iss.stdout)["name"] == "ISS (ZARYA)", iss.stderr
        state = wait_track(b, lambda tr, st: tr is not None and tr["az_deg"] is not None)
        when = datetime.now(UTC)
        track = state["track"]
        assert isinstance(track, dict)
        az, el = skyfield_satellite(elements, when)
        # within the ISS's 4 deg/s across the sky in the ~0.1 s between the state and this instant
        assert separation(track["az_deg"], track["el_deg"], az, el) < 1.0
        # refusals: one line on stderr, exit 2, nothing moves
        bad = ctl(b.socket, "track", "--tle", str(tmp_path / "none.txt"))
        assert (
            bad.returncode == 2
            and bad.stderr == f"bridge: error: track: {tmp_path / 'none.txt'}: no such file\n"
        )
        bad = ctl(b.socket, "look", "--azel", "0", "95")
        assert bad.returncode == 2
        assert bad.stderr == "bridge: error: look: field 'azel[1]': elevation 95 is outside [-90, 90]\n"
        assert ctl(b.socket, "track", "--stop").returncode == 0
    finally:
        fin = b.finish()
    assert fin.code == 0 and not fin.tracebacks()
    assert fin.summary is not None and fin.summary["limit_violations"] == 0


def test_without_a_site_geo_and_track_are_refused_and_without_a_daemon_it_is_exit_1(
    tmp_path: Path, sim: Sim
) -> None:
    b = start_bridge(tmp_path, over_the_top_rig(tmp_path, sim, site=False), watch=False)
    try:
        before = b.ctl(cmd="state")["state"]["target"]
        for args in (("look", "--geo", "48", "11", "500"), ("track", "--body", "moon")):
            out = ctl(b.socket, *args)
            verb = args[0]
            assert (out.returncode, out.stdout) == (2, "")
            assert out.stderr == f"bridge: error: {verb}: no [site] in the config\n"
        enu = ctl(b.socket, "look", "--enu", "0", "-10", "10")  # needs no site: az 180, el 45
        assert enu.returncode == 0 and json.loads(enu.stdout)["pan_deg"] == 0.0  # flipped: tilt 135
        assert json.loads(enu.stdout)["tilt_deg"] == 135.0
        assert before != b.ctl(cmd="state")["state"]["target"]
    finally:
        fin = b.finish()
    assert fin.code == 0
    gone = ctl(b.socket, "look", "--azel", "0", "0")
    assert gone.returncode == 1 and gone.stderr.startswith("bridge: error: ") and gone.stdout == ""


def on(state: dict[str, object], track: dict[str, object], tol: float) -> bool:
    present = state["present"]
    assert isinstance(present, dict)
    az, el = azel_of_pose(
        math.radians(present["pan_deg"]), math.radians(present["tilt_deg"]), math.radians(10.0)
    )
    return separation(math.degrees(az), math.degrees(el), track["az_deg"], track["el_deg"]) < tol  # type: ignore[arg-type]


def separation(az1: float, el1: float, az2: float, el2: float) -> float:
    a1, e1, a2, e2 = map(math.radians, (az1, el1, az2, el2))
    c = math.sin(e1) * math.sin(e2) + math.cos(e1) * math.cos(e2) * math.cos(a1 - a2)
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def astropy_sun(when: datetime) -> tuple[float, float]:
    from astropy import units as u
    from astropy.coordinates import AltAz, EarthLocation, get_body
    from astropy.time import Time
    from astropy.utils import iers

    iers.conf.auto_download = False
    where = EarthLocation(lat=SITE.lat_deg * u.deg, lon=SITE.lon_deg * u.deg, height=SITE.alt_m * u.m)
    t = Time(when)
    sun = get_body("sun", t, where).transform_to(AltAz(obstime=t, location=where, pressure=0 * u.hPa))
    return (float(sun.az.deg), float(sun.alt.deg))


def skyfield_satellite(elements: str, when: datetime) -> tuple[float, float]:
    ts = load.timescale(builtin=True)
    lines = elements.splitlines()
    sat = EarthSatellite(lines[1], lines[2], "ISS", ts)
    place = wgs84.latlon(SITE.lat_deg, SITE.lon_deg, elevation_m=SITE.alt_m)
    alt, az, _ = (sat - place).at(ts.from_datetime(when)).altaz()
    return (float(az.degrees), float(alt.degrees))
