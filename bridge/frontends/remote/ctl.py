"""Control messages and telemetry of remote rigs: what ``bridge ctl --remote KEY`` does.

:func:`request` sends one control message as a query on ``KEY/ctl`` and collects the replies, one per
rig (a key with a wildcard reaches every rig under it); :func:`watch` yields telemetry records from
``KEY/telemetry`` as they arrive.
"""

from __future__ import annotations

import contextlib
import queue
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from bridge.frontends.remote.protocol import (
    ProtocolError,
    ctl_key,
    decode_json,
    encode_json,
    rig_of,
    telemetry_key,
)
from bridge.frontends.remote.session import import_zenoh

if TYPE_CHECKING:
    import zenoh

__all__ = ["request", "watch"]


def request(
    session: zenoh.Session, key: str, message: dict[str, Any], *, timeout: float = 5.0
) -> list[tuple[str, dict[str, Any]]]:
    """``(rig, reply)`` for every rig that answered ``message`` on ``KEY/ctl`` within ``timeout`` s,
    sorted by rig; a reply that is not a JSON object becomes ``{"ok": false, "error": ...}``."""
    z = import_zenoh()
    out: list[tuple[str, dict[str, Any]]] = []
    replies = session.get(
        ctl_key(key),
        payload=encode_json(message),
        timeout=timeout,
        target=z.QueryTarget.ALL,
        consolidation=z.QueryConsolidation(z.ConsolidationMode.NONE),
    )
    for reply in replies:
        ok = reply.ok
        if ok is None:
            err = reply.err
            text = err.payload.to_string() if err is not None else "error"
            out.append((key, {"ok": False, "error": f"query failed: {text}"}))
            continue
        rig = rig_of(str(ok.key_expr), "ctl")
        try:
            obj = decode_json(ok.payload.to_bytes())
        except ProtocolError as exc:
            obj = {"ok": False, "error": f"unreadable reply: {exc}"}
        if not isinstance(obj, dict):
            obj = {"ok": False, "error": "unreadable reply: not a JSON object"}
        out.append((rig, obj))
    return sorted(out, key=lambda r: r[0])


def watch(
    session: zenoh.Session, key: str, *, timeout: float | None = None
) -> Iterator[tuple[str, dict[str, Any]]]:
    """``(rig, record)`` per telemetry record on ``KEY/telemetry``; ends after ``timeout`` s without one."""
    records: queue.Queue[tuple[str, dict[str, Any]]] = queue.Queue(maxsize=1024)

    def on_sample(sample: Any) -> None:
        try:
            rec = decode_json(sample.payload.to_bytes())
        except ProtocolError:
            return
        if isinstance(rec, dict):
            try:
                records.put_nowait((rig_of(str(sample.key_expr), "telemetry"), rec))
            except queue.Full:  # a reader that fell behind loses the oldest: latest wins
                with contextlib.suppress(queue.Empty):
                    records.get_nowait()
                records.put_nowait((rig_of(str(sample.key_expr), "telemetry"), rec))

    sub = session.declare_subscriber(telemetry_key(key), on_sample)
    try:
        while True:
            try:
                yield records.get(timeout=timeout)
            except queue.Empty:
                return
    finally:
        sub.undeclare()  # type: ignore[no-untyped-call]  # zenoh's stub leaves undeclare() unannotated
