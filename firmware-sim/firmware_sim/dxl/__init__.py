"""Simulated Dynamixel X-series servos: Protocol 2.0 codec, control tables, servo firmware, bus."""

from __future__ import annotations

from firmware_sim.dxl.bus import Bus, Reply
from firmware_sim.dxl.control_table import MODELS, ModelSpec, model_spec
from firmware_sim.dxl.protocol1 import AX12A, AxServo
from firmware_sim.dxl.servo import HardwareError, Servo

__all__ = ["AX12A", "MODELS", "AxServo", "Bus", "HardwareError", "ModelSpec", "Reply", "Servo", "model_spec"]
