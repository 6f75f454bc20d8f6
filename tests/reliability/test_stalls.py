"""Nothing a client sends stalls the loop (issue 15): each case below is sent to a running ``bridge run``
(against ``firmware-sim dxl`` with the Bus Watchdog armed) while the gimbal glides, and each asserts:

- the longest gap between two control ticks (each tick reads the servos) within the window of the case.
  The budget is 2 control periods (10 ms), which these cases meet on a quiet machine under
  ``--realtime`` (their figures are printed, and docs/RELIABILITY.md has them). On a loaded 2-core
  machine, even with the loop under SCHED_FIFO, a gap of 10-40 ms happens now and then that no request
  causes (the same windows without any request show it): the pseudo-terminal to the simulator goes
  through the kernel's tty work queue, which runs with normal scheduling, and another thread of the
  daemon preempted while it holds the interpreter's lock keeps the loop from it (a Python process cannot
  lend the lock's holder the loop's priority). So the assertion is 16 periods (80 ms): inside the
  servos' 100 ms Bus Watchdog, and below what each of these cases cost before it was fixed (96 ms for
  the Zenoh flood, 111-168 ms for ``stats``, seconds to for ever for the files; issue 15). With
  real-time in effect it used to be 10 periods; ``.ci/run`` with two busy loops and three other test
  workers beside this one saw 50.9 ms once (the one-hour tour);
- no trip of the servos' Bus Watchdog (the daemon's ``watchdog_trips`` counter);
- where it applies, that another client is answered within 0.5 s meanwhile (a ``state`` every 50 ms on a
  connection of its own), and that the request then takes effect.

The gaps come from the telemetry stream (one record per tick: ``socket.telemetry_hz`` = the control
rate), between records with consecutive ``seq`` (a record the test's reader missed is not a gap).
docs/RELIABILITY.md lists the cases and their figures.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import os
import signal
import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from bridge.config import Config
from bridge.daemon.realtime import probe
from bridge.frontends.socket.client import CtlClient, CtlConnectionError
from tests.reliability.harness import Bridge, start_bridge, write_config
from tests.servo.conftest import Sim, launch

PERIOD_S = 1.0 / Config().motion.rate_hz
REALTIME = not probe(50, lock_memory=True)
BUDGET_S = 2 * PERIOD_S  # the budget: met on a quiet machine (printed per case)
GAP_BUDGET_S = 16 * PERIOD_S  # what a loaded machine adds (the docstring)
ANSWER_BUDGET_S = 0.5
KEY = "stall/rig"


@dataclass
class Window:
    """What one case saw: ticks (daemon clock t, seq), probe latencies, and the counters after."""

    ticks: list[tuple[float, int]] = field(default_factory=list)
    probes: list[float] = field(default_factory=list)

    def longest_gap(self) -> float:
        gaps = [b[0] - a[0] for a, b in zip(self.ticks, self.ticks[1:], strict=False) if b[1] == a[1] + 1]
        assert len(gaps) > 20, f"too few ticks seen: {len(self.ticks)}"
        return max(gaps)


class Rig:
    """The daemon, a telemetry reader and a prober, recording into the current window."""

    def __init__(self, bridge: Bridge, sim: Sim, config: Path, web_url: str, zenoh: str) -> None:
        self.bridge = bridge
        self.sim = sim
        self.config = config
        self.web_url = web_url
        self.zenoh = zenoh
        self.window: Window | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._watch, daemon=True),
            threading.Thread(target=self._probe, daemon=True),
        ]
        for th in self._threads:
            th.start()

    def _watch(self) -> None:
        with CtlClient(self.bridge.socket) as c:
            for rec in c.watch():
                if self._stop.is_set():
                    return
                with self._lock:
                    if self.window is not None:
                        self.window.ticks.append((rec["t"], rec["seq"]))

    def _probe(self) -> None:
        with CtlClient(self.bridge.socket, timeout=30.0) as c:
            while not self._stop.wait(0.05):
                t0 = time.monotonic()
                reply = c.request({"cmd": "state"})
                took = time.monotonic() - t0
                assert reply["ok"], reply
                with self._lock:
                    if self.window is not None:
                        self.window.probes.append(took)

    def ctl(self, message: dict[str, Any], timeout: float = 130.0) -> dict[str, Any]:
        with CtlClient(self.bridge.socket, timeout=timeout) as c:
            return c.request(message)

    @contextlib.contextmanager
    def case(self, *, answered: bool = True) -> Iterator[Window]:
        """A slow glide under way, then the case; the checks when it ends."""
        pan = self.ctl({"cmd": "state"})["state"]["target"]["pan_deg"]
        reply = self.ctl({"cmd": "goto", "pan_deg": -150.0 if pan > 0 else 150.0, "speed_deg_s": 15.0})
        assert reply == {"ok": True}, reply
        trips = self.ctl({"cmd": "stats"})["stats"]["bus"]["watchdog_trips"]
        w = Window()
        time.sleep(0.1)
        with self._lock:
            self.window = w
        try:
            yield w
            time.sleep(0.2)  # ticks after the case too
        finally:
            with self._lock:
                self.window = None
        gap = w.longest_gap()
        assert gap <= GAP_BUDGET_S, (
            f"the loop went {gap * 1e3:.1f} ms without a tick (budget {GAP_BUDGET_S * 1e3:.0f} ms)"
        )
        assert self.ctl({"cmd": "stats"})["stats"]["bus"]["watchdog_trips"] == trips
        if answered:
            assert w.probes, "the prober was not answered at all"
            assert max(w.probes) <= ANSWER_BUDGET_S, f"another client waited {max(w.probes):.2f} s"
        within = "within" if gap <= BUDGET_S else "beyond"
        print(
            f"longest gap {gap * 1e3:.2f} ms ({within} 2 periods), "
            f"slowest answer {max(w.probes) * 1e3:.0f} ms"
        )

    def close(self) -> None:
        self._stop.set()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Rig]:
    tmp = tmp_path_factory.mktemp("stalls")
    # The simulator stands in for hardware, which no other work on the machine slows down: SCHED_FIFO 60
    # on a CPU of its own; the loop runs real-time on another (daemon.cpu), so that neither takes the
    # other's CPU. Without the privileges both run as they can.
    pinned = REALTIME and (os.cpu_count() or 1) >= 2
    sim = launch(tmp, prefix=["taskset", "-c", "0", "chrt", "-f", "60"] if pinned else [])
    config = write_config(tmp, sim, bus={"watchdog_ms": 100})
    if pinned:
        config.write_text(config.read_text().replace("cpu = []", "cpu = [1]"))
    port = free_port()
    zenoh = f"tcp/127.0.0.1:{port}"
    extra = ["--web", "127.0.0.1:0", "--remote", KEY, "--zenoh-listen", zenoh]
    if REALTIME:
        extra.append("--realtime")
    bridge = start_bridge(tmp, config, watch=False, extra=extra)
    said = "bridge run: web console at "
    url = next(line.removeprefix(said).strip() for _, line in bridge.log if line.startswith(said))
    r = Rig(bridge, sim, config, url, zenoh)
    try:
        yield r
    finally:
        r.close()
        bridge.proc.send_signal(signal.SIGTERM)
        bridge.proc.wait(10)
        bridge.kill()
        sim.stop()


# -- files a replay names -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tours(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``hour.csv``: a one-hour tour at 100 Hz, 360 000 keyframes, about 9 MB."""
    where = tmp_path_factory.mktemp("tours")
    with (where / "hour.csv").open("w") as fh:
        fh.write("t,pan_deg,tilt_deg\n")
        for i in range(360_000):
            fh.write(f"{i * 0.01:.2f},{60 * math.sin(i * 1e-4):.4f},{20 * math.sin(i * 3e-4):.4f}\n")
    return where


