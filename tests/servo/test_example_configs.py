"""The example rig configs load, and list every key configs/default.toml lists."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from bridge.config import load_config
from bridge.servo.bus import DxlBus

CONFIGS = Path(__file__).parents[2] / "configs"


def keys(table: dict[str, Any], prefix: str = "") -> set[str]:
    out: set[str] = set()
    for k, v in table.items():
        if isinstance(v, dict):
            out |= keys(v, f"{prefix}{k}.") or {f"{prefix}{k}"}
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            out |= {f"{prefix}{k}[].{kk}" for item in v for kk in item}
        else:
            out.add(f"{prefix}{k}")
    return out


def test_xm430_u2d2_config() -> None:
    path = CONFIGS / "xm430-u2d2.toml"
    cfg = load_config(path)
    assert (cfg.bus.port, cfg.bus.baud, cfg.bus.protocol, cfg.bus.usb_latency_ms) == (
        "/dev/ttyUSB0",
        1_000_000,
        2,
        1.0,
    )
    assert [(j.name, j.id, j.model) for j in cfg.joints] == [
        ("pan", 1, "XM430-W350"),
        ("tilt", 2, "XM430-W350"),
    ]
    DxlBus.from_config(cfg)  # the limits are ticks the servos can hold
    default = tomllib.loads((CONFIGS / "default.toml").read_text())
    ours, theirs = keys(tomllib.loads(path.read_text())), keys(default)
    assert not theirs - ours, f"{path.name} lacks keys default.toml lists: {sorted(theirs - ours)}"
    assert not ours - theirs, f"{path.name} has keys default.toml does not list: {sorted(ours - theirs)}"
    assert "latency_timer" in path.read_text()  # the FTDI note
