"""SIGTERM and SIGINT at random moments (hypothesis over the moment, the signal and the shutdown
policy): ``bridge run`` as a process against ``firmware-sim dxl``, steering (a goto under way) when the
signal comes. Each example: exit 0 within 200 ms of the signal; the policy applied (Torque Enable read
back with dynamixel_sdk: 1 for hold, 0 for torque_off; the Bus Watchdog switched off); and no torn
packet left on the wire: the simulator's receiver saw only whole packets (its ``torn_packets``,
``skipped_bytes``, ``crc_errors`` and ``pending_bytes`` stay 0, docs/firmware-sim.md)."""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from pathlib import Path

import dynamixel_sdk as sdk
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from tests.reliability.harness import (
    BUS_WATCHDOG,
    TORQUE_ENABLE,
    Bridge,
    sim_stats,
    start_bridge,
    write_config,
)
from tests.servo.conftest import Sim, launch

EXIT_BUDGET_S = 0.2
WIRE = ("torn_packets", "skipped_bytes", "crc_errors", "pending_bytes")
results: list[tuple[str, str, float, float]] = []


@pytest.fixture(scope="module")
def shared_sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sim]:
    s = launch(tmp_path_factory.mktemp("sim"))
    yield s
    s.stop()
    if results:
        print("\nSHUTDOWN examples (signal, policy, delay after steering began, exit after the signal):")
        for sig, policy, delay, took in results:
            print(f"  {sig:7s} {policy:10s} {delay:5.2f} s  exit {took * 1e3:5.1f} ms")


def read_back(sim: Sim) -> list[tuple[int, int]]:
    """(Torque Enable, Bus Watchdog) of servos 1 and 2, read with the real SDK."""
    port = sdk.PortHandler(str(sim.path))
    assert port.openPort() and port.setBaudRate(1_000_000)
    ph = sdk.PacketHandler(2.0)
    out = []

    def read1(servo: int, address: int) -> int:
        # a reply that did not come (the simulator starved on a loaded machine) is asked for again, as an
        # SDK user would; three silences in a row fail
        for _ in range(3):
            value, comm, _ = ph.read1ByteTxRx(port, servo, address)
            if comm not in (sdk.COMM_RX_TIMEOUT, sdk.COMM_RX_FAIL, sdk.COMM_RX_CORRUPT):
                break
        assert comm == sdk.COMM_SUCCESS, ph.getTxRxResult(comm)
        return int(value)

    try:
        for servo in (1, 2):
            out.append((read1(servo, TORQUE_ENABLE), read1(servo, BUS_WATCHDOG)))
    finally:
        port.closePort()
    return out


def stop_with(b: Bridge, sig: int) -> float:
    """Send ``sig``; the seconds until the daemon exited, which must be with 0 within the budget."""
    t_sig = time.monotonic()
    b.proc.send_signal(sig)
    code = b.proc.wait(10)
    took = time.monotonic() - t_sig
    assert code == 0, b.log[-5:]
    assert took < EXIT_BUDGET_S, f"exit took {took * 1e3:.0f} ms"
    return took


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@example(delay=0.0, sig=signal.SIGINT, policy="torque_off")
@example(delay=3.0, sig=signal.SIGINT, policy="hold")
@given(
    delay=st.floats(min_value=0.0, max_value=3.0),
    sig=st.sampled_from([signal.SIGTERM, signal.SIGINT]),
    policy=st.sampled_from(["hold", "torque_off"]),
)
def test_a_signal_at_any_moment_stops_it_cleanly(
    tmp_path_factory: pytest.TempPathFactory, shared_sim: Sim, delay: float, sig: int, policy: str
) -> None:
    sim = shared_sim
    tmp = tmp_path_factory.mktemp("run")
    b = start_bridge(tmp, write_config(tmp, sim, policy={"shutdown": policy}), watch=False)
    try:
        sim.ctl(cmd="reset_stats")
        t_steer = b.wait_log("steering (")
        b.goto(150.0 if delay < 1.5 else -150.0, 60.0)  # goals change every tick from here
        time.sleep(max(0.0, t_steer + delay - time.monotonic()))  # the random moment
        took = stop_with(b, sig)
    finally:
        b.kill()
    assert not any("Traceback" in line for _, line in b.log)
    wire = sim_stats(sim)
    assert {k: wire[k] for k in WIRE} == dict.fromkeys(WIRE, 0)  # only whole packets
    assert wire["bytes_in"] > 0
    torque = 1 if policy == "hold" else 0
    assert read_back(sim) == [(torque, 0), (torque, 0)]  # the policy, and the watchdog off
    results.append((signal.Signals(sig).name, policy, time.monotonic() - t_steer - took, took))


@pytest.mark.parametrize(
    ("sig", "moment"),
    [(signal.SIGTERM, "ID 1 EEPROM written"), (signal.SIGINT, "servos set up")],
    ids=["SIGTERM-mid-setup", "SIGINT-after-setup"],
)
def test_a_signal_while_the_rig_is_being_set_up(tmp_path: Path, sim: Sim, sig: int, moment: str) -> None:
    """Before the loop runs (the bus being set up, the trackball, socket and services opened), a signal
    is a stop request too: taken when the loop starts, with the policy (here torque_off) applied. It
    used to end the daemon there with SIGTERM's default action (exit -15, torque left on, the Bus
    Watchdog armed) or a KeyboardInterrupt (exit 130, torque on)."""
    b = start_bridge(tmp_path, write_config(tmp_path, sim, policy={"shutdown": "torque_off"}), wait=False)
    try:
        b.wait_log(moment)
        stop_with(b, sig)
    finally:
        b.kill()
    assert b.has_log(f"shutdown ({signal.Signals(sig).name}): torque off")
    wire = sim_stats(sim)
    assert {k: wire[k] for k in WIRE} == dict.fromkeys(WIRE, 0)
    assert read_back(sim) == [(0, 0), (0, 0)]