def test_a_one_hour_tour_is_read_off_the_loop_and_freed_off_it(rig: Rig, tours: Path) -> None:
    tour = tours / "hour.csv"
    with rig.case():
        reply = rig.ctl({"cmd": "replay", "file": str(tour)})
        assert reply == {"ok": True, "keyframes": 360_000, "duration_s": 3599.99}, reply
        time.sleep(0.3)  # it plays (approaching its first keyframe)
        assert rig.ctl({"cmd": "replay_stop"}) == {"ok": True, "stopped": True}  # the tour is freed


def test_a_file_at_the_size_limit(rig: Rig, tmp_path: Path) -> None:
    from bridge.keyframes import MAX_KEYFRAME_FILE_BYTES

    big = tmp_path / "limit.csv"
    head = "t,pan_deg,tilt_deg\n" + "".join(f"{i * 0.1:.1f},{i % 40},0\n" for i in range(20_000))
    pad = "#" + "x" * 99 + "\n"
    n = (MAX_KEYFRAME_FILE_BYTES - len(head)) // len(pad)
    big.write_text(head + pad * n + "#" * (MAX_KEYFRAME_FILE_BYTES - len(head) - n * len(pad) - 1) + "\n")
    assert big.stat().st_size == MAX_KEYFRAME_FILE_BYTES
    over = tmp_path / "over.csv"
    with over.open("wb") as fh:  # sparse: refused by its size before a byte is read
        fh.truncate(MAX_KEYFRAME_FILE_BYTES + 1)
    os.sync()  # the disk's writeback of the file is done before the case (it slows the simulator down)
    with rig.case():
        reply = rig.ctl({"cmd": "replay", "file": str(big)})
        assert reply["ok"] and reply["keyframes"] == 20_000, reply
        refused = rig.ctl({"cmd": "replay", "file": str(over)})
        assert refused == {"ok": False, "error": f"replay: {over}: larger than 64 MiB, not a keyframe file"}


