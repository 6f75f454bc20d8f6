"""The web console in a real headless Chromium (selenium), against ``firmware-sim dxl`` and
``bridge run --web`` as processes.

A drag on the virtual ball ends where the rotation core says the same drag ends (arcball and trackball
mappings, mouse and touch, keyboard nudges), and where the physical trackball's counts end; preset
buttons, the mapping selector, the lease, and a page closed mid-drag (the input-lost policy) are checked
on the daemon's state and on the servos' present positions.

``BRIDGE_WEB_SCREENSHOT=docs/web-console.png uv run pytest tests/frontends/web -k screenshot`` writes the
screenshot in ``docs/`` (otherwise it goes to a temporary directory).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

from bridge.config import Config
from bridge.control.events import Motion, Pointer, Present
from bridge.control.kinematics import project, quat_from_joints
from bridge.control.mappings import turn
from bridge.control.params import Params, params_from_config
from bridge.control.step import initial_state, step
from bridge.rotation.balls import arcball, camera_delta, project_sphere, trackball, viewport_to_ball
from tests.frontends.web.conftest import (
    TICK_DEG,
    Rig,
    at,
    console_errors,
    make_driver,
    need_browser,
    open_console,
    shown,
    wait_until,
)

if TYPE_CHECKING:
    from selenium.webdriver.remote.webdriver import WebDriver
    from selenium.webdriver.remote.webelement import WebElement

PARAMS: Params = params_from_config(Config())
TOL = 1.5 * TICK_DEG  # the servos are within a tick and a half of the goal once arrived


@pytest.fixture(autouse=True)
def _no_console_errors(driver: WebDriver) -> Iterator[None]:
    driver.get_log("browser")  # what earlier tests left
    yield
    assert console_errors(driver) == []


def ball(driver: WebDriver) -> WebElement:
    from selenium.webdriver.common.by import By

    return driver.find_element(By.CSS_SELECTOR, '[data-testid="virtual-ball"]')


def click(driver: WebDriver, testid: str) -> None:
    from selenium.webdriver.common.by import By

    driver.find_element(By.CSS_SELECTOR, f'[data-testid="{testid}"]').click()


def ball_log(driver: WebDriver) -> list[dict[str, Any]]:
    log: list[dict[str, Any]] = driver.execute_script("return window.bridgeConsole.ballLog")
    return log


def mouse_drag(driver: WebDriver, dx: int, dy: int, *, release: bool = True) -> None:
    """Press at the ball's centre, move by (dx, dy) CSS pixels (screen y down), release."""
    from selenium.webdriver.common.action_chains import ActionChains

    chain = ActionChains(driver).move_to_element(ball(driver)).click_and_hold().move_by_offset(dx, dy)
    if release:
        chain = chain.release()
    chain.perform()


def drag_points(
    log: list[dict[str, Any]], since: int
) -> tuple[tuple[float, float], list[tuple[float, float]]]:
    """The ball points (ball units) of the last drag the page sent after ``since`` entries: its
    ``down`` and every ``move``, normalized as the daemon does."""
    entries = log[since:]
    downs = [i for i, e in enumerate(entries) if e["phase"] == "down"]
    assert downs, entries
    first = entries[downs[-1]]
    moves = [e for e in entries[downs[-1] + 1 :] if e["phase"] == "move"]
    assert moves, entries

    def b(e: dict[str, Any]) -> tuple[float, float]:
        return viewport_to_ball(e["px"], e["py"], e["width"], e["height"])

    return b(first), [b(e) for e in moves]


def rad(j: dict[str, float]) -> tuple[float, float, float]:
    return (math.radians(j["pan_deg"]), math.radians(j["tilt_deg"]), 0.0)


def core_arcball(
    target: dict[str, float], b0: tuple[float, float], b1: tuple[float, float]
) -> tuple[float, float]:
    """The rotation core's answer: ``d = camera_delta(arcball(P(b0), P(b1)))`` turning ``q_down`` in the
    rig's frame (``q_down * d`` in the eye frame; on this pan-tilt rig the default is the level frame:
    ``mappings.turn``), on the gimbal."""
    t0 = rad(target)
    q = turn(
        quat_from_joints(t0), camera_delta(arcball(project_sphere(*b0), project_sphere(*b1))), PARAMS.frame
    )
    j, _ = project(q, PARAMS.limits, t0)
    return math.degrees(j[0]), math.degrees(j[1])


