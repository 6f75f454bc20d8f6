"""The bounded soak of CI: ``bench/soak.py --seconds 30`` (its own process; the 10-minute run is the
documented benchmark, docs/RELIABILITY.md): the daemon at 500 Hz on ``firmware-sim dxl`` with 1 % of the
replies dropped or corrupted and garbage bursts on the wire, steered the whole time by a fake trackball.
Zero unhandled exceptions, zero goals outside the limits, resident memory growth under 5 MB after the
warm-up, and the faults counted and recovered from. Deselect with ``-m "not soak"``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SOAK = Path(__file__).resolve().parents[2] / "bench" / "soak.py"


@pytest.mark.soak
def test_a_30_s_soak_at_500_hz_with_one_percent_faults(tmp_path: Path) -> None:
    out = tmp_path / "soak.json"
    proc = subprocess.run(
        [sys.executable, str(SOAK), "--seconds", "30", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    print(proc.stdout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    res = json.loads(out.read_text())
    assert [c["name"] for c in res["checks"] if not c["ok"]] == []
    s, bus, sim = res["summary"], res["summary"]["bus"], res["sim"]
    assert res["exit_code"] == 0 and res["thread_errors"] == [] and res["tracebacks"] == []
    assert res["goals_outside"] == 0 and s["limit_violations"] == 0 and bus["clamped"] == 0
    assert res["rss_growth_mb"] < 5.0
    assert s["duration_s"] == pytest.approx(30.0, abs=0.5)
    assert s["ticks"] > 0.8 * 500 * 30  # the loop kept (most of) its rate through the faults
    assert sim["dropped"] > 0 and sim["corrupted"] > 0 and sim["garbage_bytes"] > 0
    assert bus["read_failures"] > 0 and bus["reconnects"] == 0 and bus["setups"] == 1
    assert s["latency_count"] > 100  # it steered: trackball batches went to the wire at once
