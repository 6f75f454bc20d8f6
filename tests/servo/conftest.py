"""Fixtures for the servo bus tests: ``firmware-sim dxl`` as a subprocess over its real pty (its ``ready``
line awaited, its control socket for faults), and rig configs pointing at it.

Reply timeouts in these configs use ``usb_latency_ms = 10``: the simulator is a Python process on a
shared 2-core machine and is now and then late by a few milliseconds, which the real 1 ms of a U2D2 does
not need; tests of a timeout keep their faults well past it.
"""

from __future__ import annotations

import dataclasses
import select
import subprocess
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from firmware_sim.dxl.control import ControlClient

from bridge.config import Config, JointConfig

COMMAND = str(Path(sys.executable).with_name("firmware-sim"))


@dataclass
class Sim:
    proc: subprocess.Popen[str]
    path: Path
    control_path: Path
    device: str

    def ctl(self, **request: Any) -> dict[str, Any]:
        """One control request; the reply means the change is in effect."""
        with ControlClient(self.control_path) as client:
            reply = client.send(request)
        assert reply["ok"], reply
        return reply

    def kill(self) -> None:
        """SIGKILL: the pty hangs up and a stale link stays at the path. The link is then pointed at a
        device name no pty can get (``/dev/pts/N.gone``): the kernel hands the freed pty number to the
        next simulator started, and a daemon reconnecting through the stale link would reach another
        test's servos (in a parallel run, it did)."""
        self.proc.kill()
        self.proc.wait(10)
        stale = self.path.with_name(f".{self.path.name}.stale")
        stale.unlink(missing_ok=True)
        stale.symlink_to(f"{self.device}.gone")
        stale.replace(self.path)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(10)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        if self.proc.stderr is not None:
            self.proc.stderr.close()


SimFactory = Callable[..., Sim]


def launch(
    where: Path,
    *,
    ids: str = "1,2",
    baud: int = 1_000_000,
    model: str | None = None,
    model_of: Sequence[str] = (),
    wire_timing: bool = False,
    name: str = "dxl",
    extra: Sequence[str] = (),
    prefix: Sequence[str] = (),
) -> Sim:
    """``prefix``: a command the simulator runs under (``chrt -f 60``: standing in for hardware, which
    no other work on the machine slows down)."""
    path = where / name
    args = [*prefix, COMMAND, "dxl", "--ids", ids, "--baud", str(baud), "--link", str(path), "--seed", "7"]
    if model is not None:
        args += ["--model", model]
    for m in model_of:
        args += ["--model-of", m]
    if wire_timing:
        args.append("--wire-timing")
    args += list(extra)
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], 30.0)
    line = proc.stdout.readline() if ready else ""
    if not line.startswith("ready "):
        proc.kill()
        raise AssertionError(
            f"firmware-sim did not start: {line!r} {proc.stderr.read() if proc.stderr else ''}"
        )
    fields = dict(part.split("=", 1) for part in line.split()[1:])
    return Sim(proc, path, Path(fields["control"]), fields["device"])


@pytest.fixture
def start_sim(tmp_path: Path) -> Iterator[SimFactory]:
    """``start_sim(ids="1,2", baud=1000000, model_of=["2=XM430-W350"], wire_timing=False)``."""
    sims: list[Sim] = []

    def start(**kw: Any) -> Sim:
        sim = launch(tmp_path, **kw)
        sims.append(sim)
        return sim

    yield start
    for sim in sims:
        sim.stop()


def rig(port: Path | str, joints: Sequence[JointConfig] | None = None, **bus: Any) -> Config:
    """The default rig on ``port`` with ``bus`` overrides (10 ms latency, watchdog off unless given)."""
    cfg = Config()
    options = {"port": str(port), "usb_latency_ms": 10.0, "watchdog_ms": 0, **bus}
    cfg = dataclasses.replace(cfg, bus=dataclasses.replace(cfg.bus, **options))
    if joints is not None:
        cfg = dataclasses.replace(cfg, joints=list(joints))
    return cfg


class Probe:
    """A second host on the simulator's pty (our port, the SDK's PacketHandler) to check registers."""

    def __init__(self, sim: Sim, baud: int = 1_000_000, protocol: int = 2) -> None:
        from bridge.servo.link import DxlLink
        from bridge.servo.port import BusPort

        # a test's probe, beside the bus under test: it does not take the port's lock
        self.port = BusPort(str(sim.path), baud, usb_latency_s=0.01, exclusive=False)
        self.port.open()
        self.link = DxlLink(self.port, protocol)

    def get(self, servo_id: int, name: str, model: str = "XL430-W250") -> int:
        from bridge.servo.control_table import MODELS

        return self.link.read_item(servo_id, MODELS[model].item(name))

    def set(self, servo_id: int, name: str, value: int, model: str = "XL430-W250") -> None:
        from bridge.servo.control_table import MODELS

        self.link.write_item(servo_id, MODELS[model].item(name), value)

    def close(self) -> None:
        self.port.close()

    def __enter__(self) -> Probe:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def ax_joints() -> list[JointConfig]:
    """A pan-tilt of two AX-12A (Protocol 1.0): 1024 ticks per 300 degrees, centre tick 512."""
    return [
        JointConfig(
            name="pan", id=1, axis="pan", model="AX-12A", zero_tick=512, min_deg=-150.0, max_deg=149.0
        ),
        JointConfig(
            name="tilt", id=2, axis="tilt", model="AX-12A", zero_tick=512, min_deg=-60.0, max_deg=85.0
        ),
    ]
