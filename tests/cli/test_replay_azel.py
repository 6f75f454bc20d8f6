"""``bridge replay`` of keyframes in azimuth and elevation (``t,az_deg,el_deg``; JSON Lines
``{"t", "az_deg", "el_deg"}``): planned for the rig by the look planner, in the dry run and live. The
joints each keyframe gets point at its direction (checked by geometry, not by the planner), a tour across
the zenith goes over the top on a 0..180 tilt, a wound multi-turn pan unwinds before the tour, and bad
rows are ``FILE:LINE``, exit 2, with nothing written or moved."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import subprocess
from pathlib import Path

import pytest

from bridge.cli import main as bridge_main
from bridge.config import Config, JointConfig, dump_config
from bridge.keyframes import parse_keyframes
from bridge.pointing.poses import angle_between, enu_of_pose
from tests.cli.test_daemon_e2e import BRIDGE, TICK_DEG, telemetry
from tests.servo.conftest import Sim

R = math.radians
D = math.degrees


def rig(
    tmp_path: Path,
    *,
    pan: tuple[float, float] = (-170.0, 170.0),
    tilt: tuple[float, float] = (0.0, 180.0),
    home_pan: float = 0.0,
    north: float | None = None,
    port: str = "/dev/null",
) -> Path:
    cfg = Config()
    mode = "extended_position" if pan[1] - pan[0] > 360.0 else "position"
    joints = [
        JointConfig(name="pan", id=1, axis="pan", min_deg=pan[0], max_deg=pan[1], mode=mode),
        JointConfig(name="tilt", id=2, axis="tilt", min_deg=tilt[0], max_deg=tilt[1], zero_tick=1536),
    ]
    text = dump_config(
        dataclasses.replace(
            cfg,
            joints=joints,
            bus=dataclasses.replace(cfg.bus, port=port, usb_latency_ms=10.0),
            motion=dataclasses.replace(cfg.motion, home_pan_deg=home_pan),
        )
    )
    if north is not None:
        text += f"\n[site]\nlat_deg = 48.0\nlon_deg = 11.0\nnorth_pan_deg = {north}\n"
    path = tmp_path / "rig.toml"
    path.write_text(text)
    return path


def dry_run(
    capsys: pytest.CaptureFixture[str], tour: Path, config: Path, rate: str = "10"
) -> list[list[float]]:
    assert bridge_main(["replay", str(tour), "--dry-run", "--rate", rate, "--config", str(config)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "t,qw,qx,qy,qz,pan_deg,tilt_deg"
    return [[float(c) for c in ln.split(",")] for ln in lines[1:]]


def pointing_error(
    pan_deg: float, tilt_deg: float, az_deg: float, el_deg: float, north: float = 0.0
) -> float:
    az, el = R(az_deg), R(el_deg)
    target = (math.cos(el) * math.sin(az), math.cos(el) * math.cos(az), math.sin(el))
    return D(angle_between(enu_of_pose(R(pan_deg), R(tilt_deg), R(north)), target))


def test_azel_keyframes_parse_in_csv_and_json_lines() -> None:
    csv = parse_keyframes("# a pass\nt,el_deg,az_deg\n0,10,350\n1,90,-10\n", "p.csv")
    assert csv.quats == () and csv.lines == (3, 4)
    assert csv.azel == (pytest.approx((R(350.0), R(10.0))), (pytest.approx(R(350.0)), math.pi / 2))
    jl = parse_keyframes('{"t": 0, "az_deg": 370, "el_deg": -90}\n', "p.jsonl")
    assert jl.azel == ((pytest.approx(R(10.0)), -math.pi / 2),) and jl.is_azel


FORMS = "(t,qw,qx,qy,qz, t,pan_deg,tilt_deg or t,az_deg,el_deg)"
TWO = '{"t": 0, "az_deg": 1, "el_deg": 2}\n'
BAD = [
    (
        "p.csv",
        "t,az_deg,el_deg\n0,10,20\n1,10,91\n",
        "p.csv:3: el_deg 91 is outside [-90, 90] (elevation above the horizon)",
    ),
    ("p.csv", "t,az_deg,el_deg\n0,x,20\n", "p.csv:2: az_deg is not a number: 'x'"),
    ("p.csv", "t,az_deg\n0,1\n", "p.csv:1: missing column 'el_deg'"),
    (
        "p.csv",
        "t,az_deg,el_deg,qw\n0,1,2,3\n",
        f"p.csv:1: the header has both quaternion and az/el columns; keep one form {FORMS}",
    ),
    ("p.jsonl", '{"t": 0, "az_deg": 1}\n', "p.jsonl:1: missing key 'el_deg'"),
    (
        "p.jsonl",
        '{"t": 0, "az_deg": 1, "el_deg": 2, "q": [1, 0, 0, 0]}\n',
        "p.jsonl:1: give q or az_deg and el_deg, not both",
    ),
    (
        "p.jsonl",
        TWO + '{"t": 1, "q": [1, 0, 0, 0]}\n',
        "p.jsonl:2: a quaternion or pan/tilt after az/el keyframes; keep one form",
    ),
    ("p.jsonl", TWO + TWO, "p.jsonl:2: time 0 does not increase (previous keyframe at 0)"),
]


@pytest.mark.parametrize(("name", "text", "error"), BAD)
def test_bad_azel_rows_are_file_line_exit_2_and_nothing_is_written(
    name: str, text: str, error: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tour = tmp_path / name
    tour.write_text(text)
    out = tmp_path / "out.csv"
    assert bridge_main(["replay", str(tour), "--dry-run", "-o", str(out)]) == 2
    assert capsys.readouterr().err == f"bridge: error: {tmp_path}/{error}\n"
    assert not out.exists()


def test_a_keyframe_no_pose_reaches_is_refused_naming_its_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tour = tmp_path / "p.csv"
    tour.write_text("t,az_deg,el_deg\n0,10,20\n1,180,10\n")  # pan -180 is outside -170..170, tilt 170 > 85
    config = rig(tmp_path, tilt=(-60.0, 85.0))
    assert bridge_main(["replay", str(tour), "--dry-run", "--config", str(config)]) == 2
    assert capsys.readouterr().err == (
        f"bridge: error: {tour}:3: azimuth 180, elevation 10 is outside the joint limits "
        "(pan -170..170 deg, tilt -60..85 deg)\n"
    )
    assert bridge_main(["replay", str(tour), "--dry-run", "--interp", "squad"]) == 2
    assert "az/el keyframes are interpolated linearly in the joints" in capsys.readouterr().err


def test_a_tour_across_the_zenith_goes_over_the_top_on_a_0_to_180_tilt(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    keys = [(0, 20.0, 30.0), (2, 20.0, 60.0), (4, 20.0, 90.0), (6, 200.0, 60.0), (8, 200.0, 30.0)]
    tour = tmp_path / "zenith.csv"
    tour.write_text("t,az_deg,el_deg\n" + "".join(f"{t},{a},{e}\n" for t, a, e in keys))
    rows = dry_run(capsys, tour, rig(tmp_path, north=5.0))
    at = {row[0]: row for row in rows}
    for t, az, el in keys:
        assert pointing_error(at[t][5], at[t][6], az, el, north=5.0) < 1e-9  # each keyframe exactly
    assert {round(row[5], 9) for row in rows} == {-15.0}  # pan = north - az, steady: no half-turn
    assert at[8][6] == pytest.approx(150.0)  # tilt 180 - 30: over the top
    tilts = [row[6] for row in rows]
    assert all(b > a for a, b in itertools.pairwise(tilts))
    # the orientation column is the camera's own, upside down past the zenith
    cp, sp, ct, st = math.cos(R(-7.5)), math.sin(R(-7.5)), math.cos(R(75.0)), math.sin(R(75.0))
    assert rows[-1][1:5] == pytest.approx([cp * ct, sp * st, -cp * st, sp * ct])  # q(-15, 150)


def test_a_wound_multi_turn_pan_unwinds_before_the_tour(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # azimuth 110 -> 20: the pan turns +90 from -110 (or from 250, the home's turn, into the limit at 270)
    keys = [(0, 110.0, 10.0), (30, 80.0, 20.0), (60, 50.0, 20.0), (90, 20.0, 10.0)]
    tour = tmp_path / "wrap.jsonl"
    tour.write_text("".join(json.dumps({"t": t, "az_deg": a, "el_deg": e}) + "\n" for t, a, e in keys))
    rows = dry_run(
        capsys, tour, rig(tmp_path, pan=(-270.0, 270.0), tilt=(0.0, 90.0), home_pan=250.0), rate="1"
    )
    pans = [row[5] for row in rows]
    assert pans[0] == pytest.approx(-110.0) and pans[-1] == pytest.approx(-20.0)
    assert all(-270.0 <= p <= 270.0 for p in pans)
    at = {row[0]: row for row in rows}
    for t, az, el in keys:
        assert pointing_error(at[t][5], at[t][6], az, el) < 1e-9
    # a tour that fits from the wound pan keeps it (never a full turn)
    fits = tmp_path / "fits.csv"
    fits.write_text("t,az_deg,el_deg\n0,110,10\n30,140,10\n")
    rows = dry_run(
        capsys, fits, rig(tmp_path, pan=(-270.0, 270.0), tilt=(0.0, 90.0), home_pan=250.0), rate="1"
    )
    assert rows[0][5] == pytest.approx(250.0) and rows[-1][5] == pytest.approx(220.0)


def test_a_live_azel_replay_ends_flipped_on_the_servos(tmp_path: Path, sim: Sim) -> None:
    tour = tmp_path / "tour.csv"
    tour.write_text("t,az_deg,el_deg\n0,30,40\n0.6,60,80\n1.2,200,30\n")
    tel = tmp_path / "tel.csv"
    config = rig(tmp_path, tilt=(-90.0, 180.0), port=str(sim.path))
    argv = [
        *BRIDGE,
        "replay",
        str(tour),
        "--config",
        str(config),
        "--telemetry",
        str(tel),
        "--approach-speed",
        "120",
    ]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    last = telemetry(tel)[-1]
    assert last[4] is not None and last[4] > 90.0  # the goal's tilt: over the top
    assert pointing_error(last[3], last[4], 200.0, 30.0) < 1e-6
    assert last[5] is not None and last[6] is not None
    assert abs(last[5] - last[3]) <= TICK_DEG and abs(last[6] - last[4]) <= TICK_DEG  # the servos are there


def test_a_recorded_pose_over_the_top_is_written_as_its_orientation() -> None:
    from bridge.cli.record import Recorder
    from bridge.keyframes import parse_jsonl
    from bridge.rotation.gimbal import quat_from_pan_tilt

    rec = Recorder(rate=10.0, button=None, has_roll=False)
    text = rec.line(0.0, (R(10.0), R(40.0), 0.0)) + "\n" + rec.line(0.5, (R(10.0), R(130.0), 0.0)) + "\n"
    first, second = (json.loads(line) for line in text.splitlines())
    assert first == {"t": 0.0, "pan_deg": pytest.approx(10.0), "tilt_deg": pytest.approx(40.0)}
    assert set(second) == {"t", "q"}  # tilt 130 is no elevation: the camera's orientation, upside down
    kf = parse_jsonl(text, "rec.jsonl")  # and it loads: bridge replay plays it back
    assert kf.quats[1] == pytest.approx(quat_from_pan_tilt(R(10.0), R(130.0)))
