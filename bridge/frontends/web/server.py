"""The web console's server: aiohttp in a thread of its own, with its own asyncio loop.

Routes: ``GET /`` the page, ``GET /static/NAME`` its assets (a fixed list, read from the package once at
start: no directory is served), ``GET /ws`` the WebSocket. Message flow (``docs/web.md``):

- The page's first message is ``{"cmd": "hello", "token": ...}``; the server answers
  ``{"type": "hello", "ok": true, "client": "web:ADDR:N", ...}`` or refuses (wrong or missing token:
  close code 4401).
- Every other message is a command of the command layer (``bridge.daemon.commands``), submitted to the
  :class:`~bridge.daemon.commands.service.CommandService` under the page's client name (the lease applies
  as on the control socket). The answer comes back through ``loop.call_soon_threadsafe`` as
  ``{"type": "reply", "cmd": ..., "id": ..., "ok": ...}``: for every message that carried an ``id``,
  and for every refusal. ``{"cmd": "ping"}`` is answered here, ``{"type": "pong", "t": <daemon clock>}``.
- Telemetry: ``{"type": "telemetry", "record": {...}}`` (the hub's newest record) at most
  ``web.telemetry_hz`` times a second; a page that reads slowly gets the newest record, never a backlog.
- A page that goes away mid-drag (closed, crashed, its network gone: heartbeat pings every
  :data:`HEARTBEAT_S`) has lost its input: ``InputLost`` is streamed for it (the input-lost policy
  applies at once), and the page's lease is released.
- Bounds: each page may send :data:`MESSAGES_PER_S` messages a second (burst :data:`BURST`); beyond that
  the server stops reading from it for a while. At most ``web.max_clients`` pages that said hello;
  connections that have not said hello yet have a pool of their own (:data:`MAX_GREETING`; the oldest is
  closed to make room), so they can never lock out a page that holds the token.

The loop never waits on a browser: its answers are a ``call_soon_threadsafe`` (a lock and a byte on a
pipe). Telemetry is read from ``hub.latest``, so the loop does no work per page at all.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import json
import logging
import secrets
import socket
import threading
from collections import deque
from dataclasses import dataclass, field
from importlib import resources
from typing import TYPE_CHECKING, Any
from urllib.parse import urlsplit

from aiohttp import WSCloseCode, WSMsgType, web

from bridge import __version__
from bridge.config import MAPPING_MODES
from bridge.control.events import InputLost, InputResumed
from bridge.daemon.commands.limits import TokenBucket
from bridge.errors import DeviceError

if TYPE_CHECKING:
    from bridge.config import Config
    from bridge.daemon.commands.service import CommandService

log = logging.getLogger(__name__)

__all__ = [
    "ASSETS",
    "HEARTBEAT_S",
    "WebConsole",
    "WebConsoleError",
    "is_loopback",
    "load_assets",
    "resolve_token",
]

#: The page's files (``bridge/frontends/web/static/``) and their content types.
ASSETS = {
    "index.html": "text/html; charset=utf-8",
    "console.js": "text/javascript; charset=utf-8",
    "console.css": "text/css; charset=utf-8",
    "favicon.svg": "image/svg+xml",
}
HEARTBEAT_S = 2.0  # WebSocket ping interval; no pong within half of it closes the connection
HELLO_TIMEOUT_S = 5.0
BAD_TOKEN_DELAY_S = 0.5
MAX_MESSAGE = 64 * 1024
MAX_IN_FLIGHT = 64  # messages of one page the loop has not answered yet; more are refused
MAX_QUEUED = 512  # replies waiting for a page that does not read; more close the connection
MESSAGES_PER_S = 200.0  # a page's messages beyond this rate (and burst) wait: the server stops reading it
BURST = 400.0
MAX_GREETING = 16  # connections that have not said hello yet; the oldest is closed to make room
#: Control messages a page may not send, and why.
REFUSED = {
    "replay": "replay reads a file on the daemon's machine; start it there (bridge ctl replay FILE)",
}
#: Fields the console refuses in a command it otherwise passes on: they name a file on the daemon's machine.
REFUSED_FIELDS = {
    ("track", "tle"): "a TLE file is read on the daemon's machine; start it there (bridge ctl track --tle "
    "FILE), or track a body (sun, moon) from here",
}
CLOSE_AUTH = 4401
CLOSE_HELLO = 4400
CLOSE_FULL = 4503
CSP = (
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; "
    "base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
)
HEADERS = {
    "Content-Security-Policy": CSP,
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-cache",
}


class WebConsoleError(DeviceError):
    """The console cannot be served (address in use, unknown host): one line."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a bind address or a Host header's name) is this machine only."""
    h = host.strip("[]").lower()
    if h == "localhost" or h.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