def test_a_fifo_without_a_writer(rig: Rig, tmp_path: Path) -> None:
    fifo = tmp_path / "tour.fifo"
    os.mkfifo(fifo)
    with rig.case():
        reply = rig.ctl({"cmd": "replay", "file": str(fifo)}, timeout=10.0)
    assert reply == {
        "ok": False,
        "error": f"replay: {fifo}: not a regular file (a FIFO, a socket or a device), not a keyframe file",
    }


def test_a_very_wide_csv_header(rig: Rig, tmp_path: Path) -> None:
    wide = tmp_path / "wide.csv"
    cols = [f"c{i}" for i in range(100_000)]
    wide.write_text(
        ",".join(["t", "pan_deg", "tilt_deg", *cols])
        + "\n"
        + ",".join(["0", "5", "0", *"0" * 100_000])
        + "\n"
    )
    with rig.case():
        reply = rig.ctl({"cmd": "replay", "file": str(wide)})
        assert reply == {"ok": True, "keyframes": 1, "duration_s": 0.0}, reply


def test_stats_from_many_clients(rig: Rig) -> None:
    # the figures come from bounded structures (histograms: O(bins) at any uptime, see
    # tests/daemon/test_summary_reliability.py), and 8 clients asking as fast as they can do not stall
    stop = threading.Event()
    counts = [0] * 8

    def ask(k: int) -> None:
        with CtlClient(rig.bridge.socket, timeout=30.0) as c:
            while not stop.is_set():
                assert c.request({"cmd": "stats"})["ok"]
                counts[k] += 1

    with rig.case():
        threads = [threading.Thread(target=ask, args=(k,), daemon=True) for k in range(8)]
        for th in threads:
            th.start()
        time.sleep(1.5)
        stop.set()
        for th in threads:
            th.join(10)
    assert sum(counts) > 100


def test_a_reload_with_2000_presets(rig: Rig) -> None:
    text = rig.config.read_text()
    presets = "".join(f"\n[presets.p{i}]\npan_deg = {i % 100 - 50}.0\ntilt_deg = 10.0\n" for i in range(2000))
    rig.config.write_text(text + presets)
    try:
        with rig.case():
            rig.bridge.proc.send_signal(signal.SIGHUP)
            deadline = time.monotonic() + 30.0
            while "p1999" not in rig.ctl({"cmd": "state"})["state"]["presets"]:
                assert time.monotonic() < deadline, "the reload did not take effect"
                time.sleep(0.1)
        assert rig.ctl({"cmd": "preset", "name": "p1999"}) == {"ok": True}  # and it steers
    finally:
        rig.config.write_text(text)


