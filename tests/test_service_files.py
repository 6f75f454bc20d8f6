"""The service files in service/: a systemd unit that waits for READY=1 and has a watchdog, runs
unprivileged and hardened; udev rules that grant a group, never the world; and the daemon speaking
sd_notify for real (READY=1 after setup, WATCHDOG=1 from the loop, STOPPING=1)."""

from __future__ import annotations

import configparser
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

from tests.cli.test_daemon_e2e import rig_config
from tests.servo.conftest import Sim

ROOT = Path(__file__).resolve().parent.parent


def unit() -> configparser.ConfigParser:
    cp = configparser.ConfigParser(strict=False, interpolation=None)
    cp.optionxform = str  # keys as written (configparser lowercases them by default)
    cp.read(ROOT / "service" / "bridge.service")
    return cp


def test_unit_is_notify_with_a_watchdog_unprivileged_and_hardened() -> None:
    svc = unit()["Service"]
    assert svc["Type"] == "notify"
    assert svc["WatchdogSec"] == "2s"
    assert svc["ExecStart"].split()[1:3] == ["run", "--config"]
    assert svc["User"] == "bridge" and svc["User"] != "root"
    assert svc["NoNewPrivileges"] == "yes"
    assert svc["ProtectSystem"] == "strict"
    assert svc["DevicePolicy"] == "closed"
    assert svc["CapabilityBoundingSet"] == ""
    assert svc["RuntimeDirectory"] == "bridge"


def test_udev_rules_grant_a_group_never_the_world() -> None:
    rules = [
        ln
        for ln in (ROOT / "service" / "99-bridge.rules").read_text().splitlines()
        if ln and not ln.startswith("#")
    ]
    assert rules
    for line in rules:
        mode = re.search(r'MODE="(\d+)"', line)
        if mode:
            assert int(mode.group(1), 8) & 0o007 == 0, line
            assert 'GROUP="bridge"' in line, line
    assert any('ATTR{latency_timer}="1"' in ln and "ftdi_sio" in ln for ln in rules)
    assert any('SUBSYSTEM=="hidraw"' in ln for ln in rules)


def test_the_daemon_speaks_sd_notify(tmp_path: Path, sim: Sim) -> None:
    path = tmp_path / "notify.sock"
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    listener.bind(str(path))
    listener.settimeout(15.0)
    env = {"NOTIFY_SOCKET": str(path), "WATCHDOG_USEC": "200000", "PATH": "/usr/bin:/bin"}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "bridge",
            "run",
            "--config",
            str(rig_config(tmp_path, sim)),
            "--hid",
            "path:/dev/none",
            "--no-socket",
            "--duration",
            "1.0",
        ],
        env=env,
        stderr=subprocess.PIPE,
        text=True,
    )
    messages: list[str] = []
    t_ready = None
    try:
        while True:
            data = listener.recv(4096).decode()
            messages.append(data)
            if data.startswith("READY=1"):
                t_ready = time.monotonic()
            if data == "STOPPING=1":
                break
    finally:
        assert proc.wait(20) == 0, proc.stderr.read() if proc.stderr else ""
        listener.close()
    assert messages[0].startswith("READY=1"), messages
    watchdogs = messages.count("WATCHDOG=1")
    assert t_ready is not None
    assert 8 <= watchdogs <= 12  # every 100 ms (half of WATCHDOG_USEC) over the 1 s run
    assert messages[-1] == "STOPPING=1"
