"""HID layer: report descriptor parsing, the pointer layout, report decoding and encoding, quirks.

Pure code (no I/O except :mod:`bridge.hid.descriptor_file`, which reads a descriptor file). Typical use::

    layout = parse_pointer_layout(descriptor_bytes, vid=0x046D, pid=0xC534)
    event = decode(layout, report_bytes)   # PointerEvent(report_id, dx, dy, wheel, hwheel, buttons)
"""

from __future__ import annotations

from .decode import (
    NotPointerReportError,
    PointerEvent,
    ReportError,
    ReportLengthError,
    UnknownReportError,
    button_numbers,
    decode,
    find_report,
)
from .descriptor import DescriptorError, MainField, ReportDescriptor, ReportKind, parse_descriptor
from .descriptor_file import DescriptorSource, load_descriptor_file, read_descriptor_file
from .encode import encode
from .layout import (
    LayoutField,
    NoPointerCollectionError,
    PointerLayout,
    ReportLayout,
    ResolutionMultiplier,
    build_pointer_layout,
    parse_pointer_layout,
)
from .quirks import Quirk, is_vendor_interface, quirks_for

__all__ = [
    "DescriptorError",
    "DescriptorSource",
    "LayoutField",
    "MainField",
    "NoPointerCollectionError",
    "NotPointerReportError",
    "PointerEvent",
    "PointerLayout",
    "Quirk",
    "ReportDescriptor",
    "ReportError",
    "ReportKind",
    "ReportLayout",
    "ReportLengthError",
    "ResolutionMultiplier",
    "UnknownReportError",
    "build_pointer_layout",
    "button_numbers",
    "decode",
    "encode",
    "find_report",
    "is_vendor_interface",
    "load_descriptor_file",
    "parse_descriptor",
    "parse_pointer_layout",
    "quirks_for",
    "read_descriptor_file",
]
