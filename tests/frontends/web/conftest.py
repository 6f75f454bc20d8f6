"""Fixtures for the web console tests.

- A real headless Chromium driven by selenium through Debian's ``/usr/bin/chromedriver`` (``Service``
  given explicitly, so Selenium Manager never downloads anything). Without chromium or chromedriver the
  browser tests are skipped with the reason, except under CI (``CI`` set), where that is a failure:
  ``.ci/run`` installs both.
- A rig: ``firmware-sim dxl`` (two XL430-W250 on a pty) and ``bridge run --web 127.0.0.1:0`` as
  processes, the daemon's control socket for setting up and checking, and the console's URL as the
  daemon printed it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import select
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

from bridge.config import Config, dump_config
from bridge.frontends.socket.client import CtlClient

if TYPE_CHECKING:
    from selenium.webdriver.remote.webdriver import WebDriver

CHROMEDRIVER = "/usr/bin/chromedriver"
BIN = Path(sys.executable).parent
FSIM = str(BIN / "firmware-sim")
BRIDGE = str(BIN / "bridge")
TICK_DEG = 360.0 / 4096.0
CHROME_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
)


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def need_browser() -> str:
    """The chromium executable, or skip (fail under CI) naming what is missing."""
    exe = chromium_path()
    missing = [
        name for name, ok in (("chromium", exe), ("chromedriver", os.path.exists(CHROMEDRIVER))) if not ok
    ]
    if missing:
        what = " and ".join(missing)
        if os.environ.get("CI"):
            pytest.fail(f"{what} missing under CI: .ci/run must install chromium and chromium-driver")
        pytest.skip(f"{what} not installed (apt-get install chromium chromium-driver); browser tests skipped")
    assert exe is not None
    return exe


def make_driver(profile: Path, *, width: int = 1280, height: int = 1000) -> WebDriver:
    """Headless Chromium with a fresh profile and the browser console log captured."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = need_browser()
    for arg in (*CHROME_ARGS, f"--user-data-dir={profile}", f"--window-size={width},{height}"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    profile.mkdir(parents=True, exist_ok=True)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


def console_errors(driver: WebDriver) -> list[dict[str, Any]]:
    return [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]


def open_console(driver: WebDriver, url: str, timeout: float = 30.0) -> str:
    """Load the page, wait until it is connected and shows a record; its client name."""
    driver.get(url)

    def ready() -> str | None:
        name = driver.execute_script(
            "const c = window.bridgeConsole; return c && c.connected && c.record ? c.client : null;"
        )
        return None if name is None else str(name)

    try:
        client: str = wait_until(ready, timeout, "the page to connect")
    except AssertionError:
        raise AssertionError(
            f"the page did not connect: {shown(driver, 'connection')!r}, {driver.get_log('browser')}"
        ) from None
    return client


def shown(driver: WebDriver, testid: str) -> str:
    from selenium.webdriver.common.by import By

    return str(driver.find_element(By.CSS_SELECTOR, f'[data-testid="{testid}"]').text)


def wait_until(check: Callable[[], Any], timeout: float = 5.0, what: str = "the condition") -> Any:
    end = time.monotonic() + timeout
    last: Any = None
    while time.monotonic() < end:
        last = check()
        if last:
            return last
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@dataclass
class Rig:
    """The simulator and the daemon (processes), the control socket, the console's URL."""

    sim: subprocess.Popen[str]
    daemon: subprocess.Popen[str]
    socket: Path
    url: str
    log: list[str] = field(default_factory=list)

    def ctl(self, message: dict[str, Any]) -> dict[str, Any]:
        with CtlClient(self.socket) as client:
            return client.request(message)

    def state(self) -> dict[str, Any]:
        reply = self.ctl({"cmd": "state"})
        assert reply["ok"], reply
        state: dict[str, Any] = reply["state"]
        return state

    def wait_state(
        self, check: Callable[[dict[str, Any]], bool], timeout: float = 5.0, what: str = ""
    ) -> dict[str, Any]:
        last: dict[str, Any] = {}

        def probe() -> dict[str, Any] | None:
            nonlocal last
            last = self.state()
            return last if check(last) else None

        try:
            result: dict[str, Any] = wait_until(probe, timeout, what or "the daemon's state")
        except AssertionError as exc:
            raise AssertionError(f"{exc}; last state: {last}") from None
        return result

    def settle(self, pan: float, tilt: float) -> dict[str, Any]:
        """Glide there from the control socket, give the lease back, wait until the servos are there."""
        reply = self.ctl({"cmd": "goto", "pan_deg": pan, "tilt_deg": tilt})
        assert reply["ok"], reply
        self.ctl({"cmd": "lease", "action": "release"})
        return self.wait_state(lambda s: at(s, "present", pan, tilt) and at(s, "goal", pan, tilt), 8.0,
                               f"the servos at pan {pan}, tilt {tilt}")  # fmt: skip

    def free(self) -> None:
        """Nobody holds the lease (a test that took it over gives it back through force + release)."""
        self.ctl({"cmd": "lease", "action": "request", "force": True})
        self.ctl({"cmd": "lease", "action": "release"})


def at(state: dict[str, Any], key: str, pan: float, tilt: float, tol: float = 1.5 * TICK_DEG) -> bool:
    j = state.get(key)
    return j is not None and abs(j["pan_deg"] - pan) <= tol and abs(j["tilt_deg"] - tilt) <= tol


def _drain(stream: Any, sink: list[str]) -> None:
    with contextlib.suppress(ValueError, OSError):
        for line in stream:
            sink.append(line.rstrip("\n"))


def start_rig(where: Path, web: str = "127.0.0.1:0", **policy: Any) -> Rig:
    link = where / "dxl"
    sim = subprocess.Popen(
        [FSIM, "dxl", "--ids", "1,2", "--baud", "1000000", "--link", str(link), "--seed", "7"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert sim.stdout is not None
    ready, _, _ = select.select([sim.stdout], [], [], 30.0)
    line = sim.stdout.readline() if ready else ""
    if not line.startswith("ready "):
        sim.kill()
        raise AssertionError(f"firmware-sim did not start: {line!r}")
    cfg = Config()
    cfg = dataclasses.replace(
        cfg,
        # 10 ms reply budget and no Bus Watchdog: the machine is shared, and a late tick must not reset
        # the target to the present position in the middle of a comparison
        bus=dataclasses.replace(cfg.bus, port=str(link), usb_latency_ms=10.0, watchdog_ms=0),
        policy=dataclasses.replace(cfg.policy, **policy),
    )
    config = where / "rig.toml"
    config.write_text(dump_config(cfg))
    sock = where / "ctl.sock"
    argv = [BRIDGE, "run", "--config", str(config), "--hid", "path:/dev/none", "--socket", str(sock),
            "--web", web]  # fmt: skip
    daemon = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert daemon.stderr is not None
    log: list[str] = []
    url = ""
    end = time.monotonic() + 30.0
    while not url and time.monotonic() < end:
        ready, _, _ = select.select([daemon.stderr], [], [], max(end - time.monotonic(), 0.0))
        if not ready:
            break
        line = daemon.stderr.readline()
        if not line:
            break
        log.append(line.rstrip("\n"))
        if "web console at " in line:
            url = line.split("web console at ", 1)[1].strip()
    if not url:
        daemon.kill()
        sim.kill()
        raise AssertionError("bridge run --web did not start:\n" + "\n".join(log))
    threading.Thread(target=_drain, args=(daemon.stderr, log), daemon=True).start()
    return Rig(sim, daemon, sock, url, log)


def stop_rig(rig: Rig) -> None:
    for proc in (rig.daemon, rig.sim):
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    for proc in (rig.daemon, rig.sim):
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                with contextlib.suppress(OSError):
                    stream.close()


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Rig]:
    """One rig per module; ``policy.input_lost = neutral`` (0.3 s) so that a lost page is visible,
    and a 30 s lease so that a lease a test took stays put while the page acts."""
    need_browser()
    r = start_rig(
        tmp_path_factory.mktemp("rig"), input_lost="neutral", input_lost_timeout_s=0.3, lease_ttl_s=30.0
    )
    yield r
    stop_rig(r)


@pytest.fixture(scope="module")
def driver(tmp_path_factory: pytest.TempPathFactory) -> Iterator[WebDriver]:
    d = make_driver(tmp_path_factory.mktemp("chromium"))
    yield d
    d.quit()


def deg(x: float) -> float:
    return math.degrees(x) + 0.0
