"""Remote steering latency: operator's trackball report read -> goal written on the gimbal's servo wire.

Every round plays the same scripted trackball (umockdev, the real hidapi ``hidraw`` backend; a report every
10 ms, back and forth inside one drag, so every report moves the target) against ``firmware-sim dxl`` with
wire timing (2 x XL430-W250 at 1 Mbit/s), alternating A B A B ... after a warm-up:

A  local: ``bridge run --hid`` reads the trackball itself; the daemon's latency figure is report read ->
   its goals written (the control socket's ``latency_*`` stats);
B  remote: ``bridge operate`` reads the trackball and publishes on Zenoh; ``bridge run --remote`` on the
   same machine (TCP on localhost, explicit endpoints) applies it. Operator and gimbal share the boot's
   monotonic clock, so the gimbal measures from the operator's read time: report read -> JSON -> Zenoh ->
   tracker -> loop -> goals written.
Z  Zenoh alone, once: a process publishing small JSON messages at 500/s with its monotonic send time, this
   process subscribing (the floor B pays on top of A).

Prints per round p50/p99 of A and B, then the medians, B - A and the ratio B / A with its min-max, and the
gimbal's and operator's CPU share. Run:

    uv run python bench/bench_remote.py [--rounds 3] [--seconds 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
FSIM = str(Path(sys.executable).with_name("firmware-sim"))
BRIDGE = [sys.executable, "-m", "bridge"]
SLIMBLADE = ROOT / "tests" / "data" / "hid-descriptors" / "kensington_slimblade_047d_2041.txt"
START_DELAY_MS = 2500

PUBLISHER = r"""
import json, sys, time
from bridge.config import RemoteConfig
from bridge.frontends.remote.session import open_session, session_config
s = open_session(session_config(RemoteConfig(connect=[sys.argv[1]])))
import zenoh
pub = s.declare_publisher("bench/z", express=True, priority=zenoh.Priority.INTERACTIVE_HIGH)
while not pub.matching_status.matching:
    time.sleep(0.01)
n, period = int(sys.argv[2]), 1.0 / 500.0
t0 = time.monotonic()
for i in range(n):
    while time.monotonic() < t0 + i * period:
        time.sleep(0.0002)
    pub.put(json.dumps({"v": 1, "seq": i, "t": time.monotonic(), "pad": "x" * 200}).encode())
s.close()
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def pct(values: list[float], p: float) -> float:
    s = sorted(values)
    return s[max(0, min(len(s) - 1, round(p / 100.0 * len(s) + 0.5) - 1))]