def test_empty_lines_on_four_socket_connections(rig: Rig) -> None:
    stop = threading.Event()

    def flood() -> None:
        with contextlib.suppress(OSError):
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.connect(str(rig.bridge.socket))
            s.settimeout(0.2)
            while not stop.is_set():
                with contextlib.suppress(TimeoutError):
                    s.sendall(b"\n" * 65536)
            s.close()

    with rig.case():
        threads = [threading.Thread(target=flood, daemon=True) for _ in range(4)]
        for th in threads:
            th.start()
        time.sleep(1.5)
        stop.set()
        for th in threads:
            th.join(10)
    assert rig.ctl({"cmd": "goto", "pan_deg": 0.0}) == {"ok": True}  # the socket still steers


def test_500_socket_connections(rig: Rig) -> None:
    conns: list[socket.socket] = []
    with rig.case():
        for _ in range(500):
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                s.connect(str(rig.bridge.socket))
                s.sendall(b'{"cmd": "state"}\n')
            except OSError:
                s.close()
                continue
            conns.append(s)
        time.sleep(0.5)
        refused = 0
        for s in conns:
            s.settimeout(10.0)
            with contextlib.suppress(OSError):
                if b"connections are open" in s.recv(65536):
                    refused += 1
        for s in conns:
            s.close()
    assert refused >= 500 - 32 - 4  # the socket serves 32 connections at once; the rest are told so
    assert rig.ctl({"cmd": "state"})["ok"]


def test_eight_web_pages_sending_stats(rig: Rig) -> None:
    import aiohttp

    url = rig.web_url.split("#", 1)[0].replace("http://", "ws://") + "ws"
    origin = rig.web_url.split("/#", 1)[0].rstrip("/")

    async def page(until: float) -> int:
        n = 0
        async with aiohttp.ClientSession() as s, s.ws_connect(url, headers={"Origin": origin}) as ws:
            await ws.send_json({"cmd": "hello"})
            while time.monotonic() < until:
                await ws.send_json({"cmd": "stats", "id": n})
                n += 1
                with contextlib.suppress(asyncio.TimeoutError):
                    await ws.receive(timeout=0.0001)
        return n

    async def pages() -> list[int]:
        until = time.monotonic() + 1.5
        return list(await asyncio.gather(*(page(until) for _ in range(8))))

    with rig.case():
        sent = asyncio.run(pages())
    assert sum(sent) > 100


def test_unauthenticated_zenoh_input(rig: Rig) -> None:
    from bridge.config import RemoteConfig
    from bridge.frontends.remote.session import close_session, open_session, session_config

    session = open_session(session_config(RemoteConfig(connect=[rig.zenoh])))
    try:
        pub = session.declare_publisher(f"{KEY}/input")
        junk = json.dumps({"v": 1, "client": "flood", "seq": 1, "t": 0.0, "x": "y" * 200}).encode()
        with rig.case():
            t_end = time.monotonic() + 1.5
            n = 0
            while time.monotonic() < t_end:
                pub.put(junk)
                n += 1
        assert n > 1000
    finally:
        close_session(session)
    assert rig.ctl({"cmd": "state"})["ok"]


def test_sigterm_ends_it_within_its_budget_while_a_tour_is_being_read(
    tmp_path: Path, tours: Path, rig: Rig
) -> None:
    # a daemon (and a simulator) of its own: SIGTERM while the preparer reads a one-hour tour ends it at
    # once, holding, as any SIGTERM does
    sim = launch(tmp_path)
    own = start_bridge(tmp_path, write_config(tmp_path, sim, name="own.toml"), watch=False)
    replies: list[dict[str, Any]] = []

    def ask() -> None:
        with contextlib.suppress(CtlConnectionError), CtlClient(own.socket, timeout=30.0) as c:
            replies.append(c.request({"cmd": "replay", "file": str(tours / "hour.csv")}))

    try:
        threading.Thread(target=ask, daemon=True).start()
        time.sleep(1.0)  # well inside its preparation
        t0 = time.monotonic()
        own.proc.send_signal(signal.SIGTERM)
        assert own.proc.wait(10) == 0
        took = time.monotonic() - t0
        assert took < 1.0, f"SIGTERM took {took:.2f} s"
        assert own.has_log("shutdown (SIGTERM): holding position")
    finally:
        own.kill()
        sim.stop()
