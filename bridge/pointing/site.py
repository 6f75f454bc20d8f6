"""The rig's place on the Earth and the pan at which it faces true north (the ``[site]`` table)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from bridge.config import SiteConfig
from bridge.pointing.geodesy import AzEl, enu_to_azel, geodetic_to_ecef, geodetic_to_enu

__all__ = ["Site"]


@dataclass(frozen=True)
class Site:
    """Geodetic ``lat``, ``lon`` (rad, WGS84, east positive), height ``alt_m`` above the ellipsoid (m), and
    ``north_pan`` (rad): the pan at which the camera faces true north."""

    lat: float
    lon: float
    alt_m: float = 0.0
    north_pan: float = 0.0

    def __post_init__(self) -> None:
        for name in ("lat", "lon", "alt_m", "north_pan"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"site.{name}: expected a finite number, got {value!r}")
        if not -math.pi / 2 <= self.lat <= math.pi / 2:
            raise ValueError(f"site.lat: {self.lat!r} rad is outside [-pi/2, pi/2]")

    @classmethod
    def from_config(cls, cfg: SiteConfig) -> Site:
        """The ``[site]`` table (degrees) as a site (radians)."""
        return cls(cfg.lat_rad, cfg.lon_rad, cfg.alt_m, cfg.north_pan_rad)

    @property
    def ecef(self) -> tuple[float, float, float]:
        """The site's Earth-centred Earth-fixed position (m)."""
        return geodetic_to_ecef(self.lat, self.lon, self.alt_m)

    def azel_of_geodetic(self, lat: float, lon: float, alt_m: float = 0.0) -> AzEl:
        """Where a geodetic point (rad, rad, m above the ellipsoid) is seen from the site."""
        return enu_to_azel(*geodetic_to_enu(lat, lon, alt_m, self.lat, self.lon, self.alt_m))
