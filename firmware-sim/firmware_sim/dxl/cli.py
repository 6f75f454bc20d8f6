"""``firmware-sim dxl``: a bus of simulated Dynamixel X-series servos on a pseudo-terminal.

``--model AX-12A`` (or ``--model-of ID=AX-12A``) puts Protocol 1.0 AX-12A servos on the bus, alone or
next to X-series ones; their baud rates are 2,000,000 / (n + 1) bit/s, so ``--baud`` must be within
the 3 % UART tolerance of one of those (57600 -> n = 34, 57143 bit/s; 1000000 -> n = 1, the AX-12A's
factory rate).

Prints exactly one line starting with ``ready`` on stdout once it answers packets, then runs until
SIGINT/SIGTERM, removes PATH and the control socket, and exits 0. See docs/firmware-sim.md.
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import signal
import sys
from pathlib import Path
from types import FrameType
from typing import Any

from firmware_sim.dxl.control import ControlChannel, ControlCommands
from firmware_sim.dxl.control_table import model_spec
from firmware_sim.dxl.pty_link import PtyLink
from firmware_sim.dxl.server import BusServer, WireFaults, clock_from_zero
from firmware_sim.dxl.state import EepromStore
from firmware_sim.errors import SimInputError

log = logging.getLogger(__name__)

MAX_ID = 252
_DECIMAL = re.compile(r"[0-9]{1,3}")  # ASCII digits only: str.isdigit() accepts '١' and '²'


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = sub.add_parser(
        "dxl",
        help="simulated Dynamixel X-series servos on a pseudo-terminal",
        description="Simulated Dynamixel X-series servos (Protocol 2.0) and AX-12A servos (Protocol 1.0) "
        "behind a pseudo-terminal at PATH.",
    )
    p.add_argument("--ids", metavar="ID[,ID...]", help="servo ids on the bus, e.g. 1,2 (required)")
    p.add_argument(
        "--model",
        default="XL430-W250",
        help="model of every servo: XL430-W250, XM430-W350, XC330-M288, XL330-M288, XL330-M077 or AX-12A "
        "(default: %(default)s)",
    )
    p.add_argument("--link", metavar="PATH", help="symlink to create for the pty device (required)")
    p.add_argument(
        "--model-of", metavar="ID=MODEL", action="append", default=[], help="model of one servo (repeatable)"
    )
    p.add_argument("--baud", default="57600", help="the servos' initial baud rate in bit/s (default: 57600)")
    p.add_argument(
        "--firmware",
        metavar="N",
        help="Firmware Version of every X-series servo (address 6; default: the model's, 48 on X430, "
        "52 on X330); below 45 (X430) / 46 (X330) there is no Fast Sync Read",
    )
    p.add_argument(
        "--hard-stop",
        metavar="ID=LO:HI",
        action="append",
        default=[],
        help="mechanical stops of a servo's shaft, in ticks as Present Position reads them at power-up "
        "(the shaft starts at 2048); repeatable",
    )
    p.add_argument(
        "--wire-timing",
        action="store_true",
        help="deliver replies after Return Delay Time + bytes x 10 / baud (the baud the host set)",
    )
    p.add_argument("--drop-rate", default="0", metavar="P", help="probability a reply is dropped")
    p.add_argument("--corrupt-rate", default="0", metavar="P", help="probability a reply is corrupted")
    p.add_argument("--state", metavar="FILE", help="keep every servo's EEPROM area in FILE across runs")
    p.add_argument("--control", metavar="SOCKET", help="control socket path (default: PATH.ctl)")
    p.add_argument("--seed", default=None, help="seed of the fault RNG (default: random)")
    p.set_defaults(func=_run)


def parse_ids(text: str | None) -> list[int]:
    if text is None:
        raise SimInputError("--ids: required (e.g. --ids 1,2)")
    ids: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not _DECIMAL.fullmatch(part) or int(part) > MAX_ID:
            raise SimInputError(f"--ids: {part!r} in {text!r} is not a servo id (0-{MAX_ID})")
        if int(part) in ids:
            raise SimInputError(f"--ids: id {int(part)} is listed twice in {text!r}")
        ids.append(int(part))
    return ids


AX_MODEL = "AX-12A"
_AX_NAMES = ("AX-12A", "AX-12")


def parse_model(text: str, option: str) -> str:
    if text.strip().upper() in _AX_NAMES:
        return AX_MODEL
    try:
        return model_spec(text).name
    except KeyError as exc:
        raise SimInputError(f"{option}: {exc.args[0][:-1]}, {AX_MODEL})") from None


def parse_models_of(items: list[str], ids: list[int]) -> dict[int, str]:
    out: dict[int, str] = {}
    for item in items:
        key, sep, model = item.partition("=")
        if not sep or not _DECIMAL.fullmatch(key.strip()):
            raise SimInputError(f"--model-of: {item!r} is not ID=MODEL")
        servo_id = int(key)
        if servo_id in out:
            raise SimInputError(f"--model-of: id {servo_id} is given twice")
        if servo_id not in ids:
            raise SimInputError(f"--model-of: id {servo_id} is not in --ids {','.join(map(str, ids))}")
        out[servo_id] = parse_model(model, "--model-of")
    return out


def parse_firmware(text: str | None) -> int | None:
    if text is None:
        return None
    if not _DECIMAL.fullmatch(text.strip()) or int(text) > 255:
        raise SimInputError(f"--firmware: {text!r} is not a firmware version (0-255)")
    return int(text)


_TICKS = re.compile(r"-?[0-9]{1,7}")


def parse_hard_stops(items: list[str], ids: list[int], models: dict[int, str]) -> dict[int, tuple[int, int]]:
    out: dict[int, tuple[int, int]] = {}
    for item in items:
        key, sep, span = item.partition("=")
        lo, colon, hi = span.partition(":")
        if not sep or not colon or not _DECIMAL.fullmatch(key.strip()):
            raise SimInputError(f"--hard-stop: {item!r} is not ID=LO:HI")
        if not _TICKS.fullmatch(lo.strip()) or not _TICKS.fullmatch(hi.strip()):
            raise SimInputError(f"--hard-stop: {item!r}: LO and HI must be integers (ticks)")
        servo_id, low, high = int(key), int(lo), int(hi)
        if servo_id not in ids:
            raise SimInputError(f"--hard-stop: id {servo_id} is not in --ids {','.join(map(str, ids))}")
        if servo_id in out:
            raise SimInputError(f"--hard-stop: id {servo_id} is given twice")
        if models[servo_id] == AX_MODEL:
            raise SimInputError(f"--hard-stop: id {servo_id} is an AX-12A (hard stops are X-series only)")
        if not low < high:
            raise SimInputError(f"--hard-stop: {item!r}: LO must be below HI")
        out[servo_id] = (low, high)
    return out


def parse_rate(text: str, option: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SimInputError(f"{option}: {text!r} is not a number") from None
    if not 0.0 <= value <= 1.0:
        raise SimInputError(f"{option}: {text!r} is outside [0, 1]")
    return value


def parse_baud(text: str, models: list[str]) -> int:
    try:
        baud = int(text)
    except ValueError:
        raise SimInputError(f"--baud: {text!r} is not a number of bit/s") from None
    from firmware_sim.dxl.bus import ax_baud_index

    for name in models:
        if name == AX_MODEL:
            try:
                ax_baud_index(baud)
            except ValueError as exc:
                raise SimInputError(f"--baud: {exc}") from None
            continue
        rates = sorted(model_spec(name).baud_rates.values())
        if baud not in rates:
            raise SimInputError(
                f"--baud: {name} does not support {baud} (supported: {', '.join(map(str, rates))})"
            )
    return baud


def check_paths(link: str, control: str, state: str | None) -> None:
    """Refuse, before anything is created, paths the simulator could not create or replace."""
    _check_creatable(link, "--link", "a symlink")
    _check_creatable(control, "--control", "a socket")
    if state is not None:
        _check_creatable(state, "--state", "a regular file")


def _check_creatable(path: str, option: str, kind: str) -> None:
    p = Path(path)
    where = path  # the messages name the path, as PtyLink, ControlChannel and EepromStore do
    if p.is_dir() and not p.is_symlink():
        raise SimInputError(f"{option} {path}: is a directory, not {kind}")
    parent = p.parent
    if not parent.is_dir():
        what = "is not a directory" if parent.exists() else "does not exist"
        raise SimInputError(f"{where}: directory {parent} {what}")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise SimInputError(f"{where}: directory {parent} is not writable")
    if kind == "a symlink" and p.exists() and not p.is_symlink():
        raise SimInputError(f"{where}: exists and is not a symlink; refusing to replace it")
    if kind == "a socket" and p.exists() and not p.is_socket():
        raise SimInputError(f"{where}: exists and is not a socket; refusing to replace it")
    if kind == "a regular file" and p.exists() and not p.is_file():
        raise SimInputError(f"{option} {path}: is not a regular file")
    if kind == "a regular file" and p.exists() and not os.access(p, os.R_OK | os.W_OK):
        raise SimInputError(f"{where}: the file is not readable and writable")


def parse_seed(text: str | None) -> int | None:
    if text is None:
        return None
    try:
        return int(text)
    except ValueError:
        raise SimInputError(f"--seed: {text!r} is not an integer") from None


def _run(args: argparse.Namespace) -> int:
    from firmware_sim.dxl.bus import Bus  # the firmware core

    ids = parse_ids(args.ids)
    if not args.link:
        raise SimInputError("--link: required (the path the host opens, e.g. /tmp/dxl0)")
    model = parse_model(args.model, "--model")
    models_of = parse_models_of(args.model_of, ids)
    models = {i: models_of.get(i, model) for i in ids}
    baud = parse_baud(args.baud, sorted(set(models.values())))
    firmware = parse_firmware(args.firmware)
    hard_stops = parse_hard_stops(args.hard_stop, ids, models)
    faults = WireFaults(
        drop_rate=parse_rate(args.drop_rate, "--drop-rate"),
        corrupt_rate=parse_rate(args.corrupt_rate, "--corrupt-rate"),
    )
    seed = parse_seed(args.seed)
    control_path = args.control or f"{args.link}.ctl"
    check_paths(args.link, control_path, args.state)

    clock = clock_from_zero()  # the servos power up at t = 0
    bus = Bus.create(ids, model, models_of=models_of, baud=baud, firmware=firmware, hard_stops=hard_stops)
    slots = dict(zip(ids, bus.all_servos, strict=True))  # by the ID given on the command line
    store = EepromStore(args.state, models) if args.state else None
    if store is not None:
        loaded = store.load_into(slots)
        log.info("state: %d servo EEPROM image(s) loaded from %s", loaded, args.state)

    link = PtyLink(args.link, initial_baud=baud)
    server = BusServer(
        bus, link, wire_timing=args.wire_timing, default_baud=baud, faults=faults, seed=seed, clock=clock
    )
    control = ControlChannel(control_path, server, ControlCommands(server, lambda: bus.servos, parser=bus))
    if store is not None:

        def persist() -> None:
            try:
                store.save_if_changed(slots)
            except OSError as exc:  # keep serving; the next change tries again
                log.error("%s: cannot write the state file: %s", args.state, exc)

        server.after_activity.append(persist)

    def on_signal(signum: int, frame: FrameType | None) -> None:
        server.stop()

    def on_ready() -> None:
        id_list = ",".join(map(str, ids))
        print(f"ready link={link.path} device={link.device} ids={id_list} control={control_path}", flush=True)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    control.open()
    try:
        server.run(on_ready=on_ready)
    finally:
        control.close()
        if store is not None:
            store.save_if_changed(slots, durable=True)
        for s, handler in old.items():
            signal.signal(s, handler)
    sys.stdout.flush()
    return 0
