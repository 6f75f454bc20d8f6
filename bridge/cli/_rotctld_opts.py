"""``bridge run --rotctld [HOST:]PORT``: the option and the service hook that start the rotctld server,
hamlib's NET rotator protocol (:mod:`bridge.frontends.rotctld.server`).

Listed in ``bridge run``'s services (:data:`bridge.cli.run.OPTION_HOOKS`,
:data:`bridge.cli.run.SERVICE_HOOKS`, :data:`bridge.cli.run.CONFIG_HOOKS`; :mod:`bridge.cli._services`).
The service hook checks ``--rotctld`` (or ``rotator.bind``) and the allow-list before any device opens
(a bad value: exit 2 naming it); the front end it returns listens on the TCP port (in use: exit 1,
before the rig is set up), prints where on stderr, and registers its shutdown on the run's exit stack.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
from typing import TYPE_CHECKING, Any

from bridge.cli._say import say
from bridge.config import parse_allow, parse_bind
from bridge.errors import InputError

if TYPE_CHECKING:
    from bridge.config import Config
    from bridge.daemon.build import FrontEnd
    from bridge.daemon.commands.service import CommandService

__all__ = ["add_options", "service", "with_option"]


def add_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--rotctld",
        metavar="[HOST:]PORT",
        help=(
            "serve hamlib's NET rotator protocol on this TCP port (usual 4533; default host 127.0.0.1; "
            "port 0: any free one): gpredict and rotctl -m 2 steer the rig (docs/rotctld.md); peers "
            "outside rotator.allow are closed unread"
        ),
    )


def with_option(args: argparse.Namespace, cfg: Any) -> Any:
    """``cfg`` with ``--rotctld`` in ``rotator.bind`` (what ``--print-config`` shows)."""
    text = getattr(args, "rotctld", None)
    if text is None:
        return cfg
    return dataclasses.replace(cfg, rotator=dataclasses.replace(cfg.rotator, bind=text))


def service(args: argparse.Namespace, cfg: Config) -> FrontEnd | None:
    text = getattr(args, "rotctld", None)
    where = "--rotctld"
    if text is None:
        text, where = cfg.rotator.bind, f"{cfg.source}: rotator.bind"
    if not text:
        return None
    try:
        host, port = parse_bind(text)
    except ValueError as exc:
        raise InputError(f"{where}: {text!r}: {exc}") from None
    try:
        allow = parse_allow(cfg.rotator.allow)
    except ValueError as exc:  # checked with the config already; kept for a config built in code
        raise InputError(f"{cfg.source}: rotator.allow: {exc}") from None

    def start(commands: CommandService, config: Config, stack: contextlib.ExitStack) -> None:
        from bridge.frontends.rotctld.server import RotatorSettings, RotctldServer

        rc = config.rotator
        settings = RotatorSettings(
            north_pan=rc.north_pan_rad(config.site), move_speed=math.radians(rc.move_speed_deg_s)
        )
        server = RotctldServer(commands, host, port, allow=allow, settings=settings)
        server.start()  # RotctldServerError is a DeviceError: exit 1
        stack.callback(server.close)
        bound_host, bound_port = server.address
        shown = f"[{bound_host}]" if ":" in bound_host else bound_host
        say(f"bridge run: rotctld on tcp {shown}:{bound_port}")

    return start
