"""WGS84 geodesy: geodetic <-> ECEF <-> ENU at a site, and ENU -> azimuth, elevation, range.

Exact on the ellipsoid (no flat-earth or spherical shortcut): a geodetic point is turned into Earth-centred
Earth-fixed metres and then rotated into the site's local east-north-up frame, whose "up" is the ellipsoid
normal at the site. Azimuth is clockwise from true north seen from above (east = pi/2), in [0, 2 pi);
elevation is up from the geodetic horizon, without refraction. Angles are radians, lengths metres.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from bridge.errors import InputError

__all__ = [
    "WGS84_A",
    "WGS84_E2",
    "WGS84_F",
    "AzEl",
    "azel_to_enu",
    "ecef_to_enu",
    "ecef_to_geodetic",
    "enu_to_azel",
    "enu_to_ecef",
    "geodetic_to_ecef",
    "geodetic_to_enu",
]

WGS84_A = 6378137.0
"""Semi-major axis (m)."""
WGS84_F = 1.0 / 298.257223563
"""Flattening."""
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
"""First eccentricity squared."""
_B = WGS84_A * (1.0 - WGS84_F)
_EP2 = WGS84_E2 / (1.0 - WGS84_E2)

Vec3 = tuple[float, float, float]


class AzEl(NamedTuple):
    """A direction seen from the site: azimuth and elevation (rad) and the range (m; ``inf``: far away)."""

    az: float
    el: float
    range_m: float = math.inf


def geodetic_to_ecef(lat: float, lon: float, alt_m: float = 0.0) -> Vec3:
    """ECEF ``(x, y, z)`` (m) of the geodetic ``lat``, ``lon`` (rad, east positive) and height above the
    ellipsoid ``alt_m``."""
    s, c = math.sin(lat), math.cos(lat)
    n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s * s)
    r = (n + alt_m) * c
    return (r * math.cos(lon), r * math.sin(lon), (n * (1.0 - WGS84_E2) + alt_m) * s)


def ecef_to_geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    """Geodetic ``(lat, lon, alt_m)`` of an ECEF point: Bowring's start, refined by fixed-point steps on the
    latitude until it no longer changes (exact to rounding at any height, the poles included)."""
    p = math.hypot(x, y)
    lon = math.atan2(y, x)
    if p == 0.0:  # on the axis
        lat = math.copysign(math.pi / 2, z) if z != 0.0 else math.pi / 2
        return (lat, lon, abs(z) - _B)
    th = math.atan2(z * WGS84_A, p * _B)
    lat = math.atan2(z + _EP2 * _B * math.sin(th) ** 3, p - WGS84_E2 * WGS84_A * math.cos(th) ** 3)
    for _ in range(6):
        s, c = math.sin(lat), math.cos(lat)
        n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s * s)
        nxt = math.atan2(z + WGS84_E2 * n * s, p)
        if nxt == lat:
            break
        lat = nxt
    s, c = math.sin(lat), math.cos(lat)
    n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s * s)
    # the height along the normal, well conditioned at every latitude
    alt = p * c + z * s - n * (1.0 - WGS84_E2 * s * s)
    return (lat, lon, alt)


def _enu_rows(lat: float, lon: float) -> tuple[Vec3, Vec3, Vec3]:
    sl, cl = math.sin(lat), math.cos(lat)
    so, co = math.sin(lon), math.cos(lon)
    return ((-so, co, 0.0), (-sl * co, -sl * so, cl), (cl * co, cl * so, sl))


def ecef_to_enu(point: Vec3, lat: float, lon: float, alt_m: float = 0.0) -> Vec3:
    """East, north, up (m) of the ECEF ``point`` relative to the site at ``lat``, ``lon``, ``alt_m``."""
    x0, y0, z0 = geodetic_to_ecef(lat, lon, alt_m)
    d = (point[0] - x0, point[1] - y0, point[2] - z0)
    e, n, u = _enu_rows(lat, lon)
    return (
        e[0] * d[0] + e[1] * d[1],
        n[0] * d[0] + n[1] * d[1] + n[2] * d[2],
        u[0] * d[0] + u[1] * d[1] + u[2] * d[2],
    )


def enu_to_ecef(enu: Vec3, lat: float, lon: float, alt_m: float = 0.0) -> Vec3:
    """The ECEF point (m) at ``enu`` east, north, up of the site (the inverse of :func:`ecef_to_enu`)."""
    x0, y0, z0 = geodetic_to_ecef(lat, lon, alt_m)
    e, n, u = _enu_rows(lat, lon)
    E, N, U = enu
    return (
        x0 + e[0] * E + n[0] * N + u[0] * U,
        y0 + e[1] * E + n[1] * N + u[1] * U,
        z0 + n[2] * N + u[2] * U,
    )


def geodetic_to_enu(
    lat: float, lon: float, alt_m: float, site_lat: float, site_lon: float, site_alt_m: float = 0.0
) -> Vec3:
    """East, north, up (m) of a geodetic point relative to a geodetic site (both on WGS84)."""
    return ecef_to_enu(geodetic_to_ecef(lat, lon, alt_m), site_lat, site_lon, site_alt_m)


def enu_to_azel(e: float, n: float, u: float) -> AzEl:
    """Azimuth (clockwise from north, [0, 2 pi)), elevation and range of an ENU vector.

    A zero vector has no direction: :class:`InputError` (the target is the rig itself). Straight up or
    down gives azimuth 0.
    """
    for name, v in (("east", e), ("north", n), ("up", u)):
        if not math.isfinite(v):
            raise InputError(f"enu: {name} {v!r} is not a finite number of metres")
    horizontal = math.hypot(e, n)
    rng = math.hypot(horizontal, u)
    if rng == 0.0:
        raise InputError("enu: (0, 0, 0) is the rig's own position and has no direction")
    az = math.atan2(e, n) % math.tau if horizontal > 0.0 else 0.0
    if az == math.tau:  # a tiny negative angle rounds up to 2 pi
        az = 0.0
    return AzEl(az, math.atan2(u, horizontal), rng)


def azel_to_enu(az: float, el: float, range_m: float = 1.0) -> Vec3:
    """The ENU vector of length ``range_m`` in the direction ``az``, ``el`` (rad)."""
    ce = math.cos(el)
    return (range_m * ce * math.sin(az), range_m * ce * math.cos(az), range_m * math.sin(el))
