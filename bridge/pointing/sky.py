"""Where the sky's targets are seen from the site: satellites by SGP4, the sun and the moon by an ephemeris.

Satellites: the element set is propagated by SGP4 (the ``sgp4`` package, Vallado's code) to the true UTC
instant, any distance from its epoch, into the TEME frame; TEME is turned into Earth-fixed coordinates by
the Greenwich mean sidereal time of 1982 at UT1 (as SGP4 defines; polar motion, under 15 m, is left out),
and then into the site's east-north-up frame on WGS84 (:mod:`bridge.pointing.geodesy`). Topocentric, no
refraction; the light time (1.3 ms at 400 km) is left out.

The sun and the moon: apparent topocentric positions (light time, aberration, deflection, nutation) by
skyfield from the JPL DE421 ephemeris that ships inside the ``skyfield-data`` package, with skyfield's
built-in time scale (UT1 and leap seconds): nothing is downloaded, ever. DE421 covers 1900-2050.

These libraries are the optional extra ``track``; without them the functions here raise one
:class:`InputError` saying how to install it. Times are timezone-aware :class:`datetime` objects (any zone;
UTC is used) or, for the low-level functions, Julian dates. No clock is read here.
"""

from __future__ import annotations

import importlib.resources
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any, Literal

from bridge.errors import InputError
from bridge.pointing.geodesy import AzEl, ecef_to_enu, enu_to_azel
from bridge.pointing.site import Site
from bridge.pointing.tle import Tle

__all__ = [
    "INSTALL_HINT",
    "Satellite",
    "Sky",
    "gmst82",
    "julian_date",
    "satellite",
    "satellite_azel",
    "satellite_azel_jd",
]

INSTALL_HINT = 'tracking needs the "track" extra: uv sync --extra track (or pip install "bridge[track]")'
"""The one line a missing sky library gives."""

Body = Literal["sun", "moon"]


def _missing(exc: ImportError) -> InputError:
    return InputError(f"{INSTALL_HINT} ({exc.name or 'a module'} is not installed)")


def julian_date(when: datetime) -> tuple[float, float]:
    """The UTC Julian date of ``when`` as ``(jd, fraction)``: ``jd`` at the midnight that starts the UTC
    day (ending in .5), ``fraction`` of that day (so no precision is lost on a large number)."""
    if when.tzinfo is None or when.utcoffset() is None:
        raise InputError(f"{when.isoformat()}: a time without a time zone (give UTC)")
    u = when.astimezone(UTC)
    seconds = u.hour * 3600 + u.minute * 60 + u.second + u.microsecond * 1e-6
    return (u.toordinal() + 1721424.5, seconds / 86400.0)


def gmst82(jd_ut1: float, fraction: float = 0.0) -> float:
    """Greenwich mean sidereal angle (rad, [0, 2 pi)) of IAU 1982 at the UT1 Julian date ``jd_ut1 +
    fraction``: the rotation from SGP4's TEME frame to the Earth-fixed one (Vallado, AIAA 2006-6753)."""
    t = (jd_ut1 - 2451545.0 + fraction) / 36525.0
    # GMST = 67310.54841 s + (876600 h + 8640184.812866 s) t + 0.093104 s t^2 - 6.2e-6 s t^3; the 876600 h t
    # term is (jd - 2451545) whole and fractional days, so mod one day it is the day fraction of the date
    day_part = (jd_ut1 % 1.0) + fraction
    seconds_part = (67310.54841 + (8640184.812866 + (0.093104 - 6.2e-6 * t) * t) * t) / 86400.0 % 1.0
    return ((day_part + seconds_part) % 1.0) * math.tau


@dataclass(frozen=True)
class Satellite:
    """An element set ready for SGP4 (:func:`satellite`)."""

    tle: Tle
    satrec: Any = field(compare=False, repr=False)

    @property
    def name(self) -> str:
        return self.tle.name


def satellite(tle: Tle) -> Satellite:
    """Initialise SGP4 (WGS72 constants, as the element sets are fitted) from ``tle``."""
    try:
        from sgp4.api import WGS72, Satrec
    except ImportError as exc:
        raise _missing(exc) from None
    try:
        rec = Satrec.twoline2rv(tle.line1, tle.line2, WGS72)
    except ValueError as exc:
        raise InputError(
            f"{tle.source}:{tle.lineno}: {tle.name}: not an element set SGP4 reads: {exc}"
        ) from None
    if rec.error:
        raise InputError(
            f"{tle.source}:{tle.lineno}: {tle.name}: SGP4 refuses these elements (error {rec.error})"
        )
    return Satellite(tle, rec)


def satellite_azel_jd(sat: Satellite, site: Site, jd: float, fraction: float, dut1_s: float = 0.0) -> AzEl:
    """Azimuth, elevation (rad) and range (m) of ``sat`` from ``site`` at the UTC Julian date ``jd +
    fraction``; ``dut1_s`` is UT1 - UTC (s), which turns the Earth (0.9 s at most: 0.4 km at the ground)."""
    try:
        from sgp4.api import SGP4_ERRORS
    except ImportError as exc:
        raise _missing(exc) from None
    err, r, _v = sat.satrec.sgp4(jd, fraction)
    if err:
        raise InputError(f"{sat.name}: SGP4 cannot propagate to JD {jd + fraction:.5f}: {SGP4_ERRORS[err]}")
    theta = gmst82(jd, fraction + dut1_s / 86400.0)
    c, s = math.cos(theta), math.sin(theta)
    x, y, z = (1000.0 * r[0], 1000.0 * r[1], 1000.0 * r[2])
    ecef = (c * x + s * y, -s * x + c * y, z)  # Rz(-theta): TEME -> Earth-fixed (pseudo Earth-fixed)
    return enu_to_azel(*ecef_to_enu(ecef, site.lat, site.lon, site.alt_m))


