"""Which layout a device gets: a pointer layout for a mouse, an axis layout for the rest.

:func:`parse_input_layout` decides by the top-level collection the device was selected by (hidraw lists
one entry per collection, with its usage page and usage):

- a Mouse or Pointer collection (or any other usage, e.g. a keyboard or vendor entry): the pointer
  layout, exactly as :func:`bridge.hid.layout.parse_pointer_layout` builds it;
- a Multi-axis Controller (0x01:0x08), Joystick (0x01:0x04) or Game Pad (0x01:0x05): the axis layout
  of that collection (:func:`bridge.hid.axis_layout.build_axis_layout`).

Without a collection (a descriptor file), a descriptor with a mouse or pointer collection gets the pointer
layout, as it always has; one without gets the axis layout of its first multi-axis, joystick or game pad
collection. Neither: :class:`NoInputCollectionError`, one line that lists the collections there are.
Pure code.
"""

from __future__ import annotations

from .axis_layout import AxisLayout, NoAxisCollectionError, axis_applications, build_axis_layout
from .descriptor import CollectionType, parse_descriptor
from .kind import AXIS_KINDS, KIND_OF_USAGE, DeviceKind
from .layout import NoPointerCollectionError, PointerLayout, parse_pointer_layout

__all__ = ["InputLayout", "NoInputCollectionError", "layout_kind", "parse_input_layout"]

InputLayout = PointerLayout | AxisLayout


class NoInputCollectionError(NoPointerCollectionError, NoAxisCollectionError):
    """Neither a mouse/pointer collection nor a multi-axis/joystick/game pad one with input controls."""


def layout_kind(layout: InputLayout) -> DeviceKind:
    """``pointer`` for a pointer layout, else the axis layout's kind."""
    return layout.kind if isinstance(layout, AxisLayout) else DeviceKind.POINTER


def parse_input_layout(
    descriptor: bytes,
    *,
    vid: int | None = None,
    pid: int | None = None,
    collection: tuple[int, int] | None = None,
) -> InputLayout:
    """The layout of ``descriptor``; ``collection`` = ``(usage_page, usage)`` of the top-level collection
    the device was selected by (``DeviceInfo.usage_page``/``usage``), ``None`` for a descriptor file.

    ``vid``/``pid`` pick the quirks of a pointer device (see :func:`parse_pointer_layout`). Raises
    :class:`~bridge.hid.descriptor.DescriptorError` with a one-line message.
    """
    rd = parse_descriptor(descriptor)
    if collection is not None:
        usage = ((collection[0] & 0xFFFF) << 16) | (collection[1] & 0xFFFF)
        if KIND_OF_USAGE.get(usage) in AXIS_KINDS:
            return build_axis_layout(rd, usage=usage)
        return parse_pointer_layout(descriptor, vid=vid, pid=pid)
    try:
        return parse_pointer_layout(descriptor, vid=vid, pid=pid)
    except NoPointerCollectionError as exc:
        if not axis_applications(rd):
            apps = ", ".join(
                f"0x{c.usage:08x}"
                for c in rd.collections
                if c.parent is None and c.type == CollectionType.APPLICATION
            )
            raise NoInputCollectionError(
                "no mouse collection (usage page 0x01, usage 0x02) with input controls in the descriptor, "
                "nor a multi-axis controller (0x08), joystick (0x04) or game pad (0x05) one"
                + (f"; application collections: {apps}" if apps else "; it has no application collection")
            ) from exc
    return build_axis_layout(rd)
