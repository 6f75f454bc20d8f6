"""The simulated SpaceMouse, game pad and joystick: reports laid out by hid-tools (the axis encoder),
decoded by the bridge as an independent check; the timing each real device has; ``build --scenario``."""

from __future__ import annotations

import json
import math
from itertools import pairwise
from pathlib import Path

import pytest
from firmware_sim.cli import main as fsim_main
from firmware_sim.errors import SimInputError
from firmware_sim.trackball.axis_encoder import AxisReportEncoder, AxisStep
from firmware_sim.trackball.scenarios import SCENARIOS, Keyframe, state_at

from bridge.hid.axes import AxisShaping, axis_rates
from bridge.hid.axis_decode import AxisState, decode_axes
from bridge.hid.axis_layout import AxisLayout
from bridge.hid.descriptor_file import read_descriptor_file
from bridge.hid.input_layout import parse_input_layout

AXES = Path(__file__).resolve().parents[2] / "data" / "hid-descriptors" / "axes"
FILES = {
    "spacemouse": "3dconnexion_spacenavigator_046d_c626.txt",
    "gamepad": "sony_dualshock4_usb_054c_05c4.txt",
    "joystick": "logitech_wingman_force_3d_046d_c283.txt",
}
MAX = math.radians(90.0)


def layout(descriptor: bytes) -> AxisLayout:
    lay = parse_input_layout(descriptor)
    assert isinstance(lay, AxisLayout)
    return lay


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_scenario_descriptors_are_the_data_files(name: str) -> None:
    assert SCENARIOS[name].descriptor == read_descriptor_file(AXES / FILES[name])


@pytest.mark.parametrize("name", sorted(FILES))
def test_the_encoder_and_the_bridge_agree_on_every_axis(name: str) -> None:
    desc = read_descriptor_file(AXES / FILES[name])
    enc = AxisReportEncoder(desc)
    lay = layout(desc)
    for d in (-1.0, -0.5, 0.0, 0.25, 1.0):
        for axis in lay.axis_names:
            state = AxisState(lay)
            for rid in enc.report_ids:
                state.apply(decode_axes(lay, enc.encode(AxisStep(axes={axis: d}), rid)))
            f = lay.axis_field(axis)
            value = round((f.logical_min + f.logical_max) / 2 + d * (f.logical_max - f.logical_min) / 2)
            assert state.axes[axis] == pytest.approx((value - f.centre) / f.half_range), (axis, d)
            others = [v for k, v in state.axes.items() if k != axis]
            assert all(abs(v) <= 0.5 / f.half_range + 1e-12 for v in others)  # the rest centred
    if lay.has_hat:
        for direction in range(9):
            (rid,) = enc.axis_reports()
            assert decode_axes(lay, enc.encode(AxisStep(hat=direction), rid)).hat == direction
    for number in lay.button_numbers:
        rid = next(r for r in enc.button_reports() if f"button{number}" in enc.carries(r))
        assert decode_axes(lay, enc.encode(AxisStep(buttons=1 << (number - 1)), rid)).buttons == 1 << (
            number - 1
        )


def test_encoder_errors() -> None:
    enc = AxisReportEncoder(SCENARIOS["spacemouse"].descriptor, "sn")
    with pytest.raises(SimInputError, match=r"^line 3: unknown axis 'q' \(axes: x, y, z, rx"):
        enc.encode(AxisStep(axes={"q": 1.0}), 1, "line 3")
    with pytest.raises(SimInputError, match=r"^step: rz = 400 is outside the logical range -350\.\.350$"):
        enc.encode(AxisStep(raw={"rz": 400}), 2)
    with pytest.raises(
        SimInputError, match=r"^step: no input report 4 in the multi-axis collection: 1, 2, 3$"
    ):
        enc.encode(AxisStep(), 4)
    wingman = AxisReportEncoder(SCENARIOS["joystick"].descriptor)
    assert wingman.encode(AxisStep(raw={"x": 255}), None)[0] == 255
    slim = bytes.fromhex("05010902a1010901a100093009311581257f750895028106c0c0")
    with pytest.raises(SimInputError, match="no multi-axis controller, joystick or game pad collection"):
        AxisReportEncoder(slim)


def test_state_at_interpolates_axes_and_steps_buttons() -> None:
    keys = [Keyframe(0.0), Keyframe(1.0, {"rz": 1.0}, hat=3, buttons=1), Keyframe(2.0)]
    assert state_at(keys, 0.25).axes == {"rz": 0.25} and state_at(keys, 0.25).buttons == 0
    mid = state_at(keys, 1.5)
    assert (mid.axes, mid.hat, mid.buttons) == ({"rz": 0.5}, 3, 1)
    assert state_at(keys, 5.0).axes == {} and state_at([], 1.0) == AxisStep()


def _rates_along(name: str) -> list[tuple[float, float, float, float]]:
    sc = SCENARIOS[name]
    lay = layout(sc.descriptor)
    state = AxisState(lay)
    out = []
    for r in sc.reports():
        state.apply(decode_axes(lay, r.data))
        rates = axis_rates(lay.kind, state.axes, MAX, AxisShaping(0.1, 0.0))
        out.append((r.t, rates.pan, rates.tilt, rates.roll))
    return out


def _at(rates: list[tuple[float, float, float, float]], t: float) -> tuple[float, float, float]:
    last = next(r for r in reversed(rates) if r[0] <= t)
    return last[1], last[2], last[3]


