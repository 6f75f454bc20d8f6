"""``bridge replay FILE --dry-run``: the CSV contract, interpolation choice, errors, plots."""

from __future__ import annotations

import csv
import importlib.util
import io
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bridge.cli import main
from bridge.rotation.gimbal import quat_from_pan_tilt
from bridge.rotation.quaternion import angle_between

ROOT = Path(__file__).resolve().parents[2]
SURVEY = ROOT / "configs" / "tours" / "survey.csv"
SIGN_FLIP = ROOT / "configs" / "tours" / "sign_flip.jsonl"


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def rows(text: str) -> list[dict[str, float]]:
    reader = csv.DictReader(io.StringIO(text))
    return [{k: float(v) for k, v in r.items()} for r in reader]


def test_header_times_and_endpoints(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    tour = tmp_path / "t.csv"
    tour.write_text("t,pan_deg,tilt_deg\n0.5,10,5\n1.75,40,-5\n")
    code, out, err = run(["replay", str(tour), "--dry-run", "--rate", "4"], capsys)
    assert code == 0, err
    assert out.splitlines()[0] == "t,qw,qx,qy,qz,pan_deg,tilt_deg"
    data = rows(out)
    # t = t0 + k/HZ for every k with t <= t_last: 0.5, 0.75, ..., 1.75 -> 6 samples
    assert [r["t"] for r in data] == [0.5 + k / 4 for k in range(6)]
    assert data[0]["pan_deg"] == pytest.approx(10.0, abs=1e-12)
    assert data[0]["tilt_deg"] == pytest.approx(5.0, abs=1e-12)
    assert data[-1]["pan_deg"] == pytest.approx(40.0, abs=1e-12)
    assert data[-1]["tilt_deg"] == pytest.approx(-5.0, abs=1e-12)
    q_end = (data[-1]["qw"], data[-1]["qx"], data[-1]["qy"], data[-1]["qz"])
    assert angle_between(q_end, quat_from_pan_tilt(math.radians(40), math.radians(-5))) < 1e-15


def test_last_sample_not_past_last_keyframe(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    tour = tmp_path / "t.jsonl"
    tour.write_text('{"t": 0, "pan_deg": 0, "tilt_deg": 0}\n{"t": 1, "pan_deg": 30, "tilt_deg": 0}\n')
    code, out, _ = run(["replay", str(tour), "--dry-run", "--rate", "3"], capsys)
    assert code == 0
    assert [r["t"] for r in rows(out)] == [0.0, 1 / 3, 2 / 3, 1.0]


def test_slerp_between_neighbours_is_constant_speed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tour = tmp_path / "t.csv"
    tour.write_text("t,pan_deg,tilt_deg\n0,0,0\n1,90,0\n")
    code, out, _ = run(["replay", str(tour), "--dry-run", "--rate", "10"], capsys)
    assert code == 0
    pans = [r["pan_deg"] for r in rows(out)]
    assert pans == pytest.approx([9.0 * k for k in range(11)], abs=1e-12)


def test_sign_flipped_keyframes_take_the_short_way(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["replay", str(SIGN_FLIP), "--dry-run", "--rate", "20"], capsys)
    assert code == 0
    data = rows(out)
    pans = np.array([r["pan_deg"] for r in data])
    # keyframes at pan 0, 45, 90, 30 deg (two of them written as -q): never leave [0, 90]
    assert pans.min() > -1e-9
    assert pans.max() < 90 + 1e-9
    assert np.max(np.abs(np.diff(pans))) < 60.0 / 20 + 1e-9  # largest span: 90 -> 30 in 1 s
    q = np.array([[r["qw"], r["qx"], r["qy"], r["qz"]] for r in data])
    # each segment starts at its first key as written; within a segment the path is sign-continuous
    keys = [(1.0, 0.0, 0.0, 0.0), (-0.9238795325112867, 0.0, 0.0, -0.3826834323650898)]
    assert tuple(q[0]) == keys[0]
    assert tuple(q[20]) == keys[1]
    assert np.all(np.einsum("ij,ij->i", q[1:20], q[:19]) > 0.99)
    assert float(np.dot(q[19], q[20])) < -0.99  # the file flips sign at t = 1: so does the output


def test_squad_output_is_sign_continuous(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["replay", str(SIGN_FLIP), "--dry-run", "--rate", "20", "--interp", "squad"], capsys)
    assert code == 0
    q = np.array([[r["qw"], r["qx"], r["qy"], r["qz"]] for r in rows(out)])
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0.99)


@pytest.mark.parametrize("interp", ["nlerp", "squad"])
def test_other_interpolations_pass_through_keyframes(interp: str, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["replay", str(SURVEY), "--dry-run", "--rate", "2", "--interp", interp], capsys)
    assert code == 0
    by_t = {r["t"]: r for r in rows(out)}
    for t, pan, tilt in [(0.0, 0, 0), (1.5, 45, 10), (3.0, 90, 25), (5.0, -150, -10), (8.0, 0, 0)]:
        assert by_t[t]["pan_deg"] == pytest.approx(pan, abs=1e-9)
        assert by_t[t]["tilt_deg"] == pytest.approx(tilt, abs=1e-9)


def test_pan_is_atan2_by_default(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["replay", str(SURVEY), "--dry-run", "--rate", "50"], capsys)
    assert code == 0
    data = rows(out)
    pans = np.array([r["pan_deg"] for r in data])
    assert pans.min() >= -180.0
    assert pans.max() <= 180.0
    jumps = np.nonzero(np.abs(np.diff(pans)) > 2.0)[0]
    assert len(jumps) == 1  # 150 -> -150 goes through 180 once: the wrap is the only jump
    t_jump = data[int(jumps[0])]["t"]
    assert 4.0 < t_jump < 5.0
    assert pans[jumps[0]] > 170.0
    assert pans[jumps[0] + 1] < -170.0


def test_unwrap_pan_is_continuous_across_180(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["replay", str(SURVEY), "--dry-run", "--rate", "50", "--unwrap-pan"], capsys)
    assert code == 0
    pans = np.array([r["pan_deg"] for r in rows(out)])
    assert np.max(np.abs(np.diff(pans))) < 2.0
    assert pans.max() > 180.0  # 150 -> -150 went through 180, not back through 0
    assert pans[-1] == pytest.approx(360.0, abs=1e-9)
    code, wrapped, _ = run(["replay", str(SURVEY), "--dry-run", "--rate", "50"], capsys)
    other = np.array([r["pan_deg"] for r in rows(wrapped)])
    assert np.allclose(np.mod(pans - other + 180.0, 360.0) - 180.0, 0.0, atol=1e-9)


def test_output_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_csv = tmp_path / "out.csv"
    code, out, _ = run(["replay", str(SURVEY), "--dry-run", "--rate", "1", "--output", str(out_csv)], capsys)
    assert code == 0
    assert out == ""
    lines = out_csv.read_text().splitlines()
    assert lines[0] == "t,qw,qx,qy,qz,pan_deg,tilt_deg"
    assert len(lines) == 1 + 9


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("t,qw,qx,qy,qz\n0,1,0,0,0\n1,0,0,0,0\n", "bad.csv:3: the quaternion [0.0, 0.0, 0.0, 0.0] is zero"),
        ("t,qw,qx,qy\n0,1,0,0\n", "bad.csv:1: missing column 'qz'"),
        ("t,pan_deg,tilt_deg\n0,1,2\n0,1,2\n", "bad.csv:3: time 0 does not increase"),
    ],
)
def test_bad_keyframes_exit_2_one_line_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str, message: str
) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    out_csv = tmp_path / "out.csv"
    code, out, err = run(["replay", str(bad), "--dry-run", "--output", str(out_csv)], capsys)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert err.startswith(f"bridge: error: {bad.parent}/{message}")
    assert not out_csv.exists()


