"""Rig setup: from the config to servos that hold where they are, writing only what differs.

For every configured joint, before anything is written: ping its ID and check the model number (a
missing servo is a :class:`~bridge.servo.interface.ServoBusError`, a wrong model a
:class:`~bridge.servo.interface.SetupError` naming the joint and the key; nothing moves). Then, servo by
servo (:func:`configure`):

1. read the EEPROM settings: Return Delay Time, Drive Mode, Operating Mode, Min/Max Position Limit (a
   second line of defence behind the clamping of every goal; position mode only, the servo ignores them
   in extended position mode) and the Shutdown mask. Only when one differs is torque switched off (a
   servo holding a camera is not let go for nothing), and only the differing ones are written, then
   read back;
2. Profile Acceleration and Velocity (RAM; after the mode, which resets them);
3. Bus Watchdog 0 (which also clears a tripped one);
4. Goal Position = Present Position, then torque on: the servo holds where it is, no jump at start.

The Bus Watchdog itself is switched on by the bus for all servos at once at the end (one Sync Write), so
no servo's watchdog runs while the others are still being set up. Protocol 1.0 (AX-12A) has the same
steps with its registers (CW/CCW Angle Limit as the position limits, Moving Speed as the profile) and no
watchdog.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

from bridge.config import BusConfig, JointConfig
from bridge.servo.control_table import AX_HARDWARE_MASK, MODELS, Item, ModelTable, model_name, with_article
from bridge.servo.errors import ServoError
from bridge.servo.interface import ServoBusError, SetupError
from bridge.servo.link import DxlLink
from bridge.servo.protocols import protocol_of
from bridge.servo.units import (
    JointUnits,
    UnitsError,
    profile_acceleration_raw,
    profile_velocity_raw,
)

__all__ = ["Joint", "SetupReport", "check_models", "configure", "make_joints", "read_block"]

ACCESS_ERROR = 7

log = logging.getLogger(__name__)

# Protocol 2.0 blocks read at setup and by the bus's housekeeping poll.
P2_EEPROM_BLOCK = (9, 55)  # Return Delay Time (9) .. Shutdown (63)
P2_RAM_BLOCK = (64, 35)  # Torque Enable (64) .. Bus Watchdog (98)
P1_EEPROM_BLOCK = (5, 14)  # Return Delay Time (5) .. Shutdown (18)


@dataclass(frozen=True)
class Joint:
    """A configured joint with its units and its servo's control table."""

    index: int
    config: JointConfig
    units: JointUnits
    table: ModelTable

    @property
    def servo_id(self) -> int:
        return self.config.id

    @property
    def label(self) -> str:
        return f"joints[{self.index}] ({self.config.name})"

    def key(self, name: str) -> str:
        """``joints[1].model (tilt)``: a config key of this joint, with its name."""
        return f"joints[{self.index}].{name} ({self.config.name})"


@dataclass(frozen=True)
class SetupReport:
    """What setup found and did on one servo."""

    joint: int
    servo_id: int
    written: tuple[str, ...]  # EEPROM items written (the ones that differed)
    torque_switched_off: bool  # torque was on and went off for the EEPROM writes
    hardware_error: int  # Hardware Error Status (Protocol 1.0: the status's hardware bits)
    present_tick: int
    torque_on: bool


def make_joints(joints: Sequence[JointConfig]) -> list[Joint]:
    """The joints with their units; :class:`SetupError` naming the key when a limit cannot be a tick."""
    out = []
    for i, j in enumerate(joints):
        try:
            units = JointUnits.of(j, i)
        except UnitsError as exc:
            raise SetupError(f"{exc} ({j.name})") from None
        out.append(Joint(i, j, units, MODELS[j.model]))
    return out


PING_ATTEMPTS = 3  # a servo is missing only when this many pings in a row get no reply


def read_block(link: DxlLink, j: Joint, start: int, length: int) -> bytes:
    """``length`` bytes from ``start`` in one Read; a servo that refuses the block with an Access Error
    (a firmware that will not read across undefined addresses) is read item by item instead, the gaps
    between its items reading 0."""
    try:
        return link.read(j.servo_id, start, length)
    except ServoError as exc:
        if exc.number != ACCESS_ERROR:
            raise
    log.info(
        "%s: ID %d refused a block read at %d (%d bytes); reading item by item",
        j.label,
        j.servo_id,
        start,
        length,
    )
    block = bytearray(length)
    for it in j.table.items:
        if start <= it.address and it.end <= start + length:
            off = it.address - start
            block[off : off + it.size] = link.read(j.servo_id, it.address, it.size)
    return bytes(block)


