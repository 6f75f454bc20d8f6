"""What the loop does with each command (the registry's handlers).

A handler gets the checked :class:`~bridge.daemon.commands.schema.Command`, the loop's
:class:`~bridge.daemon.commands.registry.LoopControl` and, for a prepared command, what the preparer made
(a replay's tour). It answers with the reply, and acts only when the reply is ``ok``: a command that
could do nothing now is refused with the reason instead (a goto during a fault hold, a goto while the bus
is down -- it would be lost at the reconnect --, an unknown preset), and nothing moves. Each handler does
a constant, small amount of work: the loop never waits on a request.

Pure: no I/O, no clock (the time is the loop's ``now``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from bridge.control.events import ClearHold, Rate, Recall, Stop

if TYPE_CHECKING:
    from bridge.daemon.commands.registry import LoopControl
    from bridge.daemon.commands.schema import Command

__all__ = ["clear_faults", "events", "move", "rate", "refusal", "replay_stop", "start_plan"]

OK: dict[str, Any] = {"ok": True}


def refusal(cmd: Command, loop: LoopControl) -> str | None:
    """Why a well-formed command that moves the gimbal would do nothing now (``None``: it would not)."""
    s = loop.state
    name = cmd.name
    if name == "stop":
        return None  # stopping is always possible
    if s.fault_hold:
        if s.faulted:
            return (
                f"{name}: the gimbal holds after a servo fault ({loop.faulted_names()} shut down); "
                "send clear_faults once the servo is back"
            )
        return f"{name}: the gimbal holds after a servo fault; send clear_faults to steer again"
    if not loop.bus_ok:
        return f"{name}: the servos are not answering (the bus is down, reconnecting); nothing moved"
    if loop.teaching:
        return (
            f"{name}: the rig is being taught by hand (bridge record --by-hand): torque is off; nothing moved"
        )
    if not s.started:
        return f"{name}: the servos have not been read yet; nothing moved"
    for ev in cmd.events:
        if isinstance(ev, Recall) and ev.name not in s.presets:
            have = ", ".join(sorted(s.presets)) or "none yet"
            return f"preset: field 'name': no preset '{ev.name}' (presets: {have})"
    return None


def events(cmd: Command, loop: LoopControl, prepared: object = None) -> dict[str, Any]:
    """A command that is its events (store, hold, mapping, recenter, ball)."""
    loop.emit(cmd.events)
    return OK


def move(cmd: Command, loop: LoopControl, prepared: object = None) -> dict[str, Any]:
    """A command that sets the target (goto, home, preset, stop): it supersedes a replay or a track."""
    why = refusal(cmd, loop)
    if why is not None:
        return {"ok": False, "error": why}
    loop.stop_plan()
    loop.emit(cmd.events)
    return OK


def rate(cmd: Command, loop: LoopControl, prepared: object = None) -> dict[str, Any]:
    """Turn at the rates until the deadman (``timeout`` s from now), or until another target."""
    why = refusal(cmd, loop)
    if why is not None:
        return {"ok": False, "error": why}
    loop.stop_plan()
    rates = cmd.args["rates"]
    if any(rates):
        loop.emit((Rate(rates, loop.now + float(cmd.args["timeout"])),))
    else:
        loop.emit((Stop(),))
    return OK


def start_plan(cmd: Command, loop: LoopControl, prepared: object = None) -> dict[str, Any]:
    """A prepared command that becomes the loop's target source (a replay)."""
    why = refusal(cmd, loop)
    if why is not None:
        return {"ok": False, "error": why}
    plan, reply = loop.make_plan(cmd, prepared)
    loop.start_plan(plan)
    return {"ok": True, **reply}


def replay_stop(cmd: Command, loop: LoopControl, prepared: object = None) -> dict[str, Any]:
    """End the replay (or track); the gimbal holds where it is."""
    was = loop.stop_plan()
    loop.emit((Stop(),))
    return {"ok": True, "stopped": was}


def clear_faults(cmd: Command, loop: LoopControl, prepared: object = None) -> dict[str, Any]:
    if loop.state.faulted:
        return {
            "ok": False,
            "error": f"clear_faults: still shut down: {loop.faulted_names()}; power-cycle or reboot the "
            "servo first (policy.hardware_error = 'reboot' does it itself)",
        }
    loop.emit((ClearHold(),))
    return OK
