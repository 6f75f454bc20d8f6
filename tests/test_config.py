"""The config: defaults equal configs/default.toml, every key checked, one-line errors naming the key."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from bridge.config import Config, JointConfig, dump_config, load_config, parse_action, parse_config
from bridge.errors import InputError

ROOT = Path(__file__).resolve().parent.parent


def test_default_toml_is_the_builtin_defaults() -> None:
    cfg = load_config(ROOT / "configs" / "default.toml")
    assert cfg == Config()
    assert cfg.source.endswith("default.toml")


def test_the_issue_rig() -> None:
    cfg = Config()
    assert cfg.bus.baud == 1_000_000
    pan, tilt = cfg.joints
    assert (pan.id, pan.axis, pan.model, pan.zero_tick, pan.direction) == (1, "pan", "XL430-W250", 2048, 1)
    assert (tilt.id, tilt.axis, tilt.model) == (2, "tilt", "XL430-W250")
    assert (pan.min_deg, pan.max_deg, tilt.min_deg, tilt.max_deg) == (-170.0, 170.0, -60.0, 85.0)


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "configs").glob("*.toml")))
def test_every_example_config_loads(name: str) -> None:
    load_config(ROOT / "configs" / name)


def test_dump_round_trips() -> None:
    roll = JointConfig(name="roll", id=3, axis="roll", min_deg=-45.0, max_deg=45.0)
    cfg = dataclasses.replace(Config(), joints=[*Config().joints, roll], buttons={"1": "recall:x"})
    again = parse_config(dump_config(cfg), "dumped.toml")
    assert again == cfg
    assert again.has_roll


BAD = [
    (
        "[bus]\nbaud = 12\n",
        "bad.toml: bus.baud: 12 bit/s is below the minimum 9600 bit/s",
    ),
    (
        "[bus]\nbaud = '1M'\n",
        "bad.toml: bus.baud: expected an integer, got the string '1M'",
    ),
    (
        "[motion]\nmax_sped_deg_s = 1\n",
        "bad.toml: motion.max_sped_deg_s: unknown key (did you mean 'max_speed_deg_s'?)",
    ),
    (
        "[mothion]\n",
        "bad.toml: mothion: unknown key (did you mean 'motion'?)",
    ),
    (
        "[motion]\nmax_speed_deg_s = 0\n",
        "bad.toml: motion.max_speed_deg_s: 0.0 deg/s must be above 0.0 deg/s",
    ),
    (
        "[motion]\nmax_speed_deg_s = nan\n",
        "bad.toml: motion.max_speed_deg_s: expected a finite number, got nan",
    ),
    (
        "[mapping]\nmode = 'arcbal'\n",
        (
            "bad.toml: mapping.mode: the string 'arcbal' is not one of arcball, trackball, rate, "
            "euler (did you mean 'arcball'?)"
        ),
    ),
    (
        "[bus\n",
        "bad.toml: not valid TOML: Expected ']' at the end of a table declaration (at line 1, column 5)",
    ),
    (
        "[[joints]]\nname='pan'\naxis='pan'\n",
        "bad.toml: joints: a pan joint and a tilt joint are needed",
    ),
    (
        "[[joints]]\nid=1\naxis='pan'\nname='a'\n[[joints]]\nid=1\naxis='tilt'\nname='b'\n",
        "bad.toml: joints[1].id: 1 is already used by joints[0]",
    ),
    (
        "[[joints]]\nid=1\naxis='pan'\nname='a'\n[[joints]]\nid=2\naxis='tilt'\nname='b'\nmin_deg=-185.0\n",
        "bad.toml: joints[1]: a tilt joint's limits must lie within [-180, 180] deg (tilt is elevation; past "
        "+-90 the camera looks back over the top)",
    ),
    (
        "[[joints]]\nid=1\naxis='pan'\nname='a'\nmodel='XL430'\n",
        (
            "bad.toml: joints[0].model: unknown model 'XL430' (did you mean 'XL430-W250'?) (one of "
            "XL430-W250, XM430-W350, XC330-M288, XL330-M288, XL330-M077, AX-12A)"
        ),
    ),
    (
        (
            "[[joints]]\nid=1\naxis='pan'\nname='a'\nmin_deg=-200.0\nmax_deg=200.0\n[[joints]]\nid=2"
            "\naxis='tilt'\nname='b'\n"
        ),
        (
            "bad.toml: joints[0].max_deg: limits span 400 deg, more than the one turn of position "
            'mode; use mode = "extended_position"'
        ),
    ),
    (
        "[buttons]\n1 = 'recal:a'\n",
        "bad.toml: buttons.1: unknown action 'recal:a' (did you mean 'recall:NAME'?)",
    ),
    (
        "[buttons]\n40 = 'home'\n",
        "bad.toml: buttons.40: button numbers are 1 to 32",
    ),
    (
        "[wheel]\nupp = 'home'\n",
        "bad.toml: wheel.upp: unknown key (did you mean 'up'?)",
    ),
    (
        "[socket]\nmode = 0o666\n",
        (
            "bad.toml: socket.mode: 0o666 gives other users access; the control socket is for its "
            "owner and group only"
        ),
    ),
    (
        "[bus]\nwatchdog_ms = 30\n",
        "bad.toml: bus.watchdog_ms: 30 is not a multiple of 20 ms (the Bus Watchdog counts 20 ms units)",
    ),
    (
        "[bus]\nreturn_delay_us = 3\n",
        "bad.toml: bus.return_delay_us: 3 is odd (Return Delay Time counts 2 us units)",
    ),
    (
        "[presets.'a b']\npan_deg = 1\n",
        "bad.toml: presets.a b: preset names are letters, digits, - and _",
    ),
    (
        "[presets.a]\ntilt_deg = 190\n",
        "bad.toml: presets.a.tilt_deg: 190.0 deg is above the maximum 180.0 deg",
    ),
    (
        "bus = 3\n",
        "bad.toml: bus: expected a table, got 3",
    ),
]


@pytest.mark.parametrize(("text", "message"), BAD, ids=[b[1].split(":")[1].strip() for b in BAD])
def test_bad_config_is_one_line_naming_the_key(text: str, message: str) -> None:
    with pytest.raises(InputError) as info:
        parse_config(text, "bad.toml")
    got = str(info.value)
    assert "\n" not in got
    assert got.startswith(message), got


def test_missing_and_oversized_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nope.toml: no such file"):
        load_config(tmp_path / "nope.toml")
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (1 << 20) + "\n")
    with pytest.raises(InputError, match="larger than 1048576 bytes"):
        load_config(big)
    with pytest.raises(InputError, match="is a directory"):
        load_config(tmp_path)


def test_overrides_are_checked() -> None:
    cfg = Config().with_overrides(port="/dev/ttyUSB3", baud=57600)
    assert (cfg.bus.port, cfg.bus.baud) == ("/dev/ttyUSB3", 57600)
    with pytest.raises(InputError, match="--baud: 5 bit/s is below the minimum 9600"):
        Config().with_overrides(baud=5)


def test_actions() -> None:
    assert parse_action("recall:a") == ("recall", "a")
    assert parse_action("home") == ("home", "")
    assert parse_action("mapping:rate") == ("mapping", "rate")
    with pytest.raises(ValueError, match="unknown mapping 'fast'"):
        parse_action("mapping:fast")
    with pytest.raises(ValueError, match="euler axis must be x, y or z"):
        parse_action("euler:w")


def test_a_bad_input_device_is_refused_before_anything_opens(tmp_path: Path) -> None:
    import argparse

    from bridge.cli._rig import load_rig_config

    cfg = tmp_path / "rig.toml"
    cfg.write_text("[input]\ndevice = 'usage:keyboard'\n")
    args = argparse.Namespace(config=str(cfg), port=None, baud=None)
    with pytest.raises(InputError) as info:
        load_rig_config(args)
    assert str(info.value).startswith(f"{cfg}: input.device: ")


def test_docs_config_lists_every_key_as_the_schema_has_it() -> None:
    from bridge.config import reference_markdown

    page = (ROOT / "docs" / "config.md").read_text()
    begin = page.index("-->\n", page.index("<!-- generated by bridge.config.reference_markdown()")) + 4
    end = page.index("\n<!-- end of generated reference -->")
    assert page[begin:end] == reference_markdown(), "docs/config.md is stale: regenerate its key reference"


@pytest.mark.parametrize(
    ("text", "error"),
    [
        (
            "[motion]\nhome_pan_deg = 175.0\n",
            "test.toml: motion.home_pan_deg: 175 is outside the joint limits [-170, 170] of pan",
        ),
        (
            "[motion]\nhome_tilt_deg = -70.0\n",
            "test.toml: motion.home_tilt_deg: -70 is outside the joint limits [-60, 85] of tilt",
        ),
        (
            "[presets.sky]\npan_deg = 0.0\ntilt_deg = 89.0\n",
            "test.toml: presets.sky.tilt_deg: 89 is outside the joint limits [-60, 85] of tilt",
        ),
        (
            "[presets.tilted]\nroll_deg = 10.0\n",
            "test.toml: presets.tilted.roll_deg: 10: this rig has no roll joint",
        ),
    ],
)
def test_poses_outside_the_joint_limits_are_config_errors(text: str, error: str) -> None:
    # as a goto to the same pose is refused; before, home and presets were clamped without a word
    with pytest.raises(InputError) as info:
        parse_config(text, "test.toml")
    assert str(info.value) == error
