"""PtyLink: the symlinked pseudo-terminal, its life cycle, raw bytes, reopen and the host's baud."""

from __future__ import annotations

import errno
import os
import select
import signal
import subprocess
import sys
import tty
from pathlib import Path

import pytest
import serial
from firmware_sim.dxl.pty_link import PtyLink, speed_of
from firmware_sim.errors import SimInputError


def read_master(link: PtyLink, n: int, timeout: float = 2.0) -> bytes:
    out = b""
    while len(out) < n:
        ready, _, _ = select.select([link.fileno()], [], [], timeout)
        assert ready, f"only {out!r} of {n} bytes arrived"
        out += link.read()
    return out


def test_open_publishes_a_symlink_to_the_slave_and_close_removes_it(tmp_path: Path) -> None:
    path = tmp_path / "dxl"
    link = PtyLink(path)
    link.open()
    assert path.is_symlink()
    assert os.readlink(path) == link.device
    assert link.device.startswith("/dev/pts/")
    link.close()
    assert not os.path.lexists(path)
    assert not link.is_open


def test_a_stale_symlink_is_replaced(tmp_path: Path) -> None:
    path = tmp_path / "dxl"
    os.symlink("/dev/pts/999999", path)  # what a killed simulator leaves behind
    with PtyLink(path) as link:
        assert os.readlink(path) == link.device
    assert not os.path.lexists(path)


def test_a_path_that_is_not_a_symlink_is_refused_and_left_alone(tmp_path: Path) -> None:
    path = tmp_path / "dxl"
    path.write_text("keep me")
    with pytest.raises(SimInputError) as err:
        PtyLink(path).open()
    assert str(err.value) == f"{path}: exists and is not a symlink; refusing to replace it"
    assert path.read_text() == "keep me"


def test_a_missing_directory_is_a_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "nope" / "dxl"
    with pytest.raises(SimInputError) as err:
        PtyLink(path).open()
    assert str(err.value) == f"{path}: directory {path.parent} does not exist"


def test_close_leaves_a_path_that_now_points_elsewhere(tmp_path: Path) -> None:
    path = tmp_path / "dxl"
    first = PtyLink(path)
    first.open()
    second = PtyLink(path)  # a new simulator took the path over
    second.open()
    first.close()
    assert os.readlink(path) == second.device
    second.close()
    assert not os.path.lexists(path)


def test_bytes_pass_raw_in_both_directions_without_echo(tmp_path: Path) -> None:
    every_byte = bytes(range(256))
    with PtyLink(tmp_path / "dxl") as link, serial.Serial(str(link.path), 57600, timeout=2.0) as host:
        host.write(every_byte)
        assert read_master(link, 256) == every_byte
        assert link.write(every_byte) == 256
        assert host.read(256) == every_byte
        host.timeout = 0
        assert host.read(10) == b""  # nothing echoed back


def test_read_returns_nothing_when_no_bytes_are_pending(tmp_path: Path) -> None:
    with PtyLink(tmp_path / "dxl") as link:
        assert link.read() == b""


def test_without_a_held_slave_the_master_hangs_up_when_the_host_closes() -> None:
    # The fact the link works around: a bare pty whose slave nobody holds reports POLLHUP and EIO.
    master, slave = os.openpty()
    os.close(slave)
    os.set_blocking(master, False)
    try:
        poller = select.poll()
        poller.register(master, select.POLLIN)
        assert poller.poll(0) == [(master, select.POLLHUP)]
        with pytest.raises(OSError) as err:
            os.read(master, 10)
        assert err.value.errno == errno.EIO
    finally:
        os.close(master)


def test_the_host_can_close_and_reopen_and_the_idle_master_stays_quiet(tmp_path: Path) -> None:
    with PtyLink(tmp_path / "dxl") as link:
        poller = select.poll()
        poller.register(link.fileno(), select.POLLIN)
        for round_ in range(3):
            with serial.Serial(str(link.path), 57600, timeout=2.0) as host:
                host.write(bytes([round_, 0xFF]))
                assert read_master(link, 2) == bytes([round_, 0xFF])
                link.write(b"\x55" * 3)
                assert host.read(3) == b"\x55" * 3
            assert poller.poll(0) == []  # no POLLHUP while the host has the port closed


@pytest.mark.parametrize("baud", [9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000])
def test_host_baud_is_what_the_host_set_on_the_terminal(tmp_path: Path, baud: int) -> None:
    with PtyLink(tmp_path / "dxl") as link, serial.Serial(str(link.path), 57600) as host:
        assert link.host_baud() == 57600
        host.baudrate = baud  # 4.5 Mbit/s is not a B-constant: pyserial sets it with BOTHER
        assert link.host_baud() == baud


def test_host_baud_is_none_when_closed_and_speed_of_rejects_unknown_codes(tmp_path: Path) -> None:
    assert PtyLink(tmp_path / "dxl").host_baud() is None
    assert speed_of(0o010000) is None


def test_a_new_pty_starts_at_the_servos_baud_and_a_host_may_change_it(tmp_path: Path) -> None:
    with PtyLink(tmp_path / "dxl", initial_baud=1_000_000) as link:
        assert (
            link.host_baud() == 1_000_000
        )  # a host that never configures the line talks at the servos' rate
        with serial.Serial(str(link.path), 57600):
            assert link.host_baud() == 57600
    with PtyLink(tmp_path / "dxl") as link:
        assert link.host_baud() == 38400  # Linux's default for a new pty


def test_a_raw_host_that_sets_no_baud_is_answered_by_the_cli_simulator(tmp_path: Path) -> None:
    path = tmp_path / "dxl0"
    proc = subprocess.Popen(
        [str(Path(sys.executable).with_name("firmware-sim")), "dxl", "--ids", "1", "--link", str(path)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], 20.0)
        assert ready and proc.stdout.readline().startswith("ready")
        fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
        try:
            tty.setraw(fd)  # raw mode only: the speed stays what the simulator set (57600, its default)
            os.write(fd, bytes.fromhex("ff ff fd 00 01 03 00 01 19 4e"))  # ping ID 1 (e-manual)
            reply = b""
            while len(reply) < 14:
                ready, _, _ = select.select([fd], [], [], 5.0)
                assert ready, f"no reply, got {reply.hex(' ')}"
                reply += os.read(fd, 64)
            assert reply[:9] == bytes.fromhex("ff ff fd 00 01 07 00 55 00")
            assert int.from_bytes(reply[9:11], "little") == 1060  # XL430-W250
        finally:
            os.close(fd)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(10.0)