def start_sim(tmp: Path) -> tuple[subprocess.Popen[str], Path]:
    link = tmp / f"dxl-{time.monotonic_ns()}"
    p = subprocess.Popen(
        [FSIM, "dxl", "--ids", "1,2", "--baud", "1000000", "--wire-timing", "--link", str(link)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert p.stdout is not None
    line = p.stdout.readline()
    assert line.startswith("ready "), line
    return p, link


def stop(p: subprocess.Popen[Any]) -> None:
    if p.poll() is None:
        p.terminate()
        p.wait(10)


def config(tmp: Path, link: Path) -> Path:
    from bridge.config import Config, dump_config

    cfg = Config().with_overrides(port=str(link))
    # a reply timeout of 2 x 10 ms (it only matters for replies that do not come): a simulator process on a
    # loaded shared machine sometimes misses the 1 ms default's 4.6 ms during setup
    cfg = dataclasses.replace(cfg, bus=dataclasses.replace(cfg.bus, usb_latency_ms=10.0))
    path = tmp / "rig.toml"
    path.write_text(dump_config(cfg))
    return path


def testbed(tmp: Path, seconds: float) -> Path:
    script = tmp / "motion.jsonl"
    lines = []
    n = int(seconds / 0.01)
    for i in range(n):  # back and forth: 20 reports right, 20 left (the cursor stays near the centre)
        dx = 30 if (i // 20) % 2 == 0 else -30
        lines.append(json.dumps({"t": round(0.01 * i, 4), "dx": dx, "dy": -5}))
    script.write_text("\n".join(lines) + "\n")
    out = tmp / "tb"
    subprocess.run(
        [FSIM, "trackball", "build", "--descriptor", str(SLIMBLADE), "--script", str(script),
         "--start-delay-ms", str(START_DELAY_MS), "--out", str(out)],
        check=True, capture_output=True,
    )  # fmt: skip
    return out


def local_round(tmp: Path, tb: Path, seconds: float) -> dict[str, Any]:
    sim, link = start_sim(tmp)
    try:
        summary = tmp / "local.json"
        duration = START_DELAY_MS / 1000.0 + seconds + 0.5
        p = subprocess.run(
            [FSIM, "trackball", "run", str(tb), "--", *BRIDGE, "run", "--config", str(config(tmp, link)),
             "--hid", "1209:0001", "--no-socket", "--duration", str(duration), "--summary", str(summary)],
            capture_output=True, text=True, timeout=120, check=False,
        )  # fmt: skip
        if p.returncode != 0:
            raise RuntimeError(f"the local daemon failed: {p.stderr.strip()}")
        result: dict[str, Any] = json.loads(summary.read_text())
        return result
    finally:
        stop(sim)


def remote_round(tmp: Path, tb: Path, seconds: float) -> dict[str, Any]:
    sim, link = start_sim(tmp)
    port = free_port()
    summary = tmp / "remote.json"
    gimbal = subprocess.Popen(
        [*BRIDGE, "-v", "run", "--config", str(config(tmp, link)), "--remote", "bench", "--zenoh-listen",
         f"tcp/127.0.0.1:{port}", "--no-socket", "--duration", "120", "--summary", str(summary)],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert gimbal.stderr is not None
        for line in gimbal.stderr:
            if "remote: rig bench on Zenoh" in line:
                break
        else:
            raise RuntimeError("the gimbal did not start")
        threading.Thread(target=lambda: gimbal.stderr.read() if gimbal.stderr else None, daemon=True).start()
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.monotonic()
        op_summary = tmp / "op.json"
        p = subprocess.run(
            [FSIM, "trackball", "run", str(tb), "--", *BRIDGE, "operate", "--hid", "1209:0001", "--remote",
             "bench", "--zenoh-connect", f"tcp/127.0.0.1:{port}", "--duration",
             str(START_DELAY_MS / 1000.0 + seconds + 0.3), "--summary", str(op_summary)],
            capture_output=True, text=True, timeout=120, check=False,
        )  # fmt: skip
        if p.returncode != 0:
            raise RuntimeError(f"the operator failed: {p.stderr.strip()}")
        wall = time.monotonic() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        gimbal.terminate()
        gimbal.wait(10)
        result: dict[str, Any] = json.loads(summary.read_text())
        cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
        result["operator_cpu_share"] = cpu / wall
        result["operator_messages"] = json.loads(op_summary.read_text())["messages"]
        return result
    finally:
        stop(gimbal)
        stop(sim)


def zenoh_alone(n: int = 1500) -> tuple[float, float]:
    from bridge.config import RemoteConfig
    from bridge.frontends.remote.session import close_session, open_session, session_config

    port = free_port()
    session = open_session(session_config(RemoteConfig(listen=[f"tcp/127.0.0.1:{port}"])))
    lat: list[float] = []
    done = threading.Event()

    def on(sample: Any) -> None:
        now = time.monotonic()
        msg = json.loads(sample.payload.to_bytes())
        lat.append(now - msg["t"])
        if msg["seq"] == n - 1:
            done.set()

    sub = session.declare_subscriber("bench/z", on)
    subprocess.run([sys.executable, "-c", PUBLISHER, f"tcp/127.0.0.1:{port}", str(n)], check=True, timeout=60)
    done.wait(5.0)
    sub.undeclare()  # type: ignore[no-untyped-call]  # zenoh's stub leaves undeclare() unannotated
    close_session(session)
    warm = lat[100:]
    return pct(warm, 50) * 1e3, pct(warm, 99) * 1e3


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=3.0, help="trackball motion per round")
    args = ap.parse_args()
    if shutil.which("umockdev-run") is None:
        print("bench_remote: needs umockdev-run (apt-get install umockdev)", file=sys.stderr)
        return 2
    tmp = Path(tempfile.mkdtemp(prefix="bench-remote-"))
    try:
        tb = testbed(tmp, args.seconds)
        print(f"# {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}; {args.rounds} rounds after a warm-up")
        local_round(tmp, tb, 1.0)  # warm-up (caches, first imports)
        rows = []
        for r in range(args.rounds):
            a = local_round(tmp, tb, args.seconds)
            b = remote_round(tmp, tb, args.seconds)
            rows.append((a, b))
            print(
                f"round {r + 1}: local p50 {a['latency_p50_ms']:.3f} p99 {a['latency_p99_ms']:.3f} ms "
                f"(n={a['latency_count']})  remote p50 {b['latency_p50_ms']:.3f} "
                f"p99 {b['latency_p99_ms']:.3f} ms (n={b['latency_count']}, {b['operator_messages']} msgs)",
                flush=True,
            )
        zp50, zp99 = zenoh_alone()
        med = statistics.median
        a50 = med(a["latency_p50_ms"] for a, _ in rows)
        a99 = med(a["latency_p99_ms"] for a, _ in rows)
        b50 = med(b["latency_p50_ms"] for _, b in rows)
        b99 = med(b["latency_p99_ms"] for _, b in rows)
        ratios = [b["latency_p50_ms"] / a["latency_p50_ms"] for a, b in rows]
        print()
        print("| path | p50 ms | p99 ms |")
        print("|---|---|---|")
        print(f"| A local: report read -> goals written | {a50:.2f} | {a99:.2f} |")
        print(
            f"| B remote (Zenoh, localhost TCP): operator's read -> goals written | {b50:.2f} | {b99:.2f} |"
        )
        print(f"| B - A (what the remote path adds) | {b50 - a50:.2f} | {b99 - a99:.2f} |")
        print(f"| Z Zenoh alone: publish -> subscriber, small JSON at 500/s | {zp50:.2f} | {zp99:.2f} |")
        print()
        print(f"p50 ratio B / A: median {med(ratios):.2f} (min {min(ratios):.2f}, max {max(ratios):.2f})")
        print(
            f"CPU: gimbal daemon {100 * med(b['cpu_share'] for _, b in rows):.1f}% of a core (local daemon "
            f"{100 * med(a['cpu_share'] for a, _ in rows):.1f}%), operator "
            f"{100 * med(b['operator_cpu_share'] for _, b in rows):.1f}% (with umockdev-run)"
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
