"""One simulated X-series servo: its control-table memory and the firmware rules around it.

Pure code: no I/O, no clock; every call that depends on time takes ``now`` (seconds, any epoch, never
decreasing). Motion comes from :class:`firmware_sim.dxl.motor.Motor` (engineer D2); this module maps the
registers onto its :class:`MotionSettings` and copies its :class:`MotorState` into the Present/Trajectory
registers.

Rules implemented (e-manual X-series control table and Protocol 2.0 error table):

- Reads: a range that touches at least one defined item is answered, the bytes of undefined gaps inside
  it reading 0 (so a host can read a whole block, as Dynamixel Wizard does); a range lying wholly in an
  undefined area, or running past the last address, is an Access error (7) with no data (e-manual error
  table: "Attempted to read a value from an Address that ... has not been defined").
- Writes are checked as a whole before anything changes, in this order: a range touching an undefined
  address or past the end, or a read-only item -> Access error (7); an EEPROM item (address < 64) while
  Torque Enable is 1 -> Access error (7); a range cutting an item in two -> Data Length error (5); a value
  outside the item's static range (or an operating mode / baud the model lacks) -> Data Range error (4);
  a goal item while the Bus Watchdog has tripped -> Data Range error (4, e-manual Bus Watchdog); a goal
  outside its limit register (Goal Position outside Min/Max Position Limit in position mode, Goal
  Velocity/PWM/Current beyond their limits) -> Data Limit error (6).
- Hardware errors (Hardware Error Status, 70): bit 0 input voltage (Present Input Voltage outside the
  Min/Max Voltage Limit), bit 2 overheating (Present Temperature above Temperature Limit), bit 3 motor
  encoder, bit 4 electrical shock, bit 5 overload (injected). A bit that is set in Shutdown (63) latches,
  turns torque off, and only Reboot clears it; torque-on writes are then ignored (the status carries the
  Alert bit, no error number). A voltage/temperature bit not in the mask follows the condition. Every
  status packet carries the Alert bit (0x80) while register 70 is not 0.
- Bus Watchdog (98): with torque on and a value of 1-127, no instruction packet for value x 20 ms stops
  the servo (held where it is; Profile Velocity/Acceleration set to 0), 98 reads -1 and the goal items
  answer writes with a Data Range error until 98 is written 0.
- Reboot: the status is sent first (by the bus), then the servo is silent for :attr:`boot_time_s`; RAM
  returns to its defaults, latched errors clear, Present Position restarts inside one revolution.

Choices where the e-manual is silent (so a test can pin them):

- Torque on in a position mode makes Goal Position = Present Position (the servo holds where it is);
  in velocity mode it starts towards the Goal Velocity already written.
- Factory Reset while Torque Enable is 1 is refused with an Access error (it rewrites the locked EEPROM).
- Current (0) and PWM (16) modes are accepted where the model has them, but the shaft just holds: the
  motion model covers position, extended position, current-based position (as position) and velocity.
- Indirect Data bytes read and write the byte their Indirect Address points at; a write through them is
  checked and applied as a write to the target (a Goal Position packed there moves the servo).
- Present PWM / Current / Load are plausible, not physical: proportional to the present velocity.
- Startup Configuration (60) bit 0 (torque on at boot) is honoured; bit 1 (RAM restore) is not: the
  Control Table Backup instruction is not simulated. Gains are not reset on a mode change.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from enum import IntEnum

from .control_table import EEPROM_END, Item, ModelSpec
from .forces import Forces
from .motor import MotionSettings, Motor, MotorState
from .protocol2 import ALERT_BIT, ErrorNumber

# Addresses used on the hot path (identical on every supported model).
A_MODEL = 0
A_FIRMWARE = 6
A_ID = 7
A_BAUD = 8
A_RETURN_DELAY = 9
A_DRIVE_MODE = 10
A_OPERATING_MODE = 11
A_SECONDARY_ID = 12
A_PROTOCOL = 13
A_HOMING_OFFSET = 20
A_MOVING_THRESHOLD = 24
A_TEMPERATURE_LIMIT = 31
A_MAX_VOLTAGE = 32
A_MIN_VOLTAGE = 34
A_PWM_LIMIT = 36
A_CURRENT_LIMIT = 38
A_VELOCITY_LIMIT = 44
A_MAX_POSITION = 48
A_MIN_POSITION = 52
A_STARTUP = 60
A_SHUTDOWN = 63
A_TORQUE = 64
A_STATUS_RETURN_LEVEL = 68
A_REGISTERED = 69
A_HW_ERROR = 70
A_BUS_WATCHDOG = 98
A_GOAL_PWM = 100
A_GOAL_CURRENT = 102
A_GOAL_VELOCITY = 104
A_PROFILE_ACCELERATION = 108
A_PROFILE_VELOCITY = 112
A_GOAL_POSITION = 116
A_REALTIME_TICK = 120
A_MOVING = 122
A_MOVING_STATUS = 123
A_PRESENT_PWM = 124
A_PRESENT_CURRENT = 126  # Present Load on the XL430
A_PRESENT_VELOCITY = 128
A_PRESENT_POSITION = 132
A_VELOCITY_TRAJECTORY = 136
A_POSITION_TRAJECTORY = 140
A_PRESENT_VOLTAGE = 144
A_PRESENT_TEMPERATURE = 146

_GOAL_ADDRESSES = (A_GOAL_PWM, A_GOAL_CURRENT, A_GOAL_VELOCITY, A_GOAL_POSITION)
# Writes to these invalidate the cached MotionSettings.
_SETTINGS_SPAN = frozenset(
    list(range(A_DRIVE_MODE, A_OPERATING_MODE + 1))
    + list(range(A_HOMING_OFFSET, A_MOVING_THRESHOLD + 4))
    + list(range(A_VELOCITY_LIMIT, A_MIN_POSITION + 4))
    + list(range(A_PROFILE_ACCELERATION, A_PROFILE_VELOCITY + 4))
)
CLEAR_MULTI_TURN = b"\x01\x44\x58\x4c\x22"
_PRESENT = struct.Struct("<HBBhhiiii")


class HardwareError(IntEnum):
    """Bit numbers of Hardware Error Status (70) and Shutdown (63)."""

    INPUT_VOLTAGE = 0
    OVERHEATING = 2
    MOTOR_ENCODER = 3
    ELECTRICAL_SHOCK = 4
    OVERLOAD = 5


class FactoryResetOption(IntEnum):
    ALL = 0xFF
    ALL_BUT_ID = 0x01
    ALL_BUT_ID_AND_BAUD = 0x02


def _s32(mem: bytearray, a: int) -> int:
    return int.from_bytes(mem[a : a + 4], "little", signed=True)


def _u16(mem: bytearray, a: int) -> int:
    return mem[a] | mem[a + 1] << 8


def _put(mem: bytearray, a: int, size: int, value: int) -> None:
    mem[a : a + size] = value.to_bytes(size, "little", signed=value < 0)


@dataclass(frozen=True, slots=True)
class WriteResult:
    error: int  # ErrorNumber value, 0 for success
    reboot: bool = False  # the instruction asks for a reboot once its status is out


class Servo:
    """One servo. ``servo_id``/``baud_index`` override the EEPROM defaults (factory state otherwise)."""

    #: After Reboot / Factory Reset the servo ignores the bus this long (the firmware restarting).
    boot_time_s: float = 0.1

    def __init__(
        self,
        spec: ModelSpec,
        servo_id: int = 1,
        baud_index: int = 1,
        now: float = 0.0,
        eeprom: bytes | None = None,
        initial_position: float = 2048.0,
        *,
        firmware: int | None = None,
        hard_stop: tuple[int, int] | None = None,
    ) -> None:
        self.spec = spec
        #: Firmware Version (6): what the firmware-dependent behaviour follows (docs/firmware-sim.md)
        self.firmware = spec.firmware_version if firmware is None else firmware
        if not 0 <= self.firmware <= 255:
            raise ValueError(f"firmware version {self.firmware} is not 0-255")
        self.mem = spec.defaults()
        self.mem[A_FIRMWARE] = self.firmware
        self.mem[A_ID] = servo_id
        self.mem[A_BAUD] = baud_index
        if eeprom is not None:
            self._load_eeprom_bytes(eeprom)
        self._has_current = spec.has("Current Limit")
        self._voltage_raw = spec.units.nominal_voltage_raw
        self._temperature_c = spec.units.idle_temperature_c
        self._injected = 0  # injected hardware error bits (latched until reboot)
        self._latched = 0  # condition bits latched by the Shutdown mask
        self._registered: tuple[int, bytes] | None = None
        self._settings: MotionSettings | None = None
        self._last_instruction = now
        self._boot_time = now
        self._busy_until = now
        self._last_sample = now
        upr = spec.units.position_per_rev
        self.forces = Forces(hard_stop, free_speed=spec.units.no_load_rpm * upr / 60.0)
        self.motor = Motor(
            position_unit_per_rev=upr, initial_raw_position=self.forces.clamp(initial_position)
        )
        self.motor.forces = self.forces
        self._boot(now)

    # ----------------------------------------------------------------- registers
    @property
    def id(self) -> int:
        return self.mem[A_ID]

    @property
    def baud_index(self) -> int:
        return self.mem[A_BAUD]

    @property
    def baud(self) -> int:
        return self.spec.baud_rates.get(self.mem[A_BAUD], 0)

    @property
    def secondary_id(self) -> int | None:
        sid = self.mem[A_SECONDARY_ID]
        return sid if sid <= 252 else None

    @property
    def protocol(self) -> int:
        return self.mem[A_PROTOCOL]

    @property
    def return_delay_s(self) -> float:
        return self.mem[A_RETURN_DELAY] * self.spec.units.return_delay_s

    @property
    def status_return_level(self) -> int:
        return self.mem[A_STATUS_RETURN_LEVEL]

    @property
    def torque_enabled(self) -> bool:
        return self.mem[A_TORQUE] == 1

    @property
    def hardware_error_status(self) -> int:
        return self.mem[A_HW_ERROR]

    @property
    def has_fast_read(self) -> bool:
        """Fast Sync Read / Fast Bulk Read exist from firmware 45 (X430) / 46 (X330)."""
        return self.firmware >= self.spec.fast_sync_read_firmware

    @property
    def has_clear(self) -> bool:
        """The Clear instruction exists from firmware 42 (e-manual Protocol 2.0, Clear)."""
        return self.firmware >= 42

    def listening(self, now: float) -> bool:
        """False while the firmware restarts after Reboot / Factory Reset."""
        return now >= self._busy_until

    def value(self, name: str) -> int:
        """Decoded value of a control-table item by name (tests, telemetry)."""
        it = self.spec.item(name)
        return int.from_bytes(self.mem[it.address : it.end], "little", signed=it.signed)

    def status_error(self, error: int = 0) -> int:
        """The ERR byte of a status packet: error number plus the Alert bit when 70 is not 0."""
        return error | ALERT_BIT if self.mem[A_HW_ERROR] else error

    def ping_params(self) -> bytes:
        return bytes(self.mem[0:2]) + bytes((self.mem[A_FIRMWARE],))

    # ----------------------------------------------------------------- persistence / faults
    def eeprom_bytes(self) -> bytes:
        """The EEPROM area (addresses 0-63) as the servo would keep it across a power cycle."""
        return bytes(self.mem[:EEPROM_END])

    def load_eeprom(self, data: bytes, now: float | None = None) -> None:
        """Power-cycle with this EEPROM content (from :meth:`eeprom_bytes`); raises ValueError."""
        self._load_eeprom_bytes(data)
        at = self._last_sample if now is None else now
        self.motor.reboot(at)
        self._boot(at)

    def _load_eeprom_bytes(self, data: bytes) -> None:
        if len(data) != EEPROM_END:
            raise ValueError(f"EEPROM image is {len(data)} bytes, expected {EEPROM_END}")
        model = data[0] | data[1] << 8
        if model != self.spec.model_number:
            raise ValueError(
                f"EEPROM image is of model number {model}, this servo is a {self.spec.name} "
                f"({self.spec.model_number})"
            )
        for it in self.spec.items:
            if it.eeprom and it.writable:
                v = int.from_bytes(data[it.address : it.end], "little", signed=it.signed)
                bad = (it.minimum is not None and v < it.minimum) or (
                    it.maximum is not None and v > it.maximum
                )
                if it.address == A_OPERATING_MODE and v not in self.spec.operating_modes:
                    bad = True
                if it.address == A_BAUD and v not in self.spec.baud_rates:
                    bad = True
                if bad:
                    where = f"{it.name} (address {it.address})"
                    raise ValueError(f"EEPROM image: {where} = {v} is not valid for a {self.spec.name}")
        keep = bytes(self.mem[0:7])
        self.mem[:EEPROM_END] = data
        self.mem[0:7] = keep

    def inject_hardware_error(self, bit: int, now: float | None = None) -> None:
        """Raise Hardware Error Status bit ``bit`` (a :class:`HardwareError`, 0-7), latched until Reboot."""
        if not 0 <= bit <= 7:
            raise ValueError(f"hardware error bit {bit} is not 0-7")
        self._injected |= 1 << bit
        self._update_hardware_errors(self._last_sample if now is None else now)

    def set_input_voltage(self, raw: int, now: float | None = None) -> None:
        """Supply voltage as Present Input Voltage reads it (0.1 V units)."""
        if not 0 <= raw <= 0xFFFF:
            raise ValueError(f"input voltage {raw} is not 0-65535 (0.1 V)")
        self._voltage_raw = raw
        self._update_hardware_errors(self._last_sample if now is None else now)

    def turn(self, ticks: int, now: float | None = None) -> None:
        """A hand turns the shaft by ``ticks``: free with torque off; with torque on the servo resists
        and returns (a current spike). The hard stops still hold."""
        at = self._last_sample if now is None else now
        self._sample(at)
        self.forces.turn(float(ticks))
        self._sample(at)

    def set_load(self, torque_nm: float, now: float | None = None) -> None:
        """A steady external torque on the shaft (N m, positive toward increasing world ticks)."""
        stall = self.spec.units.stall_torque_nm
        if not math.isfinite(torque_nm) or abs(torque_nm) > 10.0 * stall:
            raise ValueError(
                f"torque {torque_nm!r} N m is not within +-{10.0 * stall:g} (10x the stall torque)"
            )
        at = self._last_sample if now is None else now
        self._sample(at)
        self.forces.set_load(torque_nm / stall)
        self._sample(at)

    def set_temperature(self, celsius: int, now: float | None = None) -> None:
        if not 0 <= celsius <= 255:
            raise ValueError(f"temperature {celsius} is not 0-255 degC")
        self._temperature_c = celsius
        self._update_hardware_errors(self._last_sample if now is None else now)

    # ----------------------------------------------------------------- time
    def note_instruction(self, now: float) -> None:
        """An instruction packet for this servo arrived (feeds the Bus Watchdog)."""
        self._last_instruction = now

    def advance(self, now: float) -> None:
        """Bring the watchdog, motion registers and Realtime Tick up to ``now``."""
        mem = self.mem
        wd = mem[A_BUS_WATCHDOG]
        if 0 < wd < 128 and mem[A_TORQUE]:
            expiry = self._last_instruction + wd * self.spec.units.bus_watchdog_s
            if now >= expiry:
                self._trip_watchdog(max(expiry, self._last_sample))
        self._sample(now)

    def _available(self) -> float:
        """The fraction of its stall output the drive may give: Goal PWM within PWM Limit, Current Limit,
        and in the current modes (0, 5) Goal Current."""
        mem = self.mem
        pwm_limit = _u16(mem, A_PWM_LIMIT)
        goal_pwm = abs(int.from_bytes(mem[A_GOAL_PWM : A_GOAL_PWM + 2], "little", signed=True))
        frac = min(goal_pwm, pwm_limit) / 885.0
        units = self.spec.units
        if self._has_current and units.current_ma is not None:
            per = units.current_ma / units.stall_current_ma
            frac = min(frac, _u16(mem, A_CURRENT_LIMIT) * per)
            if mem[A_OPERATING_MODE] in (0, 5):
                goal = abs(int.from_bytes(mem[A_GOAL_CURRENT : A_GOAL_CURRENT + 2], "little", signed=True))
                frac = min(frac, goal * per)
        return max(0.0, min(1.0, frac))

    def _motor_torque(self, on: bool, now: float) -> None:
        """Torque on/off: a displacement the forces held becomes where the motor stands."""
        self.motor.displace(self.forces.fold())
        self.motor.set_torque(on, now)

    def _trip_watchdog(self, at: float) -> None:
        self.motor.stop(at)
        mem = self.mem
        mem[A_BUS_WATCHDOG] = 0xFF
        _put(mem, A_PROFILE_ACCELERATION, 4, 0)
        _put(mem, A_PROFILE_VELOCITY, 4, 0)
        self._settings = None

    def settings(self) -> MotionSettings:
        s = self._settings
        if s is None:
            mem = self.mem
            drive = mem[A_DRIVE_MODE]
            s = MotionSettings(
                operating_mode=mem[A_OPERATING_MODE],
                time_based=bool(drive & 0x04),
                reverse=bool(drive & 0x01),
                profile_acceleration=_s32(mem, A_PROFILE_ACCELERATION),
                profile_velocity=_s32(mem, A_PROFILE_VELOCITY),
                homing_offset=_s32(mem, A_HOMING_OFFSET),
                min_position_limit=_s32(mem, A_MIN_POSITION),
                max_position_limit=_s32(mem, A_MAX_POSITION),
                velocity_limit=_s32(mem, A_VELOCITY_LIMIT),
                moving_threshold=_s32(mem, A_MOVING_THRESHOLD),
            )
            self._settings = s
        return s

    def _sample(self, now: float) -> None:
        if now < self._last_sample:
            now = self._last_sample
        self._last_sample = now
        mem = self.mem
        forces = self.forces
        if forces.active:
            self.motor.available = self._available()
        st: MotorState = self.motor.sample(now, self.settings())
        velocity = st.present_velocity
        # plausible drive effort: proportional to speed, nothing with torque off
        if mem[A_TORQUE]:
            limit = _s32(mem, A_VELOCITY_LIMIT) or 1
            pwm = max(-885, min(885, round(velocity * 600 / limit)))
        else:
            pwm = 0
        effort = round(pwm * 0.15) if self._has_current else round(pwm * 1000 / 885 * 0.15)
        if forces.active:
            pwm, effort = self._forced_effort(pwm, effort, now)
        # whole ms since boot (the epsilon keeps 32.767 s from reading 32766 in binary floating point)
        tick = int((now - self._boot_time) * 1000.0 + 1e-6) % self.spec.units.realtime_tick_wrap
        # 120 tick, 122 moving, 123 moving status, 124 PWM, 126 current/load, 128 velocity, 132 position,
        # 136 velocity trajectory, 140 position trajectory: one contiguous block on every X-series model
        _PRESENT.pack_into(
            mem,
            A_REALTIME_TICK,
            tick,
            1 if st.moving else 0,
            st.moving_status & 0xFF,
            pwm,
            effort,
            velocity,
            st.present_position,
            st.velocity_trajectory,
            st.position_trajectory,
        )

    def _forced_effort(self, pwm: int, effort: int, now: float) -> tuple[int, int]:
        """Present PWM and Present Current/Load with the forces' effort (a stall, a load, a hand)."""
        forces = self.forces
        f = forces.effort
        units = self.spec.units
        pwm = max(-885, min(885, pwm + round(f * 885)))
        if self._has_current and units.current_ma is not None:
            effort = max(-32767, min(32767, effort + round(f * units.stall_current_ma / units.current_ma)))
        else:
            effort = max(-1000, min(1000, effort + round(f * 1000)))
        if forces.overloaded and not self._injected & (1 << HardwareError.OVERLOAD):
            self._injected |= 1 << HardwareError.OVERLOAD  # persistent load beyond the output: Overload
            forces.overload_s = 0.0
            self._update_hardware_errors(now)
        elif int(forces.heat) != self.mem[A_PRESENT_TEMPERATURE] - self._temperature_c:
            self._update_hardware_errors(now)
        return pwm, effort

    def _update_hardware_errors(self, now: float) -> None:
        mem = self.mem
        cond = 0
        v = self._voltage_raw
        temperature = min(255, self._temperature_c + int(self.forces.heat))
        if v < _u16(mem, A_MIN_VOLTAGE) or v > _u16(mem, A_MAX_VOLTAGE):
            cond |= 1 << HardwareError.INPUT_VOLTAGE
        if temperature > mem[A_TEMPERATURE_LIMIT]:
            cond |= 1 << HardwareError.OVERHEATING
        mask = mem[A_SHUTDOWN]
        new_latch = (cond | self._injected) & mask
        self._latched |= new_latch
        status = self._latched | cond | self._injected
        mem[A_HW_ERROR] = status
        _put(mem, A_PRESENT_VOLTAGE, 2, v)
        mem[A_PRESENT_TEMPERATURE] = temperature
        if self._latched and mem[A_TORQUE]:
            mem[A_TORQUE] = 0
            self._motor_torque(False, now)

    # ----------------------------------------------------------------- boot
    def _boot(self, now: float) -> None:
        """Power-up: RAM to defaults (EEPROM kept); the motor re-bases Present Position into one turn."""
        mem = self.mem
        mem[EEPROM_END:] = self.spec.defaults()[EEPROM_END:]
        self._injected = 0
        self._latched = 0
        self._registered = None
        self._settings = None
        self._boot_time = now
        self._last_instruction = now
        self._last_sample = now
        # goal items start at their limits / the present position
        _put(mem, A_GOAL_PWM, 2, _u16(mem, A_PWM_LIMIT))
        if self._has_current_item():
            _put(mem, A_GOAL_CURRENT, 2, _u16(mem, A_CURRENT_LIMIT))
        self._sample(now)
        _put(mem, A_GOAL_POSITION, 4, _s32(mem, A_PRESENT_POSITION))
        self._update_hardware_errors(now)
        if mem[A_STARTUP] & 0x01 and not self._latched:  # Startup Configuration bit 0: torque on at boot
            mem[A_TORQUE] = 1
            self._torque_changed(False, now)

    def _has_current_item(self) -> bool:
        return self.spec.has("Current Limit")

    def reboot(self, now: float) -> None:
        """Restart the firmware (call after the Reboot status packet has been produced)."""
        self._sample(now)
        self.motor.displace(self.forces.fold())
        self.motor.reboot(now)
        self._boot(now)
        self._busy_until = now + self.boot_time_s

    def factory_reset(self, option: int, now: float) -> int:
        """Apply Factory Reset ``option``; returns an error number. The caller reboots on success."""
        if option not in (0xFF, 0x01, 0x02):
            return ErrorNumber.DATA_RANGE
        if self.mem[A_TORQUE]:
            return ErrorNumber.ACCESS
        keep_id = self.mem[A_ID]
        keep_baud = self.mem[A_BAUD]
        self.mem[:EEPROM_END] = self.spec.defaults()[:EEPROM_END]
        self.mem[A_FIRMWARE] = self.firmware
        if option in (0x01, 0x02):
            self.mem[A_ID] = keep_id
        if option == 0x02:
            self.mem[A_BAUD] = keep_baud
        return ErrorNumber.NONE

    def clear(self, params: bytes, now: float) -> int:
        """Clear instruction: only option 0x01 (multi-turn reset), only while not moving. Goal Position
        becomes the re-based Present Position (the servo holds where it is, one turn's worth away from
        the goal it had)."""
        if not self.has_clear:
            return ErrorNumber.INSTRUCTION
        if len(params) != len(CLEAR_MULTI_TURN):
            return ErrorNumber.DATA_LENGTH
        if params != CLEAR_MULTI_TURN:
            return ErrorNumber.DATA_RANGE
        self._sample(now)
        if self.mem[A_MOVING]:
            return ErrorNumber.RESULT_FAIL
        self.motor.clear_multi_turn(now)
        self._sample(now)
        _put(self.mem, A_GOAL_POSITION, 4, _s32(self.mem, A_PRESENT_POSITION))
        return ErrorNumber.NONE

    # ----------------------------------------------------------------- read / write
    def read(self, address: int, length: int) -> tuple[int, bytes]:
        """``(error number, data)`` for a Read of ``length`` bytes at ``address``."""
        if length <= 0:
            return ErrorNumber.DATA_LENGTH, b""
        end = address + length
        spec = self.spec
        if address < 0 or end > spec.table_size:
            return ErrorNumber.ACCESS, b""
        if (
            spec.item_at(address) is None
            and spec.item_at(end - 1) is None
            and not spec.defined_in(address, end)
        ):
            return ErrorNumber.ACCESS, b""
        indirect = spec.indirect_address
        if indirect and end > indirect[0][1]:
            return ErrorNumber.NONE, self._read_indirect(address, end)
        return ErrorNumber.NONE, bytes(self.mem[address:end])

    def _indirect_target(self, address: int) -> int | None:
        for first_addr, first_data, count in self.spec.indirect_address:
            if first_data <= address < first_data + count:
                return _u16(self.mem, first_addr + 2 * (address - first_data))
        return None

    def _read_indirect(self, address: int, end: int) -> bytes:
        out = bytearray(self.mem[address:end])
        for a in range(address, end):
            target = self._indirect_target(a)
            if target is not None and 0 <= target < self.spec.table_size:
                out[a - address] = self.mem[target]
        return bytes(out)

    def check_write(self, address: int, data: bytes) -> int:
        """The error number a Write of ``data`` at ``address`` gets, without writing anything."""
        spec = self.spec
        end = address + len(data)
        if not data:
            return ErrorNumber.DATA_LENGTH
        if address < 0 or end > spec.table_size:
            return ErrorNumber.ACCESS
        items: list[Item] = []
        a = address
        while a < end:
            it = spec.item_at(a)
            if it is None or not it.writable:
                return ErrorNumber.ACCESS
            items.append(it)
            a = it.end
        torque = self.mem[A_TORQUE]
        if torque and address < EEPROM_END:
            return ErrorNumber.ACCESS
        if items[0].address != address or items[-1].end != end:
            return ErrorNumber.DATA_LENGTH
        values: dict[int, int] = {}
        for it in items:
            off = it.address - address
            v = int.from_bytes(data[off : off + it.size], "little", signed=it.signed)
            if (it.minimum is not None and v < it.minimum) or (it.maximum is not None and v > it.maximum):
                return ErrorNumber.DATA_RANGE
            values[it.address] = v
        mode = values.get(A_OPERATING_MODE, self.mem[A_OPERATING_MODE])
        if A_OPERATING_MODE in values and mode not in spec.operating_modes:
            return ErrorNumber.DATA_RANGE
        if A_BAUD in values and values[A_BAUD] not in spec.baud_rates:
            return ErrorNumber.DATA_RANGE
        if A_DRIVE_MODE in values and values[A_DRIVE_MODE] & ~self._drive_mode_bits():
            return ErrorNumber.DATA_RANGE
        goals = [g for g in _GOAL_ADDRESSES if g in values]
        if goals:
            if self.mem[A_BUS_WATCHDOG] == 0xFF:
                return ErrorNumber.DATA_RANGE
            err = self._check_goal_limits(values, mode)
            if err:
                return err
        return ErrorNumber.NONE

    def _drive_mode_bits(self) -> int:
        """Drive Mode bits this firmware has: bit 0 reverse; bit 2 time-based profile from v42; bit 3
        torque on by goal update from v45 (X430) / v46 (X330)."""
        bits = 0x01 | 0x02
        if self.firmware >= 42:
            bits |= 0x04
        if self.has_fast_read:
            bits |= 0x08
        return bits

    def _limit(self, values: dict[int, int], address: int, size: int) -> int:
        if address in values:
            return values[address]
        return int.from_bytes(self.mem[address : address + size], "little", signed=True)

    def _check_goal_limits(self, values: dict[int, int], mode: int) -> int:
        if A_GOAL_POSITION in values and mode == 3:
            lo = self._limit(values, A_MIN_POSITION, 4)
            hi = self._limit(values, A_MAX_POSITION, 4)
            if not lo <= values[A_GOAL_POSITION] <= hi:
                return ErrorNumber.DATA_LIMIT
        if A_GOAL_VELOCITY in values and abs(values[A_GOAL_VELOCITY]) > self._limit(
            values, A_VELOCITY_LIMIT, 4
        ):
            return ErrorNumber.DATA_LIMIT
        if A_GOAL_PWM in values and abs(values[A_GOAL_PWM]) > self._limit(values, A_PWM_LIMIT, 2):
            return ErrorNumber.DATA_LIMIT
        if (
            A_GOAL_CURRENT in values
            and self._has_current
            and abs(values[A_GOAL_CURRENT]) > self._limit(values, A_CURRENT_LIMIT, 2)
        ):
            return ErrorNumber.DATA_LIMIT
        return ErrorNumber.NONE

    def write(self, address: int, data: bytes, now: float) -> int:
        """Write instruction: check, then apply with side effects. Returns the error number.

        Bytes written to Indirect Data go to the address their Indirect Address points at, with that
        item's checks and side effects (a Goal Position packed into indirect data moves the servo)."""
        runs = self._runs(address, data)
        for a, d in runs:
            err = self.check_write(a, d)
            if err:
                return err
        for a, d in runs:
            self._apply_write(a, d, now)
        return ErrorNumber.NONE

    def _runs(self, address: int, data: bytes) -> list[tuple[int, bytes]]:
        """The write as runs of consecutive destination addresses (indirect data resolved)."""
        end = address + len(data)
        if not any(fd < end and address < fd + n for _, fd, n in self.spec.indirect_address):
            return [(address, data)]
        runs: list[tuple[int, bytes]] = []
        start = -2
        buf = bytearray()
        prev = -2
        for i, a in enumerate(range(address, end)):
            target = self._indirect_target(a)
            dest = a if target is None else target
            if buf and dest == prev + 1:
                buf.append(data[i])
            else:
                if buf:
                    runs.append((start, bytes(buf)))
                start, buf = dest, bytearray((data[i],))
            prev = dest
        runs.append((start, bytes(buf)))
        return runs

    def _apply_write(self, address: int, data: bytes, now: float) -> None:
        mem = self.mem
        end = address + len(data)
        old_mode = mem[A_OPERATING_MODE]
        torque_before = mem[A_TORQUE]
        mem[address:end] = data
        if any(a in _SETTINGS_SPAN for a in range(address, end)):
            self._settings = None

        def touched(a: int) -> bool:
            return address <= a < end

        if touched(A_OPERATING_MODE) and mem[A_OPERATING_MODE] != old_mode:
            # e-manual: a mode change resets the profile and the goal PWM/current to their limits
            _put(mem, A_PROFILE_ACCELERATION, 4, 0)
            _put(mem, A_PROFILE_VELOCITY, 4, 0)
            _put(mem, A_GOAL_PWM, 2, _u16(mem, A_PWM_LIMIT))
            if self._has_current:
                _put(mem, A_GOAL_CURRENT, 2, _u16(mem, A_CURRENT_LIMIT))
            self._settings = None
        if (
            touched(A_MIN_VOLTAGE)
            or touched(A_MAX_VOLTAGE)
            or touched(A_TEMPERATURE_LIMIT)
            or touched(A_SHUTDOWN)
        ):
            self._update_hardware_errors(now)
        if touched(A_BUS_WATCHDOG):
            self._last_instruction = now
        goal_written = touched(A_GOAL_POSITION) or touched(A_GOAL_VELOCITY)
        if goal_written and not mem[A_TORQUE] and mem[A_DRIVE_MODE] & 0x08 and not touched(A_TORQUE):
            mem[A_TORQUE] = 1  # Drive Mode bit 3: torque on by goal update
        if mem[A_TORQUE] != torque_before or touched(A_TORQUE):
            self._torque_changed(bool(torque_before), now)
        elif goal_written and mem[A_TORQUE]:
            self._command_goal(now)
        elif self._settings is None:
            self._sample(now)  # Homing Offset, Drive Mode, ...: Present Position shows it at once

    def _torque_changed(self, before: bool, now: float) -> None:
        mem = self.mem
        on = bool(mem[A_TORQUE])
        if on and self._latched:
            mem[A_TORQUE] = 0  # only Reboot re-enables torque after a shutdown
            return
        if on == before:
            return
        self._motor_torque(on, now)
        self._sample(now)  # torque on in Position mode re-bases Present Position (motor)
        if on:
            if mem[A_OPERATING_MODE] in (3, 4, 5):
                # the servo holds where it is: Goal Position follows Present Position
                _put(mem, A_GOAL_POSITION, 4, _s32(mem, A_PRESENT_POSITION))
            else:
                self._command_goal(now)

    def _command_goal(self, now: float) -> None:
        mem = self.mem
        mode = mem[A_OPERATING_MODE]
        if mode in (3, 4, 5):
            self.motor.command_position(_s32(mem, A_GOAL_POSITION), self.settings(), now)
        elif mode == 1:
            self.motor.command_velocity(_s32(mem, A_GOAL_VELOCITY), self.settings(), now)
        self._sample(now)

    def reg_write(self, address: int, data: bytes) -> int:
        for a, d in self._runs(address, data):
            err = self.check_write(a, d)
            if err:
                return err
        self._registered = (address, bytes(data))
        self.mem[A_REGISTERED] = 1
        return ErrorNumber.NONE

    def action(self, now: float) -> int:
        if self._registered is None:
            return ErrorNumber.INSTRUCTION
        address, data = self._registered
        self._registered = None
        self.mem[A_REGISTERED] = 0
        return self.write(address, data, now)  # checked again: the state may have changed since
