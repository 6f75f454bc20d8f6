"""``bridge run --mavlink URL``: a bad URL (or ``mavlink.url``) is exit 2 naming it, a link that cannot be
opened exit 1 before anything moves, a signing passphrase file that cannot be read exit 2 naming it,
pymavlink missing exit 2 with the line that installs it; ``--print-config`` shows the URL. (SIGTERM's
exit 0 is checked by every rig of the other tests.)"""

from __future__ import annotations

import socket
import sys
from pathlib import Path

import pytest

from tests.cli_helpers import run_bridge


def rig(tmp_path: Path, extra: str = "") -> Path:
    path = tmp_path / "rig.toml"
    path.write_text(f'[bus]\nport = "{tmp_path / "no-bus"}"\n{extra}')
    return path


def run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], *argv: str, extra: str = ""
) -> tuple[int, str, str]:
    return run_bridge(["run", "--config", str(rig(tmp_path, extra)), "--no-socket", *argv], capsys)


@pytest.mark.parametrize("url", ["udp:127.0.0.1:14550", "tcp:host", "udpin:[::1]:14550", "/dev/ttyUSB0,fast"])
def test_a_bad_url_is_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], url: str) -> None:
    code, _, err = run(tmp_path, capsys, "--mavlink", url)
    assert code == 2
    assert err.startswith(f"bridge: error: --mavlink: {url!r}: ") and err.count("\n") == 1, err


def test_a_bad_url_in_the_config_names_the_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(tmp_path, capsys, extra='[mavlink]\nurl = "udpin:14550"\n')
    assert code == 2 and f"{tmp_path / 'rig.toml'}: mavlink.url: 'udpin:14550': needs HOST:PORT" in err


def test_a_link_that_cannot_be_opened_is_exit_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))  # bound, not listening: refused
        port = probe.getsockname()[1]
        code, _, err = run(tmp_path, capsys, "--mavlink", f"tcp:127.0.0.1:{port}")
    assert code == 1
    assert f"--mavlink tcp:127.0.0.1:{port}: cannot connect" in err and err.count("\n") == 1, err


def test_the_signing_file_is_checked_first(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(tmp_path, capsys, "--mavlink", "udpin:127.0.0.1:0",
                       extra='[mavlink]\nsigning_key_file = "missing.key"\n')  # fmt: skip
    assert code == 2 and f"mavlink.signing_key_file: {tmp_path / 'missing.key'}: " in err, err
    (tmp_path / "empty.key").write_text("\n")
    code, _, err = run(tmp_path, capsys, "--mavlink", "udpin:127.0.0.1:0",
                       extra='[mavlink]\nsigning_key_file = "empty.key"\n')  # fmt: skip
    assert code == 2 and "the signing passphrase file is empty" in err, err


def test_print_config_shows_the_url(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(tmp_path, capsys, "--mavlink", "udpout:192.168.1.10:14550", "--print-config")
    assert code == 0
    table = out[out.index("[mavlink]") :]
    assert 'url = "udpout:192.168.1.10:14550"' in table.splitlines()[1:3]


def test_without_pymavlink_the_error_says_how_to_install_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    for name in [m for m in sys.modules if m == "pymavlink" or m.startswith("pymavlink.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "pymavlink", None)  # import pymavlink: ImportError
    code, _, err = run(tmp_path, capsys, "--mavlink", "udpin:127.0.0.1:14550")
    assert code == 2 and "uv sync --extra mavlink" in err
