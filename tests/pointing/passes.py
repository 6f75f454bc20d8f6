"""Synthetic passes for the planner tests and the docs' plot: a target on a great circle from horizon to
horizon, tilted ``miss_deg`` away from the zenith."""

from __future__ import annotations

import math

from bridge.pointing.geodesy import enu_to_azel


def great_circle_pass(
    miss_deg: float, aos_az_deg: float = 30.0, rate_deg_s: float = 1.0, step_s: float = 1.0
) -> list[tuple[float, float, float]]:
    """``(t, az, el)`` (s, rad, rad) every ``step_s`` of a target rising at azimuth ``aos_az_deg`` and
    moving at ``rate_deg_s`` along a great circle that passes ``miss_deg`` from the zenith (to the right
    of the track; 0: through it), from 1 deg to 179 deg of its arc."""
    d, a0 = math.radians(miss_deg), math.radians(aos_az_deg)
    out = []
    k = 0
    while True:
        phi = math.radians(1.0 + rate_deg_s * step_s * k)
        if phi > math.radians(179.0) + 1e-12:
            return out
        x, y, z = math.cos(phi), math.sin(phi) * math.sin(d), math.sin(phi) * math.cos(d)
        e = math.sin(a0) * x + math.cos(a0) * y
        n = math.cos(a0) * x - math.sin(a0) * y
        az, el, _ = enu_to_azel(e, n, z)
        out.append((k * step_s, az, el))
        k += 1
