"""Soak: the daemon steering for a long time at 500 Hz with about 1 % of the servos' replies faulty.

The real daemon (``bridge.cli.run.run_daemon``: the loop, ``DxlBus`` on the real SDK and pyserial)
steers two XL430-W250 on ``firmware-sim dxl`` (its own process, 1 Mbit/s) from a trackball that never
stops moving: the in-process fake hidraw device, fed by a thread at 125 Hz with drags in every direction
(into the joint limits too), pauses that end them, and a press of button 2 (home) now and then. The
simulator drops ``--faults / 2`` of its replies and corrupts as many, and a thread puts a burst of
garbage on the wire every ``--garbage-every`` seconds (noise, header fragments, a stray status).

Checks (any failed one: exit 1): no unhandled exception (the loop returned; no thread died; no
log record with a traceback), no goal outside the joint limits (every tick, the summary's
``limit_violations`` and the bus's ``clamped``), resident memory growth under ``--max-growth-mb``
(``VmRSS`` of this process after the warm-up and at the end), faults really injected and recovered from
(read failures counted, and reads going on after each). Prints the figures: rate, overruns, jitter,
latency, the bus's recovery counts, the simulator's fault counts, the memory samples.

    uv run python bench/soak.py                      # 10 minutes (--seconds 600), the documented run
    uv run python bench/soak.py --seconds 30 --json out.json   # what tests/reliability/test_soak.py runs

Where OPENBLAS_CORETYPE is set, this script re-runs itself once without it (it slows numpy's import).
"""

from __future__ import annotations

import os
import sys

if os.environ.get("OPENBLAS_CORETYPE"):
    env = dict(os.environ)
    env.pop("OPENBLAS_CORETYPE")
    os.execve(sys.executable, [sys.executable, *sys.argv], env)

import argparse
import dataclasses
import json
import logging
import math
import random
import select
import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from bridge.cli.demo_scenario import SLIMBLADE_DESCRIPTOR
from bridge.cli.run import run_daemon
from bridge.config import Config
from bridge.daemon.loop import Daemon, TickInfo
from bridge.hid.fake import FakeDeviceSpec, FakeHidBackend

FSIM = str(Path(sys.executable).with_name("firmware-sim"))
GARBAGE = [
    "00",
    "ff",
    "ff ff fd",
    "ff ff fd 00",
    "ff ff fd 00 01 07 00 55 00",
    "55 aa 55 aa",
    "fd fd fd 00 ff",
]