def read_firmware(link: DxlLink, j: Joint) -> int:
    """The servo's Firmware Version."""
    return link.read(j.servo_id, protocol_of(j.table.protocol).firmware_address, 1)[0]


def check_models(link: DxlLink, joints: Sequence[Joint]) -> None:
    """Ping every joint's ID and check its model number; nothing is written. A lost reply is pinged again
    (``PING_ATTEMPTS``): a busy bus is not a missing servo."""
    port = link.port
    for j in joints:
        number = _ping(link, j.servo_id)
        if number is not None and number != j.table.model_number:
            # A late reply to an earlier transaction (a setup attempt that timed out on a busy machine)
            # is taken for the ping's by the SDK when its ID matches: the line is let go quiet and the
            # servo asked again. A servo of another model gives the same answer twice.
            dropped = port.wait_quiet()
            log.info(
                "%s: ID %d answered model %d; asking again (%d late bytes)",
                j.label,
                j.servo_id,
                number,
                dropped,
            )
            number = _ping(link, j.servo_id)
        if number is None:
            raise ServoBusError(
                f"{j.label}: no reply from ID {j.servo_id} at {port.baudrate} bit/s on {port.port_name} "
                "(`bridge scan --all-bauds` finds servos at another baud or ID)"
            )
        if number != j.table.model_number:
            found = model_name(number)
            raise SetupError(
                f"{j.key('model')}: ID {j.servo_id} is {with_article(found)} (model number {number}); "
                f"the config says {j.config.model}"
            )


def _ping(link: DxlLink, servo_id: int) -> int | None:
    """The model number ``servo_id`` answers, pinged up to ``PING_ATTEMPTS`` times; None: no reply."""
    for _ in range(PING_ATTEMPTS):
        number = link.ping(servo_id)
        if number is not None:
            return number
    return None


