"""``bridge ctl --remote KEY [--client NAME] [--zenoh-connect ENDPOINT]... [--zenoh-config FILE] COMMAND``:
the control socket's commands sent to remote rigs over Zenoh (:mod:`bridge.frontends.remote.ctl`).

A key without a wildcard talks to one rig and prints what the socket would (one reply, ``watch`` its
telemetry). A key with a wildcard reaches every rig under it: one line per rig, ``{"rig": KEY, ...}``
(``watch``: each record's line prefixed with its rig; ``--json``: the records with a ``rig`` key).
Exit codes as for the socket: a reply with ``ok: false`` -> its error on stderr, exit 2; no rig answers
-> exit 1. The lease name is ``remote:`` + ``--client``, else ``remote.client``, else ``ctl:USER@HOST``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from typing import Any

from bridge.cli._say import say
from bridge.errors import DeviceError, InputError

from ._remote import add_zenoh_args, client_name, fleet_key, remote_config

__all__ = ["add_ctl_args", "run_remote"]

REPLY_TIMEOUT_S = 5.0


def add_ctl_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--remote",
        type=fleet_key,
        metavar="KEY",
        help="talk to the rig KEY over Zenoh instead (a wildcard: every rig under it); docs/remote.md",
    )
    p.add_argument(
        "--client", type=client_name, metavar="NAME", help="with --remote: this client's name in the lease"
    )
    add_zenoh_args(p, listen=False)


def run_remote(
    args: argparse.Namespace,
    message_of: Callable[[argparse.Namespace], dict[str, Any]],
    line_of: Callable[[dict[str, Any]], str],
) -> int:
    from bridge.frontends.remote.protocol import has_wildcard
    from bridge.frontends.remote.session import close_session, default_client, open_session, session_config

    from ._rig import load_rig_config

    if args.socket:
        raise InputError("give --socket or --remote, not both")
    key: str = args.remote
    fleet = has_wildcard(key)
    cfg = load_rig_config(argparse.Namespace(config=args.config))
    rcfg = remote_config(args, cfg)
    zc = session_config(rcfg)
    msg = None if args.ctl_command == "watch" else message_of(args)
    if msg is not None:
        msg = {**msg, "client": args.client or rcfg.client or default_client("ctl")}
    session = open_session(zc)
    try:
        if msg is None:
            return _watch(session, key, fleet, args, line_of)
        from bridge.frontends.remote.ctl import request

        replies = request(session, key, msg, timeout=REPLY_TIMEOUT_S)
    finally:
        close_session(session)
    if not replies:
        raise DeviceError(f"{key}: no rig answers (is `bridge run --remote {key}` running and reachable?)")
    indent = 2 if args.ctl_command in ("state", "stats") and not fleet else None
    errors = []
    for rig, reply in replies:
        if not reply.get("ok"):
            errors.append(f"{rig}: {reply.get('error', 'the daemon refused the request')}" if fleet else
                          str(reply.get("error", "the daemon refused the request")))  # fmt: skip
            continue
        print(json.dumps({"rig": rig, **reply} if fleet else reply, indent=indent))
    if errors:
        for e in errors[:-1]:
            say(f"bridge: error: {e}")
        raise InputError(errors[-1])
    return 0


def _watch(
    session: Any,
    key: str,
    fleet: bool,
    args: argparse.Namespace,
    line_of: Callable[[dict[str, Any]], str],
) -> int:
    from bridge.frontends.remote.ctl import watch

    for n, (rig, rec) in enumerate(watch(session, key), start=1):
        if args.json:
            print(json.dumps({"rig": rig, **rec} if fleet else rec))
        else:
            print(f"{rig}  {line_of(rec)}" if fleet else line_of(rec))
        sys.stdout.flush()
        if args.count is not None and n >= args.count:
            break
    return 0