def test_without_dry_run_it_plays_live_and_a_missing_bus_is_exit_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run(["replay", str(SURVEY), "--port", str(tmp_path / "no-bus")], capsys)
    assert code == 1
    assert out == ""
    assert err == f"bridge: error: {tmp_path / 'no-bus'}: cannot open: No such file or directory\n"


def test_bad_rate_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["replay", str(SURVEY), "--dry-run", "--rate", "-3"])
    assert exc.value.code == 2
    assert "must be a positive number of Hz" in capsys.readouterr().err


def test_a_rate_giving_too_many_samples_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_csv = tmp_path / "out.csv"
    code, out, err = run(["replay", str(SURVEY), "--dry-run", "--rate", "1e7", "-o", str(out_csv)], capsys)
    assert code == 2
    assert out == ""
    assert err == (
        "bridge: error: --rate: 1e+07 Hz over 8 s is 8e+07 samples, more than 20,000,000; lower the rate\n"
    )
    assert not out_csv.exists()


def test_plot_without_matplotlib_says_how_to_install(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    real = importlib.util.find_spec

    def fake_find_spec(name: str, package: str | None = None) -> object:
        return None if name == "matplotlib" else real(name, package)

    monkeypatch.setattr(importlib.util, "find_spec", fake_find_spec)
    png = tmp_path / "p.png"
    code, out, err = run(["replay", str(SURVEY), "--dry-run", "--plot", str(png)], capsys)
    assert code == 2
    assert out == ""
    assert "uv sync --extra plot" in err
    assert not png.exists()


def test_plot_writes_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "p.png"
    code, _, err = run(
        [
            "replay",
            str(SURVEY),
            "--dry-run",
            "--rate",
            "20",
            "--output",
            str(tmp_path / "o.csv"),
            "--plot",
            str(png),
        ],
        capsys,
    )
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_dry_run_without_plot_imports_neither_scipy_nor_matplotlib(tmp_path: Path) -> None:
    code = (
        "import sys\n"
        "from bridge.cli import main\n"
        f"assert main(['replay', {str(SURVEY)!r}, '--dry-run', '-o', {str(tmp_path / 'o.csv')!r}]) == 0\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'matplotlib'))\n"
        "print('IMPORTED=' + ','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.splitlines()[-1] == "IMPORTED="
    assert (tmp_path / "o.csv").read_text().startswith("t,qw,qx,qy,qz,pan_deg,tilt_deg\n")
