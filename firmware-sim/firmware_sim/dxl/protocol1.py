"""Dynamixel Protocol 1.0 and a simulated AX-12A (e-manual ``protocol1.md``, ``ax/ax-12a.md``).

Pure code, no I/O. Layout::

    instruction: FF FF | ID | LEN | INST | P1..Pn | CHK        LEN = n + 2
    status:      FF FF | ID | LEN | ERR  | P1..Pn | CHK        CHK = ~(ID + LEN + INST/ERR + sum(P)) & 0xFF

No reserved byte, no stuffing, 1-byte addresses and lengths, IDs 0-253, 0xFE broadcast. The status ERR
byte is a bit field (:class:`ErrorBit`), not a number as in Protocol 2.0.

AX-12A behaviour simulated: Ping, Read, Write, Reg Write, Action, Factory Reset (0x06, no option), Sync
Write (0x83); Status Return Level (16) and Return Delay Time (5); Lock (47: EEPROM and the limits
read-only until power off); Goal Position outside CW/CCW Angle Limit -> Angle Limit error bit, value not
taken; out-of-range values, read-only or undefined addresses -> Range error bit; an undefined instruction
or Action without Reg Write -> Instruction error bit; a bad checksum -> Checksum error bit. Joint mode
moves at Moving Speed (32; 0 = as fast as it goes), wheel mode (both angle limits 0) turns at Moving Speed
(0-1023 CCW, 1024-2047 CW). Hardware errors (voltage outside 12/13, temperature above 11, injected
overload) set their bits in every status; a bit set in Shutdown (18) turns torque off (Torque Limit 0, as
the e-manual says) until Torque Limit is written again or power is cycled.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntFlag

from .control_table import Access, Item, ModelSpec, Units
from .motor import MotionSettings, Motor
from .protocol2 import InstructionPacket, PacketError

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
MAX_PACKET_LEN = 250

PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
FACTORY_RESET = 0x06
SYNC_WRITE = 0x83


class ErrorBit(IntFlag):
    NONE = 0
    INPUT_VOLTAGE = 0x01
    ANGLE_LIMIT = 0x02
    OVERHEATING = 0x04
    RANGE = 0x08
    CHECKSUM = 0x10
    OVERLOAD = 0x20
    INSTRUCTION = 0x40


def checksum(body: bytes) -> int:
    """Checksum of ID..last parameter."""
    return ~sum(body) & 0xFF


def _frame(servo_id: int, first: int, params: bytes) -> bytes:
    if not 0 <= servo_id <= BROADCAST_ID:
        raise PacketError(f"protocol 1.0 packet ID {servo_id} is not 0-254")
    if len(params) + 6 > MAX_PACKET_LEN:
        raise PacketError(f"protocol 1.0 packet of {len(params) + 6} bytes is longer than {MAX_PACKET_LEN}")
    body = bytes((servo_id, len(params) + 2, first)) + params
    return HEADER + body + bytes((checksum(body),))


def encode_instruction(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    return _frame(servo_id, instruction, params)


def encode_status(servo_id: int, error: int, params: bytes = b"") -> bytes:
    return _frame(servo_id, error, params)


@dataclass(frozen=True, slots=True)
class Status1:
    servo_id: int
    error: int
    params: bytes


def _check(packet: bytes, what: str) -> None:
    if len(packet) < 6 or packet[:2] != HEADER:
        raise PacketError(f"{what}: not FF FF and at least 6 bytes")
    if packet[3] + 4 != len(packet):
        raise PacketError(f"{what}: LEN field says {packet[3]} but {len(packet) - 4} bytes follow it")
    calc = checksum(packet[2:-1])
    if packet[-1] != calc:
        raise PacketError(f"{what}: checksum is 0x{packet[-1]:02x}, expected 0x{calc:02x}")


def decode_instruction(packet: bytes) -> InstructionPacket:
    _check(packet, "protocol 1.0 instruction packet")
    return InstructionPacket(packet[2], packet[4], bytes(packet[5:-1]))


def decode_status(packet: bytes) -> Status1:
    _check(packet, "protocol 1.0 status packet")
    return Status1(packet[2], packet[4], bytes(packet[5:-1]))


class Protocol1Parser:
    """Streaming receiver for Protocol 1.0 instruction packets (same resync rules as Protocol 2.0's).

    A Protocol 2.0 header ``FF FF FD 00`` reads here as ID 0xFD with LEN 0: a false start, skipped. Status
    packets cannot be told from instructions in Protocol 1.0; the bus only ever carries the host's
    instructions and our own replies, so everything framed is returned."""

    def __init__(self, idle_timeout_s: float | None = 0.1) -> None:
        self._buf = bytearray()
        self._idle = idle_timeout_s
        self._last: float | None = None

    def feed(self, data: bytes, now: float | None = None) -> list[InstructionPacket]:
        if now is not None:
            if self._idle is not None and self._last is not None and now - self._last > self._idle:
                self._buf.clear()
            self._last = now
        buf = self._buf
        buf += data
        out: list[InstructionPacket] = []
        pos = 0
        n = len(buf)
        while True:
            start = buf.find(HEADER, pos)
            if start < 0:
                keep = 1 if n > pos and buf[-1] == 0xFF else 0
                del buf[: n - keep]
                return out
            if n - start < 4:
                del buf[:start]
                return out
            servo_id = buf[start + 2]
            length = buf[start + 3]
            if servo_id == 0xFF:  # FF FF FF: the header may start one byte later
                pos = start + 1
                continue
            if servo_id > BROADCAST_ID or length < 2:
                pos = start + 1
                continue
            end = start + 4 + length
            if n < end:
                del buf[:start]
                return out
            body = bytes(buf[start + 2 : end - 1])
            ok = checksum(body) == buf[end - 1]
            out.append(InstructionPacket(servo_id, buf[start + 4], bytes(buf[start + 5 : end - 1]), ok))
            pos = end if ok else start + 1


# ----------------------------------------------------------------------------- AX-12A control table
R, RW = Access.R, Access.RW

AX12A = ModelSpec(
    name="AX-12A",
    model_number=12,
    firmware_version=24,
    items=(
        Item("Model Number", 0, 2, R, 12),
        Item("Firmware Version", 2, 1, R, 0),
        Item("ID", 3, 1, RW, 1, 0, 253),
        Item("Baud Rate", 4, 1, RW, 1, 0, 254),
        Item("Return Delay Time", 5, 1, RW, 250, 0, 254, unit="2 us"),
        Item("CW Angle Limit", 6, 2, RW, 0, 0, 1023),
        Item("CCW Angle Limit", 8, 2, RW, 1023, 0, 1023),
        Item("Temperature Limit", 11, 1, RW, 70, 0, 99),
        Item("Min Voltage Limit", 12, 1, RW, 60, 50, 160),
        Item("Max Voltage Limit", 13, 1, RW, 140, 50, 160),
        Item("Max Torque", 14, 2, RW, 1023, 0, 1023),
        Item("Status Return Level", 16, 1, RW, 2, 0, 2),
        Item("Alarm LED", 17, 1, RW, 36, 0, 127),
        Item("Shutdown", 18, 1, RW, 36, 0, 127),
        Item("Torque Enable", 24, 1, RW, 0, 0, 1),
        Item("LED", 25, 1, RW, 0, 0, 1),
        Item("CW Compliance Margin", 26, 1, RW, 1, 0, 255),
        Item("CCW Compliance Margin", 27, 1, RW, 1, 0, 255),
        Item("CW Compliance Slope", 28, 1, RW, 32, 0, 254),
        Item("CCW Compliance Slope", 29, 1, RW, 32, 0, 254),
        Item("Goal Position", 30, 2, RW, 0, 0, 1023),
        Item("Moving Speed", 32, 2, RW, 0, 0, 2047),
        Item("Torque Limit", 34, 2, RW, 1023, 0, 1023),
        Item("Present Position", 36, 2, R, 0),
        Item("Present Speed", 38, 2, R, 0),
        Item("Present Load", 40, 2, R, 0),
        Item("Present Voltage", 42, 1, R, 0),
        Item("Present Temperature", 43, 1, R, 0),
        Item("Registered", 44, 1, R, 0),
        Item("Moving", 46, 1, R, 0),
        Item("Lock", 47, 1, RW, 0, 0, 1),
        Item("Punch", 48, 2, RW, 32, 0, 1023),
    ),
    operating_modes=frozenset(),
    baud_rates={v: round(2_000_000 / (v + 1)) for v in range(255)},
    units=Units(
        position_per_rev=1229,  # 1024 positions span 300 degrees: 1228.8 per turn, rounded
        velocity_rpm=0.111,
        acceleration_rpm2=0.0,
        voltage_v=0.1,
        load_percent=0.1,
        nominal_voltage_raw=111,
    ),
)
EEPROM_END1 = 24
AX_MAX_RPM = 114.0  # no-load speed at 12 V, what Moving Speed 0 ("no speed control") means
_X_VELOCITY_RPM = 0.229  # the motion model's velocity unit

A_ID, A_BAUD, A_RDT, A_CW, A_CCW = 3, 4, 5, 6, 8
A_TEMP_LIMIT, A_MIN_V, A_MAX_V, A_MAX_TORQUE, A_SRL, A_SHUTDOWN = 11, 12, 13, 14, 16, 18
A_TORQUE, A_GOAL, A_SPEED, A_TORQUE_LIMIT = 24, 30, 32, 34
A_PRESENT_POS, A_PRESENT_SPEED, A_PRESENT_LOAD, A_VOLTAGE, A_TEMPERATURE = 36, 38, 40, 42, 43
A_REGISTERED, A_MOVING, A_LOCK = 44, 46, 47


def _u16(mem: bytearray, a: int) -> int:
    return mem[a] | mem[a + 1] << 8


def _put16(mem: bytearray, a: int, v: int) -> None:
    mem[a] = v & 0xFF
    mem[a + 1] = (v >> 8) & 0xFF


class AxServo:
    """A simulated AX-12A speaking Protocol 1.0 (same bus-facing methods as :class:`Servo`)."""

    boot_time_s: float = 0.1
    protocol = 1

    def __init__(
        self, servo_id: int = 1, baud_index: int = 1, now: float = 0.0, initial_position: float = 512.0
    ):
        self.spec = AX12A
        self.mem = AX12A.defaults()
        self.mem[2] = AX12A.firmware_version
        self.mem[A_ID] = servo_id
        self.mem[A_BAUD] = baud_index
        self.motor = Motor(
            position_unit_per_rev=AX12A.units.position_per_rev, initial_raw_position=initial_position
        )
        self._voltage = AX12A.units.nominal_voltage_raw
        self._temperature = 30
        self._injected = 0
        self._shutdown = False
        self._registered: tuple[int, bytes] | None = None
        self._last = now
        self._boot(now)

    # ------------------------------------------------------------------ registers
    @property
    def id(self) -> int:
        return self.mem[A_ID]

    @property
    def baud_index(self) -> int:
        return self.mem[A_BAUD]

    @property
    def baud(self) -> int:
        return self.spec.baud_rates[self.mem[A_BAUD]]

    @property
    def return_delay_s(self) -> float:
        return self.mem[A_RDT] * 2e-6

    @property
    def status_return_level(self) -> int:
        return self.mem[A_SRL]

    @property
    def secondary_id(self) -> int | None:
        return None

    def listening(self, now: float) -> bool:
        return True

    def value(self, name: str) -> int:
        it = self.spec.item(name)
        return int.from_bytes(self.mem[it.address : it.end], "little")

    def ping_params(self) -> bytes:
        return b""

    def error_bits(self) -> int:
        """Hardware condition bits every status packet carries."""
        mem = self.mem
        bits = self._injected
        if not mem[A_MIN_V] <= self._voltage <= mem[A_MAX_V]:
            bits |= ErrorBit.INPUT_VOLTAGE
        if self._temperature > mem[A_TEMP_LIMIT]:
            bits |= ErrorBit.OVERHEATING
        return bits

    # ------------------------------------------------------------------ faults, persistence
    def inject_hardware_error(self, bit: int, now: float | None = None) -> None:
        """Set a Protocol 1.0 error bit (0 voltage, 2 overheating, 5 overload) until power-off."""
        if bit not in (0, 2, 5):
            raise ValueError(f"AX-12A hardware error bit {bit} is not 0, 2 or 5")
        self._injected |= 1 << bit
        self._check_shutdown(self._last if now is None else now)

    def set_input_voltage(self, raw: int, now: float | None = None) -> None:
        if not 0 <= raw <= 255:
            raise ValueError(f"input voltage {raw} is not 0-255 (0.1 V)")
        self._voltage = raw
        self._check_shutdown(self._last if now is None else now)

    def set_temperature(self, celsius: int, now: float | None = None) -> None:
        if not 0 <= celsius <= 255:
            raise ValueError(f"temperature {celsius} is not 0-255 degC")
        self._temperature = celsius
        self._check_shutdown(self._last if now is None else now)

    def _check_shutdown(self, now: float) -> None:
        self.mem[A_VOLTAGE] = self._voltage
        self.mem[A_TEMPERATURE] = self._temperature
        if self.error_bits() & self.mem[A_SHUTDOWN] and not self._shutdown:
            self._shutdown = True
            _put16(self.mem, A_TORQUE_LIMIT, 0)
            self.mem[A_TORQUE] = 0
            self.motor.set_torque(False, now)

    def eeprom_bytes(self) -> bytes:
        return bytes(self.mem[:EEPROM_END1])

    def load_eeprom(self, data: bytes, now: float | None = None) -> None:
        if len(data) != EEPROM_END1:
            raise ValueError(f"EEPROM image is {len(data)} bytes, expected {EEPROM_END1}")
        if data[0] | data[1] << 8 != 12:
            raise ValueError(
                f"EEPROM image is of model number {data[0] | data[1] << 8}, this servo is an AX-12A (12)"
            )
        for it in self.spec.items:
            if it.eeprom and it.writable:
                v = int.from_bytes(data[it.address : it.end], "little")
                if (it.minimum is not None and v < it.minimum) or (it.maximum is not None and v > it.maximum):
                    where = f"{it.name} (address {it.address})"
                    raise ValueError(f"EEPROM image: {where} = {v} is not valid for an AX-12A")
        keep = bytes(self.mem[0:3])
        self.mem[:EEPROM_END1] = data
        self.mem[0:3] = keep
        self._boot(self._last if now is None else now)

    # ------------------------------------------------------------------ time and motion
    def note_instruction(self, now: float) -> None:
        """The AX-12A has no Bus Watchdog: an arriving instruction changes nothing here."""

    def _boot(self, now: float) -> None:
        mem = self.mem
        mem[EEPROM_END1:] = self.spec.defaults()[EEPROM_END1:]
        _put16(mem, A_TORQUE_LIMIT, _u16(mem, A_MAX_TORQUE))
        self._shutdown = False
        self._injected = 0
        self._registered = None
        self.advance(now)
        _put16(mem, A_GOAL, min(1023, _u16(mem, A_PRESENT_POS)))
        self._check_shutdown(now)

    def _wheel(self) -> bool:
        return _u16(self.mem, A_CW) == 0 and _u16(self.mem, A_CCW) == 0

    def _settings(self) -> MotionSettings:
        speed = _u16(self.mem, A_SPEED) & 0x3FF
        x_speed = round(speed * self.spec.units.velocity_rpm / _X_VELOCITY_RPM)
        return MotionSettings(
            operating_mode=1 if self._wheel() else 3,
            time_based=False,
            reverse=False,
            profile_acceleration=0,
            profile_velocity=0 if speed == 0 else max(1, x_speed),
            homing_offset=0,
            min_position_limit=_u16(self.mem, A_CW),
            max_position_limit=_u16(self.mem, A_CCW),
            velocity_limit=round(AX_MAX_RPM / _X_VELOCITY_RPM),
            moving_threshold=0,
        )

    def advance(self, now: float) -> None:
        now = max(now, self._last)
        self._last = now
        st = self.motor.sample(now, self._settings())
        mem = self.mem
        _put16(mem, A_PRESENT_POS, max(0, min(1023, st.present_position)))
        ax_speed = min(1023, round(abs(st.present_velocity) * _X_VELOCITY_RPM / self.spec.units.velocity_rpm))
        _put16(mem, A_PRESENT_SPEED, ax_speed | (0x400 if st.present_velocity < 0 else 0))
        _put16(mem, A_PRESENT_LOAD, 0)
        mem[A_MOVING] = 1 if st.moving else 0
        mem[A_VOLTAGE] = self._voltage
        mem[A_TEMPERATURE] = self._temperature

    # ------------------------------------------------------------------ instructions
    def read(self, address: int, length: int) -> tuple[int, bytes]:
        if length <= 0 or address + length > self.spec.table_size:
            return ErrorBit.RANGE, b""
        return 0, bytes(self.mem[address : address + length])

    def check_write(self, address: int, data: bytes) -> int:
        end = address + len(data)
        if not data or end > self.spec.table_size:
            return ErrorBit.RANGE
        a = address
        values: dict[int, int] = {}
        locked = self.mem[A_LOCK] == 1
        while a < end:
            it = self.spec.item_at(a)
            if it is None or not it.writable or (locked and (it.eeprom or it.address == A_LOCK)):
                return ErrorBit.RANGE
            if it.address != a or it.end > end:
                return ErrorBit.RANGE
            v = int.from_bytes(data[a - address : it.end - address], "little")
            if (it.minimum is not None and v < it.minimum) or (it.maximum is not None and v > it.maximum):
                return ErrorBit.RANGE
            values[it.address] = v
            a = it.end
        if A_GOAL in values and not self._wheel():
            cw = values.get(A_CW, _u16(self.mem, A_CW))
            ccw = values.get(A_CCW, _u16(self.mem, A_CCW))
            if not cw <= values[A_GOAL] <= ccw:
                return ErrorBit.ANGLE_LIMIT
        return 0

    def write(self, address: int, data: bytes, now: float) -> int:
        err = self.check_write(address, data)
        if err:
            return err
        self.advance(now)
        mem = self.mem
        before = mem[A_TORQUE]
        end = address + len(data)
        mem[address:end] = data
        touched = range(address, end)
        if A_TORQUE_LIMIT in touched and self._shutdown:
            # e-manual: after an alarm shutdown, writing Torque Limit again re-enables the output (the
            # injected condition is taken as gone; a voltage/temperature one shuts it down again)
            self._shutdown = False
            self._injected = 0
        if (A_GOAL in touched or A_SPEED in touched) and not mem[A_TORQUE] and not self._shutdown:
            mem[A_TORQUE] = 1  # an AX-12A turns torque on when it is given a goal
        if self._shutdown:
            mem[A_TORQUE] = 0
        if mem[A_TORQUE] != before:
            self.motor.set_torque(bool(mem[A_TORQUE]), now)
        if mem[A_TORQUE] and (A_GOAL in touched or A_SPEED in touched or mem[A_TORQUE] != before):
            settings = self._settings()
            if self._wheel():
                speed = _u16(mem, A_SPEED)
                mag = round((speed & 0x3FF) * self.spec.units.velocity_rpm / _X_VELOCITY_RPM)
                self.motor.command_velocity(-mag if speed & 0x400 else mag, settings, now)
            else:
                self.motor.command_position(_u16(mem, A_GOAL), settings, now)
        self._check_shutdown(now)
        self.advance(now)
        return 0

    def reg_write(self, address: int, data: bytes) -> int:
        err = self.check_write(address, data)
        if not err:
            self._registered = (address, bytes(data))
            self.mem[A_REGISTERED] = 1
        return err

    def action(self, now: float) -> int:
        if self._registered is None:
            return ErrorBit.INSTRUCTION
        address, data = self._registered
        self._registered = None
        self.mem[A_REGISTERED] = 0
        return self.write(address, data, now)

    def factory_reset(self, now: float) -> None:
        self.mem[:EEPROM_END1] = self.spec.defaults()[:EEPROM_END1]
        self.mem[2] = self.spec.firmware_version
        self._boot(now)
