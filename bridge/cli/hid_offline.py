"""``bridge hid describe`` / ``bridge hid decode``: placeholder until its issue lands."""

from __future__ import annotations

import argparse
from typing import Any


def register(sub: argparse._SubParsersAction[Any]) -> None:
    del sub
