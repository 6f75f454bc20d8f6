"""Stopping the daemon: the shutdown policy first, since it is what matters to the rig, then the rest.

``hold``: every goal becomes the present position, torque stays on; ``torque_off``: torque off. Then the
bus is closed, the trackball's reader stopped, what the command service still prepares cancelled (its
child process killed) and the telemetry streams ended. Once, whatever calls it first (the end of a
run, an error in the loop).
"""

from __future__ import annotations

import logging

from bridge.daemon.commands.service import CommandService
from bridge.daemon.inputs import InputDriver
from bridge.daemon.notify import Notifier
from bridge.servo.interface import ServoBus

log = logging.getLogger(__name__)

__all__ = ["Shutdown"]


class Shutdown:
    def __init__(
        self, bus: ServoBus, driver: InputDriver, service: CommandService, notifier: Notifier
    ) -> None:
        self.bus = bus
        self.driver = driver
        self.service = service
        self.notifier = notifier
        self.done = False

    def run(self, policy: str, reason: str | None) -> None:
        if self.done:
            return
        self.done = True
        self.notifier.stopping()
        try:
            if policy == "torque_off":
                self.bus.torque_off()
                log.info("shutdown (%s): torque off", reason)
            else:
                self.bus.hold()
                log.info("shutdown (%s): holding position", reason)
        finally:
            self.bus.close()
            self.driver.stop()
            self.service.close()
            self.service.hub.close()
