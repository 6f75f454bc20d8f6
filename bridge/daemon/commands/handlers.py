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

import math
from typing import TYPE_CHECKING, Any

from bridge.control.events import ClearHold, Goto, Rate, Recall, Stop
from bridge.pointing.planner import Unreachable, plan_look
from bridge.pointing.poses import Pose

if TYPE_CHECKING:
    from bridge.daemon.commands.registry import LoopControl
    from bridge.daemon.commands.schema import Command

__all__ = [
    "clear_faults",
    "events",
    "look",
    "move",
    "rate",
    "refusal",
    "replay_stop",
    "start_plan",
    "track",
    "track_stop",
]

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


def _deg(x: float) -> float:
    return round(math.degrees(x), 9) + 0.0


def look(cmd: Command, loop: LoopControl, prepared: object = None) -> dict[str, Any]:
    """Point at a direction (the schema worked out its azimuth and elevation): the pose within the joint
    limits nearest the current one (the direct or the flipped pose, the nearest pan equivalent), or a
    refusal naming the limits. It supersedes a replay or a track. About 10 us (``plan_look``)."""
    why = refusal(cmd, loop)
    if why is not None:
        return {"ok": False, "error": why}
    p, here = loop.params, loop.state.command
    az, el = float(cmd.args["az"]), float(cmd.args["el"])
    aim = plan_look(az, el, current=Pose(here[0], here[1]), limits=p.pointing_limits, north_pan=p.north_pan)
    if isinstance(aim, Unreachable):
        return {"ok": False, "error": aim.refusal("look")}
    loop.stop_plan()
    loop.emit((Goto(pan=aim.pan, tilt=aim.tilt, speed=cmd.args.get("speed")),))
    reply: dict[str, Any] = {
        "ok": True,
        "az_deg": _deg(az),
        "el_deg": _deg(el),
        "pan_deg": _deg(aim.pan),
        "tilt_deg": _deg(aim.tilt),
        "flipped": aim.flipped,
    }
    rng = float(cmd.args.get("range_m", math.inf))
    if math.isfinite(rng):
        reply["range_m"] = round(rng, 3)
    return reply


def _tracking(loop: LoopControl) -> bool:
    return callable(getattr(loop.plan, "track_status", None))


def track(cmd: Command, loop: LoopControl, prepared: object = None) -> dict[str, Any]:
    """Start following a satellite, the sun or the moon (prepared off the loop: the TLE read, the
    ephemeris loaded); it supersedes a replay or another track."""
    if loop.params.site is None:  # a reload took the [site] away meanwhile
        return {"ok": False, "error": "track: no [site] in the config"}
    return start_plan(cmd, loop, prepared)


def track_stop(cmd: Command, loop: LoopControl, prepared: object = None) -> dict[str, Any]:
    """End the track, if one runs: the gimbal holds where it is (``stopped``: whether one ran)."""
    if not _tracking(loop):
        return {"ok": True, "stopped": False}
    loop.stop_plan()
    loop.emit((Stop(),))
    return {"ok": True, "stopped": True}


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