def resolve_token(configured: str, host: str) -> str | None:
    """The page's token: ``web.token`` when set; none on a loopback bind; else a new random one."""
    if configured:
        return configured
    return None if is_loopback(host) else secrets.token_urlsafe(18)


def load_assets() -> dict[str, bytes]:
    root = resources.files("bridge.frontends.web") / "static"
    return {name: (root / name).read_bytes() for name in ASSETS}


@dataclass(eq=False)
class _Page:
    """One connected page."""

    ws: web.WebSocketResponse
    name: str
    wake: asyncio.Event = field(default_factory=asyncio.Event)
    queue: deque[str] = field(default_factory=deque)
    telemetry: str | None = None
    in_flight: int = 0
    dragging: bool = False  # its last ball message was down or move
    steered: bool = False  # it sent something that takes the lease
    bucket: TokenBucket | None = None
    #: read-only messages (state, stats, lease) sent after ones the loop has not answered yet: answered
    #: after those, so that a page's replies come in the order of its messages and reflect them
    deferred: deque[tuple[Any, Any, str | None]] = field(default_factory=deque)


@dataclass
class ConsoleStats:
    connections: int = 0
    refused: int = 0  # wrong Origin or Host, too many pages
    bad_tokens: int = 0
    messages: int = 0
    too_many_in_flight: int = 0
    lost_mid_drag: int = 0


