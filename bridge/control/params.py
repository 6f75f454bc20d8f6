"""The control step's parameters, in rad and seconds, derived once from the config."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property

from bridge.config import HAT_BUTTON_BASE, HAT_DIRECTIONS, MAPPING_MODES, Config, parse_action
from bridge.control.axes import AxisShaping
from bridge.control.events import InputDevice
from bridge.control.kinematics import Joints, Limits
from bridge.control.mappings import MappingContext
from bridge.pointing.poses import MotionLimits, PanTiltLimits
from bridge.pointing.site import Site
from bridge.rotation.gimbal import JointLimits

__all__ = ["MappingParams", "Params", "params_from_config"]

Action = tuple[str, str]


@dataclass(frozen=True)
class MappingParams:
    """``[mapping]`` in rad and seconds (``rate_max`` is rad/s: full stick, and an axis device's full
    deflection)."""

    mode: str = "arcball"
    counts_per_unit: float = 4000.0
    projection: str = "sphere"
    invert_x: bool = False
    invert_y: bool = False
    grab_world: bool = False
    deadband: int = 1
    curve: float = 1.0
    curve_ref_counts_s: float = 2000.0
    drag: str = "idle"
    idle_end_s: float = 0.3
    anchor_radius: float = 0.8
    fine_factor: float = 0.25
    coarse_factor: float = 3.0
    rate_max: float = math.radians(90.0)
    rate_return_s: float = 0.15
    rate_deadzone: float = 0.05
    frame: str = "auto"  # arcball/trackball: "level", "eye", or "auto" (level without a roll joint)
    axis_deadzone: float = 0.1
    axis_expo: float = 0.3
    axis_timeout_s: float = 0.2
    axis_reports: str = "auto"

    @cached_property
    def axis_shaping(self) -> AxisShaping:
        return AxisShaping(self.axis_deadzone, self.axis_expo)


@dataclass(frozen=True)
class Params:
    """Everything the step needs. ``axes``: the axis of each config joint, in config order."""

    axes: tuple[str, ...] = ("pan", "tilt")
    limits: Limits = field(default_factory=lambda: Limits(JointLimits()))
    max_speed: float = math.radians(180.0)
    max_accel: float = math.radians(1440.0)
    home: Joints = (0.0, 0.0, 0.0)
    home_at_start: bool = False
    mapping: MappingParams = field(default_factory=MappingParams)
    buttons: Mapping[int, Action] = field(default_factory=dict)
    wheel: Mapping[str, Action] = field(default_factory=dict)
    presets: Mapping[str, Joints] = field(default_factory=dict)
    input_lost: str = "hold"
    input_lost_timeout_s: float = 1.0
    rate_timeout_s: float = 0.5
    modes: tuple[str, ...] = MAPPING_MODES
    #: where the rig stands (``[site]``; ``None``: unknown) and the pan at which it faces true north
    #: (``site.north_pan_deg``, else 0): for the ``look`` and ``track`` commands
    site: Site | None = None
    north_pan: float = 0.0

    @cached_property
    def pointing_limits(self) -> PanTiltLimits:
        """The pan and tilt limits as the look/track planner takes them (made once)."""
        pt = self.limits.pan_tilt
        return PanTiltLimits(pt.pan_min, pt.pan_max, pt.tilt_min, pt.tilt_max)

    @cached_property
    def motion_limits(self) -> MotionLimits:
        """The speed and acceleration bounds as the look/track planner takes them (made once)."""
        return MotionLimits(self.max_speed, self.max_accel)

    tick_s: float = 0.005  # the control period (1 / motion.rate_hz): how a stop's braking is planned
    #: The config, when it has ``[[input.profiles]]``: :meth:`for_device` makes each device's params of it.
    profiles_config: Config | None = field(default=None, compare=False, repr=False)
    _per_device: dict[tuple[int, int, int, int], Params] = field(
        default_factory=dict, init=False, compare=False, repr=False
    )

    def for_device(self, device: InputDevice | None) -> Params:
        """The params of the input device ``device`` (``[[input.profiles]]`` applied): these same params
        when no profile can apply; made once per device and kept."""
        cfg = self.profiles_config
        if cfg is None or device is None:
            return self
        key = (device.vendor_id, device.product_id, device.usage_page, device.usage)
        got = self._per_device.get(key)
        if got is None:
            if any(p.device_match.matches(*key) for p in cfg.input.profiles):
                # a profile changes the mapping and the buttons only: the rest stays this Params' own
                # (a replay's approach has its own max_speed, for one)
                dev = params_from_config(cfg.for_device(*key), profiles=False)
                got = dataclasses.replace(
                    self, mapping=dev.mapping, buttons=dev.buttons, profiles_config=None
                )
            else:
                got = self
            self._per_device[key] = got
        return got

    @cached_property
    def frame(self) -> str:
        """The arcball's and trackball's frame: ``mapping.frame``, with "auto" resolved by the rig: "level"
        without a roll joint, "eye" (the lecture's arcball, roll and all) with one."""
        f = self.mapping.frame
        if f == "auto":
            return "eye" if self.limits.has_roll else "level"
        return f

    @cached_property
    def mapping_context(self) -> MappingContext:
        """The mappings' settings (:mod:`bridge.control.mappings`), made once."""
        m = self.mapping
        return MappingContext(
            limits=self.limits,
            projection=m.projection,
            grab_world=m.grab_world,
            anchor_radius=m.anchor_radius,
            rate_max=m.rate_max,
            rate_return_s=m.rate_return_s,
            rate_deadzone=m.rate_deadzone,
            idle_end_s=m.idle_end_s,
            idle_drag=m.drag == "idle",
            frame=self.frame,
        )


def params_from_config(cfg: Config, *, profiles: bool = True) -> Params:
    """The step's parameters for ``cfg`` (already checked by the config loader). ``profiles``: keep the
    config's ``[[input.profiles]]`` for :meth:`Params.for_device` (a device's own params have none)."""
    pan = cfg.joint("pan")
    tilt = cfg.joint("tilt")
    roll = cfg.joint("roll")
    assert pan is not None and tilt is not None  # the loader requires both
    limits = Limits(
        JointLimits(pan.min_rad, pan.max_rad, tilt.min_rad, tilt.max_rad),
        roll.min_rad if roll else 0.0,
        roll.max_rad if roll else 0.0,
    )
    m = cfg.mapping
    mp = MappingParams(
        mode=m.mode,
        counts_per_unit=m.counts_per_unit,
        projection=m.projection,
        invert_x=m.invert_x,
        invert_y=m.invert_y,
        grab_world=m.grab_world,
        deadband=m.deadband,
        curve=m.curve,
        curve_ref_counts_s=m.curve_ref_counts_s,
        drag=m.drag,
        idle_end_s=m.idle_end_s,
        anchor_radius=m.anchor_radius,
        fine_factor=m.fine_factor,
        coarse_factor=m.coarse_factor,
        rate_max=math.radians(m.rate_max_deg_s),
        rate_return_s=m.rate_return_s,
        rate_deadzone=m.rate_deadzone,
        frame=m.frame,
        axis_deadzone=m.axis_deadzone,
        axis_expo=m.axis_expo,
        axis_timeout_s=m.axis_timeout_s,
        axis_reports=m.axis_reports,
    )
    buttons = {int(k): parse_action(v) for k, v in cfg.buttons.items()}
    for i, direction in enumerate(HAT_DIRECTIONS, start=1):  # the hat's directions are buttons 33-40
        action = cfg.hat.get(direction, "none")
        if action != "none":
            buttons[HAT_BUTTON_BASE + i] = parse_action(action)
    home = limits.clamp((math.radians(cfg.motion.home_pan_deg), _rad(cfg.motion.home_tilt_deg), 0.0))
    presets = {
        name: limits.clamp((math.radians(p.pan_deg), _rad(p.tilt_deg), math.radians(p.roll_deg)))
        for name, p in cfg.presets.items()
    }
    return Params(
        axes=tuple(j.axis for j in cfg.joints),
        limits=limits,
        max_speed=math.radians(cfg.motion.max_speed_deg_s),
        max_accel=math.radians(cfg.motion.max_accel_deg_s2),
        home=home,
        home_at_start=cfg.motion.home_at_start,
        mapping=mp,
        buttons=buttons,
        wheel={k: parse_action(v) for k, v in cfg.wheel.items()},
        presets=presets,
        input_lost=cfg.policy.input_lost,
        input_lost_timeout_s=cfg.policy.input_lost_timeout_s,
        rate_timeout_s=cfg.policy.rate_timeout_s,
        site=Site.from_config(cfg.site) if cfg.site is not None else None,
        north_pan=math.radians(cfg.north_pan_deg),
        tick_s=1.0 / cfg.motion.rate_hz,
        profiles_config=cfg if profiles and cfg.input.profiles else None,
    )


def _rad(deg: float) -> float:
    return math.copysign(math.pi / 2, deg) if abs(deg) == 90.0 else math.radians(deg)
