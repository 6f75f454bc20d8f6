"""The axis devices' config: [[input.profiles]] (matching by VID:PID or usage, in order, per key), the
mapping.axis_* and frame keys, [hat], one-line errors naming the key, the dump's round trip, the
commented examples of configs/default.toml, and the step's params per device."""

from __future__ import annotations

import math
import pickle
import re
from pathlib import Path

import pytest

from bridge.config import (
    HAT_BUTTON_BASE,
    HAT_DIRECTIONS,
    Config,
    DeviceMatch,
    dump_config,
    load_config,
    parse_config,
    parse_device_match,
)
from bridge.control.events import InputDevice
from bridge.control.params import params_from_config
from bridge.errors import InputError
from bridge.hid.axes import HAT_NAMES
from bridge.hid.select import parse_selector

ROOT = Path(__file__).resolve().parent.parent

PROFILES = """
[buttons]
1 = "fine"
2 = "home"
[[input.profiles]]
match = "usage:gamepad"
mapping = { rate_max_deg_s = 60.0, axis_deadzone = 0.15 }
buttons = { 2 = "hold", 3 = "recall:a" }
hat = { left = "store:a" }
[[input.profiles]]
match = "054c:05c4"
mapping = { rate_max_deg_s = 45.0, frame = "eye" }
[[input.profiles]]
match = "usage:0x01:0x08"
mapping = { axis_expo = 0.6, mode = "euler" }
"""


def test_every_matching_profile_applies_in_order_key_by_key() -> None:
    cfg = parse_config(PROFILES, "p.toml")
    ds4 = cfg.for_device(0x054C, 0x05C4, 0x01, 0x05)
    assert ds4.mapping.rate_max_deg_s == 45.0  # the later profile wins the key both name
    assert ds4.mapping.axis_deadzone == 0.15 and ds4.mapping.frame == "eye"
    assert ds4.mapping.axis_expo == cfg.mapping.axis_expo  # a key no profile names: [mapping]'s
    assert ds4.buttons == {"1": "fine", "2": "hold", "3": "recall:a"}  # entries replaced one by one
    assert ds4.hat == {**cfg.hat, "left": "store:a"}
    other_pad = cfg.for_device(0x046D, 0xC216, 0x01, 0x05)
    assert other_pad.mapping.rate_max_deg_s == 60.0 and other_pad.mapping.frame == "auto"
    spacemouse = cfg.for_device(0x256F, 0xC635, 0x01, 0x08)
    assert (spacemouse.mapping.axis_expo, spacemouse.mapping.mode) == (0.6, "euler")
    assert cfg.for_device(0x047D, 0x2041, 0x01, 0x02) == cfg  # a trackball: no profile
    # the DS4's VID:PID profile applies whatever collection it is read by
    assert cfg.for_device(0x054C, 0x05C4, 0x01, 0x02).mapping.rate_max_deg_s == 45.0


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("046d:c626", DeviceMatch(vendor_id=0x046D, product_id=0xC626)),
        ("46D:C626", DeviceMatch(vendor_id=0x046D, product_id=0xC626)),
        ("usage:multi-axis", DeviceMatch(usage_page=1, usage=8)),
        ("usage:joystick", DeviceMatch(usage_page=1, usage=4)),
        ("usage:gamepad", DeviceMatch(usage_page=1, usage=5)),
        ("usage:mouse", DeviceMatch(usage_page=1, usage=2)),
        ("usage:0x01:0x08", DeviceMatch(usage_page=1, usage=8)),
        ("usage:1:5", DeviceMatch(usage_page=1, usage=5)),
    ],
)
def test_device_matches(text: str, match: DeviceMatch) -> None:
    assert parse_device_match(text) == match


@pytest.mark.parametrize("text", ["usage:multi-axis", "usage:joystick", "usage:gamepad", "usage:mouse"])
def test_a_profiles_usage_names_are_the_selectors(text: str) -> None:
    m = parse_device_match(text)
    sel = parse_selector(text)
    assert (m.usage_page, m.usage) == (sel.usage_page, sel.usage)  # type: ignore[attr-defined]


