"""``bridge hid ...``: HID report descriptors and live trackball input.

The offline commands (``describe``, ``decode``) live in :mod:`bridge.cli.hid_offline`; the live ones
(``monitor``, ``record``) in :mod:`bridge.cli.hid_live`. Each exposes ``register(hid_subparsers)``.
"""

from __future__ import annotations

import argparse
from typing import Any

from . import hid_live, hid_offline
from ._one_line import add_parser


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = add_parser(sub, "hid", help="HID descriptors and reports: describe, decode, monitor, record")
    hid_sub = p.add_subparsers(dest="hid_command", metavar="HID_COMMAND", required=True)
    hid_offline.register(hid_sub)
    hid_live.register(hid_sub)
