"""Failures of single transactions on the bus, and the port going away.

A :class:`TransactionError` is one transaction that did not work (no reply, a corrupt reply, a servo
that answered with an error number); the bus counts it and goes on. :class:`PortGoneError` is the port
itself failing (USB unplugged, the simulator killed): the bus drops it and reconnects.
"""

from __future__ import annotations

from bridge.errors import DeviceError
from bridge.servo.interface import ServoBusError
from bridge.servo.protocols import PROTOCOL_1, protocol_of

__all__ = [
    "CorruptReplyError",
    "NoReplyError",
    "NotSupportedError",
    "PortGoneError",
    "ServoError",
    "TransactionError",
]


class TransactionError(DeviceError):
    """One transaction failed; the port is still usable."""


class NoReplyError(TransactionError):
    """No (complete) reply before the timeout."""


class CorruptReplyError(TransactionError):
    """A reply arrived but its CRC/checksum or framing was wrong."""


class NotSupportedError(TransactionError):
    """The protocol has no such instruction (Protocol 1.0: reboot, sync read, broadcast ping)."""


class ServoError(TransactionError):
    """The servo answered with an error number (Protocol 2.0) or error bits (Protocol 1.0)."""

    def __init__(self, servo_id: int, error: int, protocol: int, what: str) -> None:
        self.servo_id = servo_id
        self.error = error
        self.protocol = protocol
        super().__init__(f"ID {servo_id} refused {what}: {protocol_of(protocol).describe_error(error)}")

    @property
    def number(self) -> int:
        """The Protocol 2.0 error number (1-7; 7 is Access Error), 0 on Protocol 1.0."""
        return protocol_of(self.protocol).error_number(self.error)


def describe_error_bits(error: int) -> str:
    """A Protocol 1.0 status error byte: ``0x08`` -> ``"range error"``."""
    return PROTOCOL_1.describe_error(error)


class PortGoneError(ServoBusError):
    """The port failed or vanished (the SDK's port state has been reset)."""
