"""A faulty link for the end-to-end tests: forwards ``SRC/input`` to ``DST/input`` over Zenoh, dropping,
duplicating and reordering chosen messages (counted among those that carry reports, from 1).

    python tests/frontends/remote/relay.py --listen EP --connect EP --src KEY --dst KEY [--drop N]...
        [--dup N]...
        [--swap N]...

``--swap N`` holds message N back and sends it after message N + 1. Prints ``ready`` once the gimbal at DST
listens, then one line per fault as it happens (``drop 5 seq=12``), and serves until SIGTERM.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from typing import Any

from bridge.config import RemoteConfig
from bridge.frontends.remote.session import close_session, open_session, session_config


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--listen", required=True)
    p.add_argument("--connect", required=True)
    p.add_argument("--src", required=True)
    p.add_argument("--dst", required=True)
    p.add_argument("--drop", type=int, action="append", default=[])
    p.add_argument("--dup", type=int, action="append", default=[])
    p.add_argument("--swap", type=int, action="append", default=[])
    args = p.parse_args()
    session = open_session(session_config(RemoteConfig(listen=[args.listen], connect=[args.connect])))
    pub = session.declare_publisher(f"{args.dst}/input")
    matched = threading.Event()
    listener = pub.declare_matching_listener(lambda st: matched.set() if st.matching else None)
    lock = threading.Lock()
    state: dict[str, Any] = {"n": 0, "held": None}

    def say(text: str) -> None:
        print(text, flush=True)

    def on_sample(sample: Any) -> None:
        payload = sample.payload.to_bytes()
        msg = json.loads(payload)
        with lock:
            has_reports = bool(msg.get("batch", {}).get("reports"))
            if has_reports:
                state["n"] += 1
            n = state["n"]
            if has_reports and n in args.drop:
                say(f"drop {n} seq={msg['seq']}")
                return
            if has_reports and n in args.swap:
                state["held"] = (n, msg["seq"], payload)
                return
            pub.put(payload)
            if has_reports and n in args.dup:
                pub.put(payload)
                say(f"dup {n} seq={msg['seq']}")
            held = state["held"]
            if held is not None:
                state["held"] = None
                pub.put(held[2])
                say(f"swap {held[0]} seq={held[1]} after seq={msg['seq']}")

    sub = session.declare_subscriber(f"{args.src}/input", on_sample)
    if not matched.wait(20.0):
        print("the gimbal never listened", file=sys.stderr)
        return 1
    say("ready")
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    done.wait()
    sub.undeclare()
    listener.undeclare()
    close_session(session)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
