"""Every front end, attacked with bad input: exactly one line on stderr, exit code 2, nothing written.

Commands run in-process through their ``main()`` (argparse errors are caught as ``SystemExit``); only the
broken-pipe checks need a real process. Each case snapshots the working directory before and after, so a
partial CSV, a temporary file, a symlink, a socket or a half-built testbed left behind fails the test.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest
from firmware_sim import cli as sim_cli
from firmware_sim.dxl.server import BusServer

from bridge import cli as bridge_cli
from bridge.cli import hid_live
from bridge.hid.fake import FakeClock, FakeDeviceSpec, FakeHidBackend
from tests.cli_helpers import run

ROOT = Path(__file__).resolve().parent.parent
DESCRIPTORS = ROOT / "tests" / "data" / "hid-descriptors"
PLOOPY = DESCRIPTORS / "qmk_ploopy_default_8bit.txt"  # no report IDs, 5-byte reports
HIDPP = DESCRIPTORS / "logitech_dj_paired_mouse_mse_plus_hidpp.txt"  # report IDs 0x02 (pointer), 0x10, ...
TOUR = ROOT / "configs" / "tours" / "survey.csv"

GOOD_CSV = "t,qw,qx,qy,qz\n0,1,0,0,0\n1,0.7071067811865476,0,0,0.7071067811865476\n"
MOUSE_HEX = (
    "05 01 09 02 a1 01 09 01 a1 00 05 09 19 01 29 03 15 00 25 01 95 03 75 01 81 02 95 01 75 05 81 03 "
    "05 01 09 30 09 31 15 81 25 7f 75 08 95 02 81 06 c0 c0\n"
)
KEYBOARD_HEX = "05 01 09 06 a1 01 05 07 19 e0 29 e7 15 00 25 01 75 01 95 08 81 02 c0\n"


def tree(root: Path) -> dict[str, bytes | str]:
    """Every entry under ``root``: file contents, symlink targets, 'dir' / 'socket' markers."""
    out: dict[str, bytes | str] = {}
    for p in sorted(root.rglob("*")):
        key = str(p.relative_to(root))
        if p.is_symlink():
            out[key] = "-> " + os.readlink(p)
        elif p.is_socket():
            out[key] = "socket"
        elif p.is_fifo():
            out[key] = "fifo"
        elif p.is_dir():
            out[key] = "dir"
        else:
            out[key] = p.read_bytes()
    return out


def assert_one_line_error(err: str, prefix: str) -> None:
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert err.startswith(prefix), err
    assert "Traceback" not in err


KNOWN_FILES = (
    "empty.csv", "header.csv", "binary.csv", "nan.csv", "good.csv", "mouse.txt", "keyboard.txt",
    "garbage.txt", "odd.txt", "truncated.txt", "ok.jsonl", "state.json",
)  # fmt: skip


@pytest.fixture
def work(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A working directory with one file of each kind of bad input."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("x")
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "header.csv").write_text("t,qw,qx,qy,qz\n")
    (tmp_path / "binary.csv").write_bytes(b"\x7fELF\x02\x01\x01\x00\xff\xfe\x00\x00")
    (tmp_path / "nan.csv").write_text("t,qw,qx,qy,qz\n0,1,0,0,0\n1,nan,0,0,0\n")
    (tmp_path / "good.csv").write_text(GOOD_CSV)
    (tmp_path / "mouse.txt").write_text(MOUSE_HEX)
    (tmp_path / "keyboard.txt").write_text(KEYBOARD_HEX)
    (tmp_path / "garbage.txt").write_text("zz yy\n")
    (tmp_path / "odd.txt").write_text("05 01 0\n")
    (tmp_path / "truncated.txt").write_text(MOUSE_HEX.split(" 29 03")[0] + "\n")
    (tmp_path / "ok.jsonl").write_text('{"t": 0, "dx": 1}\n')
    (tmp_path / "state.json").write_text("{not json")
    return tmp_path


# -- bridge replay ----------------------------------------------------------------------------------------

KEYFRAME_TEXT_CASES = [
    (
        "k.jsonl",
        '{"t": 0, "q": [1, 0, 0, 0], "pan_deg": 5, "tilt_deg": 0}\n',
        "bridge: error: k.jsonl:1: give q or pan_deg and tilt_deg, not both",
    ),
    (
        "k.csv",
        "t,qw,qx,qy,qz,pan_deg\n0,1,0,0,0,5\n",
        "bridge: error: k.csv:1: the header has both quaternion and pan/tilt columns; keep one form",
    ),
    (
        "k.csv",
        "t,qw,qx,qy,qz,QW\n0,1,0,0,0,1\n",
        "bridge: error: k.csv:1: column 'qw' appears twice in the header",
    ),
    (
        "k.csv",
        "t,qw,qx,qy,qz\n-1e308,1,0,0,0\n1e308,1,0,0,0\n",
        "bridge: error: k.csv: the keyframe times span more seconds than a float holds",
    ),
    ("k.csv", "t,qw,qx,qy,qz\n0,1,0,0,0\n0,1,0,0,0\n", "bridge: error: k.csv:3: time 0 does not increase"),
    (
        "k.csv",
        "t,qw,qx,qy,qz\n0,0,0,0,0\n",
        "bridge: error: k.csv:2: the quaternion [0.0, 0.0, 0.0, 0.0] is zero",
    ),
    ("k.jsonl", '{"t": 0, "q": [1, 0, 0]}\n', "bridge: error: k.jsonl:1: q must be a list of 4 numbers"),
    ("k.jsonl", '{"t": 0, "q": [true, 0, 0, 0]}\n', "bridge: error: k.jsonl:1: q[0] is not a number: true"),
    (
        "k.jsonl",
        '{"t": 1e400, "q": [1, 0, 0, 0]}\n',
        "bridge: error: k.jsonl:1: t is not a finite number: inf",
    ),
]


@pytest.mark.parametrize(("name", "text", "prefix"), KEYFRAME_TEXT_CASES)
def test_replay_bad_keyframes(
    work: Path, name: str, text: str, prefix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    (work / name).write_text(text)
    before = tree(work)
    code, out, err = run(bridge_cli.main, ["replay", "--dry-run", name, "-o", "out.csv"], capsys)
    assert (code, out) == (2, "")
    assert_one_line_error(err, prefix)
    assert tree(work) == before


REPLAY_CASES = [
    (["nofile.csv"], "bridge: error: nofile.csv: no such file"),
    (["adir"], "bridge: error: adir: is a directory, not a keyframe file"),
    (["binary.csv"], "bridge: error: binary.csv: not a UTF-8 text file"),
    (["empty.csv"], "bridge: error: empty.csv: empty file"),
    (["header.csv"], "bridge: error: header.csv: no keyframes"),
    (["nan.csv"], "bridge: error: nan.csv:3: qw is not a finite number: 'nan'"),
    (["/dev/zero"], "bridge: error: /dev/zero: larger than 64 MiB, not a keyframe file"),
    (["good.csv", "--rate", "nan"], "bridge replay: error: argument --rate: must be a positive number of Hz"),
    (["good.csv", "--rate", "inf"], "bridge replay: error: argument --rate: must be a positive number of Hz"),
    (["good.csv", "--rate", "-1"], "bridge replay: error: argument --rate: must be a positive number of Hz"),
    (["good.csv", "--rate", "0"], "bridge replay: error: argument --rate: must be a positive number of Hz"),
    (["good.csv", "--rate", "fast"], "bridge replay: error: argument --rate: not a number: 'fast'"),
    (["good.csv", "--rate", "1e308"], "bridge: error: --rate: 1e+308 Hz over 1 s is 1e+308 samples"),
    (["good.csv", "--interp", "cubic"], "bridge replay: error: argument --interp: invalid choice: 'cubic'"),
    (["good.csv", "--bogus"], "bridge replay: error: unrecognized arguments: --bogus"),
    (
        ["good.csv", "-o", "missing/out.csv"],
        "bridge: error: --output missing/out.csv: directory missing does not",
    ),
    (["good.csv", "-o", "adir"], "bridge: error: --output adir: is a directory"),
    (
        ["good.csv", "-o", "afile/out.csv"],
        "bridge: error: --output afile/out.csv: directory afile is not a dir",
    ),
    (
        ["good.csv", "--plot", "missing/p.png"],
        "bridge: error: --plot missing/p.png: directory missing does not",
    ),
    # the plot path is checked before anything is written, so the CSV is not written either
    (["good.csv", "-o", "out.csv", "--plot", "adir"], "bridge: error: --plot adir: is a directory"),
]


@pytest.mark.parametrize(("args", "prefix"), REPLAY_CASES)
def test_replay_bad_input(
    work: Path, args: list[str], prefix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    before = tree(work)
    code, out, err = run(bridge_cli.main, ["replay", "--dry-run", *args], capsys)
    assert (code, out) == (2, "")
    assert_one_line_error(err, prefix)
    assert tree(work) == before


def test_replay_without_dry_run_moves_nothing(work: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(bridge_cli.main, ["replay", "good.csv", "-o", "out.csv"], capsys)
    assert (code, out) == (2, "")
    assert_one_line_error(err, "bridge: error: --output: only for --dry-run")
    assert not (work / "out.csv").exists()


def test_replay_a_failing_plot_leaves_no_csv(
    work: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("matplotlib")
    import bridge.cli.plot

    def no_space(*_args: object, **_kwargs: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(bridge.cli.plot, "plot_tour", no_space)
    before = tree(work)
    code, out, err = run(bridge_cli.main, ["replay", "good.csv", "--dry-run", "--plot", "p.png"], capsys)
    assert (code, out) == (2, "")  # nothing on stdout either: the plot comes first
    assert err == "bridge: error: --plot p.png: cannot write: No space left on device\n"
    assert tree(work) == before


def test_replay_ctrl_c_mid_write_leaves_no_partial_csv(
    work: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from bridge.cli import replay

    real = replay.write_csv

    def interrupted(samples: Any, fh: Any) -> None:
        real(samples, fh)
        raise KeyboardInterrupt

    monkeypatch.setattr(replay, "write_csv", interrupted)
    (work / "out.csv").write_text("the previous run\n")
    before = tree(work)
    code, out, err = run(bridge_cli.main, ["replay", "good.csv", "--dry-run", "-o", "out.csv"], capsys)
    assert (code, out, err) == (130, "", "")
    assert tree(work) == before  # the old file is intact and no temporary file is left


def test_replay_writes_into_a_fifo_without_replacing_it(
    work: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo = work / "pipe"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    try:
        code, out, err = run(
            bridge_cli.main, ["replay", "good.csv", "--dry-run", "--rate", "1", "-o", "pipe"], capsys
        )
    finally:
        if reader.is_alive():  # unblock the reader if nothing opened the FIFO for writing
            os.close(os.open(fifo, os.O_WRONLY))
        reader.join(timeout=10)
    assert (code, out, err) == (0, "", "")
    assert fifo.is_fifo()  # not replaced by a regular file (nor would /dev/null be)
    assert got[0].decode().splitlines()[0] == "t,qw,qx,qy,qz,pan_deg,tilt_deg"
    assert len(got[0].decode().splitlines()) == 3
    assert sorted(tree(work)) == sorted(["adir", "afile", *KNOWN_FILES, "pipe"])


def test_replay_writes_exactly_the_named_files(work: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    argv = ["replay", "good.csv", "--dry-run", "--rate", "2", "-o", "out.csv", "--plot", "plot"]
    code, out, err = run(bridge_cli.main, argv, capsys)
    assert (code, out, err) == (0, "", "")
    new = set(tree(work)) - {"adir", "afile"}
    assert {"out.csv", "plot"} <= new and not any(n.startswith(".") for n in new)  # no ".png" appended
    assert (work / "plot").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (work / "out.csv").read_text().splitlines()[0] == "t,qw,qx,qy,qz,pan_deg,tilt_deg"
    assert len((work / "out.csv").read_text().splitlines()) == 4  # header + t = 0, 0.5, 1


# -- bridge hid describe / decode -------------------------------------------------------------------------

DESCRIBE_CASES = [
    ("nofile.txt", "bridge: error: nofile.txt: cannot read descriptor file: No such file or directory"),
    ("adir", "bridge: error: adir: cannot read descriptor file: Is a directory"),
    ("empty.csv", "bridge: error: empty.csv: the file is empty"),
    ("garbage.txt", "bridge: error: garbage.txt:1: 'zz' is not a hex byte"),
    ("odd.txt", "bridge: error: odd.txt:1: '0' is not a hex byte"),
    ("keyboard.txt", "bridge: error: keyboard.txt: no mouse collection (usage page 0x01, usage 0x02)"),
    ("truncated.txt", "bridge: error: truncated.txt:1: byte 8: Collection is never closed"),
    ("/dev/zero", "bridge: error: /dev/zero: larger than 1024 KiB, not a report descriptor"),
]


@pytest.mark.parametrize(("descriptor", "prefix"), DESCRIBE_CASES)
@pytest.mark.parametrize("command", [["describe"], ["describe", "--json"], ["decode"]])
def test_hid_bad_descriptor(
    work: Path, command: list[str], descriptor: str, prefix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    reports = ["00 00 00"] if command == ["decode"] else []
    before = tree(work)
    code, out, err = run(bridge_cli.main, ["hid", *command, "--descriptor", descriptor, *reports], capsys)
    assert (code, out) == (2, "")
    assert_one_line_error(err, prefix)
    assert tree(work) == before


DECODE_CASES = [
    ("mouse.txt", ["00 00 00", "zz"], "bridge: error: report 2 ('zz'): not hex bytes: 'zz' is not hex"),
    ("mouse.txt", ["000"], "bridge: error: report 1 ('000'): not hex bytes: '000' has an odd number of hex"),
    ("mouse.txt", [""], "bridge: error: report 1 (''): not hex bytes: no bytes"),
    ("mouse.txt", ["0x100"], "bridge: error: report 1 ('0x100'): not hex bytes: '0x100' has an odd number"),
    ("mouse.txt", ["00 00"], "bridge: error: report 1 (00 00): report is 3 bytes, got only 2"),
    (str(PLOOPY), ["00 00 00 00"], "bridge: error: report 1 (00 00 00 00): report is 5 bytes, got only 4"),
    (
        str(HIDPP),
        ["77 00 00 00 00 00 00 00"],
        "bridge: error: report 1 (77 00 00 00 00 00 00 00): unknown report",
    ),
    (
        str(HIDPP),
        ["10 00 00 00 00 00 00"],
        "bridge: error: report 1 (10 00 00 00 00 00 00): report ID 0x10 is not",
    ),
]


@pytest.mark.parametrize(("descriptor", "reports", "prefix"), DECODE_CASES)
def test_hid_decode_bad_reports_print_nothing(
    work: Path, descriptor: str, reports: list[str], prefix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run(bridge_cli.main, ["hid", "decode", "--descriptor", descriptor, *reports], capsys)
    assert (code, out) == (2, "")  # every report is checked before the first is printed
    assert_one_line_error(err, prefix)


@pytest.mark.parametrize(
    ("argv", "prefix"),
    [
        (["hid"], "bridge hid: error: the following arguments are required: HID_COMMAND"),
        (["hid", "bogus"], "bridge hid: error: argument HID_COMMAND: invalid choice: 'bogus'"),
        (["hid", "decode", "--descriptor", "mouse.txt"], "bridge hid decode: error: the following arguments"),
        (
            ["hid", "describe"],
            "bridge hid describe: error: the following arguments are required: --descriptor",
        ),
        (
            ["hid", "describe", "--descriptor", "mouse.txt", "--quirks", "zz"],
            "bridge: error: --quirks: 'zz' is",
        ),
        (
            ["hid", "decode", "--descriptor", "mouse.txt", "00 00 00", "--x"],
            "bridge hid decode: error: unrecog",
        ),
        (["devices", "--bogus"], "bridge devices: error: unrecognized arguments: --bogus"),
    ],
)
def test_bridge_argument_errors_are_one_line(
    work: Path, argv: list[str], prefix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run(bridge_cli.main, argv, capsys)
    assert (code, out) == (2, "")
    assert_one_line_error(err, prefix)


# -- bridge hid monitor / record (fake hidraw backend) ----------------------------------------------------

NANO = bytes.fromhex(
    "05010902a10185020901a1000509190129101500250195107501810205011601f826ff07750c95020930093181061581"
    "257f7508950109388106050c0a380295018106c0c0"
)


@pytest.fixture
def backend(monkeypatch: pytest.MonkeyPatch) -> FakeHidBackend:
    clock = FakeClock(50.0)
    b = FakeHidBackend(clock)
    monkeypatch.setattr(hid_live, "_backend", lambda: b)
    monkeypatch.setattr(hid_live, "_clock", lambda: clock)
    return b


def nano_spec() -> FakeDeviceSpec:
    return FakeDeviceSpec(NANO, 0x046D, 0xC534, "USB Receiver", "Logitech", "R1", interface=1)


@pytest.mark.parametrize("command", [["monitor"], ["record", "out.hid"]])
@pytest.mark.parametrize(
    ("options", "prefix"),
    [
        (["--device", ""], "bridge: error: device selector '': empty selector"),
        (["--device", "serial:"], "bridge: error: device selector 'serial:': nothing after serial:"),
        (
            ["--device", "046d:"],
            "bridge: error: device selector '046d:': product ID '' is not 1-4 hex digits",
        ),
        (["--device", "12345:1"], "bridge: error: device selector '12345:1': unknown selector kind '12345'"),
        (["--device", "usage:zz"], "bridge: error: device selector 'usage:zz': usage must be mouse, pointer"),
        (["--count", "0"], "bridge: error: --count 0: must be > 0"),
        (["--duration", "nan"], "bridge: error: --duration nan: must be > 0 seconds"),
        (["--duration", "soon"], "bridge hid {}: error: argument --duration: invalid float value: 'soon'"),
    ],
)
def test_hid_live_bad_arguments(
    work: Path,
    backend: FakeHidBackend,
    command: list[str],
    options: list[str],
    prefix: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = backend.add_device(nano_spec())
    before = tree(work)
    code, out, err = run(bridge_cli.main, ["hid", *command, *options], capsys)
    assert (code, out) == (2, "")
    assert_one_line_error(err, prefix.format(command[0]))
    assert tree(work) == before
    assert backend.open_handles(path) == 0


@pytest.mark.parametrize(
    ("out_path", "prefix"),
    [
        ("missing/out.hid", "bridge: error: OUT missing/out.hid: directory missing does not exist"),
        ("adir", "bridge: error: OUT adir: is a directory"),
        ("afile/out.hid", "bridge: error: OUT afile/out.hid: directory afile is not a directory"),
    ],
)
def test_record_to_a_bad_path_is_bad_input_even_without_a_device(
    work: Path, backend: FakeHidBackend, out_path: str, prefix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    before = tree(work)
    code, out, err = run(bridge_cli.main, ["hid", "record", out_path], capsys)
    assert (code, out) == (2, "")
    assert_one_line_error(err, prefix)
    assert tree(work) == before


@pytest.mark.parametrize("command", [["monitor"], ["record", "out.hid"]])
def test_no_device_is_exit_1_in_one_line_and_creates_nothing(
    work: Path, backend: FakeHidBackend, command: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    before = tree(work)
    code, out, err = run(bridge_cli.main, ["hid", *command, "--device", "047d:2041"], capsys)
    assert (code, out) == (1, "")
    assert (
        err == "bridge: error: no HID device matches 047d:2041 ('bridge devices' lists the connected ones)\n"
    )
    assert tree(work) == before


def _interrupt() -> None:
    raise KeyboardInterrupt


def test_monitor_ctrl_c_is_exit_130_without_traceback(
    work: Path, backend: FakeHidBackend, capsys: pytest.CaptureFixture[str]
) -> None:
    path = backend.add_device(nano_spec())
    backend.schedule(path, 50.1, bytes([2, 0, 0, 3, 0, 0, 0, 0]))
    backend.call_at(50.3, _interrupt)
    code, out, err = run(bridge_cli.main, ["hid", "monitor", "--json"], capsys)
    assert code == 130
    assert out == '{"t": 0.1, "report_id": 2, "dx": 3, "dy": 0, "wheel": 0, "hwheel": 0, "buttons": []}\n'
    assert err == "reading /dev/hidraw0 046d:c534 Logitech USB Receiver (Ctrl-C to stop)\n"
    assert backend.open_handles(path) == 0


def test_record_ctrl_c_keeps_what_was_read(
    work: Path, backend: FakeHidBackend, capsys: pytest.CaptureFixture[str]
) -> None:
    path = backend.add_device(nano_spec())
    backend.schedule(path, 50.1, bytes([2, 0, 0, 3, 0, 0, 0, 0]))
    backend.call_at(50.3, _interrupt)
    code, out, err = run(bridge_cli.main, ["hid", "record", "out.hid"], capsys)
    assert (code, out) == (130, "")
    assert err.endswith("recorded 1 reports to out.hid\n") and "Traceback" not in err
    lines = (work / "out.hid").read_text().splitlines()
    assert lines[-1] == "E: 000000.000000 8 02 00 00 03 00 00 00 00"
    assert backend.open_handles(path) == 0


# -- firmware-sim dxl -------------------------------------------------------------------------------------

DXL_CASES = [
    (["--ids", "1,,2"], "firmware-sim: error: --ids: '' in '1,,2' is not a servo id (0-252)"),
    (["--ids", "300"], "firmware-sim: error: --ids: '300' in '300' is not a servo id (0-252)"),
    (["--ids", "1,2,1"], "firmware-sim: error: --ids: id 1 is listed twice in '1,2,1'"),
    (["--ids", "\u0661"], "firmware-sim: error: --ids: '\u0661' in '\u0661' is not a servo id"),  # Arabic 1
    (["--ids", "-1"], "firmware-sim: error: --ids: '-1' in '-1' is not a servo id"),
    ([], "firmware-sim: error: --ids: required"),
    (["--model", "XL999"], "firmware-sim: error: --model: unknown Dynamixel model 'XL999'"),
    (["--model-of", "2=XM430-W350"], "firmware-sim: error: --model-of: id 2 is not in --ids 1"),
    (["--model-of", "1"], "firmware-sim: error: --model-of: '1' is not ID=MODEL"),
    (["--model-of", "1=nope"], "firmware-sim: error: --model-of: unknown Dynamixel model 'nope'"),
    (
        ["--model-of", "1=XM430-W350", "--model-of", "1=XC330-M288"],
        "firmware-sim: error: --model-of: id 1 is given twice",
    ),
    (["--baud", "12"], "firmware-sim: error: --baud: XL430-W250 does not support 12"),
    (["--baud", "fast"], "firmware-sim: error: --baud: 'fast' is not a number of bit/s"),
    (["--drop-rate", "1.5"], "firmware-sim: error: --drop-rate: '1.5' is outside [0, 1]"),
    (["--drop-rate", "nan"], "firmware-sim: error: --drop-rate: 'nan' is outside [0, 1]"),
    (["--corrupt-rate", "-0.1"], "firmware-sim: error: --corrupt-rate: '-0.1' is outside [0, 1]"),
    (["--corrupt-rate", "x"], "firmware-sim: error: --corrupt-rate: 'x' is not a number"),
    (["--seed", "x"], "firmware-sim: error: --seed: 'x' is not an integer"),
    (["--link", "missing/dxl0"], "firmware-sim: error: missing/dxl0: directory missing does not exist"),
    (["--link", "afile/dxl0"], "firmware-sim: error: afile/dxl0: directory afile is not a directory"),
    (["--link", "afile"], "firmware-sim: error: afile: exists and is not a symlink; refusing to replace it"),
    (["--link", "adir"], "firmware-sim: error: --link adir: is a directory, not a symlink"),
    (["--control", "missing/c"], "firmware-sim: error: missing/c: directory missing does not exist"),
    (
        ["--control", "afile"],
        "firmware-sim: error: afile: exists and is not a socket; refusing to replace it",
    ),
    (["--state", "missing/s.json"], "firmware-sim: error: missing/s.json: directory missing does not exist"),
    (["--state", "adir"], "firmware-sim: error: --state adir: is a directory, not a regular file"),
    (["--state", "state.json"], "firmware-sim: error: state.json:1: not JSON"),
    (["--state", "/dev/null"], "firmware-sim: error: --state /dev/null: is not a regular file"),
    (["--bogus"], "firmware-sim dxl: error: unrecognized arguments: --bogus"),
]


@pytest.mark.parametrize(("options", "prefix"), DXL_CASES)
def test_dxl_bad_input_creates_nothing(
    work: Path,
    options: list[str],
    prefix: str,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    def serve(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("bad input reached the server")  # fail, rather than serve until SIGINT

    monkeypatch.setattr(BusServer, "run", serve)
    argv = ["dxl"]
    if "--ids" not in options and options:
        argv += ["--ids", "1"]
    if "--link" not in options and options:
        argv += ["--link", "dxl0"]
    before = tree(work)
    code, out, err = run(sim_cli.main, argv + options, capsys)
    assert (code, out) == (2, "")
    assert_one_line_error(err, prefix)
    assert tree(work) == before  # no symlink, no control socket, the state file untouched


# -- firmware-sim trackball -------------------------------------------------------------------------------

MOTION_CASES = [
    ('{"t": 0, "dx": "a"}', 'firmware-sim: error: m.jsonl:1: dx must be an integer, got "a"'),
    ('{"dx": 1}', "firmware-sim: error: m.jsonl:1: missing t (seconds)"),
    ('{"t": 1}\n{"t": 0.5}', "firmware-sim: error: m.jsonl:2: t 0.5 goes back in time (previous line: 1.0)"),
    ('{"t": 0, "dx": 100000}', "firmware-sim: error: m.jsonl:1: X = 100000 is outside the field's logical"),
    ('{"t": 0, "foo": 1}', "firmware-sim: error: m.jsonl:1: unknown key 'foo'"),
    ('{"t": NaN}', "firmware-sim: error: m.jsonl:1: t must be a number >= 0, got NaN"),
    ('{"t": 1e300}', "firmware-sim: error: m.jsonl:1: t 1e+300 is later than 86400 s (one day)"),
    ('{"t": Infinity}', "firmware-sim: error: m.jsonl:1: t Infinity is later than 86400 s (one day)"),
    ("garbage", "firmware-sim: error: m.jsonl:1: not JSON"),
    ("", "firmware-sim: error: m.jsonl: no motion lines"),
]


@pytest.mark.parametrize(("script", "prefix"), MOTION_CASES)
def test_trackball_bad_motion_script(
    work: Path, script: str, prefix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    (work / "m.jsonl").write_text(script + "\n")
    before = tree(work)
    argv = ["trackball", "build", "--descriptor", str(PLOOPY), "--script", "m.jsonl", "--out", "bed"]
    code, out, err = run(sim_cli.main, argv, capsys)
    assert (code, out) == (2, "")
    assert_one_line_error(err, prefix)
    assert tree(work) == before


RECORDING_CASES = [
    ("R: 2 05 01\nE: 0.0 3 00 00\n", "firmware-sim: error: rec.hid:2: E: says 3 bytes but holds 2"),
    ("E: x 3 00 00 00\n", "firmware-sim: error: rec.hid:1: E: timestamp 'x' is not sec.usec"),
    ("R: 3 zz 01 02\n", "firmware-sim: error: rec.hid:1: 'zz' is not a hex byte"),
    ("E: 000000.000000 4 00 00 00 00\n", "firmware-sim: error: rec.hid: no R: line; pass --descriptor"),
    ("", "firmware-sim: error: rec.hid: no E: events"),
    (
        "E: 99999999999999.000000 5 00 01 00 00 00\n",
        "firmware-sim: error: rec.hid:1: E: timestamp 99999999999999.000000 is later than 86400 s",
    ),
    (
        "E: \u0661.000000 5 00 01 00 00 00\n",
        "firmware-sim: error: rec.hid:1: E: timestamp '\u0661.000000' is not",
    ),
    (b"\xff\xfe\x00", "firmware-sim: error: rec.hid: cannot read recording: not UTF-8 text"),
]


@pytest.mark.parametrize(("text", "prefix"), RECORDING_CASES)
def test_trackball_bad_recording(
    work: Path, text: str | bytes, prefix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = work / "rec.hid"
    rec.write_bytes(text if isinstance(text, bytes) else text.encode())
    before = tree(work)
    code, out, err = run(
        sim_cli.main, ["trackball", "build", "--recording", "rec.hid", "--out", "bed"], capsys
    )
    assert (code, out) == (2, "")
    assert_one_line_error(err, prefix)
    assert tree(work) == before


TRACKBALL_CASES = [
    (
        ["--descriptor", "keyboard.txt"],
        "firmware-sim: error: keyboard.txt: no input report holds both X and Y",
    ),
    (["--descriptor", "garbage.txt"], "firmware-sim: error: garbage.txt:1: 'zz' is not a hex byte"),
    (["--descriptor", "nofile"], "firmware-sim: error: nofile: cannot read descriptor: No such file"),
    (["--descriptor", "empty.csv"], "firmware-sim: error: empty.csv: empty descriptor file"),
    (["--descriptor", "/dev/zero"], "firmware-sim: error: /dev/zero: larger than 1024 KiB"),
    (["--out", "afile"], "firmware-sim: error: --out afile: exists and is not a directory"),
    (["--out", "afile/a/b"], "firmware-sim: error: --out afile/a/b: afile is not a directory"),
    (["--script", "nofile"], "firmware-sim: error: nofile: cannot read motion script: No such file or direc"),
    (["--script", "adir"], "firmware-sim: error: adir: cannot read motion script: Is a directory"),
    (["--script", "/dev/zero"], "firmware-sim: error: /dev/zero: larger than 64 MiB, not a motion script"),
    (["--vid", "zz"], "firmware-sim trackball build: error: argument --vid: 'zz' is not hex"),
    (["--report-id", "9"], f"firmware-sim: error: {PLOOPY}: no input report with ID 9"),
    (["--node", "-1"], "firmware-sim: error: --node must be >= 0"),
]


@pytest.mark.parametrize(("options", "prefix"), TRACKBALL_CASES)
def test_trackball_build_bad_input(
    work: Path, options: list[str], prefix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    defaults = {"--descriptor": str(PLOOPY), "--script": "ok.jsonl", "--out": "bed"}
    argv = ["trackball", "build", *options]
    for flag, value in defaults.items():
        if flag not in options:
            argv += [flag, value]
    before = tree(work)
    code, out, err = run(sim_cli.main, argv, capsys)
    assert (code, out) == (2, "")
    assert_one_line_error(err, prefix)
    assert tree(work) == before


@pytest.mark.parametrize(
    ("argv", "prefix"),
    [
        (["trackball", "run", "adir", "--", "true"], "firmware-sim: error: adir: not a testbed directory"),
        (["trackball", "run", "nofix", "--", "true"], "firmware-sim: error: nofix: not a testbed directory"),
        (["trackball", "run", "adir"], "firmware-sim: error: run: no command after --"),
        (["trackball"], "firmware-sim trackball: error: the following arguments are required"),
        ([], "firmware-sim: error: the following arguments are required: COMMAND"),
    ],
)
def test_trackball_run_and_parser_errors(
    work: Path, argv: list[str], prefix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run(sim_cli.main, argv, capsys)
    assert (code, out) == (2, "")
    assert_one_line_error(err, prefix)


# -- broken pipe (`... | head`): a real process with its stdout closed ------------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        [sys.executable, "-m", "bridge", "replay", str(TOUR), "--dry-run", "--rate", "1000"],
        [sys.executable, "-m", "bridge", "hid", "describe", "--descriptor", str(PLOOPY)],
        [
            sys.executable,
            "-c",
            "import sys; from firmware_sim.cli import main; sys.exit(main())",
            "trackball",
            "build",
            "--descriptor",
            str(PLOOPY),
            "--script",
            "ok.jsonl",
            "--out",
            "bed",
        ],
    ],
)
def test_a_closed_stdout_is_no_traceback(work: Path, argv: list[str]) -> None:
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=work)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader is gone before the first line
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=30) == 141
    assert err == ""
