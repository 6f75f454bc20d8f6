"""``bridge scan`` against the simulator: one baud, all bauds, JSON, nothing found, Protocol 1.0, and the
errors (port not there: exit 1; bad input: exit 2 before any port is opened)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.cli_helpers import run_bridge as run

from .cli_helpers import sim_config
from .conftest import Probe, SimFactory

XL = {"model": "XL430-W250", "model_number": 1060, "firmware": 48}


def test_scan_one_baud_text_and_json(
    start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sim = start_sim(ids="1,7", model_of=["7=XM430-W350"])
    cfg = str(sim_config(tmp_path, sim.path))
    code, out, err = run(["scan", "--config", cfg], capsys)
    assert (code, err) == (0, "")
    assert out.splitlines() == [
        " ID  model          model number  firmware      baud",
        "  1  XL430-W250             1060        48   1000000",
        "  7  XM430-W350             1020        48   1000000",
    ]
    code, out, err = run(["scan", "--config", cfg, "--port", str(sim.path), "--json"], capsys)
    assert code == 0
    assert json.loads(out) == [
        {"id": 1, **XL, "baud": 1000000},
        {"id": 7, "model": "XM430-W350", "model_number": 1020, "firmware": 48, "baud": 1000000},
    ]
    assert all(list(obj) == ["id", "model", "model_number", "firmware", "baud"] for obj in json.loads(out))


def test_scan_all_bauds_finds_servos_at_different_rates(
    start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sim = start_sim(baud=57600)
    with Probe(sim, baud=57600) as p:
        p.set(2, "Baud Rate", 6)  # ID 2 -> 4 Mbit/s
    cfg = str(sim_config(tmp_path, sim.path))
    code, out, _ = run(["scan", "--config", cfg, "--all-bauds", "--json"], capsys)
    assert code == 0
    assert json.loads(out) == [{"id": 1, **XL, "baud": 57600}, {"id": 2, **XL, "baud": 4000000}]


def test_nothing_found_is_an_empty_list(
    start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sim = start_sim()
    cfg = str(sim_config(tmp_path, sim.path))
    assert run(["scan", "--config", cfg, "--baud", "115200", "--json"], capsys) == (0, "[]\n", "")
    code, out, _ = run(["scan", "--config", cfg, "--baud", "115200"], capsys)
    assert (code, out) == (0, f"no servo answered on {sim.path} (Protocol 2.0 at 115200 bit/s)\n")


def test_protocol_1_scan(start_sim: SimFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sim = start_sim(ids="3,4", model="AX-12A")
    cfg = tmp_path / "ax.toml"  # 254 pings, each waiting its timeout: 3 ms latency keeps it near 2 s
    cfg.write_text(f'[bus]\nport = "{sim.path}"\nusb_latency_ms = 3.0\n')
    code, out, _ = run(["scan", "--config", str(cfg), "--protocol", "1", "--json"], capsys)
    assert code == 0
    ax = {"model": "AX-12A", "model_number": 12, "firmware": 24, "baud": 1000000}
    assert json.loads(out) == [{"id": 3, **ax}, {"id": 4, **ax}]


def test_scan_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "no-such-port"
    assert run(["scan", "--port", str(missing)], capsys) == (
        1,
        "",
        f"bridge: error: {missing}: cannot open: No such file or directory\n",
    )
    bad = tmp_path / "bad.toml"
    bad.write_text('[bus]\nbaud = "fast"\n')
    assert run(["scan", "--config", str(bad), "--port", str(missing)], capsys) == (
        2,
        "",
        f"bridge: error: {bad}: bus.baud: expected an integer, got the string 'fast'\n",
    )
    code, out, err = run(["scan", "--port", str(missing), "--baud", "57600", "--all-bauds"], capsys)
    assert (code, out, err) == (2, "", "bridge: error: --baud and --all-bauds: give one of them\n")
    code, _, err = run(["scan", "--port", str(missing), "--protocol", "3"], capsys)
    assert code == 2 and len(err.splitlines()) == 1 and "argument --protocol" in err
    code, _, err = run(["scan", "--port", str(missing), "--baud", "9"], capsys)
    assert (code, err) == (2, "bridge: error: --baud: 9 bit/s is below the minimum 9600 bit/s\n")
