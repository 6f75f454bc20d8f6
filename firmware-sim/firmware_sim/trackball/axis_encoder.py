"""Input reports of a multi-axis controller (SpaceMouse), joystick or game pad, laid out by hid-tools.

The encoder uses ``hidtools.hid.ReportDescriptor`` (hid-tools' parser and its ``HidField`` bit writer),
not the bridge's parser, so what the simulated device sends is an independent check of the bridge's
axis layout and decoder.

An :class:`AxisStep` is the device's whole state: a deflection in [-1, 1] per axis name (``x`` ``y``
``z`` ``rx`` ``ry`` ``rz`` ``slider`` ``dial`` ``wheel``, Generic Desktop 0x30..0x38; ``rudder``
``throttle`` ``accelerator`` ``brake`` ``steering``, Simulation Controls), or a raw value per name, the
hat direction (0 centred, 1 up, 2 up-right, ... 8 up-left, clockwise) and the pressed buttons. A
deflection d becomes the logical value ``round(c + d * h)`` (``c``, ``h``: centre and half-width of the
field's LOGICAL range); a centred hat is the first value outside its logical range (the Null State).

:meth:`AxisReportEncoder.encode` builds one input report (by report ID) of the application collection
(Generic Desktop 0x08 Multi-axis Controller, 0x04 Joystick or 0x05 Game Pad; the first one).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hidtools.hid import ReportDescriptor

from firmware_sim.errors import SimInputError

APPLICATIONS = {0x010008: "multi-axis", 0x010004: "joystick", 0x010005: "gamepad"}
AXIS_USAGES = {
    "x": 0x010030, "y": 0x010031, "z": 0x010032, "rx": 0x010033, "ry": 0x010034, "rz": 0x010035,
    "slider": 0x010036, "dial": 0x010037, "wheel": 0x010038, "rudder": 0x0200BA, "throttle": 0x0200BB,
    "accelerator": 0x0200C4, "brake": 0x0200C5, "steering": 0x0200C8,
}  # fmt: skip
HAT_SWITCH = 0x010039
BUTTON_PAGE = 0x0009


@dataclass(frozen=True)
class AxisStep:
    """The state of an axis device: deflections (or raw values) by axis name, hat direction, buttons
    (bit n-1 = Button n). Axes not named are centred."""

    axes: Mapping[str, float] = field(default_factory=dict)
    raw: Mapping[str, int] = field(default_factory=dict)
    hat: int = 0
    buttons: int = 0


@dataclass(frozen=True)
class _Control:
    name: str
    logical_min: int
    logical_max: int
    size: int
    null: bool
    hid_field: Any


def _value_for(d: float, lo: int, hi: int) -> int:
    d = 1.0 if d > 1.0 else -1.0 if d < -1.0 else d
    v = round((lo + hi) / 2.0 + d * (hi - lo) / 2.0)
    return min(max(v, lo), hi)


class AxisReportEncoder:
    """Builds the input reports of an axis device from an :class:`AxisStep`."""

    def __init__(self, descriptor: bytes, name: str = "descriptor") -> None:
        try:
            rd = ReportDescriptor.from_bytes(list(descriptor))
        except Exception as exc:  # hid-tools raises bare Exceptions on malformed items
            raise SimInputError(f"{name}: hid-tools cannot parse the descriptor: {exc}") from None
        self.descriptor = bytes(descriptor)
        reports = {rid: rep for rid, rep in rd.input_reports.items() if rep.application in APPLICATIONS}
        if not reports:
            raise SimInputError(f"{name}: no multi-axis controller, joystick or game pad collection")
        first = next(iter(reports.values()))
        self.application: int = int(first.application or 0)
        self.kind = APPLICATIONS[self.application]
        self._reports = {rid: rep for rid, rep in reports.items() if rep.application == self.application}
        self.numbered = first.numbered
        self._controls: dict[int | None, list[_Control]] = {}
        for rid, rep in self._reports.items():
            controls: list[_Control] = []
            seen: set[str] = set()
            for f in rep.fields:
                if f.is_const:
                    continue
                usage = int(f.usage)
                label = next((n for n, u in AXIS_USAGES.items() if u == usage), None)
                if usage == HAT_SWITCH:
                    label = "hat"
                elif usage >> 16 == BUTTON_PAGE and usage & 0xFFFF:
                    label = f"button{usage & 0xFFFF}"
                if label is None or label in seen:
                    continue
                seen.add(label)
                controls.append(
                    _Control(label, int(f.logical_min), int(f.logical_max), int(f.size), bool(f.is_null), f)
                )
            self._controls[None if rid < 0 else rid] = controls
        self.sizes = {(None if rid < 0 else rid): int(rep.size) for rid, rep in self._reports.items()}

    @property
    def report_ids(self) -> list[int | None]:
        """The collection's input report IDs (``[None]`` for an unnumbered device)."""
        return list(self._controls)

    def carries(self, report_id: int | None) -> set[str]:
        """The axis names, ``hat`` and ``buttonN`` a report carries."""
        return {c.name for c in self._controls[report_id]}

    def axis_reports(self) -> list[int | None]:
        """The reports that carry axes or a hat (not buttons alone), in descriptor order."""
        names = set(AXIS_USAGES) | {"hat"}
        return [rid for rid in self._controls if self.carries(rid) & names]

    def button_reports(self) -> list[int | None]:
        return [rid for rid in self._controls if any(n.startswith("button") for n in self.carries(rid))]

    def encode(self, step: AxisStep, report_id: int | None = None, where: str = "step") -> bytes:
        """The bytes of one input report (report ID first when numbered) for ``step``."""
        if report_id not in self._controls:
            have = ", ".join(str(r) for r in self._controls)
            raise SimInputError(f"{where}: no input report {report_id} in the {self.kind} collection: {have}")
        size = self.sizes[report_id]
        r = [0] * size
        if report_id is not None:
            r[0] = report_id
        unknown = (set(step.axes) | set(step.raw)) - set(AXIS_USAGES)
        if unknown:
            names = ", ".join(AXIS_USAGES)
            raise SimInputError(f"{where}: unknown axis {sorted(unknown)[0]!r} (axes: {names})")
        for c in self._controls[report_id]:
            if c.name == "hat":
                v = self._hat_value(c, step.hat, where)
            elif c.name.startswith("button"):
                number = int(c.name[6:])
                v = (step.buttons >> (number - 1)) & 1
            elif c.name in step.raw:
                v = step.raw[c.name]
                if not c.logical_min <= v <= c.logical_max:
                    span = f"{c.logical_min}..{c.logical_max}"
                    raise SimInputError(f"{where}: {c.name} = {v} is outside the logical range {span}")
            else:
                v = _value_for(step.axes.get(c.name, 0.0), c.logical_min, c.logical_max)
            c.hid_field.fill_values(r, [v] + [0] * (int(c.hid_field.count) - 1))
        return bytes(r)

    @staticmethod
    def _hat_value(c: _Control, direction: int, where: str) -> int:
        positions = c.logical_max - c.logical_min + 1
        if direction == 0:
            if not c.null or c.logical_max + 1 >= (1 << c.size):
                raise SimInputError(f"{where}: this hat has no Null State value: it cannot be centred")
            return c.logical_max + 1
        if not 1 <= direction <= 8 or ((direction - 1) * positions) % 8:
            raise SimInputError(f"{where}: hat direction {direction} is not one of a {positions}-way hat")
        return c.logical_min + (direction - 1) * positions // 8