def _targets(j: Joint, bus: BusConfig) -> list[tuple[Item, int, str]]:
    """The EEPROM items setup owns, their wanted values and the config key each comes from."""
    t = j.table
    proto = protocol_of(t.protocol)
    rdt = (t.item("Return Delay Time"), bus.return_delay_us // 2, "bus.return_delay_us")
    shutdown = (t.item("Shutdown"), proto.shutdown_mask(tuple(j.config.shutdown)), j.key("shutdown"))
    lo, hi = j.units.min_tick, j.units.max_tick
    lo_key, hi_key = ("min_deg", "max_deg") if j.config.direction > 0 else ("max_deg", "min_deg")
    if proto.family == "AX":
        return [
            rdt,
            (t.item("CW Angle Limit"), lo, j.key(lo_key)),
            (t.item("CCW Angle Limit"), hi, j.key(hi_key)),
            shutdown,
        ]
    out = [
        rdt,
        (t.item("Drive Mode"), 0, j.key("direction")),
        (t.item("Operating Mode"), 4 if j.units.extended else 3, j.key("mode")),
    ]
    if not j.units.extended:
        out.append((t.item("Max Position Limit"), hi, j.key(hi_key)))
        out.append((t.item("Min Position Limit"), lo, j.key(lo_key)))
    out.append(shutdown)
    return out


def _value(block: bytes, start: int, item: Item) -> int:
    off = item.address - start
    return int.from_bytes(block[off : off + item.size], "little", signed=item.signed)


def _write(link: DxlLink, j: Joint, item: Item, value: int, key: str) -> None:
    try:
        link.write_item(j.servo_id, item, value)
    except ServoError as exc:
        raise SetupError(f"{key}: {exc}") from None


def configure(link: DxlLink, j: Joint, bus: BusConfig) -> SetupReport:
    """Apply the settings to one servo and switch its torque on holding the present position."""
    return _CONFIGURE[protocol_of(j.table.protocol).family](link, j, bus)


def _configure_x(link: DxlLink, j: Joint, bus: BusConfig) -> SetupReport:
    sid = j.servo_id
    t = j.table
    start, length = P2_RAM_BLOCK
    ram = read_block(link, j, start, length)
    torque = ram[64 - start]
    if ram[68 - start] < 2:  # Status Return Level: writes must be answered for setup to check them
        link.write_no_reply(sid, 68, b"\x02")
    hw = ram[70 - start]
    e_start, e_len = P2_EEPROM_BLOCK
    eeprom = read_block(link, j, e_start, e_len)
    diffs = [(it, v, key) for it, v, key in _targets(j, bus) if _value(eeprom, e_start, it) != v]
    switched_off = False
    if diffs:
        if torque:
            link.write_item(sid, t.item("Torque Enable"), 0)
            switched_off = True
            torque = 0
            log.info("%s: ID %d torque off to write its EEPROM", j.label, sid)
        for it, v, key in diffs:
            _write(link, j, it, v, key)
        check = read_block(link, j, e_start, e_len)
        for it, v, key in diffs:
            got = _value(check, e_start, it)
            if got != v:
                raise SetupError(f"{key}: ID {sid} did not keep {it.name} = {v} (reads {got})")
        log.info("%s: ID %d EEPROM written: %s", j.label, sid, ", ".join(it.name for it, _, _ in diffs))
    profile = read_block(link, j, 108, 8)
    acc = profile_acceleration_raw(j.config.profile_acceleration_deg_s2, j.config.model)
    vel = profile_velocity_raw(j.config.profile_velocity_deg_s, j.config.model)
    if _value(profile, 108, t.item("Profile Acceleration")) != acc:
        _write(link, j, t.item("Profile Acceleration"), acc, j.key("profile_acceleration_deg_s2"))
    if _value(profile, 108, t.item("Profile Velocity")) != vel:
        _write(link, j, t.item("Profile Velocity"), vel, j.key("profile_velocity_deg_s"))
    if ram[98 - start]:
        link.write_item(sid, t.item("Bus Watchdog"), 0)
    present = link.read_item(sid, t.item("Present Position"))
    hw = link.read_item(sid, t.item("Hardware Error Status"))
    if j.units.extended or j.units.min_tick <= present <= j.units.max_tick:
        _write(link, j, t.item("Goal Position"), present, j.key("min_deg"))
    else:
        log.warning(
            "%s: ID %d is at tick %d, outside its limits %d..%d; it holds there",
            j.label,
            sid,
            present,
            j.units.min_tick,
            j.units.max_tick,
        )
    if not torque:
        link.write_item(sid, t.item("Torque Enable"), 1)
    torque_on = link.read_item(sid, t.item("Torque Enable")) == 1
    written = tuple(it.name for it, _, _ in diffs)
    return SetupReport(j.index, sid, written, switched_off, hw, present, torque_on)


def _configure_p1(link: DxlLink, j: Joint, bus: BusConfig) -> SetupReport:
    sid = j.servo_id
    t = j.table
    torque = link.read_item(sid, t.item("Torque Enable"))
    e_start, e_len = P1_EEPROM_BLOCK
    eeprom = link.read(sid, e_start, e_len)
    diffs = [(it, v, key) for it, v, key in _targets(j, bus) if _value(eeprom, e_start, it) != v]
    switched_off = False
    if diffs:
        if torque:
            link.write_item(sid, t.item("Torque Enable"), 0)
            switched_off = True
            torque = 0
        for it, v, key in diffs:
            _write(link, j, it, v, key)
        check = link.read(sid, e_start, e_len)
        for it, v, key in diffs:
            got = _value(check, e_start, it)
            if got != v:
                raise SetupError(f"{key}: ID {sid} did not keep {it.name} = {v} (reads {got})")
    speed = profile_velocity_raw(j.config.profile_velocity_deg_s, j.config.model)
    if link.read_item(sid, t.item("Moving Speed")) != speed:
        _write(link, j, t.item("Moving Speed"), speed, j.key("profile_velocity_deg_s"))
    present = link.read_item(sid, t.item("Present Position"))
    hw = link.alerts.get(sid, 0) & AX_HARDWARE_MASK
    if j.units.min_tick <= present <= j.units.max_tick:
        _write(link, j, t.item("Goal Position"), present, j.key("min_deg"))
    if not torque:
        link.write_item(sid, t.item("Torque Enable"), 1)
    torque_on = link.read_item(sid, t.item("Torque Enable")) == 1
    written = tuple(it.name for it, _, _ in diffs)
    return SetupReport(j.index, sid, written, switched_off, hw, present, torque_on)


_CONFIGURE = {"X": _configure_x, "AX": _configure_p1}