class WebConsole:
    """Serves the console for ``daemon`` on ``host:port`` until :meth:`close` (port 0: any free port)."""

    def __init__(
        self,
        service: CommandService,
        config: Config,
        host: str,
        port: int,
        *,
        token: str | None = None,
        telemetry_hz: float = 30.0,
        max_clients: int = 8,
    ) -> None:
        self.service = service
        self.config = config
        self.hub = service.hub
        self.host = host
        self.port = port
        self.token = token or None
        self.loopback = is_loopback(host)
        self.telemetry_period = 1.0 / telemetry_hz
        self.max_clients = max_clients
        self.stats = ConsoleStats()
        self._assets = load_assets()
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._runner: web.AppRunner | None = None
        self._ticker: asyncio.Task[None] | None = None
        self._pages: set[_Page] = set()
        self._has_pages: asyncio.Event | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._closing = False
        self._lost_by_web = False
        self._count = 0
        self._greeting: list[web.WebSocketResponse] = []  # open, not said hello yet (oldest first)

    # -- lifecycle (any thread) -------------------------------------------------------------------------
    @property
    def url(self) -> str:
        """Where to point a browser (with the token in the fragment, which is never sent to a server)."""
        shown = self.host
        if shown in ("", "0.0.0.0", "::"):
            shown = socket.gethostname()
        if ":" in shown:
            shown = f"[{shown}]"
        url = f"http://{shown}:{self.port}/"
        return url + f"#token={self.token}" if self.token else url

    @property
    def pages(self) -> int:
        return len(self._pages)

    def start(self) -> None:
        """Listen (raises :class:`WebConsoleError`), then serve in the ``web-console`` thread."""
        self._sock = self._listen()
        self.port = self._sock.getsockname()[1]
        self._thread = threading.Thread(target=self._main, name="web-console", daemon=True)
        self._thread.start()
        self._ready.wait(10.0)
        if self._error is not None or not self._ready.is_set():
            self.close()
            raise WebConsoleError(f"web console: could not start: {self._error or 'timed out'}")
        log.info("web console at %s:%d", self.host, self.port)

    def _listen(self) -> socket.socket:
        where = f"{self.host}:{self.port}"
        try:
            infos = socket.getaddrinfo(self.host, self.port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
        except socket.gaierror as exc:
            raise WebConsoleError(f"web console: cannot resolve {self.host!r}: {exc.strerror}") from None
        family, kind, proto, _, addr = infos[0]
        sock = socket.socket(family, kind, proto)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind(addr)
            sock.listen(16)
        except OSError as exc:
            sock.close()
            raise WebConsoleError(f"web console: cannot listen on {where}: {exc.strerror or exc}") from None
        sock.setblocking(False)
        return sock

    def close(self) -> None:
        """Close every page's connection and stop the server (at most a few seconds). Idempotent."""
        loop, thread = self._loop, self._thread
        self._thread = None
        if loop is not None and thread is not None and thread.is_alive():
            with contextlib.suppress(Exception):
                asyncio.run_coroutine_threadsafe(self._shutdown(), loop).result(timeout=5.0)
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(loop.stop)
            thread.join(timeout=5.0)
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    # -- the server's thread --------------------------------------------------------------------------
    def _main(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._startup())
        except Exception as exc:
            self._error = exc
            self._ready.set()
            loop.close()
            return
        self._ready.set()
        try:
            loop.run_forever()
        finally:
            tasks = [t for t in asyncio.all_tasks(loop) if not t.done()]
            for t in tasks:
                t.cancel()
            if tasks:
                loop.run_until_complete(asyncio.gather(*tasks, return_exceptions=True))
            loop.close()

    async def _startup(self) -> None:
        assert self._sock is not None
        self._has_pages = asyncio.Event()
        app = web.Application(client_max_size=MAX_MESSAGE)
        app.router.add_get("/", self._index)
        app.router.add_get("/static/{name}", self._static)
        app.router.add_get("/ws", self._websocket)
        runner = web.AppRunner(app, access_log=None, handle_signals=False, shutdown_timeout=1.0)
        await runner.setup()
        await web.SockSite(runner, self._sock).start()
        self._runner = runner
        self._ticker = asyncio.get_running_loop().create_task(self._telemetry())

    async def _shutdown(self) -> None:
        self._closing = True
        for page in list(self._pages):
            with contextlib.suppress(Exception):
                await page.ws.close(code=WSCloseCode.GOING_AWAY, message=b"the daemon is stopping")
        if self._ticker is not None:
            self._ticker.cancel()
        if self._runner is not None:
            await self._runner.cleanup()

    # -- HTTP -----------------------------------------------------------------------------------------
    def _asset(self, name: str) -> web.Response:
        return web.Response(body=self._assets[name], content_type=None, headers=self._headers(name))

    @staticmethod
    def _headers(name: str) -> dict[str, str]:
        return {**HEADERS, "Content-Type": ASSETS[name]}

    async def _index(self, request: web.Request) -> web.Response:
        return self._asset("index.html")

    async def _static(self, request: web.Request) -> web.Response:
        name = request.match_info["name"]
        if name not in self._assets:
            raise web.HTTPNotFound()
        return self._asset(name)

    def _refusal(self, request: web.Request) -> str | None:
        """Why a WebSocket upgrade is refused (``None``: it is not)."""
        origin = request.headers.get("Origin")
        if origin is not None and urlsplit(origin).netloc.lower() != request.host.lower():
            return f"origin {origin!r} is not this console's"
        if self.token is None:
            # No token: only pages this machine loaded from a loopback name (no DNS rebinding).
            name = urlsplit("//" + request.host).hostname or ""
            if not is_loopback(name):
                return f"host {request.host!r} is not a loopback name"
        return None

    async def _websocket(self, request: web.Request) -> web.StreamResponse:
        problem = self._refusal(request)
        if problem is not None:
            self.stats.refused += 1
            log.warning("web console: refused %s: %s", request.remote, problem)
            return web.Response(status=403, text=f"refused: {problem}\n")
        if len(self._pages) >= self.max_clients:
            self.stats.refused += 1
            return web.Response(
                status=503, text=f"{self.max_clients} pages are connected (web.max_clients)\n"
            )
        ws = web.WebSocketResponse(heartbeat=HEARTBEAT_S, max_msg_size=MAX_MESSAGE, compress=False)
        await ws.prepare(request)
        if len(self._greeting) >= MAX_GREETING:  # make room: the oldest silent connection goes
            oldest = self._greeting.pop(0)
            self.stats.refused += 1
            asyncio.get_running_loop().create_task(oldest.close(code=CLOSE_HELLO, message=b"no hello"))
        self._greeting.append(ws)
        try:
            said_hello = await self._hello(ws)
        finally:
            with contextlib.suppress(ValueError):
                self._greeting.remove(ws)
        if not said_hello:
            return ws
        if len(self._pages) >= self.max_clients:  # filled up while this one said hello
            self.stats.refused += 1
            await ws.close(code=CLOSE_FULL, message=b"web.max_clients pages are connected")
            return ws
        self._count += 1
        page = _Page(ws, f"web:{request.remote}:{self._count}")
        page.bucket = TokenBucket(MESSAGES_PER_S, BURST, self.service.clock.monotonic())
        self.stats.connections += 1
        log.info("web console: %s connected", page.name)
        self._queue(page, self._welcome(page))
        latest = self.hub.latest
        if latest is not None:
            page.telemetry = json.dumps({"type": "telemetry", "record": latest}, separators=(",", ":"))
        self._pages.add(page)
        assert self._has_pages is not None
        self._has_pages.set()
        sender = asyncio.get_running_loop().create_task(self._sender(page))
        try:
            async for msg in ws:
                wait = max(page.bucket.take(self.service.clock.monotonic()), self.service.admit())
                if wait > 0:  # too fast (this page, or all clients): stop reading this page for a while
                    await asyncio.sleep(wait)
                if msg.type == WSMsgType.TEXT:
                    self._message(page, msg.data)
                elif msg.type == WSMsgType.BINARY:
                    self._queue(page, {"type": "reply", "ok": False, "error": "send JSON text messages"})
                else:
                    break
        finally:
            self._pages.discard(page)
            if not self._pages:
                self._has_pages.clear()
            sender.cancel()
            self._gone(page)
            log.info("web console: %s disconnected", page.name)
        return ws

    async def _hello(self, ws: web.WebSocketResponse) -> bool:
        # one deadline for the whole wait: ws.receive's own timeout restarts with every heartbeat pong,
        # so a client that answers pings and never says hello would stay connected
        try:
            async with asyncio.timeout(HELLO_TIMEOUT_S):
                msg = await ws.receive()
        except TimeoutError:
            await ws.close(code=CLOSE_HELLO, message=b"no hello")
            return False
        hello: Any = None
        if msg.type == WSMsgType.TEXT:
            with contextlib.suppress(ValueError, RecursionError):  # RecursionError: nested too deep
                hello = json.loads(msg.data)
        if not isinstance(hello, dict) or hello.get("cmd") != "hello":
            if not ws.closed:
                await ws.send_str(
                    json.dumps(
                        {"type": "hello", "ok": False, "error": 'the first message must be {"cmd": "hello"}'}
                    )
                )
                await ws.close(code=CLOSE_HELLO, message=b"no hello")
            return False
        if self.token is not None:
            given = hello.get("token")
            if not isinstance(given, str) or not hmac.compare_digest(given.encode(), self.token.encode()):
                self.stats.bad_tokens += 1
                await asyncio.sleep(BAD_TOKEN_DELAY_S)
                error = "wrong token" if isinstance(given, str) and given else "this console needs its token"
                await ws.send_str(json.dumps({"type": "hello", "ok": False, "auth": "token", "error": error}))
                await ws.close(code=CLOSE_AUTH, message=b"token")
                return False
        return True

    def _welcome(self, page: _Page) -> dict[str, Any]:
        idle = self.config.mapping.idle_end_s
        return {
            "type": "hello",
            "ok": True,
            "client": page.name,
            "version": __version__,
            "modes": list(MAPPING_MODES),
            # a held, unmoving pointer resends its position this often, so the drag's idle end does not
            # end a drag whose button is still down
            "keepalive_s": round(max(0.005, min(0.1, idle / 3.0)), 6),
            "heartbeat_s": HEARTBEAT_S,
            "telemetry_hz": 1.0 / self.telemetry_period,
        }

    # -- messages (the server's loop) -----------------------------------------------------------------
    def _message(self, page: _Page, text: str) -> None:
        self.stats.messages += 1
        try:
            msg = json.loads(text)
        except (ValueError, RecursionError) as exc:  # RecursionError: nested too deep
            self._queue(page, {"type": "reply", "ok": False, "error": f"not JSON: {exc}"})
            return
        ident = msg.get("id") if isinstance(msg, dict) else None
        cmd = msg.get("cmd") if isinstance(msg, dict) else None
        if cmd in ("ping", "hello", "watch"):
            if cmd == "ping":
                reply: dict[str, Any] = {"type": "pong", "t": self.service.clock.monotonic()}
            elif cmd == "hello":
                reply = self._welcome(page)
            else:
                reply = {
                    "type": "reply",
                    "cmd": cmd,
                    "ok": False,
                    "error": "watch: pages get telemetry anyway",
                }
            if ident is not None:
                reply["id"] = ident
            self._queue(page, reply)
            return
        refused = REFUSED.get(cmd) if isinstance(cmd, str) else None
        if refused is None and isinstance(msg, dict):
            refused = next((why for (c, key), why in REFUSED_FIELDS.items() if c == cmd and key in msg), None)
        if refused is not None:
            self._queue(
                page,
                {"type": "reply", "cmd": cmd, "id": ident, "ok": False, "error": f"{cmd}: {refused}"},
            )
            return
        if page.in_flight >= MAX_IN_FLIGHT:
            self.stats.too_many_in_flight += 1
            self._queue(
                page,
                {"type": "reply", "cmd": cmd if isinstance(cmd, str) else None, "id": ident, "ok": False,
                 "error": f"more than {MAX_IN_FLIGHT} messages wait for the daemon; slow down"},
            )  # fmt: skip
            return
        if cmd == "ball" and isinstance(msg, dict):
            phase = msg.get("phase")
            if phase == "down" and self._lost_by_web:
                self._lost_by_web = False
                self.service.steer(page.name, [InputResumed()])
            page.dragging = phase in ("down", "move")
        registry = self.service.registry
        if isinstance(cmd, str) and cmd in registry and registry.get(cmd).steers:
            page.steered = True
        name = cmd if isinstance(cmd, str) else None
        if (
            page.in_flight
            and isinstance(cmd, str)
            and cmd in registry
            and registry.get(cmd).where == "service"
        ):
            page.deferred.append((msg, ident, name))
            return
        self._submit(page, msg, ident, name)

    def _submit(self, page: _Page, msg: Any, ident: Any, name: str | None) -> None:
        page.in_flight += 1
        loop = self._loop
        assert loop is not None

        def on_reply(reply: dict[str, Any]) -> None:  # the daemon's thread: hand over, never wait
            with contextlib.suppress(RuntimeError):  # the console's loop is closed: nobody to tell
                loop.call_soon_threadsafe(self._answered, page, ident, name, reply)

        self.service.submit(msg, page.name, on_reply=on_reply)

    def _answered(self, page: _Page, ident: Any, cmd: str | None, reply: dict[str, Any]) -> None:
        page.in_flight -= 1
        self._reply(page, ident, cmd, reply)
        while page.deferred and not page.in_flight:
            self._submit(page, *page.deferred.popleft())

    def _reply(self, page: _Page, ident: Any, cmd: str | None, reply: dict[str, Any]) -> None:
        ok = bool(reply.get("ok"))
        if cmd == "ball" and not ok:
            page.dragging = False  # refused (the lease): this page is not steering
        if ident is None and ok:
            return
        out: dict[str, Any] = {"type": "reply", "cmd": cmd, **reply}
        if ident is not None:
            out["id"] = ident
        self._queue(page, out)

    def _queue(self, page: _Page, obj: dict[str, Any]) -> None:
        if page.ws.closed:
            return
        if len(page.queue) >= MAX_QUEUED:
            log.warning("web console: %s does not read its replies; closing it", page.name)
            page.queue.clear()
            asyncio.get_running_loop().create_task(
                page.ws.close(code=WSCloseCode.POLICY_VIOLATION, message=b"not reading")
            )
            return
        page.queue.append(json.dumps(obj, separators=(",", ":")))
        page.wake.set()

    async def _sender(self, page: _Page) -> None:
        """The only writer of a page's socket: its replies in order, then the newest telemetry."""
        try:
            while True:
                await page.wake.wait()
                page.wake.clear()
                while page.queue:
                    await page.ws.send_str(page.queue.popleft())
                tel, page.telemetry = page.telemetry, None
                if tel is not None:
                    await page.ws.send_str(tel)
        except (ConnectionError, RuntimeError):
            return  # the page went away; its handler cleans up

    async def _telemetry(self) -> None:
        """Every telemetry period while pages are connected: the hub's newest record to each page."""
        assert self._has_pages is not None
        last_seq: object = None
        while True:
            await self._has_pages.wait()
            await asyncio.sleep(self.telemetry_period)
            rec = self.hub.latest
            if rec is None or rec.get("seq") == last_seq:
                continue
            last_seq = rec.get("seq")
            text = json.dumps({"type": "telemetry", "record": rec}, separators=(",", ":"))
            for page in self._pages:
                page.telemetry = text
                page.wake.set()

    def _gone(self, page: _Page) -> None:
        """A page's connection ended: mid-drag its input is lost; its lease is given back."""
        if self._closing:
            return
        if page.dragging:
            self.stats.lost_mid_drag += 1
            self._lost_by_web = True
            log.warning("web console: %s went away mid-drag: the input-lost policy applies", page.name)
            self.service.steer(page.name, [InputLost()])
        if page.steered:
            self.service.release(page.name)