def test_spacemouse_scenario_signs_and_timing() -> None:
    rates = _rates_along("spacemouse")
    pan, tilt, roll = _at(rates, 0.9)  # twisted clockwise: pans right
    assert pan == pytest.approx(-MAX * (0.6 - 0.1) / 0.9, abs=MAX * 0.01) and tilt == roll == 0.0
    assert _at(rates, 2.2)[1] < 0 and _at(rates, 3.5)[1] > 0  # front down: tilts down; up: up
    assert _at(rates, 4.6)[0] > 0  # counter-clockwise: pans left
    assert _at(rates, 5.5) == (0.0, 0.0, 0.0)  # a slide steers nothing
    assert _at(rates, 7.0)[2] > 0  # right edge down: rolls right
    reports = SCENARIOS["spacemouse"].reports()
    ids = [r.data[0] for r in reports]
    gaps = {round(b.t - a.t, 6) for a, b in pairwise(reports) if b.t - a.t < 0.05}
    assert gaps == {0.008}  # one report every 8 ms while the cap is deflected
    axis = [r for r in reports if r.data[0] != 3]
    for a, b in pairwise(axis):  # 1, 2, 1, 2 ... in a burst; report 1 first after a rest
        assert (b.data[0] != a.data[0]) if b.t - a.t < 0.05 else b.data[0] == 1, (a, b)
    assert ids.count(3) == 2  # button 1 down, then up
    # after each release: three zero pairs, then silence until the next motion
    first_silence = next(b.t for a, b in pairwise(reports) if b.t - a.t > 0.1)
    tail = [r for r in reports if 1.2 < r.t < first_silence]
    assert [r.data[1:] for r in tail[-6:]] == [bytes(6)] * 6
    assert not any(1.35 < r.t < 1.6 for r in reports)  # at rest: no reports at all


def test_gamepad_scenario_signs_and_period() -> None:
    rates = _rates_along("gamepad")
    assert _at(rates, 1.0)[0] == pytest.approx(-MAX)  # stick full right: pans right at full rate
    assert _at(rates, 2.3)[1] > 0  # pushed up: tilts up
    pan, tilt, _ = _at(rates, 3.6)
    assert pan > 0 and tilt < 0  # left and down
    assert _at(rates, 6.0) == (0.0, 0.0, 0.0)  # right stick and trigger: nothing
    assert _at(rates, 0.1) == (0.0, 0.0, 0.0)  # at rest (128, 128): inside the dead zone
    reports = SCENARIOS["gamepad"].reports()
    assert {round(b.t - a.t, 6) for a, b in pairwise(reports)} == {0.004}
    lay = layout(SCENARIOS["gamepad"].descriptor)
    hats = [decode_axes(lay, r.data).hat for r in reports if 4.3 < r.t < 5.0]
    assert 1 in hats and 3 in hats and hats[0] == 0


def test_joystick_scenario_reports_only_on_change() -> None:
    reports = SCENARIOS["joystick"].reports()
    assert all(a.data != b.data for a, b in pairwise(reports))
    assert not any(0.51 < r.t < 2.0 for r in reports)  # held right for 1.5 s: silent
    rates = _rates_along("joystick")
    assert _at(rates, 1.5)[0] < 0  # still panning right, from the last report
    assert _at(rates, 3.0)[1] == pytest.approx(MAX)  # forward: tilts up


def test_build_scenario_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sm"
    assert fsim_main(["trackball", "build", "--scenario", "spacemouse", "--out", str(out)]) == 0
    n = len(SCENARIOS["spacemouse"].reports())
    assert capsys.readouterr().out == f"{out}: /dev/hidraw0 046d:c626 {n} reports\n"
    meta = json.loads((out / "fixture.json").read_text())
    assert meta["devices"][0]["product"] == "SpaceNavigator"
    assert "A: idProduct=c626" in (out / "trackball.umockdev").read_text()
    assert fsim_main(["trackball", "build", "--scenario", "gamepad", "--out", str(tmp_path / "gp"),
                      "--vid", "1209", "--node", "3"]) == 0  # fmt: skip
    assert "/dev/hidraw3 1209:05c4" in capsys.readouterr().out
    assert fsim_main(["trackball", "scenarios"]) == 0
    assert [line.split()[0] for line in capsys.readouterr().out.splitlines()] == [
        "spacemouse",
        "gamepad",
        "joystick",
    ]


def test_build_scenario_refuses_a_descriptor(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["trackball", "build", "--scenario", "joystick", "--descriptor", str(AXES / FILES["joystick"]),
            "--out", str(tmp_path / "x")]  # fmt: skip
    assert fsim_main(argv) == 2
    assert capsys.readouterr().err == (
        "firmware-sim: error: --scenario brings its own descriptor: drop --descriptor/--report-id\n"
    )
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(
    ("name", "usage"), [("spacemouse", (1, 8)), ("gamepad", (1, 5)), ("joystick", (1, 4))]
)
def test_scenarios_reports_prints_the_device_and_its_timed_reports(
    name: str, usage: tuple[int, int], capsys: pytest.CaptureFixture[str]
) -> None:
    """``scenarios --reports NAME``: what ``bridge demo --device`` plays on its fake device."""
    sc = SCENARIOS[name]
    assert fsim_main(["trackball", "scenarios", "--reports", name]) == 0
    lines = [json.loads(ln) for ln in capsys.readouterr().out.splitlines()]
    head, rows = lines[0], lines[1:]
    assert (head["vendor_id"], head["product_id"]) == (f"{sc.vendor_id:04x}", f"{sc.product_id:04x}")
    assert (head["usage_page"], head["usage"]) == usage == sc.collection_usage
    assert bytes.fromhex(head["descriptor"]) == sc.descriptor and head["duration"] == sc.duration
    assert [(r["t"], bytes.fromhex(r["data"])) for r in rows] == [
        (round(r.t, 6), r.data) for r in sc.reports()
    ]
