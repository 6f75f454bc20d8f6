"""A ground station played by pymavlink's ``mavutil`` (MAVLink 2), and the rig it talks to: ``bridge run
--mavlink URL`` as a process against ``firmware-sim dxl``, read back through the simulator's registers.

Waits are on conditions with generous deadlines (the suite runs on a loaded 2-core machine); nothing
asserts a wall-clock duration.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import re
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

from bridge.config import Config, JointConfig, dump_config
from bridge.frontends.mavlink.frames import pan_tilt_from_quaternion
from tests.reliability.harness import GOAL_POSITION, PRESENT_POSITION, Bridge, start_bridge
from tests.servo.conftest import Sim, launch

NAN = math.nan
TICK = 360.0 / 4096.0  # one XL430 tick (deg)
WAIT = 20.0  # the longest any condition is waited for (s)


def ticks_to_deg(tick: int, zero: int = 2048) -> float:
    if tick >= 1 << 31:
        tick -= 1 << 32
    return (tick - zero) * TICK


@dataclass
class Rig:
    sim: Sim
    bridge: Bridge
    where: str  # the link as the rig reports it (its port)
    system: int = 1
    component: int = 154

    @property
    def port(self) -> int:
        return int(self.where.rsplit(":", 1)[1])

    def servo(self, address: int = PRESENT_POSITION) -> tuple[float, float]:
        """(pan, tilt) in degrees from the simulator's registers (present position by default)."""
        pan = self.sim.ctl(cmd="peek", id=1, address=address, length=4)["value"]
        tilt = self.sim.ctl(cmd="peek", id=2, address=address, length=4)["value"]
        return ticks_to_deg(pan), ticks_to_deg(tilt)

    def goal(self) -> tuple[float, float]:
        return self.servo(GOAL_POSITION)

    def wait_servo(
        self, pan: float | None, tilt: float | None, tol: float = 1.5 * TICK
    ) -> tuple[float, float]:
        """Until the present position (and the goal) is at ``pan``/``tilt`` (None: any)."""

        def there(p: tuple[float, float]) -> bool:
            return (pan is None or abs(p[0] - pan) <= tol) and (tilt is None or abs(p[1] - tilt) <= tol)

        def found() -> tuple[float, float] | None:
            p = self.servo()
            return p if there(p) and there(self.goal()) else None

        try:
            got: tuple[float, float] = wait_for(found, f"the servos at ({pan}, {tilt})")
        except AssertionError as exc:
            tail = "\n".join(line for _, line in self.bridge.log[-15:])
            raise AssertionError(
                f"{exc} (present {self.servo()}, goal {self.goal()}); log tail:\n{tail}"
            ) from None
        return got

    def still(self, span: float = 0.4) -> tuple[float, float]:
        """Until the present position stays within a tick for ``span`` s; that position."""
        last = self.servo()
        since = time.monotonic()
        end = since + WAIT
        while time.monotonic() < end:
            time.sleep(0.05)
            now = self.servo()
            if max(abs(a - b) for a, b in zip(now, last, strict=True)) > TICK:
                last, since = now, time.monotonic()
            elif time.monotonic() - since >= span:
                return now
        raise AssertionError(f"the servos never came to rest (last {last})")

    def ctl(self, **message: Any) -> dict[str, Any]:
        return self.bridge.ctl(**message)

    def wait_lease_free(self) -> None:
        wait_for(lambda: self.ctl(cmd="state")["state"]["controller"] is None or None, "the lease to be free")


def wait_for(found: Callable[[], Any], what: str, timeout: float = WAIT, every: float = 0.02) -> Any:
    end = time.monotonic() + timeout
    while True:
        got = found()
        if got is not None and got is not False:
            return got
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(every)


