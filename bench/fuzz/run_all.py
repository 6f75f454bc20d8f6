"""Run every fuzz harness of bench/fuzz/ in turn, one at a time, and print a table of their figures.

    uv run python bench/fuzz/run_all.py --seconds 600            # the documented long run (90 minutes)
    uv run python bench/fuzz/run_all.py --seconds 5 status config  # some harnesses, briefly

Each harness runs as ``python bench/fuzz/fuzz_NAME.py -max_total_time=S -print_final_stats=1 ...
CORPUS/NAME`` with its seed corpus written into ``CORPUS/NAME`` first (``--corpus``; default a new
temporary directory, removed at the end unless ``--keep``), crash files written to ``CORPUS/`` (kept
when there are any). The table gives, per harness: executions, their rate, libFuzzer's coverage
(``cov``: instrumented edges hit; ``ft``: features, edges with hit counts), the corpus it grew, peak RSS,
and findings (crash, timeout and out-of-memory files). The exit code is 1 when there are findings.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
HARNESSES = (
    "status",
    "sim_parser",
    "sim_bus",
    "descriptor",
    "decode",
    "descriptor_file",
    "config",
    "keyframes",
    "messages",
    "recording",
    "mavlink",
)
#: Longest input per harness (libFuzzer's -max_len): a packet stream, a descriptor, a file, a session.
MAX_LEN = {
    "status": 2100,
    "sim_parser": 2100,
    "sim_bus": 4096,
    "descriptor": 4097,
    "decode": 512,
    "descriptor_file": 16384,
    "config": 16384,
    "keyframes": 16384,
    "messages": 8192,
    "recording": 16384,
    "mavlink": 4096,
}
#: libFuzzer's status lines (``DONE`` at the end; a run a finding stopped ends on its last ``NEW``)
_STATUS = re.compile(
    r"#(\d+)\s+(?:DONE|NEW|REDUCE|pulse|INITED)\s+cov: (\d+) ft: (\d+) corp: (\d+)/(\S+) .*?"
    r"exec/s: (\d+) rss: (\d+)Mb"
)
_STAT = re.compile(r"stat::(\w+):\s+(\d+)")


@dataclass
class Result:
    name: str
    seconds: float
    code: int
    execs: int = 0
    cov: int = 0
    ft: int = 0
    corpus: int = 0
    corpus_size: str = ""
    exec_s: int = 0
    rss_mb: int = 0
    findings: tuple[str, ...] = ()


def command(name: str, seconds: float, corpus: Path, artifacts: Path, extra: list[str]) -> list[str]:
    return [
        sys.executable,
        str(HERE / f"fuzz_{name}.py"),
        f"-max_total_time={seconds:g}",
        f"-max_len={MAX_LEN[name]}",
        "-rss_limit_mb=1536",
        "-timeout=30",
        "-print_final_stats=1",
        f"-artifact_prefix={artifacts}/{name}-",
        *extra,
        str(corpus),
    ]


def run_one(name: str, seconds: float, root: Path, extra: list[str], log: Path | None) -> Result:
    corpus = root / name
    artifacts = root / "artifacts"
    artifacts.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    proc = subprocess.run(
        command(name, seconds, corpus, artifacts, extra),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        check=False,
    )
    out = proc.stdout
    if log is not None:
        (log / f"{name}.log").write_text(out)
    res = Result(name, time.monotonic() - start, proc.returncode)
    done = list(_STATUS.finditer(out))
    if done:
        m = done[-1]
        res.execs, res.cov, res.ft, res.corpus = (int(m.group(k)) for k in (1, 2, 3, 4))
        res.corpus_size, res.exec_s, res.rss_mb = m.group(5), int(m.group(6)), int(m.group(7))
    stats = dict(_STAT.findall(out))
    if "number_of_executed_units" in stats:
        res.execs = int(stats["number_of_executed_units"])
    if "peak_rss_mb" in stats:
        res.rss_mb = int(stats["peak_rss_mb"])
    res.findings = tuple(sorted(p.name for p in artifacts.glob(f"{name}-*")))
    return res


def table(results: list[Result]) -> str:
    head = "| harness | time (s) | executions | exec/s | cov | ft | corpus | peak RSS (MB) | findings |"
    rows = [head, "|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in results:
        found = ", ".join(r.findings) or ("none" if r.code == 0 else f"exit {r.code}")
        rows.append(
            f"| {r.name} | {r.seconds:.0f} | {r.execs:,} | {r.exec_s:,} | {r.cov} | "
            f"{r.ft} | {r.corpus} ({r.corpus_size}) | {r.rss_mb} | {found} |"
        )
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("harness", nargs="*", help=f"some of {', '.join(HARNESSES)} (default: all)")
    p.add_argument("--seconds", type=float, default=600.0, help="per harness (default 600)")
    p.add_argument("--corpus", type=Path, help="corpus root (default: a temporary directory)")
    p.add_argument("--keep", action="store_true", help="keep the temporary corpus root")
    p.add_argument("--logs", type=Path, help="write each harness's libFuzzer output here")
    p.add_argument("--seed", type=int, default=None, help="libFuzzer -seed (default: random)")
    args = p.parse_args(argv)
    unknown = [h for h in args.harness if h not in HARNESSES]
    if unknown:
        p.error(f"unknown harness {unknown[0]!r} (one of {', '.join(HARNESSES)})")
    names = args.harness or list(HARNESSES)
    root = args.corpus or Path(tempfile.mkdtemp(prefix="bridge-fuzz-"))
    extra = [f"-seed={args.seed}"] if args.seed is not None else []
    if args.logs is not None:
        args.logs.mkdir(parents=True, exist_ok=True)
    results = []
    for name in names:
        res = run_one(name, args.seconds, root, extra, args.logs)
        results.append(res)
        print(
            f"{name}: {res.execs:,} executions in {res.seconds:.0f} s, cov {res.cov}, ft {res.ft}, "
            f"exit {res.code}, findings: {', '.join(res.findings) or 'none'}",
            file=sys.stderr,
            flush=True,
        )
    print(table(results))
    found = any(r.findings or r.code for r in results)
    if args.corpus is None and not args.keep and not found:
        shutil.rmtree(root, ignore_errors=True)
    else:
        print(f"corpus and artifacts: {root}", file=sys.stderr)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
