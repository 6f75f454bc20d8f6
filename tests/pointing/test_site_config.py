"""The [site] table: optional, lat_deg and lon_deg required in it, unknown keys refused, round trip."""

from __future__ import annotations

import dataclasses
import math

import pytest

from bridge.config import Config, SiteConfig, dump_config, parse_config
from bridge.errors import InputError
from bridge.pointing import Site


def test_no_site_means_unknown() -> None:
    assert parse_config("", "rig.toml").site is None
    assert Config().site is None
    assert "\n[site]\n" not in dump_config(Config())


def test_a_site_with_its_defaults() -> None:
    cfg = parse_config("[site]\nlat_deg = 48.1375\nlon_deg = -11.5755\n", "rig.toml")
    assert cfg.site == SiteConfig(lat_deg=48.1375, lon_deg=-11.5755, alt_m=0.0, north_pan_deg=0.0)
    site = Site.from_config(cfg.site)
    assert site == Site(math.radians(48.1375), math.radians(-11.5755), 0.0, 0.0)


def test_the_site_round_trips_through_dump() -> None:
    site = SiteConfig(lat_deg=-33.8568, lon_deg=151.2153, alt_m=25.5, north_pan_deg=-90.0)
    cfg = dataclasses.replace(Config(), site=site)
    assert parse_config(dump_config(cfg), "dumped.toml") == cfg


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[site]\nlat_deg = 1\n", "rig.toml: site.lon_deg: missing (a [site] table needs it)"),
        ("[site]\nlon_deg = 1\n", "rig.toml: site.lat_deg: missing (a [site] table needs it)"),
        (
            "[site]\nlat_deg = 1\nlon_deg = 2\nnorth_pan = 3\n",
            "rig.toml: site.north_pan: unknown key (did you mean 'north_pan_deg'?)",
        ),
        (
            "[site]\nlat_deg = 91\nlon_deg = 2\n",
            "rig.toml: site.lat_deg: 91.0 deg is above the maximum 90.0 deg",
        ),
        (
            "[site]\nlat_deg = 1\nlon_deg = -180.5\n",
            "rig.toml: site.lon_deg: -180.5 deg is below the minimum -180.0 deg",
        ),
        (
            "[site]\nlat_deg = '48N'\nlon_deg = 2\n",
            "rig.toml: site.lat_deg: expected a number, got the string '48N'",
        ),
        ("site = 3\n", "rig.toml: site: expected a table, got 3"),
    ],
)
def test_bad_sites_are_one_line_naming_the_key(text: str, message: str) -> None:
    with pytest.raises(InputError) as err:
        parse_config(text, "rig.toml")
    assert str(err.value) == message
