"""Transactions on an open bus: the SDK's PacketHandler for single-servo instructions, our codec for the
per-tick group instructions. The only module besides :mod:`bridge.servo.port` that calls the SDK.

Every SDK result is turned into a value or an exception: a timeout is :class:`NoReplyError`, a bad CRC or
checksum :class:`CorruptReplyError`, an error number in the status :class:`ServoError`, an I/O failure
:class:`PortGoneError`. The Alert bit of every status the SDK returns is kept in :attr:`DxlLink.alerts`, since
the SDK itself only hands it back and forgets it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from typing import Any

import dynamixel_sdk

from bridge.servo.control_table import Item
from bridge.servo.errors import CorruptReplyError, NoReplyError, NotSupportedError, PortGoneError, ServoError
from bridge.servo.port import BusPort
from bridge.servo.protocol2 import (
    BROADCAST_ID,
    Instruction,
    Status,
    StatusStream,
    SyncRead,
    encode_instruction,
)
from bridge.servo.protocols import BusProtocol, protocol_of

__all__ = ["DxlLink"]

log = logging.getLogger(__name__)

_OK = dynamixel_sdk.COMM_SUCCESS
_BUSY = dynamixel_sdk.COMM_PORT_BUSY
_TIMEOUT = dynamixel_sdk.COMM_RX_TIMEOUT
_CORRUPT = dynamixel_sdk.COMM_RX_CORRUPT
_NOT_AVAILABLE = dynamixel_sdk.COMM_NOT_AVAILABLE
_PING_STATUS_LEN = 14  # a Protocol 2.0 ping status: 11 + model (2) + firmware (1)


class DxlLink:
    """An open :class:`BusPort` speaking ``protocol`` (1 or 2)."""

    def __init__(self, port: BusPort, protocol: int) -> None:
        self.port = port
        self.protocol = protocol
        self.proto: BusProtocol = protocol_of(protocol)
        self.packet: Any = dynamixel_sdk.PacketHandler(float(protocol))
        #: further tries of a read or write whose reply was lost or corrupt (both are idempotent)
        self.retries = 2
        self.retried = 0
        #: the last status error byte each ID sent through the SDK (Alert bit / hardware bits included)
        self.alerts: dict[int, int] = {}

    # -- SDK calls ------------------------------------------------------------------------------------
    def _sdk(self, call: Callable[..., Any], *args: Any) -> Any:
        """Run an SDK call; a stuck ``is_using`` (COMM_PORT_BUSY) is reset and the call retried once."""
        result = call(self.port, *args)
        if _comm(result) == _BUSY:
            self.port.is_using = False
            self.port.recoveries += 1
            log.warning("%s: the SDK's port state was stuck busy; reset", self.port.port_name)
            result = call(self.port, *args)
        return result

    def _check(self, comm: int, error: int, servo_id: int, what: str) -> None:
        if comm == _TIMEOUT:
            raise NoReplyError(f"no reply from ID {servo_id} to {what}")
        if comm == _CORRUPT:
            raise CorruptReplyError(f"corrupt reply from ID {servo_id} to {what}")
        if comm == _NOT_AVAILABLE:
            raise NotSupportedError(f"Protocol {self.protocol}.0 has no {what}")
        if comm != _OK:
            raise PortGoneError(f"{self.port.port_name}: {what} failed ({self.packet.getTxRxResult(comm)})")
        self.alerts[servo_id] = error
        if self.proto.refusal(error):
            raise ServoError(servo_id, error, self.protocol, what)

    def ping(self, servo_id: int) -> int | None:
        """The model number of ``servo_id``, or None when it does not answer."""
        model, comm, error = self._sdk(self.packet.ping, servo_id)
        if comm in (_TIMEOUT, _CORRUPT):
            return None
        self._check(comm, error, servo_id, "Ping")
        return int(model)

    def _with_retries(self, call: Callable[..., Any], *args: Any) -> Any:
        """An idempotent SDK transaction, tried again (``retries``) when its reply was lost or corrupt."""
        result = self._sdk(call, *args)
        for _ in range(self.retries):
            if _comm(result) not in (_TIMEOUT, _CORRUPT):
                break
            self.retried += 1
            result = self._sdk(call, *args)
        return result

    def read(self, servo_id: int, address: int, length: int) -> bytes:
        """``length`` bytes from ``address``."""
        data, comm, error = self._with_retries(self.packet.readTxRx, servo_id, address, length)
        self._check(comm, error, servo_id, f"a Read of {length} bytes at {address}")
        if len(data) != length:
            raise CorruptReplyError(f"ID {servo_id} sent {len(data)} bytes for a Read of {length}")
        return bytes(data)

    def read_item(self, servo_id: int, item: Item) -> int:
        data = self.read(servo_id, item.address, item.size)
        return int.from_bytes(data, "little", signed=item.signed)

    def write(self, servo_id: int, address: int, data: bytes, what: str = "") -> None:
        comm, error = self._with_retries(self.packet.writeTxRx, servo_id, address, len(data), list(data))
        self._check(comm, error, servo_id, what or f"a Write of {len(data)} bytes at {address}")

    def write_item(self, servo_id: int, item: Item, value: int) -> None:
        data = value.to_bytes(item.size, "little", signed=value < 0)
        self.write(servo_id, item.address, data, f"{item.name} = {value}")

    def write_no_reply(self, servo_id: int, address: int, data: bytes) -> None:
        comm = self._sdk(self.packet.writeTxOnly, servo_id, address, len(data), list(data))
        if comm != _OK:
            raise PortGoneError(f"{self.port.port_name}: write failed ({self.packet.getTxRxResult(comm)})")

    def reboot(self, servo_id: int) -> None:
        comm, error = self._sdk(self.packet.reboot, servo_id)
        self._check(comm, error, servo_id, "Reboot")

    def factory_reset(self, servo_id: int, option: int) -> None:
        if self.proto.factory_reset_options:
            comm, error = self._sdk(self.packet.factoryReset, servo_id, option)
        else:
            comm, error = self._sdk(self.packet.factoryReset, servo_id)
        self._check(comm, error, servo_id, "Factory Reset")

    def sync_write_p1(self, address: int, size: int, values: Sequence[tuple[int, int]]) -> None:
        """A Protocol 1.0 Sync Write (the SDK's encoder): ``values`` are ``(id, value)``."""
        params: list[int] = []
        for servo_id, value in values:
            params.append(servo_id)
            params.extend(value.to_bytes(size, "little"))
        comm = self._sdk(self.packet.syncWriteTxOnly, address, size, params, len(params))
        if comm != _OK:
            raise PortGoneError(
                f"{self.port.port_name}: sync write failed ({self.packet.getTxRxResult(comm)})"
            )

    # -- our codec (Protocol 2.0 group instructions) --------------------------------------------------
    def send(self, packet: bytes) -> None:
        self.port.send(packet)

    def request(self, packet: bytes, head: bytes, length: int, timeout_s: float) -> bytes | None:
        """Send ``packet`` and return the ``length``-byte reply that starts with ``head``, or None when it
        is not all there before the timeout. Bytes before the reply (noise, a late reply) are skipped."""
        port = self.port
        port.flush_input()
        port.send(packet)
        deadline = time.monotonic() + timeout_s
        data = port.receive(4096, deadline)
        if len(data) == length and data.startswith(head):
            return data
        return self.collect(data, head, length, deadline)

    def collect(self, data: bytes, head: bytes, length: int, deadline: float) -> bytes | None:
        """Go on receiving after ``data`` until a ``length``-byte reply starting with ``head`` is in,
        or the deadline; bytes before the reply are skipped."""
        port = self.port
        buf = bytearray(data)
        while True:
            i = buf.find(head)
            if i >= 0 and len(buf) - i >= length:
                return bytes(buf[i : i + length])
            if time.monotonic() >= deadline:
                return None
            more = port.receive(4096, deadline)
            if more:
                buf += more

    def sync_read(self, group: SyncRead, timeout_s: float, *, refusals: bool = False) -> dict[int, Status]:
        """Send a plain Sync Read and collect the status of each listed servo (with the data asked for)
        before the timeout. ``refusals``: a status with an error number is taken too, whatever its
        length (a servo that refuses the read may send less data)."""
        port = self.port
        port.flush_input()
        port.send(group.request)
        deadline = time.monotonic() + timeout_s
        stream = StatusStream()
        wanted = set(group.ids)
        got: dict[int, Status] = {}
        while len(got) < len(wanted):
            data = port.receive(4096, deadline)
            if not data:
                if time.monotonic() >= deadline:
                    break
                continue
            for status in stream.feed(data):
                # a status of another length is a late reply to an earlier transaction, not this one's
                if status.servo_id in wanted and (
                    len(status.params) == group.length or (refusals and self.proto.error_number(status.error))
                ):
                    got[status.servo_id] = status
        return got

    def broadcast_ping(
        self,
        first_wait_s: float,
        gap_s: float,
        longest_s: float,
        worst_case_s: Callable[[int], float] | None = None,
    ) -> list[tuple[int, int, int]]:
        """Protocol 2.0 broadcast ping: ``(id, model number, firmware)`` of every servo that answers.

        Listening ends ``first_wait_s`` after the ping if nobody answers, ``gap_s`` after the last reply
        otherwise but not before ``worst_case_s(highest ID heard)`` after the ping, and ``longest_s``
        after the ping at the latest (bounded by the replies, not by a fixed window for 252 IDs as in
        the SDK's broadcastPing).
        """
        port = self.port
        port.flush_input()
        port.send(encode_instruction(BROADCAST_ID, Instruction.PING))
        start = time.monotonic()
        end = start + longest_s
        deadline = min(start + first_wait_s, end)
        stream = StatusStream()
        found: dict[int, tuple[int, int, int]] = {}
        while True:
            data = port.receive(4096, deadline)
            now = time.monotonic()
            if data:
                for status in stream.feed(data):
                    p = status.params
                    if len(p) == 3 and status.servo_id not in found:
                        found[status.servo_id] = (status.servo_id, p[0] | p[1] << 8, p[2])
                        self.alerts[status.servo_id] = status.error
                quiet = now + gap_s
                if worst_case_s is not None and found:
                    quiet = max(quiet, start + worst_case_s(max(found)))
                deadline = min(quiet, end)
            elif now >= deadline:
                break
        if stream.corrupt:
            log.info("broadcast ping: %d corrupt replies skipped", stream.corrupt)
        return sorted(found.values())


def _comm(result: Any) -> int:
    """The communication result of an SDK call: ``comm``, ``(comm, error)`` or ``(value, comm, error)``."""
    if isinstance(result, int):
        return result
    return int(result[1] if len(result) == 3 else result[0])


def ping_status_length() -> int:
    """Bytes of one Protocol 2.0 ping status packet."""
    return _PING_STATUS_LEN


def alert(error: int, protocol: int) -> bool:
    """Whether a status error byte reports a hardware problem."""
    return bool(error & protocol_of(protocol).alert_mask)