BAD = [
    ('[[input.profiles]]\nmapping = {axis_expo = 0.5}\n', "p.toml: input.profiles[0].match: missing"),
    ('[[input.profiles]]\nmatch = "046d"\n', "p.toml: input.profiles[0].match: '046d' is not VID:PID"),
    ('[[input.profiles]]\nmatch = "usage:spacemouse"\n',
     "p.toml: input.profiles[0].match: 'usage:spacemouse': usage must be"),
    ('[[input.profiles]]\nmatch = "usage:0x1:0x10000"\n',
     "p.toml: input.profiles[0].match: usage '0x10000' is outside"),
    ('[[input.profiles]]\nmatch = "usage:gamepad"\nmapping = {axis_expo = 1.5}\n',
     "p.toml: input.profiles[0].mapping.axis_expo: 1.5 is above the maximum 1.0"),
    ('[[input.profiles]]\nmatch = "usage:gamepad"\nmapping = {axis_exp = 0.5}\n',
     "p.toml: input.profiles[0].mapping.axis_exp: unknown key (did you mean 'axis_expo'?)"),
    ('[[input.profiles]]\nmatch = "usage:gamepad"\nmapping = {frame = "world"}\n',
     "p.toml: input.profiles[0].mapping.frame: the string 'world' is not one of auto, level, eye"),
    ('[[input.profiles]]\nmatch = "usage:gamepad"\nbuttons = {33 = "home"}\n',
     "p.toml: input.profiles[0].buttons.33: button numbers are 1 to 32"),
    ('[[input.profiles]]\nmatch = "usage:gamepad"\nhat = {north = "home"}\n',
     "p.toml: input.profiles[0].hat.north: unknown direction"),
    ('[[input.profiles]]\nmatch = "usage:gamepad"\nshape = 1\n',
     "p.toml: input.profiles[0].shape: unknown key"),
    ('[hat]\nup = "recall"\n', "p.toml: hat.up: unknown action 'recall'"),
    ('[hat]\nupright = "home"\n', "p.toml: hat.upright: unknown direction (did you mean 'up-right'?)"),
    ("[mapping]\naxis_deadzone = 0.99\n", "p.toml: mapping.axis_deadzone: 0.99 is above the maximum 0.95"),
    ("[mapping]\naxis_timeout_s = 0.01\n",
     "p.toml: mapping.axis_timeout_s: 0.01 s is below the minimum 0.05 s"),
    ('[mapping]\naxis_reports = "poll"\n', "p.toml: mapping.axis_reports: the string 'poll' is not one of"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "error"), BAD)
def test_bad_profiles_and_axis_keys_are_one_line_naming_the_key(text: str, error: str) -> None:
    with pytest.raises(InputError) as info:
        parse_config(text, "p.toml")
    assert str(info.value).startswith(error) and "\n" not in str(info.value)


def test_the_dump_round_trips_profiles() -> None:
    cfg = parse_config(PROFILES, "p.toml")
    text = dump_config(cfg)
    assert "[[input.profiles]]" in text and 'mapping = {rate_max_deg_s = 45.0, frame = "eye"}' in text
    assert parse_config(text, "dumped.toml") == cfg


def test_the_commented_examples_of_default_toml_load() -> None:
    """configs/default.toml's commented [[input.profiles]] examples are valid as written."""
    text = (ROOT / "configs" / "default.toml").read_text()
    block = re.findall(r"^# (\[\[input\.profiles\]\]\n(?:# .+\n)+)", text, re.MULTILINE)
    assert len(block) == 2
    example = "".join(re.sub(r"^# ", "", b, flags=re.MULTILINE) for b in block)
    example = "\n".join(line.split("  #")[0] for line in example.splitlines())
    cfg = parse_config(example, "default.toml (commented)")
    assert [p.match for p in cfg.input.profiles] == ["usage:gamepad", "046d:c626"]
    assert cfg.for_device(0x054C, 0x05C4, 1, 5).hat["right"] == "recall:b"
    assert load_config(ROOT / "configs" / "default.toml").input.profiles == []


def test_the_hat_directions_are_the_hid_layers_and_become_buttons_33_to_40() -> None:
    assert HAT_NAMES[1:] == HAT_DIRECTIONS
    p = params_from_config(parse_config('[hat]\nup = "home"\nup-left = "fine"\n', "h.toml"))
    assert p.buttons[HAT_BUTTON_BASE + 1] == ("home", "")
    assert p.buttons[HAT_BUTTON_BASE + 8] == ("fine", "")
    assert HAT_BUTTON_BASE + 2 not in p.buttons  # "none" is no entry


def test_the_params_of_each_device_are_made_once_and_travel_to_the_loop() -> None:
    p = params_from_config(parse_config(PROFILES, "p.toml"))
    ds4 = InputDevice(0x054C, 0x05C4, 1, 5)
    got = p.for_device(ds4)
    assert got.mapping.rate_max == pytest.approx(math.radians(45.0)) and got.frame == "eye"
    assert p.for_device(ds4) is got and p.for_device(None) is p
    assert p.for_device(InputDevice(0x047D, 0x2041, 1, 2)) is p
    assert got.for_device(ds4) is got  # a device's params have no profiles of their own
    again = pickle.loads(pickle.dumps(p))  # the preparer computes params in its process
    assert again.for_device(ds4).mapping == got.mapping
    assert params_from_config(Config()).for_device(ds4) is not None


def test_a_devices_params_keep_what_the_loop_changed_for_a_while() -> None:
    """A replay's approach runs on params with a lower max_speed: a device's profile changes only the
    mapping and the buttons of them."""
    import dataclasses

    p = params_from_config(parse_config(PROFILES, "p.toml"))
    slow = dataclasses.replace(p, max_speed=0.1)
    got = slow.for_device(InputDevice(0x054C, 0x05C4, 1, 5))
    assert got.max_speed == 0.1 and got.mapping.rate_max == pytest.approx(math.radians(45.0))
    assert got.buttons[2] == ("hold", "") and got.limits == p.limits and got.home == p.home
