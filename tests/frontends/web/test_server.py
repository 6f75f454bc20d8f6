"""The web console's server without a browser: access rules, the message flow through the loop's inbox,
a page that goes away, and ``bridge run --web``'s checks. The daemon runs in-process on the fake servo bus
and the real clock; pages are aiohttp WebSocket clients."""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
import subprocess
import sys
import threading
import time
from collections.abc import AsyncIterator, Iterator
from typing import Any

import aiohttp
import pytest

from bridge.cli import main
from bridge.clock import SystemClock
from bridge.config import Config, parse_bind, parse_config
from bridge.daemon.inputs import ThreadedInput
from bridge.daemon.loop import Daemon
from bridge.errors import InputError
from bridge.frontends.web.server import (
    ASSETS,
    WebConsole,
    WebConsoleError,
    is_loopback,
    load_assets,
    resolve_token,
)
from bridge.servo.fake import FakeServoBus

TOKEN = "t0ken-for-the-tests-0123456789"


@pytest.fixture
def daemon() -> Iterator[Daemon]:
    cfg = Config()
    clock = SystemClock()
    d = Daemon(cfg, FakeServoBus(cfg.joints, clock), ThreadedInput(None), clock)
    d.open()
    loop = threading.Thread(target=d.run, name="loop", daemon=True)
    loop.start()
    yield d
    d.request_stop()
    loop.join(5.0)


@contextlib.contextmanager
def serving(daemon: Daemon, host: str = "127.0.0.1", **kw: Any) -> Iterator[WebConsole]:
    console = WebConsole(daemon.service, daemon.config, host, 0, **kw)
    console.start()
    try:
        yield console
    finally:
        console.close()


class Page:
    """A scripted page: one WebSocket, the hello done."""

    def __init__(self, ws: aiohttp.ClientWebSocketResponse, hello: dict[str, Any]) -> None:
        self.ws = ws
        self.hello = hello
        self._id = 0

    async def next(self, kind: str, timeout: float = 3.0, **match: Any) -> dict[str, Any]:
        end = time.monotonic() + timeout
        while True:
            msg = await self.ws.receive(timeout=max(end - time.monotonic(), 0.01))
            assert msg.type == aiohttp.WSMsgType.TEXT, msg
            obj: dict[str, Any] = json.loads(msg.data)
            if obj.get("type") == kind and all(obj.get(k) == v for k, v in match.items()):
                return obj

    async def request(self, msg: dict[str, Any]) -> dict[str, Any]:
        self._id += 1
        await self.ws.send_json({**msg, "id": self._id})
        return await self.next("reply", id=self._id)

    async def send(self, msg: dict[str, Any]) -> None:
        await self.ws.send_json(msg)


@contextlib.asynccontextmanager
async def page(console: WebConsole, token: str | None = None, **headers: str) -> AsyncIterator[Page]:
    async with (
        aiohttp.ClientSession() as session,
        session.ws_connect(f"http://127.0.0.1:{console.port}/ws", headers=headers) as ws,
    ):
        await ws.send_json({"cmd": "hello", "token": token})
        p = Page(ws, {})
        p.hello = await p.next("hello")
        yield p


def wait_for(check: Any, timeout: float = 3.0) -> None:
    end = time.monotonic() + timeout
    while not check():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.01)


BALL = {"cmd": "ball", "width": 320, "height": 320}


