"""``bridge replay --dry-run`` against an independent oracle: scipy's ``Slerp`` on the same keys.

Each tour is written to a file, run through the CLI, and every row is recomputed here: the time grid
``t0 + k/HZ`` for every ``k`` with ``t <= t_last`` (an independent loop), the quaternion from scipy
(``Rotation.from_quat`` normalizes the keys; ``Slerp`` is the short-way geodesic), and pan/tilt from the
forward vector ``d = q (1, 0, 0)`` with ``atan2`` (design.md). scipy's quaternion at a sample has the sign
of the segment's first key, as ours does, except at interior key times, where scipy evaluates the end of
the previous segment and we the start of the next (the key as written); those rows are compared up to sign
and against the key itself.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from bridge.cli import main

HEADER = "t,qw,qx,qy,qz,pan_deg,tilt_deg"
Key = tuple[float, list[float]]


def q_pan_tilt(pan_deg: float, tilt_deg: float) -> list[float]:
    # Rz(pan) * Ry(-tilt) (design.md), built by scipy, not by bridge
    r = Rotation.from_euler("ZY", [math.radians(pan_deg), -math.radians(tilt_deg)])
    return [float(c) for c in r.as_quat(scalar_first=True)]


def write_tour(path: Path, keys: Sequence[tuple[float, Mapping[str, float] | list[float]]]) -> list[Key]:
    """Write ``keys`` (t, quaternion list or {pan_deg, tilt_deg}) in the format of ``path``; return (t, q)."""
    out: list[Key] = []
    lines: list[str] = []
    quat_form = isinstance(keys[0][1], list)
    if path.suffix == ".csv":
        lines.append("t,qw,qx,qy,qz" if quat_form else "t,pan_deg,tilt_deg")
    for t, v in keys:
        if isinstance(v, list):
            q = v
            lines.append(
                json.dumps({"t": t, "q": q}) if path.suffix == ".jsonl" else ",".join(map(repr, [t, *q]))
            )
        else:
            q = q_pan_tilt(v["pan_deg"], v["tilt_deg"])
            if path.suffix == ".jsonl":
                lines.append(json.dumps({"t": t, **v}))
            else:
                lines.append(f"{t!r},{v['pan_deg']!r},{v['tilt_deg']!r}")
        out.append((t, q))
    path.write_text("\n".join(lines) + "\n")
    return out


def run_dry(path: Path, rate: str, capsys: pytest.CaptureFixture[str], *extra: str) -> np.ndarray:
    code = main(["replay", str(path), "--dry-run", "--rate", rate, *extra])
    out, err = capsys.readouterr()
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0] == HEADER
    return np.array([[float(c) for c in line.split(",")] for line in lines[1:]]).reshape(-1, 7)


def oracle_times(t0: float, t_last: float, rate: float) -> list[float]:
    times = []
    k = 0
    while t0 + k / rate <= t_last:
        times.append(t0 + k / rate)
        k += 1
    return times


def check(rows: np.ndarray, keys: list[Key], rate: float, pan_atol: float = 1e-9) -> None:
    key_t = np.array([t for t, _ in keys])
    key_q = np.array([q for _, q in keys], dtype=np.float64)
    key_q /= np.linalg.norm(key_q, axis=1)[:, None]
    t = oracle_times(float(key_t[0]), float(key_t[-1]), rate)
    assert rows[:, 0].tolist() == t
    if len(keys) == 1:
        expect = np.broadcast_to(key_q[0], (len(t), 4))
    else:
        expect = Slerp(key_t, Rotation.from_quat(key_q, scalar_first=True))(t).as_quat(scalar_first=True)
    q = rows[:, 1:5]
    signed = np.abs(q - expect).max(axis=1)
    unsigned = np.minimum(signed, np.abs(q + expect).max(axis=1))
    assert unsigned.max() < 2e-15
    at_key = np.isin(rows[:, 0], key_t[1:-1])
    assert signed[~at_key].max() < 2e-15
    for i in np.nonzero(at_key)[0]:
        np.testing.assert_allclose(q[i], key_q[int(np.searchsorted(key_t, rows[i, 0]))], rtol=0, atol=4.5e-16)
    d = Rotation.from_quat(expect, scalar_first=True).apply([1.0, 0.0, 0.0])
    pan = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    tilt = np.degrees(np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])))
    np.testing.assert_allclose(rows[:, 6], tilt, rtol=0, atol=1e-12)
    assert np.all((rows[:, 5] >= -180.0) & (rows[:, 5] <= 180.0))
    off_pole = np.abs(tilt) < 90.0 - 1e-6
    dpan = np.mod(rows[:, 5] - pan + 180.0, 360.0) - 180.0
    assert np.abs(dpan[off_pole]).max(initial=0.0) < pan_atol


@pytest.mark.parametrize("suffix", [".csv", ".jsonl"])
def test_quaternion_keys_with_sign_flips_crossing_180_negative_times(
    tmp_path: Path, suffix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    raw = []
    for i in range(12):
        q = q_pan_tilt(150.0 + 60.0 * (i % 2), 10.0 * (i % 3) - 10.0)
        sign = -1.0 if i % 3 == 1 else 1.0
        raw.append((-2.3 + 0.7 * i, [sign * c * 1.000001 for c in q]))  # off unit norm by 1e-6
    keys = write_tour(tmp_path / f"flip{suffix}", raw)
    rows = run_dry(tmp_path / f"flip{suffix}", "20", capsys)
    check(rows, keys, 20.0)
    pans = rows[:, 5]
    assert np.sum(np.abs(np.diff(pans)) > 180.0) >= 10  # wrapped: it crossed +-180 at least ten times


@pytest.mark.parametrize("suffix", [".csv", ".jsonl"])
def test_pan_tilt_keys_near_and_at_the_poles(
    tmp_path: Path, suffix: str, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = [
        (-1.0, 170, 0),
        (-0.4, -170, 20),
        (0.3, 175, 89.5),
        (1.0, -175, 90),
        (1.3, 0, -90),
        (2.0, 179, -45),
    ]
    keys = write_tour(tmp_path / f"pt{suffix}", [(t, {"pan_deg": p, "tilt_deg": k}) for t, p, k in spec])
    rows = run_dry(tmp_path / f"pt{suffix}", "7", capsys)
    check(rows, keys, 7.0)
    # at the poles the pan is the one the key was written with (taken from the camera's up vector)
    by_t = {r[0]: r for r in rows}
    assert by_t[1.0][5] == pytest.approx(-175.0, abs=1e-9)
    assert by_t[1.0][6] == pytest.approx(90.0, abs=1e-12)


def test_random_quaternions_random_times(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rng = np.random.default_rng(7)
    times = 0.25 + np.cumsum(rng.uniform(0.01, 2.0, 40))
    raw = [(float(t), [float(c) for c in rng.normal(size=4)]) for t in times]
    keys = write_tour(tmp_path / "rand.csv", raw)
    check(run_dry(tmp_path / "rand.csv", "13", capsys), keys, 13.0)


@pytest.mark.parametrize(("rate", "count"), [("7", 10), ("0.5", 1), ("1000", 1301), ("3.3", 5)])
def test_non_integer_grids(tmp_path: Path, rate: str, count: int, capsys: pytest.CaptureFixture[str]) -> None:
    keys = write_tour(
        tmp_path / "g.csv", [(0.0, {"pan_deg": 0, "tilt_deg": 0}), (1.3, {"pan_deg": 100, "tilt_deg": 30})]
    )
    rows = run_dry(tmp_path / "g.csv", rate, capsys)
    assert len(rows) == count
    check(rows, keys, float(rate))


def test_single_keyframe(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    keys = write_tour(tmp_path / "one.jsonl", [(3.5, [0.0, 0.0, 0.0, -2.0])])
    rows = run_dry(tmp_path / "one.jsonl", "5", capsys)
    assert rows.tolist() == [[3.5, 0.0, 0.0, 0.0, -1.0, 180.0, 0.0]]
    check(rows, keys, 5.0)


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("angle_deg", [180.0 - 1e-6, 180.0 - 1e-3, 179.0])
def test_near_antipodal_neighbours_take_the_short_way(
    tmp_path: Path, sign: float, angle_deg: float, capsys: pytest.CaptureFixture[str]
) -> None:
    # identity -> a pan of +angle and back, the middle key written with either sign: the short way is
    # unambiguous below 180 deg, so the path pans counter-clockwise through +90 and returns the same way
    half = math.radians(angle_deg) / 2
    mid = [sign * math.cos(half), 0.0, 0.0, sign * math.sin(half)]
    keys = write_tour(
        tmp_path / "anti.csv", [(0.0, [1.0, 0.0, 0.0, 0.0]), (1.0, mid), (2.0, [1.0, 0.0, 0.0, 0.0])]
    )
    rows = run_dry(tmp_path / "anti.csv", "10", capsys)
    check(rows, keys, 10.0, pan_atol=1e-6)
    assert rows[5, 5] == pytest.approx(angle_deg / 2, abs=1e-6)
    assert rows[15, 5] == pytest.approx(angle_deg / 2, abs=1e-6)


def test_exactly_180_degrees_apart_turns_about_the_positive_axis(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # dot(q0, q1) == 0: every great circle is as short; the rule (docs/conventions.md) turns about the
    # axis of r = q1 q0^-1 whose first non-zero component is positive, here +z, whichever sign q1 has
    for qz in (1.0, -1.0):
        write_tour(tmp_path / "half.csv", [(0.0, [1.0, 0.0, 0.0, 0.0]), (1.0, [0.0, 0.0, 0.0, qz])])
        rows = run_dry(tmp_path / "half.csv", "4", capsys)
        assert rows[:, 5].tolist() == pytest.approx([0.0, 45.0, 90.0, 135.0, 180.0], abs=1e-12)
        assert rows[:, 6].tolist() == [0.0] * 5


@pytest.mark.parametrize("pan", [180.0, -180.0])
def test_a_key_at_pan_plus_or_minus_180(
    tmp_path: Path, pan: float, capsys: pytest.CaptureFixture[str]
) -> None:
    # cos(pi/2) rounds to 6e-17, so the key's sign decides the way, and its pan comes out as written
    keys = write_tour(
        tmp_path / "edge.csv",
        [(0.0, {"pan_deg": 0.0, "tilt_deg": 0.0}), (1.0, {"pan_deg": pan, "tilt_deg": 0.0})],
    )
    rows = run_dry(tmp_path / "edge.csv", "4", capsys)
    assert rows[:, 5].tolist() == pytest.approx([0.0, pan / 4, pan / 2, 3 * pan / 4, pan], abs=1e-12)
    check(rows, keys, 4.0)


def test_a_long_fast_tour(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = [
        (float(i), {"pan_deg": float((i * 77) % 360 - 180), "tilt_deg": float((i * 13) % 120 - 60)})
        for i in range(61)
    ]
    keys = write_tour(tmp_path / "long.jsonl", spec)
    rows = run_dry(tmp_path / "long.jsonl", "1000", capsys)
    assert len(rows) == 60001
    check(rows, keys, 1000.0)


def test_unwrapped_pan_equals_wrapped_modulo_360(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = [(0.0, {"pan_deg": 0, "tilt_deg": 0})] + [
        (float(i), {"pan_deg": float((100 * i) % 360 - 180), "tilt_deg": 5}) for i in range(1, 9)
    ]
    write_tour(tmp_path / "spin.csv", spec)
    wrapped = run_dry(tmp_path / "spin.csv", "25", capsys)
    unwrapped = run_dry(tmp_path / "spin.csv", "25", capsys, "--unwrap-pan")
    assert np.array_equal(wrapped[:, :5], unwrapped[:, :5])
    assert np.array_equal(wrapped[:, 6], unwrapped[:, 6])
    np.testing.assert_allclose(np.mod(unwrapped[:, 5] - wrapped[:, 5] + 180, 360) - 180, 0.0, atol=1e-9)
    assert np.abs(np.diff(unwrapped[:, 5])).max() < 180.0 / 25
    assert unwrapped[:, 5].max() > 360.0  # keeps turning the same way: 0, -80, 20, 120, 220, ...


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def _qconj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def _qlog_vec(q: np.ndarray) -> np.ndarray:
    """Vector part of log(q) for a unit q: half the rotation vector (scipy picks the short way)."""
    if q[0] < 0:
        q = -q
    return np.asarray(Rotation.from_quat(q, scalar_first=True).as_rotvec() / 2.0)


def _qexp_vec(v: np.ndarray) -> np.ndarray:
    return np.asarray(Rotation.from_rotvec(2.0 * v).as_quat(scalar_first=True))


def _plain_slerp(a: np.ndarray, b: np.ndarray, h: float) -> np.ndarray:
    """(b a^-1)**h a with no sign choice (squad's inner slerps)."""
    r = _qmul(b, _qconj(a))
    rv = float(np.linalg.norm(r[1:]))
    theta = math.atan2(rv, float(r[0]))
    k = r[1:] / rv if rv > 0 else np.array([1.0, 0.0, 0.0])
    return _qmul(np.concatenate(([math.cos(h * theta)], math.sin(h * theta) * k)), a)


def test_nlerp_and_squad_against_independent_formulas(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = [
        (0.0, 0, 0),
        (1.5, 45, 10),
        (3.0, 90, 25),
        (4.0, 150, 5),
        (5.0, -150, -10),
        (6.5, -60, 0),
        (8.0, 0, 0),
    ]
    keys = write_tour(tmp_path / "s.csv", [(t, {"pan_deg": p, "tilt_deg": k}) for t, p, k in spec])
    times = np.array([t for t, _ in keys])
    raw = np.array([q for _, q in keys])
    rate = 10.0
    grid = np.array(oracle_times(0.0, 8.0, rate))
    seg = np.minimum(np.searchsorted(times, grid, side="right") - 1, len(times) - 2)
    alpha = (grid - times[seg]) / (times[seg + 1] - times[seg])

    # nlerp: normalize((1 - a) q_i + a cn(q_i+1)), each segment from the key as written
    rows = run_dry(tmp_path / "s.csv", "10", capsys, "--interp", "nlerp")
    for r, i, a in zip(rows, seg, alpha, strict=True):
        q0, q1 = raw[i], raw[i + 1]
        q1 = q1 if np.dot(q0, q1) >= 0 else -q1
        m = (1 - a) * q0 + a * q1
        np.testing.assert_allclose(r[1:5], m / np.linalg.norm(m), rtol=0, atol=1e-15)

    # squad: keys made sign-continuous, controls s_i = q_i exp(-(h_i L- + h_i-1 L+) / (2 (h_i-1 + h_i))),
    # L+- = log(q_i^-1 q_i+-1), s_0 = q_0, s_n-1 = q_n-1; squad = slerp(slerp(q_i, q_i+1, a),
    # slerp(s_i, s_i+1, a), 2a(1-a)) with plain slerps
    cont = raw.copy()
    for i in range(1, len(cont)):
        if np.dot(cont[i], cont[i - 1]) < 0:
            cont[i] = -cont[i]
    ctrl = cont.copy()
    h = np.diff(times)
    for i in range(1, len(cont) - 1):
        inv = _qconj(cont[i])
        lp = _qlog_vec(_qmul(inv, cont[i + 1]))
        lm = _qlog_vec(_qmul(inv, cont[i - 1]))
        ctrl[i] = _qmul(cont[i], _qexp_vec(-(h[i] * lm + h[i - 1] * lp) / (2 * (h[i - 1] + h[i]))))
    rows = run_dry(tmp_path / "s.csv", "10", capsys, "--interp", "squad")
    for r, i, a in zip(rows, seg, alpha, strict=True):
        a = float(a)
        expect = _plain_slerp(
            _plain_slerp(cont[i], cont[i + 1], a), _plain_slerp(ctrl[i], ctrl[i + 1], a), 2 * a * (1 - a)
        )
        np.testing.assert_allclose(r[1:5], expect, rtol=0, atol=5e-15)
    q = rows[:, 1:5]
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0.99)  # sign-continuous
