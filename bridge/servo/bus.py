"""The Dynamixel servo bus: :class:`DxlBus`, the :class:`~bridge.servo.interface.ServoBus` on real servos.

Per tick (Protocol 2.0): :meth:`DxlBus.write_goals` sends one Sync Write of every goal (a prepared packet,
:mod:`bridge.servo.protocol2`); :meth:`DxlBus.read` sends one Fast Sync Read of Present Velocity and
Present Position (128..135) and waits in the kernel for its one reply, keeping each servo's error byte.
After ``bus.fallback_after`` consecutive failed fast reads it falls back to a plain Sync Read, and tries
the fast one again every ``bus.retry_fast_after_s``.

Housekeeping in :meth:`~DxlBus.read`, at ``bus.error_poll_hz`` and at once when a servo's Alert bit comes
up: one group read of Torque Enable .. Bus Watchdog (64..98) per servo, which shows

- Hardware Error Status (70): a new error is logged with its decoded bits and reported once in
  ``faults``; a servo whose torque it switched off is in ``faulted`` until it is back. Policy
  ``policy.hardware_error``: ``hold`` reports it (the loop holds the other joints); ``reboot`` reboots the
  servo at most once per ``policy.reboot_min_interval_s``, reapplies its settings and switches torque on at
  its present position (the reading says ``restarted``);
- a tripped Bus Watchdog (98 reads -1): that servo's setup reruns (watchdog cleared, the profile it
  zeroed restored, goal = present position), watchdog back on (``restarted``);
- torque off without an error and without :meth:`~DxlBus.torque_off` (the servo lost power, or someone
  rebooted it): its setup reruns (``restarted``).

When the port fails or vanishes, the bus drops it and :meth:`~DxlBus.read` makes at most one reconnect
attempt per call when one is due (backoff 0.05 s doubling up to ``bus.reconnect_max_s``), rerunning the
whole setup; the first reading after it says ``restarted``. Protocol 1.0 (AX-12A) has no group reads:
positions come from one read per servo, and hardware errors from every status's error bits.

Times for the backoff, the polls and the reboot rate limit come from the injected :class:`Clock`; waits
for replies are the port's (``time.monotonic``, in the kernel).
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Sequence

from bridge.clock import Clock, SystemClock
from bridge.config import BusConfig, Config, JointConfig, PolicyConfig
from bridge.servo.errors import PortGoneError, TransactionError
from bridge.servo.interface import BusReading, BusStats, HardwareFault, ServoBusError
from bridge.servo.link import DxlLink
from bridge.servo.port import BusPort
from bridge.servo.protocol2 import FastSyncRead, PacketError, SyncRead, SyncWrite
from bridge.servo.protocols import BusProtocol, protocol_of
from bridge.servo.rig_setup import (
    ACCESS_ERROR,
    P2_RAM_BLOCK,
    Joint,
    SetupReport,
    check_models,
    configure,
    make_joints,
    read_firmware,
)
from bridge.servo.timing import DEFAULT_SLACK_S
from bridge.servo.units import RigUnits

__all__ = ["DxlBus"]

#: present ticks and raw velocities (None when not read), in joint order
Present = tuple[tuple[int, ...], tuple[int, ...] | None]

log = logging.getLogger(__name__)

RECONNECT_FIRST_S = 0.05
SETUP_ATTEMPTS = 3  # a setup transaction that gets no (or a corrupt) reply is retried this often
#: How long a rebooted servo may take to answer again.
REBOOT_WAIT_S = 2.0
_GOAL_POSITION = 116
_PRESENT_VELOCITY = 128
_TORQUE = 64
_WATCHDOG = 98


class DxlBus:
    """The servo bus on a serial port (``bus.port``), driving ``joints`` (config order = joint index).

    ``read_velocity=False`` reads Present Position only (4 bytes per servo instead of 8: the benchmark's
    cycle); ``timeout_slack_s`` is the host-scheduling allowance in every reply timeout. The constructor
    only checks the joints (a limit no tick can express is a :class:`SetupError`); :meth:`open` connects.
    """

    def __init__(
        self,
        bus: BusConfig,
        joints: Sequence[JointConfig],
        policy: PolicyConfig,
        clock: Clock | None = None,
        *,
        read_velocity: bool = True,
        timeout_slack_s: float = DEFAULT_SLACK_S,
        exclusive: bool = True,
    ) -> None:
        """``exclusive``: the port is opened with its lock (:class:`~bridge.servo.port.BusPort`); a
        benchmark that runs several handlers side by side on one simulator opens it without."""
        if not joints:
            raise ValueError("a bus needs at least one joint")
        self.config = bus
        self.policy = policy
        self._clock: Clock = clock if clock is not None else SystemClock()
        self._joints = make_joints(joints)
        self._units = RigUnits([j.units for j in self._joints], [j.config.name for j in self._joints])
        self._ids = tuple(j.servo_id for j in self._joints)
        self._protocol = bus.protocol
        self._proto: BusProtocol = protocol_of(bus.protocol)  # what differs by protocol, picked once
        self._read_velocity = read_velocity
        self._slack = timeout_slack_s
        self._exclusive = exclusive
        self._masks = tuple(self._proto.shutdown_mask(tuple(j.config.shutdown)) for j in self._joints)
        #: each joint's Firmware Version, read at setup
        self.firmware: tuple[int, ...] = ()
        self._fast_missing = ""  # why Fast Sync Read is not used from the start ("" while it is)
        self._fast_missing_logged = ""
        self._poll_by_item = False  # the block poll was refused (Access Error): poll item by item
        self._limp = False  # teaching by hand: torque off, no goals sent (limp() / rearm())
        self._stats = BusStats()
        self._link: DxlLink | None = None
        self._connected = False
        self._restart_pending = False
        self.setup_reports: tuple[SetupReport, ...] = ()
        # per-tick packets (Protocol 2.0)
        ids = self._ids
        goal_address, goal_size = self._proto.goal_item
        self._sync_write = SyncWrite(goal_address, goal_size, ids) if self._proto.group_reads else None
        if read_velocity:
            self._fast = FastSyncRead(_PRESENT_VELOCITY, 8, ids, "ii")
            self._plain = SyncRead(_PRESENT_VELOCITY, 8, ids, "ii")
        else:
            self._fast = FastSyncRead(132, 4, ids, "i")
            self._plain = SyncRead(132, 4, ids, "i")
        start, length = P2_RAM_BLOCK
        self._poll_fast = FastSyncRead(start, length, ids, f"{length}s")
        self._poll_plain = SyncRead(start, length, ids, f"{length}s")
        self._fast_timeout = 0.0
        self._plain_timeout = 0.0
        self._poll_timeout = 0.0
        # read state
        self._fast_active = bus.fast_read
        self._fast_failures = 0
        self._fast_retry_at = math.inf
        self._poll_period = 1.0 / bus.error_poll_hz
        self._next_poll = 0.0
        self._alerting: frozenset[int] = frozenset()
        self._poll_now = False
        self._goal_ticks: list[int] | None = None
        self._last_ticks: tuple[int, ...] | None = None
        self._hot = False  # connected, Protocol 2.0, Fast Sync Read in use: read() takes the short path
        self._now = self._clock.monotonic
        self._torque_off_requested = False
        # faults
        self._hw_bits = [0] * len(self._joints)
        self._faulted: set[int] = set()
        self._faulted_view: frozenset[int] = frozenset()
        self._new_faults: list[HardwareFault] = []
        self._last_reboot: dict[int, float] = {}
        self._rate_limited: set[int] = set()
        # reconnecting
        self._next_attempt = 0.0
        self._backoff = RECONNECT_FIRST_S

    @classmethod
    def from_config(
        cls,
        cfg: Config,
        clock: Clock | None = None,
        *,
        read_velocity: bool = True,
        timeout_slack_s: float = DEFAULT_SLACK_S,
        exclusive: bool = True,
    ) -> DxlBus:
        """The bus a whole config describes (``[bus]``, ``[[joints]]``, ``[policy]``)."""
        return cls(
            cfg.bus,
            cfg.joints,
            cfg.policy,
            clock,
            read_velocity=read_velocity,
            timeout_slack_s=timeout_slack_s,
            exclusive=exclusive,
        )

    # -- the ServoBus interface -------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self._connected

    @property
    def stats(self) -> BusStats:
        return self._stats

    @property
    def fast_read_active(self) -> bool:
        """Whether present state is read with Fast Sync Read now (False after a fallback)."""
        return self._fast_active

    @property
    def next_reconnect_at(self) -> float | None:
        """Clock time of the next reconnect attempt while disconnected, else None."""
        return None if self._connected else self._next_attempt

    @property
    def fast_read_missing(self) -> str:
        """Why setup did not take Fast Sync Read ("" when it did): an old firmware, or no reply."""
        return self._fast_missing

    @property
    def limp(self) -> bool:
        """Whether the bus is in teach mode (:meth:`go_limp`): torque off, no goals sent."""
        return self._limp

    @property
    def link(self) -> DxlLink | None:
        """The open link (for diagnostics and tests), None while disconnected."""
        return self._link

    def open(self) -> BusReading:
        """Connect, run the setup and return the first reading (``restarted`` set).

        :class:`ServoBusError` when the port cannot be opened or a servo does not answer;
        :class:`SetupError` when the rig does not match the config (nothing has moved).
        """
        self._drop_link()
        self._connect()
        now = self._clock.monotonic()
        present = None
        for _ in range(3):
            try:
                present = self._read_present(now)
            except PortGoneError as exc:
                self._drop_link()
                raise ServoBusError(str(exc)) from None
            if present is not None:
                break
        if present is None:
            self._drop_link()
            reason = self._stats.last_error
            raise ServoBusError(f"{self.config.port}: no present position after setup ({reason})")
        self._restart_pending = False
        self._stats.reads += 1
        return self._reading(now, present, True)

    def write_goals(self, angles: Sequence[float]) -> bool:
        ticks, clamped = self._units.goals(angles)
        if clamped:
            self._stats.clamped += clamped
        self._goal_ticks = ticks
        link = self._link
        if link is None or self._limp:
            return False
        try:
            if self._sync_write is not None:
                link.port.send(self._sync_write.encode(ticks))
            else:
                link.sync_write_p1(30, 2, list(zip(self._ids, ticks, strict=True)))
        except PortGoneError as exc:
            self._lost(self._now(), exc)
            return False
        self._stats.writes += 1
        return True

    def cycle(self, angles: Sequence[float]) -> BusReading:
        """:meth:`write_goals` and :meth:`read` in one transaction: the Sync Write and the Fast Sync Read
        go out in one write, so the servos (and a simulator) take them in one piece. The reading is the
        present state after the goals arrived; the write counts in ``stats.writes``, the clamping in
        ``stats.clamped``. Off the per-tick path (Protocol 1.0, after a fallback, while disconnected or
        with housekeeping due) it is exactly ``write_goals`` then ``read``."""
        now = self._now()
        link = self._link
        if self._limp or not (
            self._hot and link is not None and not self._poll_now and now < self._next_poll
        ):
            self.write_goals(angles)
            return self.read()
        ticks, clamped = self._units.goals(angles)
        if clamped:
            self._stats.clamped += clamped
        self._goal_ticks = ticks
        assert self._sync_write is not None  # _hot: Protocol 2.0
        try:
            present = self._read_fast(link, self._sync_write.encode(ticks))
        except PortGoneError as exc:
            return self._lost(now, exc)
        self._stats.writes += 1
        if present is None:
            self._fast_failed(now)
            self._stats.read_failures += 1
            return self._reading(now, None, False)
        self._fast_failures = 0
        self._stats.reads += 1
        restarted = self._restart_pending
        self._restart_pending = False
        return self._reading(now, present, restarted)

    def read(self) -> BusReading:
        now = self._now()
        if not self._connected:
            return self._retry_connection(now)
        link = self._link
        try:
            if self._hot and link is not None:  # the per-tick path: one Fast Sync Read
                present = self._read_fast(link)
                if present is not None:
                    self._fast_failures = 0
                else:
                    self._fast_failed(now)
            else:
                present = self._read_present(now)
            if (self._poll_now or now >= self._next_poll) and self._housekeeping(now):
                self._restart_pending = True
                present = self._read_present(now)
        except PortGoneError as exc:
            return self._lost(now, exc)
        if present is None:
            self._stats.read_failures += 1
            return self._reading(now, None, False)
        self._stats.reads += 1
        restarted = self._restart_pending
        self._restart_pending = False
        return self._reading(now, present, restarted)

    def hold(self) -> None:
        """Every goal becomes the present position (the last one read, if this read fails), clamped
        into the joint limits: a servo moved by hand beyond them is not sent a goal out there. Nothing in
        teach mode (:meth:`go_limp`): the servos are limp until :meth:`rearm`."""
        link = self._link
        if link is None or self._limp:
            return
        try:
            present = self._read_present(self._clock.monotonic())
            last = present[0] if present is not None else self._last_ticks
            if last is None:
                return
            ticks = self._units.clamp(last)
            self._goal_ticks = ticks
            if self._sync_write is not None:
                link.port.send(self._sync_write.encode(ticks))
            else:
                link.sync_write_p1(30, 2, list(zip(self._ids, ticks, strict=True)))
        except PortGoneError as exc:
            self._lost(self._clock.monotonic(), exc)

    def torque_off(self) -> None:
        """Torque off on every servo (each write confirmed; a failure is logged)."""
        self._torque_off_requested = True
        link = self._link
        if link is None:
            log.warning("torque off: the bus is not connected")
            return
        for j in self._joints:
            try:
                link.write_item(j.servo_id, j.table.item("Torque Enable"), 0)
            except TransactionError as exc:
                log.error("%s: torque off failed: %s", j.label, exc)
            except PortGoneError as exc:
                self._lost(self._clock.monotonic(), exc)
                return

    def go_limp(self) -> None:
        """Teach mode: torque off on the rig's joints (and only theirs), so that a hand can move them;
        from now on no goal is sent and the housekeeping does not switch torque back on. Reads go on
        (the positions follow the hand). :meth:`rearm` ends it."""
        self._limp = True
        self.torque_off()
        log.info("%s: teach mode: torque off on ID %s", self.config.port, ", ".join(map(str, self._ids)))

    def rearm(self) -> BusReading:
        """End teach mode: every servo's goal becomes its present position and its torque goes on (its
        setup runs again), so nothing drops or jumps; the Bus Watchdog is armed again. Returns a reading
        with ``restarted`` set (the loop restarts from where the rig was left)."""
        self._limp = False
        self._torque_off_requested = False
        link = self._link
        if link is None:
            log.warning("rearm: the bus is not connected; torque goes on at the reconnect")
            return self.read()
        try:
            for j in self._joints:
                self._reconfigure(link, j)
            if self._proto.has_watchdog and self.config.watchdog_ms:
                self._watchdog_on(link, self._ids)
        except PortGoneError as exc:
            return self._lost(self._clock.monotonic(), exc)
        self._restart_pending = True
        log.info("%s: teach mode over: torque on, holding where the rig was left", self.config.port)
        return self.read()

    def close(self) -> None:
        """Switch the Bus Watchdog off (the servos keep their last goals) and close the port."""
        link = self._link
        if link is not None and self._proto.has_watchdog and self.config.watchdog_ms:
            with contextlib.suppress(PortGoneError):
                link.port.send(SyncWrite(_WATCHDOG, 1, self._ids).encode([0] * len(self._ids)))
        self._drop_link()

    # -- connecting and setup ---------------------------------------------------------------------------
    def _connect(self) -> None:
        cfg = self.config
        port = BusPort(
            cfg.port,
            cfg.baud,
            usb_latency_s=cfg.usb_latency_ms / 1000.0,
            slack_s=self._slack,
            exclusive=self._exclusive,
        )
        port.open()
        link = DxlLink(port, self._protocol)
        for attempt in range(1, SETUP_ATTEMPTS + 1):
            try:
                check_models(link, self._joints)
                firmware = tuple(read_firmware(link, j) for j in self._joints)
                reports = [configure(link, j, cfg) for j in self._joints]
                port.return_delay_s = cfg.return_delay_us * 1e-6
                if self._proto.has_watchdog and cfg.watchdog_ms:
                    self._watchdog_on(link, self._ids)
                break
            except TransactionError as exc:
                # A lost or corrupt reply (a busy bus, a late simulator): setup is idempotent (it reads,
                # then writes only what differs), so it is run again; a servo that is not there fails
                # every attempt.
                if attempt == SETUP_ATTEMPTS:
                    port.close()
                    raise ServoBusError(f"{cfg.port}: setup failed: {exc}") from None
                log.info("%s: setup attempt %d failed (%s); again", cfg.port, attempt, exc)
                port.wait_quiet()  # the failed attempt's late reply must not answer the next one
            except ServoBusError:
                port.close()
                raise
        self._link = link
        self._connected = True
        self.setup_reports = tuple(reports)
        self.firmware = firmware
        self._stats.setups += 1
        self._timeouts(port)
        self._fast_failures = 0
        self._fast_retry_at = math.inf
        self._poll_by_item = False
        self._choose_read(link, firmware)
        self._alerting = frozenset()
        self._torque_off_requested = False
        self._next_poll = self._clock.monotonic() + self._poll_period
        self._backoff = RECONNECT_FIRST_S
        self._goal_ticks = [r.present_tick for r in reports]
        self._faulted.clear()
        for r in reports:
            self._note_fault(r.joint, r.hardware_error, r.torque_on)
            if r.hardware_error and not r.torque_on:
                self._faulted.add(r.joint)
                self._poll_now = True  # apply the policy at the first read
        self._faulted_view = frozenset(self._faulted)
        log.info("%s: %d servos set up at %d bit/s", cfg.port, len(self._joints), cfg.baud)

    def _choose_read(self, link: DxlLink, firmware: Sequence[int]) -> None:
        """Fast Sync Read, or Sync Read from the start: when a servo's firmware predates the instruction
        (X430/X540 before v45, X330 before v46), or its first try gets no reply. Said once in the log."""
        cfg = self.config
        self._fast_missing = ""
        if cfg.fast_read and self._proto.group_reads:
            old = [
                f"ID {j.servo_id} ({j.config.model}) has firmware v{fw}"
                for j, fw in zip(self._joints, firmware, strict=True)
                if fw < j.table.fast_sync_read_firmware
            ]
            if old:
                first = min(j.table.fast_sync_read_firmware for j in self._joints)
                self._fast_missing = f"{'; '.join(old)}, without Fast Sync Read (from v{first})"
            else:
                try:
                    probe = self._read_fast(link)
                except PortGoneError:
                    probe = None
                if probe is None:
                    self._fast_missing = "no reply to its first Fast Sync Read"
        self._fast_active = cfg.fast_read and self._proto.group_reads and not self._fast_missing
        self._hot = self._fast_active
        if self._fast_missing and self._fast_missing != self._fast_missing_logged:
            log.warning("%s: %s; using Sync Read", cfg.port, self._fast_missing)
            self._fast_missing_logged = self._fast_missing

    def _timeouts(self, port: BusPort) -> None:
        sw = self._sync_write.packet_length if self._sync_write is not None else 0
        n = len(self._ids)
        self._fast_timeout = port.timeout_s(sw + len(self._fast.request), self._fast.reply_length)
        self._plain_timeout = port.timeout_s(sw + len(self._plain.request), self._plain.reply_length, n)
        self._poll_timeout = port.timeout_s(len(self._poll_plain.request), self._poll_plain.reply_length, n)

    def _watchdog_on(self, link: DxlLink, ids: Sequence[int]) -> None:
        units = self.config.watchdog_ms // 20
        link.port.send(SyncWrite(_WATCHDOG, 1, ids).encode([units] * len(ids)))

    def _drop_link(self) -> None:
        link, self._link = self._link, None
        self._connected = False
        self._hot = False
        if link is not None:
            link.port.close()

    def _lost(self, now: float, exc: Exception) -> BusReading:
        log.warning("%s: the bus is gone (%s); reconnecting", self.config.port, exc)
        self._stats.last_error = str(exc)
        self._stats.read_failures += 1
        if self._link is not None:
            self._stats.port_recoveries += self._link.port.recoveries
        self._drop_link()
        self._next_attempt = now
        self._backoff = RECONNECT_FIRST_S
        return self._reading(now, None, False)

    def _retry_connection(self, now: float) -> BusReading:
        if now < self._next_attempt:
            self._stats.read_failures += 1
            return self._reading(now, None, False)
        self._stats.extra["reconnect_attempts"] = self._stats.extra.get("reconnect_attempts", 0) + 1
        try:
            self._connect()
        except ServoBusError as exc:
            self._next_attempt = now + self._backoff
            self._backoff = min(self._backoff * 2.0, self.config.reconnect_max_s)
            if str(exc) != self._stats.last_error:
                log.info("reconnect: %s (next try in %.2f s)", exc, self._next_attempt - now)
            self._stats.last_error = str(exc)
            self._stats.read_failures += 1
            return self._reading(now, None, False)
        self._stats.reconnects += 1
        self._restart_pending = True
        log.info("%s: reconnected; goals restart from the present positions", self.config.port)
        return self.read()

    # -- reading present state --------------------------------------------------------------------------
    def _reading(self, now: float, present: Present | None, restarted: bool) -> BusReading:
        faults: tuple[HardwareFault, ...] = ()
        if self._new_faults:
            faults = tuple(self._new_faults)
            self._new_faults.clear()
        if present is None:
            return BusReading(now, None, None, self._connected, False, faults, self._faulted_view)
        ticks, raw_vel = present
        velocities = None if raw_vel is None else self._units.rates(raw_vel)
        return BusReading(
            now, self._units.angles(ticks), velocities, True, restarted, faults, self._faulted_view
        )

    def _read_present(self, now: float) -> Present | None:
        """Present ticks (and raw velocities) of every joint, or None when this read failed."""
        link = self._link
        if link is None:
            return None
        if not self._proto.group_reads:
            return self._read_p1(link)
        if self._fast_active:
            got = self._read_fast(link)
            if got is not None:
                self._fast_failures = 0
                return got
            self._fast_failed(now)
            return None
        if self.config.fast_read and not self._fast_missing and now >= self._fast_retry_at:
            got = self._read_fast(link)
            if got is not None:
                self._fast_active = True
                self._hot = True
                self._fast_failures = 0
                log.info("%s: Fast Sync Read works again", self.config.port)
                return got
            self._fast_retry_at = now + self.config.retry_fast_after_s
        return self._read_plain(link)

    def _fast_failed(self, now: float) -> None:
        self._fast_failures += 1
        if self._fast_failures >= self.config.fallback_after:
            self._fast_active = False
            self._hot = False
            self._fast_retry_at = now + self.config.retry_fast_after_s
            self._stats.fast_fallbacks += 1
            log.warning(
                "%s: Fast Sync Read failed %d times in a row; using Sync Read (retry in %g s)",
                self.config.port,
                self._fast_failures,
                self.config.retry_fast_after_s,
            )

    def _read_fast(self, link: DxlLink, before: bytes = b"") -> Present | None:
        """One Fast Sync Read (``before``: bytes sent in the same write, a Sync Write of goals)."""
        fast = self._fast
        data, deadline = link.port.exchange(
            before + fast.request if before else fast.request, self._fast_timeout
        )
        if len(data) != fast.reply_length or not data.startswith(fast.reply_head):
            got = link.collect(data, fast.reply_head, fast.reply_length, deadline)
            if got is None:
                self._count("timeouts")
                self._stats.last_error = "no reply to Fast Sync Read"
                return None
            data = got
        try:
            errors, fields = fast.decode(data)
        except PacketError as exc:
            self._count("corrupt")
            self._stats.last_error = str(exc)
            return None
        if any(errors) or self._alerting:
            self._check_alerts(errors)
        ticks = fields[-1]
        self._last_ticks = ticks
        return ticks, fields[0] if self._read_velocity else None

    def _count(self, name: str) -> None:
        extra = self._stats.extra
        extra[name] = extra.get(name, 0) + 1

    def _read_plain(self, link: DxlLink) -> Present | None:
        plain = self._plain
        got = link.sync_read(plain, self._plain_timeout)
        if len(got) != len(self._ids):
            missing = [i for i in self._ids if i not in got]
            self._count("timeouts")
            self._stats.last_error = f"no reply to Sync Read from ID {', '.join(map(str, missing))}"
            return None
        try:
            values = [plain.values(got[i]) for i in self._ids]
        except PacketError as exc:
            self._stats.last_error = str(exc)
            return None
        errors = tuple(got[i].error for i in self._ids)
        if any(errors) or self._alerting:
            self._check_alerts(errors)
        ticks = tuple(v[-1] for v in values)
        self._last_ticks = ticks
        return ticks, tuple(v[0] for v in values) if self._read_velocity else None

    def _check_alerts(self, errors: Sequence[int]) -> None:
        bit = self._proto.alert_mask
        alerting = frozenset(k for k, e in enumerate(errors) if e & bit)
        if alerting - self._alerting:
            self._poll_now = True  # a new Alert: look at Hardware Error Status now, not at the next poll
        self._alerting = alerting
        if not self._proto.group_reads:  # AX-12A: the status bits are the hardware errors
            self._ax_faults(errors)

    def _read_p1(self, link: DxlLink) -> Present | None:
        ticks, vel, errors = [], [], []
        for sid in self._ids:
            try:
                data = link.read(sid, 36, 4)  # Present Position, Present Speed
            except TransactionError as exc:
                self._stats.last_error = str(exc)
                return None
            ticks.append(data[0] | data[1] << 8)
            speed = data[2] | data[3] << 8
            vel.append(-(speed & 0x3FF) if speed & 0x400 else speed & 0x3FF)
            errors.append(link.alerts.get(sid, 0))
        if any(errors) or self._alerting:
            self._check_alerts(errors)
        self._last_ticks = tuple(ticks)
        return tuple(ticks), tuple(vel) if self._read_velocity else None

    # -- faults, watchdog, lost torque ------------------------------------------------------------------
    def _note_fault(self, k: int, bits: int, torque_on: bool) -> None:
        j = self._joints[k]
        old = self._hw_bits[k]
        self._hw_bits[k] = bits
        if bits == old:
            return
        if not bits:
            log.info("%s: ID %d hardware error cleared", j.label, j.servo_id)
            return
        names = self._proto.decode_hardware_error(bits)
        torque_off = bool(bits & self._masks[k]) or not torque_on
        log.error(
            "%s: ID %d hardware error 0x%02x: %s%s",
            j.label,
            j.servo_id,
            bits,
            ", ".join(names),
            "; torque is off" if torque_off else "",
        )
        self._new_faults.append(HardwareFault(k, j.servo_id, bits, names, torque_off))
        self._stats.hardware_errors += 1

    def _ax_faults(self, errors: Sequence[int]) -> None:
        for k, e in enumerate(errors):
            bits = e & self._proto.alert_mask
            if bits != self._hw_bits[k]:
                self._note_fault(k, bits, not bits & self._masks[k])
                if bits & self._masks[k]:
                    self._faulted.add(k)
                else:
                    self._faulted.discard(k)
                self._faulted_view = frozenset(self._faulted)

    def _poll_block(self, link: DxlLink) -> list[bytes] | None:
        if self._poll_by_item:
            return self._poll_items(link)
        if self._fast_active:
            fast = self._poll_fast
            data = link.request(fast.request, fast.reply_head, fast.reply_length, self._poll_timeout)
            if data is not None:
                try:
                    errors, fields = fast.decode(data)
                except PacketError:
                    pass
                else:
                    if not any(self._proto.error_number(e) == ACCESS_ERROR for e in errors):
                        return [bytes(b) for b in fields[0]]
                    return self._block_refused(link)
        plain = self._poll_plain
        got = link.sync_read(plain, self._poll_timeout, refusals=True)
        if any(self._proto.error_number(st.error) == ACCESS_ERROR for st in got.values()):
            return self._block_refused(link)
        if len(got) != len(self._ids) or any(len(st.params) != plain.length for st in got.values()):
            return None
        return [got[i].params for i in self._ids]

    def _block_refused(self, link: DxlLink) -> list[bytes] | None:
        log.info(
            "%s: the servos refuse a block read of %d..%d; polling item by item",
            self.config.port,
            P2_RAM_BLOCK[0],
            sum(P2_RAM_BLOCK) - 1,
        )
        self._poll_by_item = True
        return self._poll_items(link)

    def _poll_items(self, link: DxlLink) -> list[bytes] | None:
        """Torque Enable, Hardware Error Status and Bus Watchdog read one by one, in a block's layout."""
        start, length = P2_RAM_BLOCK
        out = []
        for sid in self._ids:
            block = bytearray(length)
            try:
                for address in (_TORQUE, 70, _WATCHDOG):
                    block[address - start] = link.read(sid, address, 1)[0]
            except TransactionError:
                return None
            out.append(bytes(block))
        return out

    def _housekeeping(self, now: float) -> bool:
        """Poll Hardware Error Status, Torque Enable and the Bus Watchdog; apply the policies.
        Returns True when a servo was restarted (reboot, watchdog, lost torque)."""
        self._next_poll = now + self._poll_period
        self._poll_now = False
        link = self._link
        if link is None:
            return False
        if not self._proto.group_reads:
            return self._housekeeping_p1(link, now)
        self._count("error_polls")
        blocks = self._poll_block(link)
        if blocks is None:
            return False
        start = P2_RAM_BLOCK[0]
        restart: list[int] = []
        tripped: list[int] = []
        for k, block in enumerate(blocks):
            torque, hw, wd = block[_TORQUE - start], block[70 - start], block[_WATCHDOG - start]
            self._note_fault(k, hw, bool(torque))
            if hw and not torque:
                self._faulted.add(k)
                if self.policy.hardware_error == "reboot":
                    restart.append(k)
            elif torque:
                self._faulted.discard(k)
                self._rate_limited.discard(k)
            elif not self._torque_off_requested and not self._limp:
                label = self._joints[k].label
                log.warning("%s: torque is off without a hardware error; setting it up again", label)
                restart.append(k)
            if wd == 0xFF:
                tripped.append(k)
        restarted = False
        for k in restart:
            j = self._joints[k]
            if self._hw_bits[k]:
                last = self._last_reboot.get(k)
                if last is not None and now - last < self.policy.reboot_min_interval_s:
                    if k not in self._rate_limited:
                        log.warning(
                            "%s: reboot rate-limited (next allowed in %.1f s); holding",
                            j.label,
                            self.policy.reboot_min_interval_s - (now - last),
                        )
                        self._rate_limited.add(k)
                    continue
                self._reboot(link, j, now)
            else:
                self._reconfigure(link, j)
            restarted = True
        if tripped:
            self._stats.watchdog_trips += 1
            log.warning(
                "%s: Bus Watchdog tripped on ID %s; restarting from the present positions",
                self.config.port,
                ", ".join(str(self._ids[k]) for k in tripped),
            )
            for k in tripped:  # setup again: clears the watchdog, restores the profile it zeroed
                self._reconfigure(link, self._joints[k])
            restarted = True
        if restarted and self.config.watchdog_ms:
            self._watchdog_on(link, self._ids)
        self._faulted_view = frozenset(self._faulted)
        return restarted

    def _housekeeping_p1(self, link: DxlLink, now: float) -> bool:
        restarted = False
        for k in sorted(self._faulted):
            if self.policy.hardware_error != "reboot":
                break
            last = self._last_reboot.get(k)
            if last is not None and now - last < self.policy.reboot_min_interval_s:
                continue
            j = self._joints[k]
            try:
                max_torque = link.read_item(j.servo_id, j.table.item("Max Torque"))
                link.write_item(j.servo_id, j.table.item("Torque Limit"), max_torque)
                self._reconfigure(link, j)
            except TransactionError as exc:
                log.error("%s: re-enabling torque failed: %s", j.label, exc)
                continue
            self._last_reboot[k] = now
            self._stats.reboots += 1
            self._faulted.discard(k)
            self._hw_bits[k] = 0
            restarted = True
        self._faulted_view = frozenset(self._faulted)
        return restarted

    def _reconfigure(self, link: DxlLink, j: Joint) -> None:
        try:
            report = configure(link, j, self.config)
        except (TransactionError, ServoBusError) as exc:
            log.error("%s: setup failed: %s", j.label, exc)
            return
        if report.torque_on:
            self._faulted.discard(j.index)
        self._hw_bits[j.index] = report.hardware_error
        if self._goal_ticks is not None:
            self._goal_ticks[j.index] = report.present_tick

    def _reboot(self, link: DxlLink, j: Joint, now: float) -> None:
        """Reboot one servo, wait until it answers (the others' goals are resent meanwhile, which feeds
        their watchdogs), then set it up again."""
        self._last_reboot[j.index] = now
        self._rate_limited.discard(j.index)
        log.warning("%s: rebooting ID %d (policy hardware_error = reboot)", j.label, j.servo_id)
        try:
            link.reboot(j.servo_id)
        except TransactionError as exc:
            log.error("%s: reboot failed: %s", j.label, exc)
            return
        self._stats.reboots += 1
        deadline = time.monotonic() + REBOOT_WAIT_S
        while True:
            if self._sync_write is not None and self._goal_ticks is not None:
                link.port.send(self._sync_write.encode(self._goal_ticks))
            if link.ping(j.servo_id) is not None:
                break
            if time.monotonic() >= deadline:
                log.error("%s: ID %d does not answer after its reboot", j.label, j.servo_id)
                return
        self._hw_bits[j.index] = 0
        self._reconfigure(link, j)
