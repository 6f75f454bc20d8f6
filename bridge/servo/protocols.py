"""What differs between Dynamixel Protocol 1.0 and 2.0, as one strategy object per protocol. Pure code.

The bus, the rig setup, the scan and the CLI pick the strategy once, from ``bus.protocol``
(:func:`protocol_of`), and ask it instead of testing the protocol number:

- the baud table (which rates the servos run at, which ``--all-bauds`` tries) and the ID range;
- which instructions exist (group reads, broadcast ping, reboot, the Bus Watchdog, factory reset options);
- the control-table family (where the goal, the present state and the firmware version are, the
  EEPROM block setup reads, which hardware-error bits exist and which status bits report them);
- how a status error byte reads (an error number plus the Alert bit, or AX-style error bits).

:data:`PROTOCOL_2` is the X-series' Protocol 2.0, :data:`PROTOCOL_1` the AX-12A's Protocol 1.0.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol

from bridge.servo.control_table import AX_ERROR_BITS, AX_HARDWARE_MASK, HARDWARE_ERROR_BITS, X_BAUD_RATES
from bridge.servo.protocol2 import ALERT_BIT, describe_error

__all__ = ["PROTOCOL_1", "PROTOCOL_2", "BusProtocol", "other_protocol", "protocol_of"]


class BusProtocol(Protocol):
    """The facts and small codecs one protocol brings."""

    @property
    def number(self) -> int:
        """1 or 2, as ``bus.protocol`` and the SDK's PacketHandler take it."""

    @property
    def name(self) -> str:
        """``"Protocol 2.0"``."""

    @property
    def family(self) -> str:
        """The control-table family its servos have: ``"X"`` (X-series) or ``"AX"`` (AX-12A)."""

    @property
    def max_id(self) -> int:
        """The highest servo ID (252 on Protocol 2.0, 253 on 1.0)."""

    @property
    def scan_bauds(self) -> tuple[int, ...]:
        """What ``bridge scan --all-bauds`` tries, lowest first."""

    @property
    def group_reads(self) -> bool:
        """Sync Read, Fast Sync Read and a broadcast ping exist (else: one read per servo, ID by ID)."""

    @property
    def has_watchdog(self) -> bool:
        """The servos have a Bus Watchdog (98)."""

    @property
    def has_reboot(self) -> bool:
        """The Reboot instruction exists."""

    @property
    def factory_reset_options(self) -> bool:
        """Factory Reset takes an option byte (all / all but ID / all but ID and baud)."""

    @property
    def factory_baud(self) -> int:
        """The baud a factory reset leaves (57600 on X-series, 1 Mbit/s on the AX-12A)."""

    @property
    def goal_item(self) -> tuple[int, int]:
        """(address, size) of Goal Position."""

    @property
    def present_item(self) -> tuple[int, int]:
        """(address, size) of the present state read per tick (position, velocity/speed)."""

    @property
    def firmware_address(self) -> int:
        """Address of Firmware Version."""

    @property
    def alert_mask(self) -> int:
        """The status error bits that report a hardware problem."""

    @property
    def error_bits(self) -> Mapping[str, int]:
        """Hardware-error names -> bit numbers (Hardware Error Status / status bits, and Shutdown)."""

    def baud_supported(self, baud: int) -> bool:
        """Whether the servos can run at ``baud`` bit/s."""

    def baud_rates_text(self) -> str:
        """The rates, for an error message."""

    def refusal(self, error: int) -> bool:
        """Whether a status error byte says the instruction was refused (not only a hardware alert)."""

    def describe_error(self, error: int) -> str:
        """A status error byte in words."""

    def error_number(self, error: int) -> int:
        """The Protocol 2.0 error number in a status error byte (7: Access Error); 0 on Protocol 1.0."""

    def decode_hardware_error(self, bits: int) -> tuple[str, ...]:
        """Names of the set hardware-error bits (unknown ones as ``bitN``)."""

    def shutdown_mask(self, names: list[str] | tuple[str, ...]) -> int:
        """The Shutdown register for these hardware-error names (those this protocol's servos have)."""


def _decode(bits: int, table: Mapping[str, int]) -> tuple[str, ...]:
    names = tuple(name for name, bit in table.items() if bits & (1 << bit))
    known = sum(1 << b for b in table.values())
    extra = tuple(f"bit{b}" for b in range(8) if bits & ~known & (1 << b))
    return names + extra


