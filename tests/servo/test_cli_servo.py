"""``bridge servo`` against the simulator: every action, the safe EEPROM writes, the verified ID and baud
changes, and the errors (bad input: exit 2, nothing written; no port or no servo: exit 1)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.cli_helpers import run_bridge as run

from .cli_helpers import sim_config
from .conftest import Probe, SimFactory


def servo(cfg: Path, *args: str) -> list[str]:
    return ["servo", "--config", str(cfg), *args]


def test_info_get_and_json(start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sim = start_sim(model_of=["2=XM430-W350"])
    cfg = sim_config(tmp_path, sim.path)
    code, out, err = run(servo(cfg, "--id", "2", "info"), capsys)
    assert (code, err) == (0, "")
    lines = out.splitlines()
    assert (
        lines[0]
        == f"ID 2: XM430-W350 (model number 1020), firmware 48, Protocol 2.0, 1000000 bit/s on {sim.path}"
    )
    assert lines[1] == "addr  name                     access value"
    assert "   8  Baud Rate                RW*    3 (1000000 bit/s)" in lines
    assert "   9  Return Delay Time        RW*    250 (500 us)" in lines
    assert " 132  Present Position         R      2048 (180.00 deg)" in lines
    assert " 126  Present Current          R      0 (0 mA)" in lines
    assert lines[-1] == "(* EEPROM: written only with torque off)"
    code, out, _ = run(servo(cfg, "--id", "1", "info", "--json"), capsys)
    doc = json.loads(out)
    assert (code, doc["id"], doc["model"], doc["model_number"], doc["firmware"], doc["baud"]) == (
        0,
        1,
        "XL430-W250",
        1060,
        48,
        1000000,
    )
    pos = next(it for it in doc["items"] if it["name"] == "Present Position")
    assert pos == {
        "name": "Present Position",
        "key": "present_position",
        "address": 132,
        "size": 4,
        "access": "R",
        "eeprom": False,
        "raw": 2048,
        "value": 180.0,
        "unit": "deg",
    }
    assert run(servo(cfg, "--id", "1", "get", "present-position"), capsys) == (
        0,
        "Present Position = 2048 (180.00 deg)\n",
        "",
    )
    assert (
        run(servo(cfg, "--id", "1", "get", "operating_mode"), capsys)[1] == "Operating Mode = 3 (position)\n"
    )


def test_set_with_units_and_the_refusals(
    start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sim = start_sim()
    cfg = sim_config(tmp_path, sim.path)
    assert run(servo(cfg, "--id", "1", "set", "profile_velocity", "20"), capsys) == (
        0,
        "Profile Velocity = 20 (4.58 rpm)\n",
        "",
    )
    assert run(servo(cfg, "--id", "1", "set", "torque_enable", "1"), capsys)[1] == "Torque Enable = 1 (on)\n"
    assert run(servo(cfg, "--id", "1", "set", "Goal Position", "90deg"), capsys)[1] == (
        "Goal Position = 1024 (90.00 deg)\n"
    )
    refusals = [
        (["set", "present_position", "5"], "NAME: Present Position is read-only"),
        (
            ["set", "goal_positon", "5"],
            "NAME: XL430-W250 has no control table item 'goal_positon' (did you mean 'Goal Position'?)",
        ),
        (["set", "led", "2"], "VALUE: 2 is outside LED's range 0..1"),
        (
            ["set", "goal_position", "90rad"],
            "VALUE: '90rad' is not an integer or a number of deg (e.g. 10deg)",
        ),
        (["set", "goal_position", "5000"], "ID 1 refused Goal Position = 5000: Data Limit Error (6)"),
        (["set", "id", "3"], "NAME: the ID is changed with set-id, which verifies the new ID"),
        (
            ["set", "return_delay_time", "0"],
            "ID 1: Return Delay Time is in the EEPROM area and torque is on; "
            "--force switches torque off for it",
        ),
    ]
    for args, message in refusals:
        assert run(servo(cfg, "--id", "1", *args), capsys) == (2, "", f"bridge: error: {message}\n"), args
    with Probe(sim) as p:
        assert (p.get(1, "Return Delay Time"), p.get(1, "Torque Enable"), p.get(1, "LED")) == (250, 1, 0)
    assert run(servo(cfg, "--id", "1", "set", "return_delay_time", "20us", "--force"), capsys) == (
        0,
        "Return Delay Time = 10 (20 us)\n",
        "ID 1: torque switched off for the EEPROM write (--force); it stays off\n",
    )
    with Probe(sim) as p:
        assert (p.get(1, "Return Delay Time"), p.get(1, "Torque Enable")) == (10, 0)


def test_reboot_and_factory_reset(
    start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sim = start_sim(ids="1,5")
    cfg = sim_config(tmp_path, sim.path)
    with Probe(sim) as p:
        p.set(5, "LED", 1)
        p.set(5, "Return Delay Time", 0)
    code, out, _ = run(servo(cfg, "--id", "5", "reboot"), capsys)
    assert code == 0 and out.startswith("ID 5 rebooted; it answers again after ")
    with Probe(sim) as p:
        assert (p.get(5, "LED"), p.get(5, "Return Delay Time")) == (0, 0)  # RAM reset, EEPROM kept
    assert run(servo(cfg, "--id", "5", "factory-reset"), capsys) == (
        0,
        "ID 5: factory reset (kept ID and baud); answers as ID 5 at 1000000 bit/s (XL430-W250)\n",
        "",
    )
    with Probe(sim) as p:
        assert p.get(5, "Return Delay Time") == 250
    assert run(servo(cfg, "--id", "5", "factory-reset", "--keep", "none"), capsys) == (
        0,
        "ID 5: factory reset (nothing kept: ID 1, 57600 bit/s); "
        "answers as ID 1 at 57600 bit/s (XL430-W250)\n",
        "",
    )


def test_set_id_and_set_baud_verify_themselves(
    start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sim = start_sim()
    cfg = sim_config(tmp_path, sim.path)
    assert run(servo(cfg, "--id", "1", "set-id", "2"), capsys) == (
        2,
        "",
        "bridge: error: NEW: ID 2 is already taken on this bus (an XL430-W250)\n",
    )
    assert (
        run(servo(cfg, "--id", "1", "set-id", "253"), capsys)[2]
        == "bridge: error: NEW: 253 is not a servo ID (0-252)\n"
    )
    assert run(servo(cfg, "--id", "1", "set-id", "9"), capsys) == (
        0,
        "ID 1 -> 9: verified (ID 9 answers, ID 1 does not)\n",
        "",
    )
    assert run(servo(cfg, "--id", "9", "set-baud", "12345"), capsys)[2] == (
        "bridge: error: N: 12345 bit/s is not an XL430-W250 baud rate "
        "(9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000, 4500000)\n"
    )
    assert run(servo(cfg, "--id", "9", "set-baud", "57600"), capsys) == (
        0,
        "ID 9: 1000000 -> 57600 bit/s: verified (answers at 57600 bit/s)\n",
        f"note: bus.baud in {cfg} is 1000000\n",
    )
    with Probe(sim, baud=57600) as p:
        assert p.link.ping(9) == 1060
    # with torque on, an ID change needs --force, and says so
    assert run(servo(cfg, "--baud", "57600", "--id", "9", "set", "torque_enable", "1"), capsys)[0] == 0
    assert run(servo(cfg, "--baud", "57600", "--id", "9", "set-id", "3"), capsys)[0] == 2
    code, out, err = run(servo(cfg, "--baud", "57600", "--id", "9", "set-id", "3", "--force"), capsys)
    assert (code, out) == (0, "ID 9 -> 3: verified (ID 3 answers, ID 9 does not)\n")
    assert err == "ID 9: torque switched off for the EEPROM write (--force); it stays off\n"


def test_protocol_1_servo(start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sim = start_sim(model="AX-12A")
    cfg = sim_config(
        tmp_path,
        sim.path,
        "protocol = 1\n[[joints]]\nname = 'pan'\nid = 1\nmodel = 'AX-12A'\n"
        "zero_tick = 512\nmin_deg = -150.0\nmax_deg = 149.0\n"
        "[[joints]]\nname = 'tilt'\nid = 2\naxis = 'tilt'\nmodel = 'AX-12A'\nzero_tick = 512\n"
        "min_deg = -60.0\nmax_deg = 85.0\n",
    )
    assert (
        run(servo(cfg, "--id", "2", "get", "present_position"), capsys)[1]
        == "Present Position = 512 (150.00 deg)\n"
    )
    assert (
        run(servo(cfg, "--id", "2", "set", "goal_position", "60deg"), capsys)[1]
        == "Goal Position = 205 (60.06 deg)\n"
    )
    # without the config: --protocol 1 on the command line
    assert (
        run(
            ["servo", "--port", str(sim.path), "--protocol", "1", "--id", "1", "get", "model_number"], capsys
        )[1]
        == "Model Number = 12\n"
    )
    assert run(servo(cfg, "--id", "2", "reboot"), capsys) == (
        2,
        "",
        "bridge: error: reboot: Protocol 1.0 has no Reboot instruction (power-cycle the servo)\n",
    )


def test_servo_errors(start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sim = start_sim()
    cfg = sim_config(tmp_path, sim.path)
    assert run(servo(cfg, "--id", "8", "info"), capsys) == (
        1,
        "",
        f"bridge: error: no reply from ID 8 at 1000000 bit/s on {sim.path}, Protocol 2.0 "
        "(`bridge scan --all-bauds --protocol 2` finds it at another baud; an AX-series servo needs "
        "--protocol 1)\n",
    )
    # the options after the action work as before it
    code, out, err = run(["servo", "info", "--port", str(sim.path), "--id", "1"], capsys)
    assert (code, err) == (0, "") and out.startswith("ID 1: XL430-W250 (model number 1060), firmware 48")
    assert run(["servo", "--port", str(sim.path), "get", "id", "--id", "2"], capsys) == (0, "ID = 2\n", "")
    assert run(["servo", "--port", str(sim.path), "info"], capsys) == (
        2,
        "",
        "bridge servo: error: the following arguments are required: --id (see 'bridge servo --help')\n",
    )
    # a baud no Dynamixel runs at: refused before the port is opened
    assert run(["servo", "--port", str(sim.path), "--baud", "12345", "--id", "1", "info"], capsys) == (
        2,
        "",
        "bridge: error: --baud: 12345 is not a baud rate of Protocol 2.0 servos "
        "(9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000, 4500000)\n",
    )
    assert run(servo(cfg, "--id", "300", "info"), capsys) == (
        2,
        "",
        "bridge: error: --id: 300 is not a servo ID (0-252)\n",
    )
    missing = tmp_path / "none"
    assert run(["servo", "--port", str(missing), "--id", "1", "info"], capsys) == (
        1,
        "",
        f"bridge: error: {missing}: cannot open: No such file or directory\n",
    )
    bad = tmp_path / "bad.toml"
    bad.write_text("[bus]\nbuad = 57600\n")
    assert run(["servo", "--config", str(bad), "--id", "1", "info"], capsys) == (
        2,
        "",
        f"bridge: error: {bad}: bus.buad: unknown key (did you mean 'baud'?)\n",
    )
    code, _, err = run(servo(cfg, "--id", "1", "frobnicate"), capsys)
    assert code == 2 and len(err.splitlines()) == 1
