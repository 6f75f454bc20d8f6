"""Editing a config file's text in place: one joint's limits, everything else byte for byte. Pure code.

``bridge calibrate`` writes a copy of the rig's config with only ``min_deg``/``max_deg`` of one joint
changed: the two values are replaced in the TOML text (their comments, the other keys, their order and
the file's layout stay), or added under the joint's ``[[joints]]`` header when the file leaves them at
their defaults. The result is parsed again and compared with the original config but for those two
values; anything else is an :class:`~bridge.errors.InputError`.
"""

from __future__ import annotations

import dataclasses
import re

from bridge.config import Config, parse_config
from bridge.errors import InputError

__all__ = ["format_deg", "set_joint_limits"]

_TABLE = re.compile(r"^\s*\[")
_JOINTS = re.compile(r"^\s*\[\[\s*joints\s*\]\]\s*(#.*)?$")


def format_deg(value: float) -> str:
    """A degree value as the config gets it: two decimals, no trailing zeros beyond one (``-167.5``)."""
    text = f"{value:.2f}".rstrip("0")
    return text + "0" if text.endswith(".") else text


def _key_line(key: str) -> re.Pattern[str]:
    return re.compile(rf"^(\s*{key}\s*=\s*)([^#\n]*?)(\s*(#.*)?)$")


def set_joint_limits(text: str, index: int, min_deg: float, max_deg: float, source: str = "<config>") -> str:
    """``text`` with ``min_deg``/``max_deg`` of the ``index``-th ``[[joints]]`` table set."""
    lines = text.splitlines(keepends=True)
    headers = [i for i, line in enumerate(lines) if _JOINTS.match(line.rstrip("\r\n"))]
    if index >= len(headers):
        raise InputError(
            f"{source}: joints[{index}] is not a [[joints]] table of its own in the file; "
            "calibrate edits [[joints]] tables only"
        )
    start = headers[index]
    end = next((i for i in range(start + 1, len(lines)) if _TABLE.match(lines[i])), len(lines))
    values = {"min_deg": format_deg(min_deg), "max_deg": format_deg(max_deg)}
    missing = []
    for key, value in values.items():
        pattern = _key_line(key)
        hits = [i for i in range(start + 1, end) if pattern.match(lines[i].rstrip("\r\n"))]
        if not hits:
            missing.append(key)
            continue
        i = hits[0]
        body = lines[i].rstrip("\r\n")
        newline = lines[i][len(body) :]
        m = pattern.match(body)
        assert m is not None
        tail = m.group(3)
        if tail.strip():  # keep a trailing comment in its column where the new value leaves room
            width = len(m.group(2)) + len(tail) - len(tail.lstrip())
            tail = " " * max(1, width - len(value)) + tail.lstrip()
        lines[i] = f"{m.group(1)}{value}{tail}{newline}"
    if missing:
        # after the table's last key line, before the blank lines and comments that end it
        at = end
        while at > start + 1 and (not lines[at - 1].strip() or lines[at - 1].lstrip().startswith("#")):
            at -= 1
        newline = "\n" if not lines[start].endswith("\r\n") else "\r\n"
        if at > 0 and not lines[at - 1].endswith(("\n", "\r")):
            lines[at - 1] += newline
        lines[at:at] = [f"{key} = {values[key]}{newline}" for key in missing]
    return "".join(lines)


def check_only_limits_changed(before: Config, after_text: str, index: int, source: str) -> Config:
    """Parse the edited text and check that only joint ``index``'s limits differ from ``before``."""
    after = parse_config(after_text, source)
    joints = list(after.joints)
    if len(joints) != len(before.joints):
        raise InputError(f"{source}: the edit changed the number of joints")
    expected = dataclasses.replace(
        before, joints=[*before.joints[:index], joints[index], *before.joints[index + 1 :]], source=source
    )
    j_before, j_after = before.joints[index], joints[index]
    if dataclasses.replace(j_after, min_deg=j_before.min_deg, max_deg=j_before.max_deg) != j_before:
        raise InputError(f"{source}: the edit changed more of joints[{index}] than its limits")
    if expected != dataclasses.replace(after, source=source):
        raise InputError(f"{source}: the edit changed more than joints[{index}]'s limits")
    return after