def rss_kib() -> int:
    """Resident set size of this process (``VmRSS``, KiB)."""
    with open("/proc/self/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


class Sim:
    """``firmware-sim dxl`` as a process, its ready line awaited; control requests by socket."""

    def __init__(self, where: Path, seed: int) -> None:
        self.path = where / "dxl"
        argv = [
            FSIM,
            "dxl",
            "--ids",
            "1,2",
            "--baud",
            "1000000",
            "--link",
            str(self.path),
            "--seed",
            str(seed),
        ]
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        assert self.proc.stdout is not None
        ready, _, _ = select.select([self.proc.stdout], [], [], 30.0)
        line = self.proc.stdout.readline() if ready else ""
        if not line.startswith("ready "):
            self.proc.kill()
            raise SystemExit(f"firmware-sim did not start: {line!r}")
        self.control = Path(dict(p.split("=", 1) for p in line.split()[1:])["control"])

    def ctl(self, **request: Any) -> dict[str, Any]:
        from firmware_sim.dxl.control import ControlClient

        with ControlClient(self.control) as c:
            reply = c.send(request)
        if not reply.get("ok"):
            raise RuntimeError(f"simulator refused {request}: {reply}")
        return reply

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(10)


@dataclasses.dataclass
class Watch:
    """What a tick observer collects: counts and a few samples, never a growing list per tick."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    warmup_until: float
    ticks: int = 0
    outside: int = 0
    restarted: int = 0
    failed_reads: int = 0
    rss: list[tuple[float, int]] = dataclasses.field(default_factory=list)
    rss_warm: int | None = None
    next_rss: float = 0.0
    start: float = 0.0
    longest_gap: float = 0.0
    last_ok: float | None = None

    def __call__(self, info: TickInfo) -> None:
        self.ticks += 1
        goals = info.command.goals
        if goals is not None:
            for g, a, b in zip(goals, self.lo, self.hi, strict=True):
                if not a - 1e-9 <= g <= b + 1e-9:
                    self.outside += 1
        r = info.reading
        if r is not None:
            if r.positions is None:
                self.failed_reads += 1
            if r.restarted:
                self.restarted += 1
        now = info.t
        if not self.start:
            self.start = now
            self.next_rss = now
        if now >= self.next_rss:
            kib = rss_kib()
            self.rss.append((now - self.start, kib))
            self.next_rss = now + 1.0
            if self.rss_warm is None and now >= self.warmup_until:
                self.rss_warm = kib


def drag_pattern(rng: random.Random) -> list[tuple[int, int, int, int]]:
    """One drag: (dx, dy, buttons, reports); then a pause (no reports) ends it."""
    angle = rng.uniform(0.0, 2.0 * math.pi)
    speed = rng.choice((5, 15, 40, 90))  # counts per report
    dx, dy = round(speed * math.cos(angle)), round(speed * math.sin(angle))
    return [(dx, dy, 0, rng.randint(20, 150))]


def feed(
    backend: FakeHidBackend, path: bytes, stop: threading.Event, seed: int, counts: dict[str, int]
) -> None:
    """A ball that is never still for long: drags every way, some long enough to run into the limits."""
    rng = random.Random(seed)
    period = 1.0 / 125.0
    next_t = time.monotonic()
    while not stop.is_set():
        for dx, dy, buttons, n in drag_pattern(rng):
            for _ in range(n):
                if stop.is_set():
                    return
                backend.push(path, bytes([buttons, dx & 0xFF, dy & 0xFF, 0, 0]))
                counts["reports"] += 1
                next_t += period
                stop.wait(max(0.0, next_t - time.monotonic()))
        if rng.random() < 0.1:  # button 2: home, pressed and released
            backend.push(path, bytes([2, 0, 0, 0, 0]))
            backend.push(path, bytes([0, 0, 0, 0, 0]))
            counts["home"] += 1
        pause = rng.uniform(0.35, 0.8)  # longer than mapping.idle_end_s: the drag ends
        stop.wait(pause)
        next_t = time.monotonic()


def inject(sim: Sim, stop: threading.Event, every: float, seed: int, counts: dict[str, int]) -> None:
    rng = random.Random(seed + 1)
    while not stop.wait(rng.uniform(0.5, 1.5) * every):
        burst = rng.choice(GARBAGE)
        sim.ctl(cmd="garbage", bytes=burst, when=rng.choice(("now", "next_reply")))
        counts["garbage_bursts"] += 1


def soak(
    seconds: float,
    rate_hz: float,
    faults: float,
    garbage_every: float,
    warmup: float,
    seed: int,
    usb_latency_ms: float,
) -> dict[str, Any]:
    tmp = Path(tempfile.mkdtemp(prefix="bridge-soak-"))
    sim = Sim(tmp, seed)
    errors: list[str] = []
    tracebacks: list[str] = []

    class Catch(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            if record.exc_info:
                tracebacks.append(self.format(record))

    handler = Catch(logging.WARNING)
    logging.getLogger().addHandler(handler)
    old_hook = threading.excepthook

    def hook(args: threading.ExceptHookArgs) -> None:
        errors.append(
            f"thread {args.thread.name if args.thread else '?'}: {args.exc_type.__name__}: {args.exc_value}"
        )
        old_hook(args)

    threading.excepthook = hook
    stop = threading.Event()
    counts = {"reports": 0, "home": 0, "garbage_bursts": 0}
    try:
        cfg = Config()
        cfg = dataclasses.replace(
            cfg,
            bus=dataclasses.replace(cfg.bus, port=str(sim.path), usb_latency_ms=usb_latency_ms),
            motion=dataclasses.replace(cfg.motion, rate_hz=rate_hz),
            input=dataclasses.replace(cfg.input, device="047d:2041"),
            socket=dataclasses.replace(cfg.socket, enabled=False),
        )
        backend = FakeHidBackend()
        path = backend.add_device(
            FakeDeviceSpec(SLIMBLADE_DESCRIPTOR, 0x047D, 0x2041, product="SlimBlade Trackball")
        )
        lo = tuple(j.min_rad for j in cfg.joints)
        hi = tuple(j.max_rad for j in cfg.joints)
        watch = Watch(lo, hi, warmup_until=math.inf)
        daemons: list[Daemon] = []
        threads = [
            threading.Thread(
                target=feed, args=(backend, path, stop, seed, counts), name="feeder", daemon=True
            ),
            threading.Thread(
                target=inject, args=(sim, stop, garbage_every, seed, counts), name="garbage", daemon=True
            ),
        ]

        def started(parts: Any) -> None:
            daemons.append(parts.daemon)

        def on_start() -> None:
            watch.warmup_until = time.monotonic() + warmup
            sim.ctl(cmd="reset_stats")
            sim.ctl(cmd="drop_rate", value=faults / 2)
            sim.ctl(cmd="corrupt_rate", value=faults / 2)
            for th in threads:
                th.start()

        summary_path = tmp / "summary.json"
        t0 = time.monotonic()
        code = run_daemon(
            cfg,
            hid="047d:2041",
            duration=seconds,
            telemetry=None,
            summary=summary_path,
            hid_backend=backend,
            on_start=on_start,
            on_built=started,
            tick_observers=[watch],
        )
        wall = time.monotonic() - t0
        stop.set()
        for th in threads:
            th.join(5.0)
        summary = json.loads(summary_path.read_text())
        sim_state = sim.ctl(cmd="state")["stats"]
    finally:
        stop.set()
        threading.excepthook = old_hook
        logging.getLogger().removeHandler(handler)
        sim.stop()
        shutil.rmtree(tmp, ignore_errors=True)
    # the end is the last sample the loop took (within a second of its end): after the loop, the summary's
    # percentiles sort every sample once, which raises the high-water mark but is no part of the run
    rss_end = watch.rss[-1][1] if watch.rss else 0
    growth_mb = (rss_end - (watch.rss_warm or rss_end)) / 1024.0
    return {
        "seconds": seconds,
        "wall_s": wall,
        "rate_hz_config": rate_hz,
        "fault_rate": faults,
        "exit_code": code,
        "thread_errors": errors,
        "tracebacks": tracebacks,
        "ticks": watch.ticks,
        "goals_outside": watch.outside,
        "failed_reads_seen": watch.failed_reads,
        "restarts_seen": watch.restarted,
        "rss_warm_kib": watch.rss_warm,
        "rss_end_kib": rss_end,
        "rss_after_summary_kib": rss_kib(),
        "rss_growth_mb": growth_mb,
        "rss_samples": watch.rss,
        "input": counts,
        "summary": summary,
        "sim": sim_state,
    }


def checks(res: dict[str, Any], max_growth_mb: float) -> list[tuple[str, bool, str]]:
    s = res["summary"]
    bus = s["bus"]
    sim = res["sim"]
    return [
        (
            "no unhandled exception",
            res["exit_code"] == 0 and not res["thread_errors"] and not res["tracebacks"],
            f"exit {res['exit_code']}, {len(res['thread_errors'])} thread errors, "
            f"{len(res['tracebacks'])} tracebacks",
        ),
        (
            "no goal outside the limits",
            res["goals_outside"] == 0 and s["limit_violations"] == 0 and bus["clamped"] == 0,
            f"{res['goals_outside']} at ticks, {s['limit_violations']} in the summary, "
            f"{bus['clamped']} clamped by the bus",
        ),
        (
            f"memory growth < {max_growth_mb:g} MB",
            res["rss_growth_mb"] < max_growth_mb,
            f"{res['rss_growth_mb']:+.2f} MB (VmRSS {res['rss_warm_kib']} -> {res['rss_end_kib']} KiB)",
        ),
        (
            "faults injected and recovered",
            sim["dropped"] > 0
            and sim["corrupted"] > 0
            and bus["read_failures"] > 0
            and bus["reads"] > 10 * bus["read_failures"]
            and s["read_gap_max_ms"] < 1000.0,
            f"{sim['dropped']} dropped, {sim['corrupted']} corrupted, {sim['garbage_bytes']} garbage bytes; "
            f"{bus['read_failures']} failed reads, {bus['reads']} good, the longest gap between good "
            f"readings {s['read_gap_max_ms']:.0f} ms",
        ),
        (
            "input steered",
            s["latency_count"] > 0 and res["input"]["reports"] > 0,
            f"{res['input']['reports']} reports, {s['latency_count']} batches written at once",
        ),
    ]


def show(res: dict[str, Any], max_growth_mb: float) -> bool:
    s = res["summary"]
    bus = s["bus"]
    sim = res["sim"]
    print(
        f"# soak: {res['seconds']:g} s at {res['rate_hz_config']:g} Hz, {res['fault_rate']:.1%} faulty "
        f"replies (half dropped, half corrupted) + garbage bursts; {os.cpu_count()} CPUs, "
        f"load {os.getloadavg()[0]:.2f}"
    )
    print(
        f"loop: {s['ticks']} ticks in {s['duration_s']:.1f} s = {s['rate_hz']:.1f} Hz, "
        f"{s['overruns']} overruns, "
        f"jitter p50/p99/max {s['jitter_p50_ms']:.2f}/{s['jitter_p99_ms']:.2f}/{s['jitter_max_ms']:.1f} ms, "
        f"CPU {s['cpu_share']:.1%} of a core"
    )
    print(
        f"input: {res['input']['reports']} reports ({res['input']['home']} home presses), "
        f"{s['latency_count']} batches, input-to-wire p50/p99/max {s['latency_p50_ms']:.2f}/"
        f"{s['latency_p99_ms']:.2f}/{s['latency_max_ms']:.1f} ms"
    )
    print(
        f"simulator: {sim['replies']} replies, {sim['dropped']} dropped, {sim['corrupted']} corrupted, "
        f"{sim['garbage_bytes']} garbage bytes in {res['input']['garbage_bursts']} bursts"
    )
    extra = ", ".join(
        f"{k} {bus[k]}" for k in ("timeouts", "corrupt", "error_polls", "reconnect_attempts") if k in bus
    )
    print(
        f"bus (recoveries): {bus['reads']} reads, {bus['read_failures']} failed ({extra}), "
        f"{bus['fast_fallbacks']} fallbacks to Sync Read, {bus['reconnects']} reconnects, "
        f"{bus['watchdog_trips']} watchdog trips, {bus['setups']} setups; longest gap between good "
        f"readings {s['read_gap_max_ms']:.1f} ms"
    )
    samples = res["rss_samples"]
    picks = [
        samples[i]
        for i in sorted({0, len(samples) // 4, len(samples) // 2, 3 * len(samples) // 4, len(samples) - 1})
    ]
    print("VmRSS: " + ", ".join(f"{t:.0f} s {kib / 1024:.1f} MB" for t, kib in picks))
    ok = True
    for name, passed, detail in checks(res, max_growth_mb):
        ok &= passed
        print(f"{'PASS' if passed else 'FAIL'} {name}: {detail}")
    return ok


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("--seconds", type=float, default=600.0)
    p.add_argument("--rate-hz", type=float, default=500.0)
    p.add_argument("--faults", type=float, default=0.01, help="share of replies dropped or corrupted")
    p.add_argument("--garbage-every", type=float, default=1.0, metavar="S")
    p.add_argument("--warmup", type=float, default=None, metavar="S", help="default: 10%% of the run, 3-30 s")
    p.add_argument("--usb-latency-ms", type=float, default=5.0)
    p.add_argument("--max-growth-mb", type=float, default=5.0)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--json", metavar="OUT", help="also write the figures as JSON")
    args = p.parse_args()
    warmup = args.warmup if args.warmup is not None else min(max(0.1 * args.seconds, 3.0), 30.0)
    res = soak(
        args.seconds, args.rate_hz, args.faults, args.garbage_every, warmup, args.seed, args.usb_latency_ms
    )
    res["checks"] = [{"name": n, "ok": ok, "detail": d} for n, ok, d in checks(res, args.max_growth_mb)]
    ok = show(res, args.max_growth_mb)
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