def core_trackball(
    target: dict[str, float], b0: tuple[float, float], moves: list[tuple[float, float]]
) -> tuple[float, float]:
    """Gortler's trackball composed event by event, as the trackball mapping does."""
    j = rad(target)
    prev = b0
    for b in moves:
        d = camera_delta(trackball(project_sphere(*prev), project_sphere(*b)))
        j, _ = project(turn(quat_from_joints(j), d, PARAMS.frame), PARAMS.limits, j)
        prev = b
    return math.degrees(j[0]), math.degrees(j[1])


def stepped(target: dict[str, float], events: list[Any], mode: str = "arcball") -> tuple[float, float]:
    """The control step (what the daemon runs) from ``target`` through ``events``."""
    s = initial_state(PARAMS, 0.0)
    pan, tilt, _ = rad(target)
    s, _ = step(s, [Present((pan, tilt), True)], 0.0, PARAMS)
    if mode != s.mode:
        from bridge.control.events import SetMapping

        s, _ = step(s, [SetMapping(mode)], 0.0, PARAMS)
    s, _ = step(s, events, 0.001, PARAMS)
    return math.degrees(s.target[0]), math.degrees(s.target[1])


def servos_at(rig: Rig, pan: float, tilt: float) -> dict[str, Any]:
    return rig.wait_state(
        lambda s: at(s, "present", pan, tilt) and not s["dragging"],
        8.0,
        f"the servos at ({pan:.3f}, {tilt:.3f})",
    )


def page_shows(driver: WebDriver, pan: float, tilt: float) -> None:
    """The page's present-pan/present-tilt hooks: plain numbers in degrees, the servos' angles."""

    def close() -> bool:
        try:
            p, t = float(shown(driver, "present-pan")), float(shown(driver, "present-tilt"))
        except ValueError:
            return False
        return abs(p - pan) <= TOL and abs(t - tilt) <= TOL

    wait_until(close, 5.0, f"the page to show ({pan:.2f}, {tilt:.2f})")


def test_page_loads_without_console_errors_and_shows_the_rig(rig: Rig, driver: WebDriver) -> None:
    rig.free()
    state = rig.settle(12.0, -8.0)
    client = open_console(driver, rig.url)
    assert client.startswith("web:127.0.0.1:")
    page_shows(driver, state["present"]["pan_deg"], state["present"]["tilt_deg"])
    assert shown(driver, "connection") == "connected"
    assert shown(driver, "controller") == "nobody"
    assert shown(driver, "input") == "ok"
    from selenium.webdriver.support.ui import Select

    mapping = Select(driver.find_element("css selector", '[data-testid="mapping"]'))
    assert [o.text for o in mapping.options] == ["arcball", "trackball", "rate", "euler"]
    assert mapping.first_selected_option.text == "arcball"
    assert float(shown(driver, "present-pan")) == pytest.approx(12.0, abs=TOL)
    assert float(shown(driver, "present-tilt")) == pytest.approx(-8.0, abs=TOL)
    assert "Hz" in shown(driver, "rate")


def test_a_mouse_drag_moves_the_servos_as_the_same_trackball_drag_would(rig: Rig, driver: WebDriver) -> None:
    rig.free()
    start = rig.settle(20.0, 10.0)["target"]
    open_console(driver, rig.url)
    n = len(ball_log(driver))
    mouse_drag(driver, 60, -40)  # right and up
    b0, moves = drag_points(ball_log(driver), n)
    want = core_arcball(start, b0, moves[-1])
    # the daemon's own step, fed the page's pointer events, agrees with the rotation core ...
    assert stepped(start, [Pointer("down", *b0), *(Pointer("move", *b) for b in moves)]) == pytest.approx(
        want, abs=1e-9
    )
    # ... and so do the physical trackball's counts for the same drag (it starts at the ball's centre)
    assert b0 == (0.0, 0.0)
    cpu = PARAMS.mapping.counts_per_unit
    counts = (round(moves[-1][0] * cpu), round(-moves[-1][1] * cpu))  # HID dy > 0 is toward you
    assert stepped(start, [Motion(counts=(counts,))]) == pytest.approx(want, abs=1e-9)
    state = servos_at(rig, *want)
    assert state["present"]["pan_deg"] < start["pan_deg"] - 10  # a drag right pans right
    assert state["present"]["tilt_deg"] > start["tilt_deg"] + 10  # a drag up tilts up
    page_shows(driver, state["present"]["pan_deg"], state["present"]["tilt_deg"])


