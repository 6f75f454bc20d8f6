"""Finding the servos on a bus (``bridge scan``): every ID, model, firmware and baud, in bounded time.

Protocol 2.0: one broadcast ping per baud. Every servo answers with a 14-byte status, in ID order; the
listening ends a quiet gap after the last reply (one more reply's time on the wire plus the largest Return
Delay Time and the USB latency), but never before the e-manual's worst case for the highest ID found so
far (its 14-byte status and 3 ms for every ID up to it, plus 16 ms: :func:`worst_case_s`), so a servo
that answers late is still heard; or after the first-reply window when nobody answers. That is
milliseconds where the SDK's ``broadcastPing`` always listens for the whole 252-ID window (807 ms at
1 Mbit/s). The SDK's window (``14 * 252`` bytes + 3 ms per ID + 16 ms) stays the upper bound.

Protocol 1.0 has no broadcast ping: every ID 0-253 is pinged in turn with the port's reply timeout (about
4.6 ms each at 1 Mbit/s with a 1 ms latency timer: 1.2 s per baud).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from bridge.servo.control_table import MODEL_NAMES, model_name
from bridge.servo.errors import TransactionError
from bridge.servo.link import DxlLink, ping_status_length
from bridge.servo.port import BusPort
from bridge.servo.protocols import PROTOCOL_1, PROTOCOL_2
from bridge.servo.timing import MAX_RETURN_DELAY_S, wire_time_s

__all__ = ["P1_BAUDS", "P2_BAUDS", "Found", "scan", "worst_case_s"]

log = logging.getLogger(__name__)

#: What ``--all-bauds`` tries: every X-series Baud Rate register value's rate
P2_BAUDS: tuple[int, ...] = PROTOCOL_2.scan_bauds
#: ... and the AX-12A's common rates 2 Mbit/s / (n + 1), n = 1, 3, 4, 7, 9, 16, 34, 103, 207
P1_BAUDS: tuple[int, ...] = PROTOCOL_1.scan_bauds
_MAX_ID = 252
_P1_MAX_ID = 253


@dataclass(frozen=True)
class Found:
    """One servo that answered."""

    id: int
    model_number: int
    firmware: int
    baud: int

    @property
    def model(self) -> str:
        return model_name(self.model_number)

    def as_json(self) -> dict[str, Any]:
        """Exactly the keys ``bridge scan --json`` prints."""
        return {
            "id": self.id,
            "model": self.model,
            "model_number": self.model_number,
            "firmware": self.firmware,
            "baud": self.baud,
        }


def scan(port: BusPort, protocol: int, bauds: Iterable[int]) -> list[Found]:
    """Every servo answering on ``port`` at each of ``bauds`` (sorted by baud, then ID)."""
    link = DxlLink(port, protocol)
    port.return_delay_s = MAX_RETURN_DELAY_S  # the servos' delays are not known yet
    each = _scan_p2 if link.proto.group_reads else _scan_p1  # broadcast ping, or ID by ID
    found: list[Found] = []
    for baud in bauds:
        port.set_baud(baud)
        found.extend(each(link, baud))
    return found


def worst_case_s(servo_id: int, baud: int) -> float:
    """When the broadcast ping's reply of ``servo_id`` may come at the latest: the SDK's (and the
    e-manual's) allowance of one 14-byte status and 3 ms per ID before it, plus 16 ms, counted for
    the IDs up to this one instead of all 253."""
    slots = servo_id + 1
    return wire_time_s(ping_status_length() * slots, baud) + 0.003 * slots + 0.016


def _scan_p2(link: DxlLink, baud: int) -> list[Found]:
    port = link.port
    status = ping_status_length()
    first = port.timeout_s(10, status)
    gap = port.timeout_s(0, status)
    longest = worst_case_s(_MAX_ID, baud)
    replies = link.broadcast_ping(first, gap, max(longest, first), lambda sid: worst_case_s(sid, baud))
    return [Found(sid, model, fw, baud) for sid, model, fw in replies]


def _scan_p1(link: DxlLink, baud: int) -> list[Found]:
    found = []
    for sid in range(_P1_MAX_ID + 1):
        model = link.ping(sid)
        if model is None:
            continue
        try:
            firmware = link.read(sid, link.proto.firmware_address, 1)[0]
        except TransactionError as exc:
            log.info("ID %d answers but its firmware version does not read: %s", sid, exc)
            firmware = 0
        found.append(Found(sid, model, firmware, baud))
    return found


def known_models() -> Sequence[str]:
    """Model names ``bridge scan`` can name."""
    return sorted(set(MODEL_NAMES.values()))