class Gcs:
    """A ground station: system ``sysid`` (255), component ``compid`` (190: MAV_COMP_ID_MISSIONPLANNER)."""

    def __init__(self, url: str, sysid: int = 255, compid: int = 190, target: tuple[int, int] = (1, 154),
                 key: bytes | None = None) -> None:  # fmt: skip
        self.link: Any = mavutil.mavlink_connection(url, source_system=sysid, source_component=compid)
        self.src = (sysid, compid)
        self.target = target
        if key is not None:
            self.link.setup_signing(key, sign_outgoing=True)

    @property
    def mav(self) -> Any:
        return self.link.mav

    def close(self) -> None:
        self.link.close()

    def heartbeat(self) -> None:
        self.mav.heartbeat_send(6, 8, 0, 0, 4)  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, active

    def recv(self, kind: str | Sequence[str], pred: Callable[[Any], bool] = lambda m: True,
             timeout: float = WAIT) -> Any:  # fmt: skip
        """The next message of ``kind`` for which ``pred`` holds (others are read and dropped)."""
        kinds = [kind] if isinstance(kind, str) else list(kind)
        end = time.monotonic() + timeout
        while True:
            left = end - time.monotonic()
            if left <= 0:
                raise AssertionError(f"{self.src}: no {kinds} came")
            m = self.link.recv_match(type=kinds, blocking=True, timeout=min(left, 0.5))
            if m is not None and pred(m):
                return m

    def none(self, kind: str, pred: Callable[[Any], bool] = lambda m: True, span: float = 1.0) -> None:
        """No message of ``kind`` matching ``pred`` within ``span`` s."""
        end = time.monotonic() + span
        while (left := end - time.monotonic()) > 0:
            m = self.link.recv_match(type=kind, blocking=True, timeout=left)
            assert m is None or not pred(m), f"unexpected {m}"

    def drain(self) -> None:
        while self.link.recv_match(blocking=False) is not None:
            pass

    def command(self, cmd: int, *params: float, target: tuple[int, int] | None = None,
                timeout: float = WAIT) -> int:  # fmt: skip
        """COMMAND_LONG ``cmd`` (params padded with 0): the result of its COMMAND_ACK."""
        p = [*params, *([0.0] * (7 - len(params)))]
        ts, tc = target or self.target
        self.mav.command_long_send(ts, tc, cmd, 0, *p)
        ack = self.recv("COMMAND_ACK", lambda m: m.command == cmd, timeout)
        assert (ack.target_system, ack.target_component) == self.src
        return int(ack.result)

    def pitchyaw(self, pitch: float, yaw: float, pitch_rate: float = NAN, yaw_rate: float = NAN,
                 flags: int = 0, device: int = 1) -> int:  # fmt: skip
        """MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW (degrees): its result."""
        return self.command(1000, pitch, yaw, pitch_rate, yaw_rate, flags, 0, device)

    def configure(self, *p: float) -> int:
        return self.command(1001, *p, NAN, NAN, 1)

    def request(self, msg_id: int, kind: str) -> Any:
        """MAV_CMD_REQUEST_MESSAGE: ACCEPTED, then the message."""
        assert self.command(512, msg_id) == 0
        return self.recv(kind)

    def status(self, pred: Callable[[Any], bool] = lambda m: True) -> Any:
        return self.recv("GIMBAL_MANAGER_STATUS", pred)

    def attitude(self, pred: Callable[[tuple[float, float]], bool] = lambda pt: True) -> tuple[float, float]:
        """(pan, tilt) in degrees of the next GIMBAL_DEVICE_ATTITUDE_STATUS for which ``pred`` holds."""
        m = self.recv("GIMBAL_DEVICE_ATTITUDE_STATUS", lambda m: pred(_deg(m)))
        return _deg(m)


def _deg(m: Any) -> tuple[float, float]:
    pt = pan_tilt_from_quaternion(tuple(m.q))
    assert pt is not None
    return math.degrees(pt[0]), math.degrees(pt[1])


def rig_config(tmp: Path, sim: Sim, *, mavlink: dict[str, Any] | None = None,
               joints: Sequence[tuple[float, float]] = ((-170.0, 170.0), (-60.0, 85.0))) -> Path:  # fmt: skip
    """The default rig on ``sim`` with short lease and controller timeouts (the tests wait on them),
    ``joints``' (min, max) degrees, ``mavlink`` keys of ``[mavlink]``."""
    cfg = Config()
    js = [JointConfig(name=n, id=i + 1, axis=n, min_deg=lo, max_deg=hi)  # type: ignore[arg-type]
          for i, (n, (lo, hi)) in enumerate(zip(("pan", "tilt"), joints, strict=True))]  # fmt: skip
    cfg = dataclasses.replace(
        cfg,
        joints=js,
        # the Bus Watchdog armed, but at 500 ms: a loaded test machine's stall of a normal-priority daemon
        # must not restart the servos from where they are (dropping the command under test); the
        # watchdog's own tests are in tests/reliability
        bus=dataclasses.replace(cfg.bus, port=str(sim.path), usb_latency_ms=10.0, watchdog_ms=500),
        motion=dataclasses.replace(cfg.motion, home_pan_deg=0.0, home_tilt_deg=0.0),
        policy=dataclasses.replace(cfg.policy, lease_ttl_s=1.0, rate_timeout_s=0.3),
        mavlink=dataclasses.replace(cfg.mavlink, controller_timeout_s=1.0, **(mavlink or {})),
    )
    path = tmp / "rig.toml"
    path.write_text(dump_config(cfg))
    return path


@contextlib.contextmanager
def running_rig(tmp: Path, url: str, *, system: int = 1, **config: Any) -> Iterator[Rig]:
    """A simulator and ``bridge run --mavlink URL`` on it; at the end SIGTERM, which must exit 0."""
    sim = launch(tmp)
    try:
        path = rig_config(tmp, sim, mavlink={"system_id": system, **config.pop("mavlink", {})}, **config)
        bridge = start_bridge(tmp, path, extra=["--mavlink", url])
        try:
            line = next(ln for _, ln in bridge.log if "MAVLink gimbal" in ln)
            where = re.sub(r".* on ", "", line)
            yield Rig(sim, bridge, where, system=system)
        except BaseException:
            bridge.kill()
            raise
        finished = bridge.finish()
        assert finished.code == 0, finished.log[-20:]
        assert not finished.tracebacks(), finished.log
    finally:
        sim.stop()