def test_a_touch_drag_steers_like_the_mouse(rig: Rig, driver: WebDriver) -> None:
    from selenium.webdriver.common.actions import interaction
    from selenium.webdriver.common.actions.action_builder import ActionBuilder
    from selenium.webdriver.common.actions.pointer_input import PointerInput

    rig.free()
    start = rig.settle(-15.0, 5.0)["target"]
    open_console(driver, rig.url)
    driver.execute_script(
        "window.__types = []; document.querySelector('[data-testid=virtual-ball]')"
        ".addEventListener('pointerdown', (e) => window.__types.push(e.pointerType));"
    )
    n = len(ball_log(driver))
    finger = PointerInput(interaction.POINTER_TOUCH, "finger")
    actions = ActionBuilder(driver, mouse=finger)
    actions.pointer_action.move_to(ball(driver)).pointer_down()
    actions.pointer_action.move_to(ball(driver), -50, -30).move_to(ball(driver), -70, -45).pointer_up()
    actions.perform()
    assert driver.execute_script("return window.__types") == ["touch"]
    b0, moves = drag_points(ball_log(driver), n)
    want = core_arcball(start, b0, moves[-1])
    state = servos_at(rig, *want)
    assert state["present"]["pan_deg"] > start["pan_deg"] + 10  # left
    assert state["present"]["tilt_deg"] > start["tilt_deg"] + 5  # up


def test_the_trackball_mapping_composes_each_move(rig: Rig, driver: WebDriver) -> None:
    from selenium.webdriver.support.ui import Select

    rig.free()
    start = rig.settle(0.0, 0.0)["target"]
    open_console(driver, rig.url)
    Select(driver.find_element("css selector", '[data-testid="mapping"]')).select_by_value("trackball")
    rig.wait_state(lambda s: s["mode"] == "trackball", 3.0, "the trackball mapping")
    rig.ctl({"cmd": "lease", "action": "release"})  # the page took it with the mapping message
    from selenium.webdriver.common.action_chains import ActionChains

    n = len(ball_log(driver))
    chain = ActionChains(driver).move_to_element(ball(driver)).click_and_hold()
    chain.move_by_offset(40, 0).move_by_offset(0, -40).move_by_offset(20, 20).release().perform()
    b0, moves = drag_points(ball_log(driver), n)
    want = core_trackball(start, b0, moves)
    events = [Pointer("down", *b0), *(Pointer("move", *b) for b in moves)]
    assert stepped(start, events, "trackball") == pytest.approx(want, abs=1e-9)
    assert want != pytest.approx(
        core_arcball(start, b0, moves[-1]), abs=0.1
    )  # path dependent, unlike the arcball
    servos_at(rig, *want)
    Select(driver.find_element("css selector", '[data-testid="mapping"]')).select_by_value("arcball")
    rig.wait_state(lambda s: s["mode"] == "arcball", 3.0, "the arcball mapping")


def test_arrow_keys_nudge(rig: Rig, driver: WebDriver) -> None:
    from selenium.webdriver.common.keys import Keys

    rig.free()
    start = rig.settle(10.0, 0.0)["target"]
    open_console(driver, rig.url)
    el = ball(driver)
    driver.execute_script("arguments[0].focus()", el)
    n = len(ball_log(driver))
    el.send_keys(Keys.ARROW_RIGHT)
    b0, moves = drag_points(ball_log(driver), n)
    assert b0 == (0.0, 0.0) and moves[-1] == pytest.approx((0.02, 0.0), abs=1e-12)
    want = core_arcball(start, b0, moves[-1])
    assert want == pytest.approx((10.0 - math.degrees(2 * math.asin(0.02)), 0.0), abs=1e-9)
    after = servos_at(rig, *want)["target"]
    el.send_keys(Keys.ARROW_UP)
    up = core_arcball(after, (0.0, 0.0), (0.0, 0.02))
    assert up[1] == pytest.approx(math.degrees(2 * math.asin(0.02)), abs=1e-6)
    servos_at(rig, *up)


def test_preset_buttons_store_recall_and_home(rig: Rig, driver: WebDriver) -> None:
    from selenium.webdriver.common.by import By

    rig.free()
    rig.settle(30.0, 15.0)
    open_console(driver, rig.url)
    name = driver.find_element(By.CSS_SELECTOR, '[data-testid="preset-name"]')
    name.clear()
    name.send_keys("deck")
    click(driver, "preset-store")
    stored = rig.wait_state(lambda s: "deck" in s["presets"], 3.0, "preset deck")
    wait_until(
        lambda: driver.find_elements(By.CSS_SELECTOR, '[data-testid="preset-deck"]'), 3.0, "its button"
    )
    rig.free()
    rig.settle(-40.0, 0.0)
    click(driver, "preset-deck")
    servos_at(rig, stored["present"]["pan_deg"], stored["present"]["tilt_deg"])
    page_shows(driver, 30.0, 15.0)
    click(driver, "home")
    servos_at(rig, 0.0, 0.0)


