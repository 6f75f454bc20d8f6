"""``bridge run --web [HOST:]PORT``: the option and the service hook that start the web console
(:mod:`bridge.frontends.web.server`).

Listed in ``bridge run``'s services (:data:`bridge.cli.run.OPTION_HOOKS`,
:data:`bridge.cli.run.SERVICE_HOOKS`; :mod:`bridge.cli._services`); light, so ``bridge --help`` never
imports aiohttp. The service hook checks ``--web`` (or ``web.bind``) and that aiohttp is installed
before any device opens (a bad value or no aiohttp: exit 2, naming the fix); the extension it returns
starts the server (before the rig is set up), prints where it is (and its token) on stderr, and registers
its shutdown on the run's exit stack.
"""

from __future__ import annotations

import argparse
import contextlib
from typing import TYPE_CHECKING

from bridge.cli._say import say
from bridge.config import parse_bind
from bridge.errors import InputError

if TYPE_CHECKING:
    from bridge.config import Config
    from bridge.daemon.build import FrontEnd
    from bridge.daemon.commands.service import CommandService

__all__ = ["INSTALL_HINT", "add_options", "service"]

INSTALL_HINT = (
    "the web console needs aiohttp, an optional extra: install it with `uv sync --extra web` "
    "(or, from the checkout, `pip install '.[web]'`)"
)


def add_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--web",
        metavar="[HOST:]PORT",
        help=(
            "serve the web console (default host 127.0.0.1; port 0: any free one); beyond localhost the "
            "page needs a token (web.token, or one generated and printed at start)"
        ),
    )


def service(args: argparse.Namespace, cfg: Config) -> FrontEnd | None:
    text = getattr(args, "web", None)
    where = "--web"
    if text is None:
        text, where = cfg.web.bind, f"{cfg.source}: web.bind"
    if not text:
        return None
    try:
        host, port = parse_bind(text)
    except ValueError as exc:
        raise InputError(f"{where}: {text!r}: {exc}") from None
    try:
        import aiohttp  # noqa: F401  (only checked here; the server imports it when it starts)
    except ImportError:
        raise InputError(f"{where}: {INSTALL_HINT}") from None
    web_cfg = cfg.web

    def start(commands: CommandService, config: Config, stack: contextlib.ExitStack) -> None:
        from bridge.frontends.web.server import WebConsole, resolve_token

        console = WebConsole(
            commands,
            config,
            host,
            port,
            token=resolve_token(web_cfg.token, host),
            telemetry_hz=web_cfg.telemetry_hz,
            max_clients=web_cfg.max_clients,
        )
        console.start()  # WebConsoleError is a DeviceError: exit 1
        stack.callback(console.close)
        say(f"bridge run: web console at {console.url}")

    return start
