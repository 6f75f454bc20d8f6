"""``firmware-sim dxl`` as a subprocess: ready line, signals, PATH and socket clean-up, --state, bad args."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import dynamixel_sdk as sdk
import pytest
from firmware_sim.cli import main
from firmware_sim.dxl.control import ControlClient

from .conftest import PatientPort

COMMAND = str(Path(sys.executable).with_name("firmware-sim"))
OK = sdk.COMM_SUCCESS


class Sim:
    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen(
            [COMMAND, "dxl", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        assert self.proc.stdout is not None
        ready, _, _ = select.select([self.proc.stdout], [], [], 20.0)
        assert ready, "no ready line within 20 s"
        self.ready_line = self.proc.stdout.readline()

    def finish(self, sig: int = signal.SIGTERM) -> tuple[int, str, str]:
        self.proc.send_signal(sig)
        out, err = self.proc.communicate(timeout=10.0)
        return self.proc.returncode, out, err


@pytest.fixture
def sims() -> Iterator[list[Sim]]:
    started: list[Sim] = []
    yield started
    for sim in started:
        if sim.proc.poll() is None:
            sim.proc.kill()
            sim.proc.wait(5.0)


def open_port(path: Path, baud: int = 57600) -> PatientPort:
    port = PatientPort(str(path))
    assert port.openPort() and port.setBaudRate(baud)
    return port


def test_ready_line_serving_and_clean_exit_on_sigterm(tmp_path: Path, sims: list[Sim]) -> None:
    path = tmp_path / "dxl0"
    sims.append(
        sim := Sim("--ids", "1,2", "--model", "XL430-W250", "--link", str(path), "--model-of", "2=XM430-W350")
    )
    device = os.readlink(path)
    assert sim.ready_line == f"ready link={path} device={device} ids=1,2 control={path}.ctl\n"
    port = open_port(path)
    packet = sdk.PacketHandler(2.0)
    assert packet.ping(port, 1) == (1060, OK, 0)
    assert packet.ping(port, 2) == (1020, OK, 0)
    port.closePort()
    code, out, err = sim.finish(signal.SIGTERM)
    assert (code, out, err) == (0, "", "")
    assert not os.path.lexists(path)
    assert not os.path.exists(f"{path}.ctl")


def test_sigint_also_exits_zero_and_a_stale_path_is_replaced(tmp_path: Path, sims: list[Sim]) -> None:
    path = tmp_path / "dxl0"
    os.symlink("/dev/pts/999999", path)
    sims.append(sim := Sim("--ids", "3", "--link", str(path), "--control", str(tmp_path / "c.sock")))
    assert sim.ready_line.startswith("ready ")
    assert os.readlink(path) != "/dev/pts/999999"
    with ControlClient(tmp_path / "c.sock") as ctl:
        assert ctl.send({"cmd": "state"})["ids"] == [3]
    code, out, _ = sim.finish(signal.SIGINT)
    assert (code, out) == (0, "")
    assert not os.path.lexists(path)
    assert not os.path.exists(tmp_path / "c.sock")


def test_state_file_keeps_eeprom_across_runs(tmp_path: Path, sims: list[Sim]) -> None:
    path, state = tmp_path / "dxl0", tmp_path / "eeprom.json"
    packet = sdk.PacketHandler(2.0)
    sims.append(first := Sim("--ids", "1", "--link", str(path), "--state", str(state)))
    port = open_port(path)
    assert packet.write1ByteTxRx(port, 1, 9, 0) == (OK, 0)  # Return Delay Time (EEPROM)
    assert packet.write1ByteTxRx(port, 1, 7, 5) == (OK, 0)  # ID 1 -> 5
    assert packet.write1ByteTxRx(port, 5, 65, 1) == (OK, 0)  # LED (RAM: not kept)
    port.closePort()
    assert first.finish()[0] == 0
    sims.append(second := Sim("--ids", "1", "--link", str(path), "--state", str(state)))
    port = open_port(path)
    assert packet.ping(port, 5) == (1060, OK, 0)
    assert packet.read1ByteTxRx(port, 5, 9) == (0, OK, 0)
    assert packet.read1ByteTxRx(port, 5, 65) == (0, OK, 0)
    port.closePort()
    assert second.finish()[0] == 0


def test_ax_12a_servos_speak_protocol_1_next_to_x_series_and_keep_their_eeprom(
    tmp_path: Path, sims: list[Sim]
) -> None:
    path, state = tmp_path / "dxl0", tmp_path / "eeprom.json"
    args = ("--ids", "1,2", "--model", "AX-12A", "--model-of", "2=XL430-W250", "--baud", "1000000")
    sims.append(first := Sim(*args, "--link", str(path), "--state", str(state)))
    assert first.ready_line.startswith("ready ")
    port = open_port(path, 1_000_000)
    p1, p2 = sdk.PacketHandler(1.0), sdk.PacketHandler(2.0)
    assert p1.ping(port, 1) == (12, OK, 0)  # AX-12A model number 12
    assert p2.ping(port, 2) == (1060, OK, 0)
    with port.impatient():
        assert p2.ping(port, 1) == (0, sdk.COMM_RX_TIMEOUT, 0)  # the AX-12A does not speak 2.0
    assert p1.read1ByteTxRx(port, 1, 4) == (1, OK, 0)  # Baud Rate register: 2 Mbps / (1 + 1)
    assert p1.write1ByteTxRx(port, 1, 5, 10) == (OK, 0)  # Return Delay Time (EEPROM)
    assert p1.write1ByteTxRx(port, 1, 25, 1) == (OK, 0)  # LED (RAM)
    port.closePort()
    assert first.finish()[0] == 0
    sims.append(second := Sim(*args, "--link", str(path), "--state", str(state)))
    port = open_port(path, 1_000_000)
    assert p1.read1ByteTxRx(port, 1, 5) == (10, OK, 0)
    assert p1.read1ByteTxRx(port, 1, 25) == (0, OK, 0)
    port.closePort()
    assert second.finish()[0] == 0


def test_drop_rate_and_wire_timing_options_reach_the_server(tmp_path: Path, sims: list[Sim]) -> None:
    path = tmp_path / "dxl0"
    sims.append(
        sim := Sim("--ids", "1", "--link", str(path), "--drop-rate", "1", "--seed", "4", "--wire-timing")
    )
    port = open_port(path)
    with port.impatient():
        assert sdk.PacketHandler(2.0).ping(port, 1) == (0, sdk.COMM_RX_TIMEOUT, 0)
    port.closePort()
    with ControlClient(f"{path}.ctl") as ctl:
        state = ctl.send({"cmd": "state"})
    assert (state["drop_rate"], state["wire_timing"], state["stats"]["dropped"]) == (1.0, True, 1)
    assert sim.finish()[0] == 0


def test_bad_arguments_exit_2_with_one_line_from_the_real_command(tmp_path: Path) -> None:
    path = tmp_path / "dxl0"
    proc = subprocess.run(
        [COMMAND, "dxl", "--ids", "1", "--link", str(path), "--model", "XL999"],
        capture_output=True,
        text=True,
        timeout=20,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr == (
        "firmware-sim: error: --model: unknown Dynamixel model 'XL999' "
        "(known: XL430-W250, XM430-W350, XC330-M288, XL330-M288, XL330-M077, AX-12A)\n"
    )
    assert not os.path.lexists(path)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--ids", "1,x"], "--ids: 'x' in '1,x' is not a servo id (0-252)"),
        (["--ids", "1,253"], "--ids: '253' in '1,253' is not a servo id (0-252)"),
        (["--ids", "1,2,1"], "--ids: id 1 is listed twice in '1,2,1'"),
        (["--ids", ""], "--ids: '' in '' is not a servo id (0-252)"),
        ([], "--ids: required (e.g. --ids 1,2)"),
        (["--ids", "1", "--model-of", "2=XM430-W350"], "--model-of: id 2 is not in --ids 1"),
        (["--ids", "1", "--model-of", "XM430-W350"], "--model-of: 'XM430-W350' is not ID=MODEL"),
        (["--ids", "1", "--drop-rate", "1.5"], "--drop-rate: '1.5' is outside [0, 1]"),
        (["--ids", "1", "--corrupt-rate", "-0.1"], "--corrupt-rate: '-0.1' is outside [0, 1]"),
        (["--ids", "1", "--corrupt-rate", "lots"], "--corrupt-rate: 'lots' is not a number"),
        (["--ids", "1", "--seed", "x"], "--seed: 'x' is not an integer"),
        (
            ["--ids", "1,2", "--model-of", "2=XC330-M288", "--baud", "4500000"],
            "--baud: XC330-M288 does not support 4500000 "
            "(supported: 9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000)",
        ),
        (["--ids", "1", "--baud", "fast"], "--baud: 'fast' is not a number of bit/s"),
        (
            ["--ids", "1", "--model", "ax-12a", "--baud", "1500000"],
            "--baud: baud 1500000 is not an AX-12A baud rate (2000000 / (n + 1))",
        ),
    ],
)
def test_bad_arguments_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    path = tmp_path / "dxl0"
    assert main(["dxl", *args, "--link", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"firmware-sim: error: {message}\n"
    assert not os.path.lexists(path)


def test_a_missing_link_is_a_one_line_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["dxl", "--ids", "1"]) == 2
    assert capsys.readouterr().err == (
        "firmware-sim: error: --link: required (the path the host opens, e.g. /tmp/dxl0)\n"
    )


def test_a_path_that_is_a_regular_file_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "dxl0"
    path.write_text("not a link")
    assert main(["dxl", "--ids", "1", "--link", str(path)]) == 2
    assert (
        capsys.readouterr().err
        == f"firmware-sim: error: {path}: exists and is not a symlink; refusing to replace it\n"
    )
    assert path.read_text() == "not a link"
    assert not os.path.exists(f"{path}.ctl")
