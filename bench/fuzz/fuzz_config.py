"""Fuzz the config loader: a rig's TOML file, as ``bridge run --config FILE`` reads it.

Target: :func:`bridge.config.parse_config` on the file's text (UTF-8, as :func:`load_config` decodes it),
then what a command does with an accepted config before it opens anything: the ``input.device``
selector check, the servo bus object (``bridge.cli._rig.make_bus``: the joints' units, the prepared
packets; built, not opened), the control step's parameters (:func:`params_from_config`) and
:func:`dump_config` (``--print-config``), whose output must load back to the same config.

Input, two forms: TOML text as it is (libFuzzer mutates the example configs byte by byte), or, after a
leading NUL byte (never valid TOML), an edit script for :class:`atheris.FuzzedDataProvider` applied to
the full default config (every key): set a key to a value from a list of edge cases (wrong types,
bounds, NaN and infinities, huge integers, odd strings), delete or misspell a key, add or drop joints,
presets and buttons; the result is written as TOML. Byte mutation alone rarely gets past the TOML
syntax into the schema checks; the edit script starts there.

Accepted: :class:`bridge.errors.InputError` from the loader, the selector check and ``make_bus`` (one
line naming the file and the key), as documented. A finding is any other exception, an accepted config
that the step then fails on, a multi-line error, or a dump that does not load back equal.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import sys
import tomllib
from pathlib import Path
from typing import Any

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # the harness helpers sit next to this script (not a package)

with atheris.instrument_imports(include=_harness.INSTRUMENT):
    from bridge.cli._rig import check_input_device
    from bridge.clock import FakeClock
    from bridge.config import dump_config, parse_config
    from bridge.control.params import params_from_config
    from bridge.daemon.build import make_bus
    from bridge.errors import InputError
    from bridge.hid import select as _select  # noqa: F401  (check_input_device imports it when called)
    from bridge.servo import bus as _bus  # noqa: F401  (make_bus imports it when called)

_SOURCE = "fuzz.toml"
_BASE: dict[str, Any] = tomllib.loads(dump_config(parse_config("")))
_VALUES: tuple[Any, ...] = (
    *(0, 1, -1, 2, 3, 7, 20, 90, 252, 253, 255, 511, 4095, 4096, 9600, 57600, 1_000_000, 4_500_000),
    *(2**31, -(2**31), 2**63 - 1, -(2**63), 10**20, 10**400, -(10**400)),
    *(0.0, -0.0, 0.5, 0.05, 1e-9, 89.999, 90.0, -90.0, 170.0, 180.0, 360.0, 92160.0, 1e308, -1e308),
    *(math.nan, math.inf, -math.inf),
    *(True, False, "", " ", "x", "pan", "tilt", "roll", "arcball", "trackball", "rate", "euler", "next"),
    *("home", "hold", "fine", "recall:a", "store:", "store:a b", "mapping:rate", "mapping:x", "euler:z"),
    *("usage:mouse", "usage:keyboard", "046d:c534", "serial:", "/dev/hidraw0", "XL430-W250", "AX-12A"),
    *("extended_position", "position", "hold", "torque_off", "neutral", "/tmp/dxl0", "127.0.0.1:8080"),
    *("tcp/[::1]:7447", "bridge/rig/**", "a" * 300, "\u00e9\u2603", "\x7f", "0o777"),
    *([], [1], ["overload"], ["overload", "overload"], ["x"], {}, {"a": 1}),
)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def _is_tables(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _toml(doc: dict[str, Any]) -> str:
    plain = {k: v for k, v in doc.items() if not (isinstance(v, dict) or _is_tables(v))}
    lines = [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in plain.items()]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f"[{json.dumps(k)}]")
            lines += [f"{json.dumps(k2)} = {_toml_value(v2)}" for k2, v2 in v.items()]
        elif _is_tables(v):
            for item in v:
                lines.append(f"[[{json.dumps(k)}]]")
                lines += [f"{json.dumps(k2)} = {_toml_value(v2)}" for k2, v2 in item.items()]
    return "\n".join(lines) + "\n"


def _slots(doc: Any) -> list[tuple[Any, Any]]:
    """Every (container, key) under ``doc``, containers included."""
    out: list[tuple[Any, Any]] = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc)
    for k, v in items:
        out.append((doc, k))
        if isinstance(v, (dict, list)):
            out += _slots(v)
    return out


def _edited(fdp: atheris.FuzzedDataProvider) -> str:
    doc = copy.deepcopy(_BASE)
    for _ in range(fdp.ConsumeIntInRange(1, 6)):
        slots = _slots(doc)
        action = fdp.ConsumeIntInRange(0, 9)
        container, key = slots[fdp.ConsumeIntInRange(0, len(slots) - 1)] if slots else (doc, "bus")
        if action <= 4:
            value = _VALUES[fdp.ConsumeIntInRange(0, len(_VALUES) - 1)]
            container[key] = copy.deepcopy(value)
        elif action == 5 and isinstance(container, dict):
            del container[key]
        elif action == 6 and isinstance(container, dict):
            container[str(key)[:-1] or "x"] = container.pop(key)  # a misspelt key
        elif action in (7, 8) and isinstance(doc.get("joints"), list) and doc["joints"]:
            joints = doc["joints"]
            k = fdp.ConsumeIntInRange(0, len(joints) - 1)
            if action == 8:
                joints.pop(k)
            elif isinstance(joints[k], dict):
                joint = copy.deepcopy(joints[k])
                joint["axis"] = fdp.PickValueInList(["pan", "tilt", "roll"])
                joint["id"] = fdp.ConsumeIntInRange(0, 4)
                joint["name"] = fdp.PickValueInList(["pan", "tilt", "roll", "r"])
                joints.append(joint)
        else:
            table = fdp.PickValueInList(["presets", "buttons", "wheel", "remote", "web"])
            name = fdp.PickValueInList(["a", "b-c", "1", "33", "0", "up", "a b", "", "\u00e9"])
            if table == "presets":
                value = {"pan_deg": _VALUES[fdp.ConsumeIntInRange(0, len(_VALUES) - 1)], "tilt_deg": 0.0}
            else:
                value = _VALUES[fdp.ConsumeIntInRange(0, len(_VALUES) - 1)]
            section = doc.setdefault(table, {})
            if isinstance(section, dict):
                section[name] = copy.deepcopy(value)
    return _toml(doc)


def TestOneInput(data: bytes) -> None:
    if data[:1] == b"\x00":
        text = _edited(atheris.FuzzedDataProvider(data[1:]))
    else:
        try:
            text = data.decode("utf-8")  # load_config: anything else is "not UTF-8 text", an InputError
        except UnicodeDecodeError:
            return
    try:
        cfg = parse_config(text, _SOURCE)
        check_input_device(cfg)
        make_bus(cfg, FakeClock())  # a limit no servo tick can express is refused here
    except InputError as exc:
        message = str(exc)
        assert "\n" not in message and message.startswith(_SOURCE), message
        return
    params_from_config(cfg)
    dumped = dump_config(cfg)
    again = parse_config(dumped, "dumped.toml")
    if dataclasses.replace(again, source=cfg.source) != cfg:
        raise AssertionError(f"--print-config does not load back to the same config:\n{dumped}")


def seeds() -> list[bytes]:
    out = [p.read_bytes() for p in sorted(_harness.CONFIGS.glob("*.toml"))]
    out.append(dump_config(parse_config("")).encode())  # every key, as --print-config writes them
    out.append(b"[[joints]]\nname='pan'\nid=1\naxis='pan'\n[[joints]]\nname='tilt'\nid=2\naxis='tilt'\n")
    out.append(b"[buttons]\n1 = 'recall:a'\n[wheel]\nup = 'mapping:rate'\n[presets.a]\npan_deg = 10\n")
    out += [b"\x00" + bytes((k, 3 * k + 1, 5 * k + 2, 7 * k + 3)) * 4 for k in range(32)]  # edit scripts
    return out


def dictionary() -> list[bytes]:
    keys = set()
    for table, value in _BASE.items():
        keys.add(f"[{table}]\n".encode())
        rows = value if isinstance(value, list) else [value]
        for row in rows:
            if isinstance(row, dict):
                keys.update(f"{k} = ".encode() for k in row)
    keys.update((b"[[joints]]\n", b"[presets.a]\n", b"nan", b"inf", b"-inf", b"1e400", b"0o777", b"0x"))
    keys.update((b'"""', b'"\'"', b"[[", b"{", b"= [", b"1979-05-27T07:32:00Z"))
    return sorted(keys)


if __name__ == "__main__":
    _harness.main(TestOneInput, seeds, dictionary())
