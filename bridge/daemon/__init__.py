"""Orchestration: the daemon loop, its inputs, live replay and recording, telemetry.

Time comes from an injected clock (:mod:`bridge.clock`), so the whole loop runs in tests on a fake
clock with exact asserts; devices come in behind their interfaces (:mod:`bridge.servo.interface`,
:class:`bridge.hid.source.InputSource`).
"""
