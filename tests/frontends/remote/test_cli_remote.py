"""The remote commands' front ends: bad input is one line and exit 2 before anything opens; Zenoh missing
says how to install it; ``bridge --help`` stays light; a fleet watch needs no trackball."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from bridge.config import parse_config
from bridge.errors import InputError
from tests.cli_helpers import run_bridge as run

NO_BUS = "/nonexistent/dxl0"  # opening it would be exit 1: exit 2 shows nothing was opened


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@pytest.mark.parametrize(
    ("argv", "error"),
    [
        (["run", "--port", NO_BUS, "--remote", "site/*"], "argument --remote: 'site/*' has a wildcard"),
        (["run", "--port", NO_BUS, "--remote", "a//b"], "argument --remote: 'a//b' has an empty chunk"),
        (["run", "--port", NO_BUS, "--remote", "a#b"], "chunk 'a#b' may not contain"),
        (["run", "--port", NO_BUS, "--remote", "r", "--zenoh-listen", "7447"],
         "argument --zenoh-listen: '7447' is not a Zenoh endpoint"),
        (["run", "--port", NO_BUS, "--zenoh-connect", "tcp/1.2.3.4:5"],
         "--zenoh-connect and --zenoh-config need --remote"),
        (["run", "--port", NO_BUS, "--remote", "r", "--zenoh-config", "/nonexistent.json5"],
         "remote.zenoh_config: /nonexistent.json5: no such file"),
        (["run", "--port", NO_BUS, "--remote", "r", "--zenoh-config", "/dev/zero"],
         "remote.zenoh_config: /dev/zero: not a regular file"),
        (["operate", "--hid", "usage:mouse"], "the following arguments are required: --remote"),
        (["operate", "--remote", "r", "--hid", "bogus:1"], "bogus"),
        (["operate", "--remote", "r", "--client", "no spaces"], "argument --client: 'no spaces': a client"),
        (["ctl", "--remote", "r", "--socket", "/tmp/x", "state"], "give --socket or --remote, not both"),
        (["ctl", "--remote", "r/**/", "state"], "argument --remote: 'r/**/' has an empty chunk"),
    ],
)  # fmt: skip
def test_bad_input_is_one_line_and_exit_2(
    argv: list[str], error: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run(argv, capsys)
    assert code == 2, err
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and error in err


def test_a_bad_zenoh_config_file_names_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "z.json5"
    bad.write_text("{ mode: 'peer', nonsense: 1 }")
    code, _, err = run(["run", "--port", NO_BUS, "--remote", "r", "--zenoh-config", str(bad)], capsys)
    assert code == 2
    assert (
        err.startswith(f"bridge: error: remote.zenoh_config: {bad}: ") and "unknown field `nonsense`" in err
    )
    assert len(err.strip().splitlines()) == 1


def test_a_listen_endpoint_in_use_is_exit_1_after_checks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from bridge.config import RemoteConfig
    from bridge.frontends.remote.session import close_session, open_session, session_config

    port = free_port()
    holder = open_session(session_config(RemoteConfig(listen=[f"tcp/127.0.0.1:{port}"])))
    try:
        code, _, err = run(["operate", "--remote", "site/*", "--zenoh-listen", f"tcp/127.0.0.1:{port}",
                            "--duration", "0.2"], capsys)  # fmt: skip
    finally:
        close_session(holder)
    assert code == 1 and "cannot open the Zenoh session: " in err and "Address already in use" in err


@pytest.mark.parametrize(
    ("key", "value", "error"),
    [
        ("key", '"site/*"', "test.toml: remote.key: 'site/*' has a wildcard"),
        ("listen", '["7447"]', "test.toml: remote.listen[0]: '7447' is not a Zenoh endpoint"),
        ("mode", '"router"', "test.toml: remote.mode: the string 'router' is not one of peer, client"),
        ("heartbeat_s", "0.0", "test.toml: remote.heartbeat_s: 0.0 s is below the minimum 0.01 s"),
        ("client", '"a b"', "test.toml: remote.client: up to 64 letters"),
        ("keys", '"x"', "test.toml: remote.keys: unknown key (did you mean 'key'?)"),
    ],
)
def test_the_remote_table_is_checked(key: str, value: str, error: str) -> None:
    with pytest.raises(InputError) as exc:
        parse_config(f"[remote]\n{key} = {value}\n", "test.toml")
    assert str(exc.value).startswith(error)


def test_without_zenoh_the_commands_say_how_to_install_it(tmp_path: Path) -> None:
    code = (
        "import sys\n"
        "sys.modules['zenoh'] = None  # as if eclipse-zenoh were not installed\n"
        "from bridge.cli import main\n"
        "raise SystemExit(main(sys.argv[1:]))\n"
    )
    for argv in (
        ["run", "--port", NO_BUS, "--remote", "r"],
        ["operate", "--remote", "r", "--hid", "usage:mouse"],
        ["ctl", "--remote", "r", "state"],
    ):
        p = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, check=False)
        assert p.returncode == 2, p.stderr
        assert p.stderr.strip().splitlines() == [
            "bridge: error: remote operation needs Zenoh (the eclipse-zenoh package), an optional extra: "
            "install it with `uv sync --extra remote` (or, from the checkout, `pip install '.[remote]'`)"
        ]


def test_help_does_not_import_zenoh() -> None:
    code = (
        "import sys\n"
        "from bridge.cli import main\n"
        "for argv in (['--help'], ['operate', '--help'], ['run', '--help'], ['ctl', '--help']):\n"
        "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
        "print('ZENOH=' + ','.join(sorted(m for m in sys.modules if m.split('.')[0] == 'zenoh')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.splitlines()[-1] == "ZENOH="


def test_ctl_with_no_rig_is_exit_1(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["ctl", "--remote", "nobody/here", "--zenoh-connect", f"tcp/127.0.0.1:{free_port()}",
                          "state"], capsys)  # fmt: skip
    assert code == 1 and out == ""
    assert err.strip() == (
        "bridge: error: nobody/here: no rig answers "
        "(is `bridge run --remote nobody/here` running and reachable?)"
    )


def test_watching_a_fleet_opens_no_trackball(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    summary = tmp_path / "op.json"
    argv = ["operate", "--remote", "site/**", "--hid", "path:/dev/nonexistent", "--duration", "0.3",
            "--zenoh-connect", f"tcp/127.0.0.1:{free_port()}", "--summary", str(summary)]  # fmt: skip
    code, out, err = run(argv, capsys)
    assert code == 0, err
    assert "bridge operate: watching site/**" in err
    s = json.loads(summary.read_text())
    assert s["steer"] == [] and s["watch"] == ["site/**"] and s["batches"] == 0 and s["rigs"] == {}
    assert out.strip().splitlines()[0] == "no telemetry yet"


def test_operate_stops_on_sigterm_with_exit_0(tmp_path: Path) -> None:
    import signal

    summary = tmp_path / "op.json"
    p = subprocess.Popen(
        [sys.executable, "-m", "bridge", "operate", "--remote", "site/*", "--summary", str(summary)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert p.stderr is not None
    assert p.stderr.readline().strip() == "bridge operate: watching site/*"
    p.send_signal(signal.SIGTERM)
    assert p.wait(5.0) == 0
    assert json.loads(summary.read_text())["stop"] == "SIGTERM"
