"""``bridge run --remote KEY [--zenoh-listen ENDPOINT]... [--zenoh-connect ENDPOINT]... [--zenoh-config
FILE]``: the daemon also served over Zenoh (:mod:`bridge.frontends.remote.gimbal`).

Listed in ``bridge run``'s services (:data:`bridge.cli.run.OPTION_HOOKS`,
:data:`bridge.cli.run.SERVICE_HOOKS`; :mod:`bridge.cli._services`). Remote operation is off unless
``--remote`` or ``remote.key`` is given; then, without ``--hid``, no trackball is opened on the gimbal's
machine. Everything is checked before a device opens (a bad key, endpoint or Zenoh file, or Zenoh
missing: exit 2).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
from typing import TYPE_CHECKING, Any

from bridge.errors import InputError

from ._remote import add_zenoh_args, remote_config, rig_key

if TYPE_CHECKING:
    from bridge.daemon.build import FrontEnd
    from bridge.daemon.commands.service import CommandService

log = logging.getLogger(__name__)


def add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--remote",
        type=rig_key,
        metavar="KEY",
        help="also serve the rig over Zenoh on key KEY (input, ctl, state, telemetry; docs/remote.md)",
    )
    add_zenoh_args(p, listen=True)


def remote_service(args: argparse.Namespace, cfg: Any) -> FrontEnd | None:
    key = args.remote or cfg.remote.key
    if not key:
        if args.zenoh_listen or args.zenoh_connect or args.zenoh_config:
            raise InputError("--zenoh-listen, --zenoh-connect and --zenoh-config need --remote KEY")
        return None
    from bridge.frontends.remote.session import boot_id, close_session, open_session, session_config

    rcfg = remote_config(args, cfg)
    zc = session_config(rcfg)  # Zenoh missing, a bad file or endpoint: exit 2 before anything opens
    args.no_default_hid = True  # remote input instead of the config's trackball, unless --hid says

    def start(commands: CommandService, config: Any, stack: contextlib.ExitStack) -> None:
        from bridge.frontends.remote.gimbal import GimbalService

        session = open_session(zc)
        stack.callback(close_session, session)
        service = GimbalService(session, key, commands, commands.clock, rcfg, boot=boot_id())
        service.start()
        stack.callback(service.close)
        listening = ", ".join(rcfg.listen) or (
            f"the endpoints of {rcfg.zenoh_config}" if rcfg.zenoh_config else "no endpoint"
        )
        connecting = ", ".join(rcfg.connect) or "none"
        log.info("remote: rig %s on Zenoh (listening on %s; connecting to %s)", key, listening, connecting)
        if not (rcfg.listen or rcfg.connect or rcfg.zenoh_config or rcfg.multicast_scouting):
            log.warning(
                "remote: %s can be reached by nobody: give --zenoh-listen or --zenoh-connect "
                "(or remote.listen, remote.connect, remote.zenoh_config)",
                key,
            )

    return start
