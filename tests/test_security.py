"""Claims of docs/SECURITY.md that no other test holds: the daemon opens no network socket unless asked,
the control socket is only served in a directory no other user controls, and configs, keyframes,
recordings and descriptors are read as data (no code of this project evaluates or unpickles anything).

Elsewhere: the socket's mode and peer check (tests/frontends/socket/test_control_socket.py), the service files
(tests/test_service_files.py), bounded sizes and the bad-input corpus (tests/bad_input/), fuzzing
(tests/fuzz/).
"""

from __future__ import annotations

import ast
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bridge.clock import SystemClock
from bridge.config import Config
from bridge.daemon.commands.service import CommandService
from bridge.daemon.inbox import Inbox
from bridge.daemon.prepare import InlinePreparer
from bridge.frontends.socket.server import ControlSocketError, ControlSocketServer
from tests.servo.conftest import Sim

ROOT = Path(__file__).resolve().parent.parent


def test_no_network_front_end_is_on_by_default() -> None:
    cfg = Config()
    assert cfg.web.bind == "" and cfg.remote.key == ""
    assert cfg.socket.mode & 0o007 == 0


def _inet_inodes() -> set[str]:
    inodes = set()
    for name in ("tcp", "tcp6", "udp", "udp6", "raw", "raw6"):
        table = Path("/proc/net") / name
        if table.exists():
            for line in table.read_text().splitlines()[1:]:
                inodes.add(line.split()[9])
    return inodes


def test_bridge_run_opens_no_network_socket(tmp_path: Path, sim: Sim) -> None:
    cfg = tmp_path / "rig.toml"
    cfg.write_text(f'[bus]\nport = "{sim.path}"\nusb_latency_ms = 10.0\n')
    sock = tmp_path / "ctl.sock"
    argv = ["run", "--config", str(cfg), "--socket", str(sock), "--hid", "path:/dev/none"]
    proc = subprocess.Popen([sys.executable, "-m", "bridge", *argv], stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30.0
        while not sock.exists():
            assert proc.poll() is None and time.monotonic() < deadline, "bridge run did not start"
            time.sleep(0.05)
        sockets = set()
        for fd in Path(f"/proc/{proc.pid}/fd").iterdir():
            target = os.readlink(fd)
            if target.startswith("socket:["):
                sockets.add(target[len("socket:[") : -1])
        assert sockets, "the control socket at least"
        assert not sockets & _inet_inodes()  # only Unix sockets (the control socket, its clients)
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0


def _server(path: Path) -> ControlSocketServer:
    service = CommandService(Inbox(), SystemClock(), lease_ttl=5.0, preparer=InlinePreparer())
    return ControlSocketServer(path, service, mode=0o660)


def test_the_socket_is_not_served_in_a_directory_every_user_may_write(tmp_path: Path) -> None:
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)  # another user could replace the socket, or make the directory set-group-ID
    with pytest.raises(ControlSocketError, match="every user may write to it; not serving a socket in it"):
        _server(shared / "control.sock").start()
    assert not (shared / "control.sock").exists()
    shared.chmod(0o1777)  # sticky, as /tmp: nobody can remove or rename the daemon's socket
    server = _server(shared / "control.sock")
    server.start()
    try:
        assert stat.S_IMODE((shared / "control.sock").stat().st_mode) == 0o660
    finally:
        server.close()


def test_the_socket_is_not_served_in_a_directory_of_another_user(tmp_path: Path) -> None:
    # /tmp/bridge-UID, the fallback without XDG_RUNTIME_DIR, is a name any local user can create first,
    # set-group-ID with a group of theirs: the socket file would take that group, and the peer check
    # would let its members steer.
    theirs = tmp_path / "bridge-1000"
    theirs.mkdir(mode=0o2770)
    if os.getuid() == 0:
        os.chown(theirs, 65534, 65534)
        with pytest.raises(ControlSocketError, match=r"owned by another user \(uid 65534\)"):
            _server(theirs / "control.sock").start()
    else:  # without root, a directory of another user is what this user cannot create: / is root's
        assert Path("/").stat().st_uid == 0
        with pytest.raises(ControlSocketError, match="cannot serve the control socket"):
            _server(Path("/control.sock")).start()
    assert not (theirs / "control.sock").exists()


def test_files_are_data_never_code() -> None:
    # Configs are TOML (tomllib), keyframes CSV/JSON, recordings and descriptors text or bytes; nothing
    # in the project evaluates, executes or unpickles what it reads, and no subprocess runs a shell.
    # The one pickle is the daemon talking to its own preparer process (bridge/daemon/prepare/frames.py)
    # over that child's anonymous pipes, which nothing else can write to: it carries the jobs and their
    # results (docs/SECURITY.md), never bytes from a file or a socket.
    forbidden_calls = {"eval", "exec", "compile", "__import__"}
    forbidden_modules = {"pickle", "marshal", "shelve", "yaml", "dill"}
    private_pipe = ROOT / "bridge" / "daemon" / "prepare" / "frames.py"
    for path in [*(ROOT / "bridge").rglob("*.py"), *(ROOT / "firmware-sim" / "firmware_sim").rglob("*.py")]:
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                assert node.func.id not in forbidden_calls, f"{path}:{node.lineno}: {node.func.id}()"
            if isinstance(node, ast.Call):
                for kw in node.keywords:
                    shell = kw.arg == "shell" and isinstance(kw.value, ast.Constant) and kw.value.value
                    assert not shell, f"{path}:{node.lineno}: shell=True"
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                for name in names:
                    if path == private_pipe and name == "pickle":
                        continue
                    assert name.split(".")[0] not in forbidden_modules, f"{path}:{node.lineno}: import {name}"