@dataclass(frozen=True)
class _Common:
    number: int
    name: str
    family: str
    max_id: int
    scan_bauds: tuple[int, ...]
    group_reads: bool
    has_watchdog: bool
    has_reboot: bool
    factory_reset_options: bool
    factory_baud: int
    goal_item: tuple[int, int]
    present_item: tuple[int, int]
    firmware_address: int
    alert_mask: int
    error_bits: Mapping[str, int] = field(repr=False)

    def decode_hardware_error(self, bits: int) -> tuple[str, ...]:
        return _decode(bits, self.error_bits)

    def shutdown_mask(self, names: list[str] | tuple[str, ...]) -> int:
        return sum(1 << self.error_bits[n] for n in set(names) if n in self.error_bits)


@dataclass(frozen=True)
class Protocol2(_Common):
    """Protocol 2.0 (X-series): an error number (1-7) plus the Alert bit (0x80) in every status."""

    def baud_supported(self, baud: int) -> bool:
        return baud in X_BAUD_RATES.values()

    def baud_rates_text(self) -> str:
        return ", ".join(str(b) for b in sorted(X_BAUD_RATES.values()))

    def refusal(self, error: int) -> bool:
        return bool(error & 0x7F)

    def describe_error(self, error: int) -> str:
        return describe_error(error)

    def error_number(self, error: int) -> int:
        return error & 0x7F


@dataclass(frozen=True)
class Protocol1(_Common):
    """Protocol 1.0 (AX-12A): the status error byte is a bit field; its hardware bits are alerts."""

    def baud_supported(self, baud: int) -> bool:
        """2 Mbit/s / (n + 1) for a register value n, within the 3 % the servos accept (57600 for
        n = 34, 115200 for n = 16), or MX's 2.25, 2.5 and 3 Mbit/s."""
        if baud <= 0:
            return False
        if baud in (2_250_000, 2_500_000, 3_000_000):
            return True
        n = round(2_000_000 / baud) - 1
        return any(
            0 <= k <= 254 and abs(2_000_000 / (k + 1) - baud) <= 0.03 * baud for k in (n - 1, n, n + 1)
        )

    def baud_rates_text(self) -> str:
        return (
            "2000000 / (n + 1) within 3 %: 1000000, 500000, 400000, 250000, 200000, 115200, 57600, 19200, "
            "9600, ..."
        )

    def refusal(self, error: int) -> bool:
        return bool(error & ~AX_HARDWARE_MASK & 0x7F)

    def describe_error(self, error: int) -> str:
        """``0x08`` -> ``"range error"``."""
        names = _decode(error, AX_ERROR_BITS)
        return ", ".join(n.replace("_", " ") + " error" for n in names) if names else "no error"

    def error_number(self, error: int) -> int:
        return 0


PROTOCOL_2: BusProtocol = Protocol2(
    number=2,
    name="Protocol 2.0",
    family="X",
    max_id=252,
    scan_bauds=tuple(sorted(X_BAUD_RATES.values())),
    group_reads=True,
    has_watchdog=True,
    has_reboot=True,
    factory_reset_options=True,
    factory_baud=57600,
    goal_item=(116, 4),
    present_item=(128, 8),
    firmware_address=6,
    alert_mask=ALERT_BIT,
    error_bits=HARDWARE_ERROR_BITS,
)
PROTOCOL_1: BusProtocol = Protocol1(
    number=1,
    name="Protocol 1.0",
    family="AX",
    max_id=253,
    # the AX-12A's common rates 2 Mbit/s / (n + 1), n = 1, 3, 4, 7, 9, 16, 34, 103, 207
    scan_bauds=tuple(sorted(round(2_000_000 / (n + 1)) for n in (1, 3, 4, 7, 9, 16, 34, 103, 207))),
    group_reads=False,
    has_watchdog=False,
    has_reboot=False,
    factory_reset_options=False,
    factory_baud=1_000_000,
    goal_item=(30, 2),
    present_item=(36, 4),
    firmware_address=2,
    alert_mask=AX_HARDWARE_MASK,
    error_bits=AX_ERROR_BITS,
)
_BY_NUMBER: Mapping[int, BusProtocol] = {1: PROTOCOL_1, 2: PROTOCOL_2}


def other_protocol(proto: BusProtocol) -> BusProtocol:
    """The other one (for a hint: "an AX-series servo needs --protocol 1")."""
    return PROTOCOL_1 if proto is PROTOCOL_2 else PROTOCOL_2


def protocol_of(number: int) -> BusProtocol:
    """The strategy of ``bus.protocol`` (1 or 2); ValueError for anything else."""
    try:
        return _BY_NUMBER[number]
    except KeyError:
        raise ValueError(f"no Dynamixel protocol {number!r} (1 or 2)") from None