def satellite_azel(sat: Satellite, site: Site, when: datetime, dut1_s: float = 0.0) -> AzEl:
    """:func:`satellite_azel_jd` at the instant ``when`` (timezone-aware)."""
    jd, fraction = julian_date(when)
    return satellite_azel_jd(sat, site, jd, fraction, dut1_s)


class Sky:
    """The ephemeris and the time scale, loaded once by :meth:`load` (it reads the 17 MB DE421 file that
    ships in ``skyfield-data``: call it off the loop), then the positions of the sun, the moon and
    satellites at any instant."""

    def __init__(self, timescale: Any, ephemeris: Any) -> None:
        self._ts = timescale
        self._eph = ephemeris

    @classmethod
    def load(cls) -> Sky:
        """Skyfield's built-in time scale and DE421 from the ``skyfield-data`` package, never a download."""
        try:
            import skyfield_data
            from skyfield.api import Loader
        except ImportError as exc:
            raise _missing(exc) from None
        # the package's own data folder; skyfield_data.get_skyfield_data_path() would read today's date to
        # warn about stale IERS tables that the built-in time scale does not use
        folder = importlib.resources.files(skyfield_data) / "data"
        path = str(folder)
        if not (folder / "de421.bsp").is_file():
            raise InputError(f"{path}: de421.bsp is missing; reinstall skyfield-data ({INSTALL_HINT})")
        loader = Loader(path, verbose=False, expire=False)
        return cls(loader.timescale(builtin=True), loader("de421.bsp"))

    def _time(self, when: datetime) -> Any:
        julian_date(when)  # refuses a naive time
        return self._ts.from_datetime(when.astimezone(UTC))

    def dut1(self, when: datetime) -> float:
        """UT1 - UTC (s) at ``when``, from the built-in time scale (predictions beyond its tables)."""
        return float(self._time(when).dut1)

    def body(self, body: Body, site: Site, when: datetime) -> AzEl:
        """The apparent topocentric azimuth, elevation (rad) and distance (m) of the sun or the moon."""
        if body not in ("sun", "moon"):
            raise InputError(f"body: {body!r} is not one of sun, moon")
        from skyfield.api import wgs84
        from skyfield.errors import EphemerisRangeError

        t = self._time(when)
        place = wgs84.latlon(math.degrees(site.lat), math.degrees(site.lon), elevation_m=site.alt_m)
        observer = self._eph["earth"] + place
        try:
            alt, az, dist = observer.at(t).observe(self._eph[body]).apparent().altaz()
        except EphemerisRangeError:
            raise InputError(f"{when.isoformat()}: outside the ephemeris DE421 (1900 to 2050)") from None
        return AzEl(float(az.radians), float(alt.radians), float(dist.m))

    def satellite(self, sat: Satellite, site: Site, when: datetime) -> AzEl:
        """:func:`satellite_azel` with UT1 - UTC from the time scale."""
        return satellite_azel(sat, site, when, self.dut1(when))

    def _times(self, whens: Sequence[datetime]) -> Any:
        for w in whens:
            julian_date(w)  # refuses a naive time
        return self._ts.from_datetimes([w.astimezone(UTC) for w in whens])

    def body_track(self, body: Body, site: Site, whens: Sequence[datetime]) -> list[AzEl]:
        """:meth:`body` at every instant of ``whens`` at once (one vectorised skyfield call: a few
        milliseconds for hundreds of instants, where one call each takes a few milliseconds)."""
        if body not in ("sun", "moon"):
            raise InputError(f"body: {body!r} is not one of sun, moon")
        if not whens:
            return []
        from skyfield.api import wgs84
        from skyfield.errors import EphemerisRangeError

        t = self._times(whens)
        place = wgs84.latlon(math.degrees(site.lat), math.degrees(site.lon), elevation_m=site.alt_m)
        observer = self._eph["earth"] + place
        try:
            alt, az, dist = observer.at(t).observe(self._eph[body]).apparent().altaz()
        except EphemerisRangeError:
            span = f"{whens[0].isoformat()} to {whens[-1].isoformat()}"
            raise InputError(f"{span}: outside the ephemeris DE421 (1900 to 2050)") from None
        return [
            AzEl(float(a), float(e), float(d))
            for a, e, d in zip(az.radians.tolist(), alt.radians.tolist(), dist.m.tolist(), strict=True)
        ]

    def satellite_track(self, sat: Satellite, site: Site, whens: Sequence[datetime]) -> list[AzEl]:
        """:meth:`satellite` at every instant of ``whens`` (UT1 - UTC from one vectorised call)."""
        if not whens:
            return []
        dut1 = self._times(whens).dut1.tolist()
        return [satellite_azel(sat, site, w, float(d)) for w, d in zip(whens, dut1, strict=True)]
