"""A bounded run of every fuzz harness of bench/fuzz/ (a few seconds each, one at a time).

Each harness runs as its own process, as documented (``python bench/fuzz/fuzz_NAME.py
-max_total_time=N ... CORPUS``), seeded with the project's real data (it writes its seed corpus into the
empty corpus directory first); the test asserts exit code 0, executions beyond the seeds, and no crash,
timeout or out-of-memory file. Longer runs and their figures: docs/RELIABILITY.md, "Fuzzing".
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FUZZ = ROOT / "bench" / "fuzz"
HARNESSES = sorted(p.stem.removeprefix("fuzz_") for p in FUZZ.glob("fuzz_*.py"))
#: Seconds of fuzzing per harness; with each process's start (imports, instrumentation, seeds) the whole
#: file stays under a minute on a shared 2-core machine.
SECONDS = 2


def test_every_harness_is_run() -> None:
    assert HARNESSES == [
        "config", "decode", "descriptor", "descriptor_file", "keyframes", "mavlink", "messages",
        "recording", "rotctld", "sim_bus", "sim_parser", "status", "visca",
    ]  # fmt: skip


@pytest.mark.parametrize("name", HARNESSES)
def test_a_bounded_fuzz_run_finds_nothing(name: str, tmp_path: Path) -> None:
    corpus = tmp_path / "corpus"
    artifacts = tmp_path / "artifacts"
    artifacts.mkdir()
    argv = [
        sys.executable,
        str(FUZZ / f"fuzz_{name}.py"),
        f"-max_total_time={SECONDS}",
        "-max_len=4096",
        "-rss_limit_mb=1024",
        "-timeout=30",
        "-seed=1",
        "-print_final_stats=1",
        f"-artifact_prefix={artifacts}/",
        str(corpus),
    ]
    proc = subprocess.run(
        argv,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=120,
        check=False,
    )
    tail = proc.stdout[-3000:]
    assert proc.returncode == 0, tail
    assert sorted(p.name for p in artifacts.iterdir()) == [], tail
    seeds = [p for p in corpus.iterdir() if p.name.startswith("seed-")]
    assert seeds, "no seed corpus written"
    executed = re.search(r"stat::number_of_executed_units:\s+(\d+)", proc.stdout)
    assert executed is not None and int(executed.group(1)) > len(seeds), tail