def test_one_controller_at_a_time(rig: Rig, driver: WebDriver) -> None:
    rig.free()
    rig.settle(0.0, 0.0)
    client = open_console(driver, rig.url)
    taken = rig.ctl({"cmd": "lease", "action": "request", "force": True})
    holder = taken["lease"]["holder"]
    assert holder.startswith("socket:")
    wait_until(lambda: shown(driver, "controller") == holder, 3.0, "the page to show the holder")
    mouse_drag(driver, 50, 0)
    wait_until(
        lambda: "control is held by socket:" in shown(driver, "notice"), 3.0, "the refusal on the page"
    )
    time.sleep(0.3)
    assert at(rig.state(), "target", 0.0, 0.0, 1e-9)  # nothing moved
    click(driver, "lease-take")
    wait_until(lambda: shown(driver, "controller") == f"you ({client})", 3.0, "the page holding control")
    refused = rig.ctl({"cmd": "goto", "pan_deg": 40.0})
    assert not refused["ok"] and f"control is held by {client}" in refused["error"]
    mouse_drag(driver, 50, 0)
    rig.wait_state(lambda s: s["target"]["pan_deg"] < -10.0, 3.0, "the page's drag")
    click(driver, "lease-release")
    wait_until(lambda: shown(driver, "controller") == "nobody", 3.0, "control free again")
    assert rig.ctl({"cmd": "goto", "pan_deg": 0.0})["ok"]
    rig.ctl({"cmd": "lease", "action": "release"})


def test_closing_the_page_mid_drag_applies_the_input_lost_policy(
    rig: Rig, driver: WebDriver, tmp_path: Path
) -> None:
    """policy.input_lost = neutral (0.3 s) in this rig: the drag stops at once, then the camera glides
    home."""
    rig.free()
    rig.settle(25.0, 0.0)
    other = make_driver(tmp_path / "chromium")
    try:
        client = open_console(other, rig.url)
        mouse_drag(other, 30, 0, release=False)
        rig.wait_state(
            lambda s: s["dragging"] and s["controller"] == client and s["target"]["pan_deg"] < 20.0,
            3.0,
            "the drag",
        )
    finally:
        other.quit()  # the browser goes away with the button still down
    t_closed = time.monotonic()
    lost = rig.wait_state(lambda s: s["input"] == "lost", 2.0, "the input-lost policy")
    assert time.monotonic() - t_closed < 1.0
    assert not lost["dragging"] and lost["controller"] is None  # the drag ended, the lease was released
    servos_at(rig, 0.0, 0.0)  # neutral: home after input_lost_timeout_s
    assert any("went away mid-drag" in line for line in rig.log)
    # the next page that steers brings the input back
    open_console(driver, rig.url)
    mouse_drag(driver, 10, 0)
    rig.wait_state(lambda s: s["input"] == "ok", 3.0, "the input back")


def test_screenshot(rig: Rig, driver: WebDriver, tmp_path: Path) -> None:
    """A screenshot of the page after a little steering (docs/web-console.png when asked for)."""
    rig.free()
    rig.settle(0.0, 0.0)
    out = os.environ.get("BRIDGE_WEB_SCREENSHOT")
    open_console(driver, rig.url)
    if out:
        for dx, dy in ((70, -30), (-40, -20), (-60, 30)):
            mouse_drag(driver, dx, dy)
            time.sleep(0.8)
        click(driver, "preset-store")  # preset "a", the field's default
        mouse_drag(driver, 80, -50, release=False)
        time.sleep(0.15)  # mid-glide: target, commanded and present apart
    path = Path(out) if out else tmp_path / "web-console.png"
    assert driver.save_screenshot(str(path))
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if out:
        from selenium.webdriver.common.action_chains import ActionChains

        ActionChains(driver).release().perform()


def test_no_browser_means_a_clear_skip_or_a_ci_failure(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without chromium/chromedriver: skipped with the reason locally, a failure under CI."""
    import shutil

    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.setenv("CI", "1")
    with pytest.raises(pytest.fail.Exception, match="chromium missing under CI"):
        need_browser()
    monkeypatch.delenv("CI")
    with pytest.raises(pytest.skip.Exception, match="apt-get install chromium chromium-driver"):
        need_browser()
