"""The gimbal manager's steering, as the command layer's messages (``docs/control-socket.md``).

- an angle (:class:`~bridge.frontends.steering.Goto`) is ``goto`` with ``pan_deg`` and ``tilt_deg``
  (the manager has checked them against the joint limits; the command layer checks again and refuses,
  never clamps) and, when a rate came with it, ``speed_deg_s``: the largest rate given caps the glide
  (a cap above ``motion.max_speed_deg_s`` is that speed: it asks for no more than the rig's own);
- a rate (:class:`~bridge.frontends.steering.Rate`) is ``rate`` with ``pan_deg_s`` and ``tilt_deg_s``
  (the command layer refuses one faster than ``motion.max_speed_deg_s``) and the command layer's own
  deadman (``policy.rate_timeout_s``), which the server keeps refreshing while the rate is held;
- :class:`~bridge.frontends.steering.Stop` is ``stop``, :class:`~bridge.frontends.steering.Home`
  ``home``.

Pure: no I/O.
"""

from __future__ import annotations

import math
from typing import Any

from bridge.frontends.steering import Goto, Home, Rate, Stop

__all__ = ["command_message"]


def command_message(steer: object, max_speed: float) -> dict[str, Any] | None:
    """The command-layer message of one steering value (``None``: not one the server sends);
    ``max_speed`` (rad/s) is ``motion.max_speed_deg_s``."""
    if isinstance(steer, Goto):
        msg: dict[str, Any] = {
            "cmd": "goto",
            "pan_deg": math.degrees(steer.pan),
            "tilt_deg": math.degrees(steer.tilt),
        }
        if steer.speed is not None and steer.speed > 0.0:
            msg["speed_deg_s"] = math.degrees(min(steer.speed, max_speed))
        return msg
    if isinstance(steer, Rate):
        return {"cmd": "rate", "pan_deg_s": math.degrees(steer.pan), "tilt_deg_s": math.degrees(steer.tilt)}
    if isinstance(steer, Stop):
        return {"cmd": "stop"}
    if isinstance(steer, Home):
        return {"cmd": "home"}
    return None