def test_tokens_and_loopback_binds() -> None:
    assert resolve_token("", "127.0.0.1") is None
    assert resolve_token("", "::1") is None
    assert resolve_token("", "localhost") is None
    a, b = resolve_token("", "0.0.0.0"), resolve_token("", "192.168.1.5")
    assert a and b and a != b and len(a) >= 24
    assert resolve_token(TOKEN, "127.0.0.1") == TOKEN
    assert is_loopback("127.0.0.2") and is_loopback("[::1]") and is_loopback("app.localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("rig.example") and not is_loopback("::")


def test_bind_syntax() -> None:
    assert parse_bind("8080") == ("127.0.0.1", 8080)
    assert parse_bind("0.0.0.0:0") == ("0.0.0.0", 0)
    assert parse_bind("[::1]:9000") == ("::1", 9000)
    assert parse_bind("rig.local:80") == ("rig.local", 80)
    for bad, why in (
        ("http", "number from 0 to 65535"),
        ("70000", "number from 0 to 65535"),
        (":8080", "give HOST:PORT"),
        ("::1:8080", "brackets"),
        ("a b:8080", "not a host"),
    ):
        with pytest.raises(ValueError, match=why):
            parse_bind(bad)


def test_config_web_table_is_checked() -> None:
    assert parse_config('[web]\nbind = "0.0.0.0:8080"\n').web.bind == "0.0.0.0:8080"
    with pytest.raises(InputError, match=r"rig.toml: web.bind: '8o80': .*number"):
        parse_config('[web]\nbind = "8o80"\n', "rig.toml")
    with pytest.raises(InputError, match=r"web.token: a token needs at least 16"):
        parse_config('[web]\ntoken = "short"\n', "rig.toml")
    with pytest.raises(InputError, match=r"web.max_clients: 0 is below"):
        parse_config("[web]\nmax_clients = 0\n", "rig.toml")


def test_the_page_and_its_assets_come_from_the_package(daemon: Daemon) -> None:
    assets = load_assets()
    html = assets["index.html"].decode()
    for name in ASSETS:
        assert assets[name]
        if name != "index.html":
            assert f"/static/{name}" in html
    for hook in ('data-testid="virtual-ball"', 'data-testid="present-pan"', 'data-testid="present-tilt"'):
        assert hook in html
    assert "http://" not in html and "https://" not in html  # nothing from elsewhere (no CDN)

    async def scenario(port: int) -> None:
        async with aiohttp.ClientSession() as s:
            async with s.get(f"http://127.0.0.1:{port}/") as r:
                assert r.status == 200 and r.headers["Content-Type"].startswith("text/html")
                assert "default-src 'none'" in r.headers["Content-Security-Policy"]
                assert await r.read() == assets["index.html"]
            async with s.get(f"http://127.0.0.1:{port}/static/console.js") as r:
                assert r.status == 200 and r.headers["Content-Type"].startswith("text/javascript")
            for path in ("/static/nope.js", "/static/..%2Fserver.py", "/static/../server.py", "/server.py"):
                async with s.get(f"http://127.0.0.1:{port}{path}") as r:
                    assert r.status == 404, path

    with serving(daemon) as console:
        asyncio.run(scenario(console.port))


def test_a_console_with_a_token_refuses_pages_without_it(daemon: Daemon) -> None:
    async def scenario(console: WebConsole) -> None:
        for given, error in ((None, "this console needs its token"), ("guess-guess-guess", "wrong token")):
            async with page(console, given) as p:
                assert p.hello == {"type": "hello", "ok": False, "auth": "token", "error": error}
                msg = await p.ws.receive(timeout=3.0)
                assert msg.type == aiohttp.WSMsgType.CLOSE and msg.data == 4401
        async with page(console, TOKEN) as p:
            assert p.hello["ok"] and p.hello["client"].startswith("web:127.0.0.1:")
            assert (await p.request({"cmd": "state"}))["ok"]

    with serving(daemon, "0.0.0.0", token=TOKEN) as console:
        assert console.url.endswith(f":{console.port}/#token={TOKEN}")
        asyncio.run(scenario(console))
        assert console.stats.bad_tokens == 2


def test_foreign_origins_and_rebound_host_names_are_refused(daemon: Daemon) -> None:
    async def refused(console: WebConsole, **headers: str) -> int:
        try:
            async with page(console, **headers):
                return 101
        except aiohttp.WSServerHandshakeError as exc:
            return exc.status

    async def scenario(console: WebConsole) -> None:
        here = f"127.0.0.1:{console.port}"
        assert await refused(console, Origin="http://evil.example") == 403
        assert await refused(console, Origin="null") == 403
        assert await refused(console, Host=f"evil.example:{console.port}") == 403  # DNS rebinding
        async with page(console, Origin=f"http://{here}") as p:
            assert p.hello["ok"]
        async with page(
            console, Origin=f"http://localhost:{console.port}", Host=f"localhost:{console.port}"
        ) as p:
            assert p.hello["ok"]

    with serving(daemon) as console:
        asyncio.run(scenario(console))
        assert console.stats.refused == 3


def test_a_page_that_answers_pings_but_never_says_hello_is_closed(
    daemon: Daemon, monkeypatch: pytest.MonkeyPatch
) -> None:
    # aiohttp's receive timeout restarts with every heartbeat pong; the hello deadline must not
    import bridge.frontends.web.server as server

    monkeypatch.setattr(server, "HELLO_TIMEOUT_S", 0.8)
    monkeypatch.setattr(server, "HEARTBEAT_S", 0.2)

    async def scenario(port: int) -> None:
        url = f"http://127.0.0.1:{port}/ws"
        async with aiohttp.ClientSession() as s, s.ws_connect(url) as a, s.ws_connect(url) as b:
            t0 = time.monotonic()
            # the clients answer the server's pings meanwhile
            got = await asyncio.gather(a.receive(timeout=5.0), b.receive(timeout=5.0))
            waited = time.monotonic() - t0
            assert [(m.type, m.data) for m in got] == [(aiohttp.WSMsgType.CLOSE, 4400)] * 2
            assert 0.6 <= waited <= 2.5, waited

    with serving(daemon, max_clients=2) as console:
        asyncio.run(scenario(console.port))


def test_silent_connections_cannot_lock_out_a_page_with_the_token(
    daemon: Daemon, monkeypatch: pytest.MonkeyPatch
) -> None:
    # connections that have not said hello have a pool of their own: they never count against
    # web.max_clients, and when the pool is full the oldest silent one makes room
    import bridge.frontends.web.server as server

    monkeypatch.setattr(server, "MAX_GREETING", 3)

    async def scenario(port: int) -> None:
        url = f"http://127.0.0.1:{port}/ws"
        headers = {"Origin": f"http://127.0.0.1:{port}"}
        async with aiohttp.ClientSession() as s:
            silent = [await s.ws_connect(url, headers=headers) for _ in range(8)]  # more than max_clients
            ws = await s.ws_connect(url, headers=headers)  # the operator, with the token
            await ws.send_json({"cmd": "hello", "token": TOKEN})
            hello = await ws.receive_json(timeout=5.0)
            assert hello["ok"] is True and hello["type"] == "hello"
            closed = [m for m in [await w.receive(timeout=5.0) for w in silent[:6]]]
            assert [(m.type, m.data) for m in closed] == [(aiohttp.WSMsgType.CLOSE, 4400)] * 6
            for w in silent:
                await w.close()
            await ws.close()

    with serving(daemon, host="127.0.0.1", token=TOKEN, max_clients=2) as console:
        asyncio.run(scenario(console.port))
        assert console.stats.refused == 6


def test_the_first_message_must_be_hello(daemon: Daemon) -> None:
    async def scenario(port: int) -> None:
        async with aiohttp.ClientSession() as s, s.ws_connect(f"http://127.0.0.1:{port}/ws") as ws:
            await ws.send_json({"cmd": "state"})
            reply = json.loads((await ws.receive(timeout=3.0)).data)
            assert reply["ok"] is False and "hello" in reply["error"]
            msg = await ws.receive(timeout=3.0)
            assert msg.type == aiohttp.WSMsgType.CLOSE and msg.data == 4400

    with serving(daemon) as console:
        asyncio.run(scenario(console.port))


def test_control_messages_go_through_the_loop(daemon: Daemon) -> None:
    async def scenario(console: WebConsole) -> None:
        async with page(console) as p:
            hello = p.hello
            assert hello["modes"] == ["arcball", "trackball", "rate", "euler"]
            assert 0 < hello["keepalive_s"] <= 0.1
            state = await p.request({"cmd": "state"})
            assert state["ok"] and state["state"]["limits"]["pan_deg"] == [-170.0, 170.0]
            assert (await p.request({"cmd": "goto", "pan_deg": 30.0}))["ok"]
            rec = await p.next("telemetry")
            for _ in range(100):
                if rec["record"]["target"]["pan_deg"] == pytest.approx(30.0):
                    break
                rec = await p.next("telemetry")
            assert rec["record"]["target"]["pan_deg"] == pytest.approx(30.0)
            assert rec["record"]["controller"] == hello["client"]
            bad = await p.request({"cmd": "goto", "pan_deg": "x"})
            assert bad == {"type": "reply", "cmd": "goto", "ok": False, "id": bad["id"],
                           "error": "goto: field 'pan_deg' must be a number, got \"x\""}  # fmt: skip
            unknown = await p.request({"cmd": "gotoo"})
            assert "did you mean 'goto'" in unknown["error"]
            await p.ws.send_str("{not json")
            assert "not JSON" in (await p.next("reply"))["error"]
            assert "telemetry anyway" in (await p.request({"cmd": "watch"}))["error"]
            replay = await p.request({"cmd": "replay", "file": "/etc/passwd"})
            assert replay["ok"] is False and "reads a file on the daemon's machine" in replay["error"]
            t0 = time.monotonic()
            await p.send({"cmd": "ping", "id": "p"})
            pong = await p.next("pong", id="p")
            assert t0 <= pong["t"] <= time.monotonic()
            # a ball move that is answered "ok" and carried no id sends nothing back
            await p.send({**BALL, "phase": "down", "px": 160, "py": 160})
            await p.send({**BALL, "phase": "move", "px": 200, "py": 160})
            await p.send({**BALL, "phase": "up"})
            marker = await p.request({"cmd": "stats"})
            assert marker["ok"]
        wait_for(lambda: daemon.state.target[0] < 0.5)  # the drag panned right from 30 deg

    with serving(daemon) as console:
        asyncio.run(scenario(console))


def test_a_page_gone_mid_drag_loses_its_input_and_gives_back_its_lease(daemon: Daemon) -> None:
    async def scenario(console: WebConsole) -> None:
        async with page(console) as p:
            await p.send({**BALL, "phase": "down", "px": 160, "py": 160})
            await p.send({**BALL, "phase": "move", "px": 190, "py": 160})
            assert (await p.request({"cmd": "lease", "action": "status"}))["lease"]["holder"] == p.hello[
                "client"
            ]
            while daemon.state.target == (0.0, 0.0, 0.0):
                await asyncio.sleep(0.01)
        # closed with the pointer still down
        wait_for(lambda: not daemon.state.input_ok and daemon.service.lease.holder is None)
        assert not daemon.state.cursor.dragging
        held = daemon.state.target  # hold: the target became the command when the page went away ...
        assert abs(held[0]) < 0.1  # ... not the -21.6 deg the drag had asked for
        time.sleep(0.2)
        assert daemon.state.target == held
        assert console.stats.lost_mid_drag == 1
        async with page(console) as p:
            await p.send({**BALL, "phase": "down", "px": 160, "py": 160})
            await p.send({**BALL, "phase": "up"})
            await p.request({"cmd": "stats"})
            assert daemon.state.input_ok  # the next page's drag brings the input back
        # a page that goes away between drags loses nothing, and gives the lease back too
        async with page(console) as p:
            assert (await p.request({"cmd": "goto", "pan_deg": 10.0}))["ok"]
        wait_for(lambda: daemon.service.lease.holder is None)
        assert daemon.state.input_ok and console.stats.lost_mid_drag == 1

    with serving(daemon) as console:
        asyncio.run(scenario(console))


def test_too_many_pages(daemon: Daemon) -> None:
    async def scenario(console: WebConsole) -> None:
        async with page(console) as p:
            assert p.hello["ok"]
            with pytest.raises(aiohttp.WSServerHandshakeError) as exc:
                async with page(console):
                    pass
            assert exc.value.status == 503

    with serving(daemon, max_clients=1) as console:
        asyncio.run(scenario(console))


def test_a_busy_port_is_one_line(daemon: Daemon) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        console = WebConsole(daemon.service, daemon.config, "127.0.0.1", port)
        with pytest.raises(
            WebConsoleError, match=rf"cannot listen on 127.0.0.1:{port}: Address already in use"
        ):
            console.start()


def test_urls() -> None:
    cfg = Config()
    clock = SystemClock()
    d = Daemon(cfg, FakeServoBus(cfg.joints, clock), ThreadedInput(None), clock)
    assert WebConsole(d.service, cfg, "127.0.0.1", 8080).url == "http://127.0.0.1:8080/"
    assert WebConsole(d.service, cfg, "::1", 8080, token=TOKEN).url == f"http://[::1]:8080/#token={TOKEN}"
    assert (
        WebConsole(d.service, cfg, "0.0.0.0", 80, token=TOKEN).url
        == f"http://{socket.gethostname()}:80/#token={TOKEN}"
    )


def test_bad_web_options_move_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--port", "/nonexistent/dxl", "--web", "80a"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["bridge: error: --web: '80a': the port must be a number from 0 to 65535, got '80a'"]


def test_without_aiohttp_the_command_says_how_to_install_it() -> None:
    code = (
        "import sys\n"
        "sys.modules['aiohttp'] = None\n"
        "from bridge.cli import main\n"
        "sys.exit(main(['run', '--port', '/nonexistent/dxl', '--web', '8080']))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 2
    assert out.stderr.strip() == (
        "bridge: error: --web: the web console needs aiohttp, an optional extra: install it with "
        "`uv sync --extra web` (or, from the checkout, `pip install '.[web]'`)"
    )


def test_help_does_not_import_aiohttp() -> None:
    code = (
        "import sys\n"
        "from bridge.cli import main\n"
        "for argv in (['--help'], ['run', '--help']):\n"
        "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
        "print('IMPORTED=' + ','.join(sorted(m for m in sys.modules if m.split('.')[0] == 'aiohttp')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "--web [HOST:]PORT" in out.stdout
    assert out.stdout.splitlines()[-1] == "IMPORTED="
