"""``bridge servo [--config FILE] [--port PATH] [--baud N] --id ID ACTION``: one servo's control table.

Actions (what people open Dynamixel Wizard for):

- ``info [--json]``: every control-table item with its value and its physical meaning;
- ``get NAME``: one item (``"Present Position"``, ``present_position`` or ``present-position``);
- ``set NAME VALUE [--force]``: a raw integer or a number with the item's unit (``90deg``, ``11.5V``,
  ``20ms``); range-checked first; an EEPROM item while torque is on is refused unless ``--force``, which
  switches torque off (and says so); the value is read back;
- ``reboot``: and waits until the servo answers again;
- ``factory-reset [--keep id-baud|id|none] [--force]``: keeps ID and baud unless told otherwise, then
  pings the servo where the reset puts it;
- ``set-id NEW [--force]`` / ``set-baud N [--force]``: each verified by a ping at the new setting.

Exit codes: 0 done; 2 bad input or a write the servo refused (nothing moved); 1 the port or the servo is
not there.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from typing import TYPE_CHECKING, Any

from bridge.cli._say import say
from bridge.errors import DeviceError, InputError

from ._one_line import add_parser
from ._rig import add_rig_args, int_arg, load_rig_config

if TYPE_CHECKING:
    from bridge.config import Config
    from bridge.servo.control_table import Item, ModelTable
    from bridge.servo.link import DxlLink

#: How long a servo may take to answer again after a reboot, a factory reset or a baud change.
ANSWER_WAIT_S = 2.0
_KEEP = {"id-baud": 0x02, "id": 0x01, "none": 0xFF}

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = add_parser(
        sub,
        "servo",
        help="one servo's control table: info, get, set, reboot, factory-reset, set-id, set-baud",
        description="Read and write one servo's control table by name, with units; reboot it, reset it, "
        "change its ID or baud (each change verified by a ping at the new setting).",
    )
    add_rig_args(p)
    p.add_argument("--id", type=int_arg, metavar="ID", help="the servo's ID (required)")
    p.add_argument(
        "--protocol",
        type=int,
        choices=(1, 2),
        help="Dynamixel protocol (overrides bus.protocol; 1: AX-series)",
    )
    acts = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    info = add_parser(acts, "info", help="the whole control table with units")
    info.add_argument("--json", action="store_true", help="one JSON object")
    get = add_parser(acts, "get", help="one item")
    get.add_argument("name", metavar="NAME")
    set_ = add_parser(acts, "set", help="write one item (read back)")
    set_.add_argument("name", metavar="NAME")
    set_.add_argument("value", metavar="VALUE", help="raw integer, or a number with the item's unit (90deg)")
    add_parser(acts, "reboot", help="reboot (Protocol 2.0) and wait until it answers")
    reset = add_parser(acts, "factory-reset", help="factory settings (keeps ID and baud by default)")
    reset.add_argument(
        "--keep", choices=tuple(_KEEP), default="id-baud", help="what survives (default: id-baud)"
    )
    set_id = add_parser(acts, "set-id", help="change the ID (verified)")
    set_id.add_argument("new", type=int_arg, metavar="NEW")
    set_baud = add_parser(acts, "set-baud", help="change the baud (verified)")
    set_baud.add_argument("new", type=int_arg, metavar="N", help="bit/s")
    for q in (set_, reset, set_id, set_baud):
        q.add_argument("--force", action="store_true", help="switch torque off for an EEPROM write")
    for q in (info, get, set_, reset, set_id, set_baud, acts.choices["reboot"]):
        _options_after_the_action(q)
    p.set_defaults(func=_run, servo_parser=p)


def _options_after_the_action(q: argparse.ArgumentParser) -> None:
    """``bridge servo info --port P --id 1`` as well as ``bridge servo --port P --id 1 info``: the
    servo's options are taken after the action too (SUPPRESS: not given there, the earlier value stays)."""
    hidden = argparse.SUPPRESS
    q.add_argument("--config", metavar="FILE", default=hidden, help=hidden)
    q.add_argument("--port", metavar="PATH", default=hidden, help=hidden)
    q.add_argument("--baud", type=int_arg, metavar="N", default=hidden, help=hidden)
    q.add_argument("--id", type=int_arg, metavar="ID", default=hidden, help=hidden)
    q.add_argument("--protocol", type=int, choices=(1, 2), default=hidden, help=hidden)


def _run(args: argparse.Namespace) -> int:
    if args.id is None:
        args.servo_parser.error("the following arguments are required: --id")
    cfg = load_rig_config(args)
    from bridge.servo.protocols import protocol_of

    protocol = cfg.bus.protocol
    max_id = protocol_of(protocol).max_id
    if not 0 <= args.id <= max_id:
        raise InputError(f"--id: {args.id} is not a servo ID (0-{max_id})")

    from bridge.servo.errors import NoReplyError, TransactionError
    from bridge.servo.interface import ServoBusError
    from bridge.servo.link import DxlLink
    from bridge.servo.port import BusPort

    port = BusPort(cfg.bus.port, cfg.bus.baud, usb_latency_s=cfg.bus.usb_latency_ms / 1000.0)
    try:
        port.open()
        link = DxlLink(port, protocol)
        return _act(args, cfg, link)
    except NoReplyError as exc:
        raise DeviceError(str(exc)) from None
    except TransactionError as exc:  # a servo that refused a write, a corrupt reply
        raise InputError(str(exc)) from None
    except ServoBusError as exc:
        raise DeviceError(str(exc)) from None
    finally:
        port.close()


def _where(cfg: Config, link: DxlLink) -> str:
    return f"{link.port.baudrate} bit/s on {cfg.bus.port}"


def _act(args: argparse.Namespace, cfg: Config, link: DxlLink) -> int:
    from bridge.servo.control_table import MODELS, model_name, table_for, with_article

    sid = args.id
    number = link.ping(sid)
    if number is None:
        from bridge.servo.protocols import other_protocol

        other = other_protocol(link.proto)
        raise DeviceError(
            f"no reply from ID {sid} at {_where(cfg, link)}, Protocol {link.protocol}.0 "
            f"(`bridge scan --all-bauds --protocol {link.protocol}` finds it at another baud; "
            f"an {other.family}-series servo needs --protocol {other.number})"
        )
    if args.action == "reboot":
        return _reboot(link, sid)
    table = table_for(number, link.protocol)
    if table is None:
        known = ", ".join(MODELS)
        raise DeviceError(
            f"ID {sid} is {with_article(model_name(number))} (model number {number}); "
            f"its control table is not known (known: {known})"
        )
    if args.action == "info":
        return _info(args, cfg, link, table)
    if args.action == "get":
        item = _item(table, args.name)
        print(_show(link, sid, item, table))
        return 0
    if args.action == "set":
        return _set(args, link, table)
    if args.action == "factory-reset":
        return _factory_reset(args, cfg, link, table)
    if args.action == "set-id":
        return _set_id(args, link, table)
    if args.action == "set-baud":
        return _set_baud(args, cfg, link, table)
    raise InputError(f"unknown action {args.action!r}")  # argparse allows only the ones above


def _item(table: ModelTable, name: str) -> Item:

    try:
        return table.item(name)
    except KeyError as exc:
        raise InputError(f"NAME: {exc.args[0]}") from None


def _value(link: DxlLink, sid: int, item: Item) -> int:
    return link.read_item(sid, item)


def _show(link: DxlLink, sid: int, item: Item, table: ModelTable) -> str:
    from bridge.servo.units import describe

    return f"{item.name} = {describe(item, _value(link, sid, item), table)}"


def _info(args: argparse.Namespace, cfg: Config, link: DxlLink, table: ModelTable) -> int:
    from bridge.servo.units import describe, physical

    sid = args.id
    end = table.table_end
    block = link.read(sid, 0, end)
    values = {
        it.name: int.from_bytes(block[it.address : it.end], "little", signed=it.signed) for it in table.items
    }
    firmware = values["Firmware Version"]
    if args.json:
        items = []
        for it in table.items:
            raw = values[it.name]
            value, unit = physical(it, raw, table)
            items.append(
                {
                    "name": it.name,
                    "key": it.key,
                    "address": it.address,
                    "size": it.size,
                    "access": it.access,
                    "eeprom": it.eeprom,
                    "raw": raw,
                    "value": value,
                    "unit": unit,
                }
            )
        doc = {
            "id": sid,
            "model": table.name,
            "model_number": table.model_number,
            "firmware": firmware,
            "baud": link.port.baudrate,
            "protocol": link.protocol,
            "port": cfg.bus.port,
            "items": items,
        }
        print(json.dumps(doc, indent=1))
        return 0
    print(
        f"ID {sid}: {table.name} (model number {table.model_number}), firmware {firmware}, "
        f"Protocol {link.protocol}.0, {_where(cfg, link)}"
    )
    print(f"{'addr':>4}  {'name':<24} {'access':<6} value")
    for it in table.items:
        access = it.access + ("*" if it.eeprom and it.writable else "")
        print(f"{it.address:>4}  {it.name:<24} {access:<6} {describe(it, values[it.name], table)}")
    print("(* EEPROM: written only with torque off)")
    return 0


def _torque_off_for_eeprom(args: argparse.Namespace, link: DxlLink, table: ModelTable, what: str) -> None:
    """Refuse (exit 2) or, with ``--force``, switch torque off for an EEPROM write, and say so."""

    torque = table.item("Torque Enable")
    if not _value(link, args.id, torque):
        return
    if not args.force:
        raise InputError(
            f"ID {args.id}: {what} is in the EEPROM area and torque is on; --force switches torque off for it"
        )
    link.write_item(args.id, torque, 0)
    say(f"ID {args.id}: torque switched off for the EEPROM write (--force); it stays off")


def _set(args: argparse.Namespace, link: DxlLink, table: ModelTable) -> int:
    from bridge.servo.units import parse_value

    item = _item(table, args.name)
    if item.name == "ID":
        raise InputError("NAME: the ID is changed with set-id, which verifies the new ID")
    if item.name == "Baud Rate":
        raise InputError("NAME: the baud is changed with set-baud, which verifies the new baud")
    if not item.writable:
        raise InputError(f"NAME: {item.name} is read-only")
    try:
        value = parse_value(item, args.value, table)
    except ValueError as exc:
        raise InputError(f"VALUE: {exc}") from None
    lo, hi = item.minimum, item.maximum
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise InputError(f"VALUE: {value} is outside {item.name}'s range {lo}..{hi}")
    if item.eeprom:
        _torque_off_for_eeprom(args, link, table, item.name)
    link.write_item(args.id, item, value)
    print(_show(link, args.id, item, table))
    return 0


def _wait_for(link: DxlLink, sid: int) -> float | None:
    """Ping ``sid`` until it answers; seconds it took, or None after :data:`ANSWER_WAIT_S`."""
    start = time.monotonic()
    while True:
        if link.ping(sid) is not None:
            return time.monotonic() - start
        if time.monotonic() - start > ANSWER_WAIT_S:
            return None


def _reboot(link: DxlLink, sid: int) -> int:

    if not link.proto.has_reboot:
        raise InputError(f"reboot: {link.proto.name} has no Reboot instruction (power-cycle the servo)")
    link.reboot(sid)
    took = _wait_for(link, sid)
    if took is None:
        raise DeviceError(f"ID {sid} did not answer within {ANSWER_WAIT_S:g} s of its reboot")
    print(f"ID {sid} rebooted; it answers again after {took:.2f} s")
    return 0


def _factory_reset(args: argparse.Namespace, cfg: Config, link: DxlLink, table: ModelTable) -> int:
    sid = args.id
    option = _KEEP[args.keep]
    _torque_off_for_eeprom(args, link, table, "a factory reset")
    link.factory_reset(sid, option)
    factory_baud = link.proto.factory_baud
    if not link.proto.factory_reset_options:  # the AX-12A's reset has no options: ID 1 at 1 Mbit/s
        new_id, new_baud, kept = 1, factory_baud, f"nothing kept: ID 1, {factory_baud} bit/s"
    elif option == 0x02:
        new_id, new_baud, kept = sid, link.port.baudrate, "kept ID and baud"
    elif option == 0x01:
        new_id, new_baud, kept = sid, factory_baud, f"kept the ID; baud {factory_baud}"
    else:
        new_id, new_baud, kept = 1, factory_baud, f"nothing kept: ID 1, {factory_baud} bit/s"
    link.port.set_baud(new_baud)
    took = _wait_for(link, new_id)
    if took is None:
        raise DeviceError(f"after the factory reset no servo answers as ID {new_id} at {_where(cfg, link)}")
    print(f"ID {sid}: factory reset ({kept}); answers as ID {new_id} at {new_baud} bit/s ({table.name})")
    return 0


def _set_id(args: argparse.Namespace, link: DxlLink, table: ModelTable) -> int:
    from bridge.servo.control_table import model_name, with_article

    sid, new = args.id, args.new
    max_id = link.proto.max_id
    if not 0 <= new <= max_id:
        raise InputError(f"NEW: {new} is not a servo ID (0-{max_id})")
    if new == sid:
        print(f"ID {sid}: already ID {sid}; nothing written")
        return 0
    other = link.ping(new)
    if other is not None:
        raise InputError(f"NEW: ID {new} is already taken on this bus ({with_article(model_name(other))})")
    item = table.item("ID")
    _torque_off_for_eeprom(args, link, table, "the ID")
    _write_then_verify(link, sid, item, new)
    if _wait_for(link, new) is None:
        raise DeviceError(f"ID {sid} -> {new}: no servo answers as ID {new}")
    old = link.ping(sid)
    if old is not None:
        raise DeviceError(f"ID {sid} -> {new}: ID {new} answers, but so does ID {sid} still")
    print(f"ID {sid} -> {new}: verified (ID {new} answers, ID {sid} does not)")
    return 0


def _write_then_verify(link: DxlLink, sid: int, item: Item, value: int) -> None:
    """Write an ID or baud change once (never again: a retry would go to the old setting); a lost reply
    is no error here, since the ping at the new setting that follows decides."""
    from bridge.servo.errors import NoReplyError

    retries, link.retries = link.retries, 0
    try:
        link.write_item(sid, item, value)
    except NoReplyError:
        log.info("ID %d: no status to the %s write; verifying at the new setting", sid, item.name)
    finally:
        link.retries = retries


def _set_baud(args: argparse.Namespace, cfg: Config, link: DxlLink, table: ModelTable) -> int:
    from bridge.servo.control_table import with_article

    sid, baud = args.id, args.new
    index = table.baud_index(baud)
    if index is None:
        rates = ", ".join(str(v) for v in sorted(set(table.baud_rates.values())))
        if not link.proto.factory_reset_options:  # the AX-12A: 2 Mbit/s / (n + 1)
            rates = "2000000 / (n + 1) for n = 0..254"
        raise InputError(f"N: {baud} bit/s is not {with_article(table.name)} baud rate ({rates})")
    new_baud = table.baud_rates[index]
    old_baud = link.port.baudrate
    item = table.item("Baud Rate")
    if _value(link, sid, item) == index:
        print(f"ID {sid}: already at {new_baud} bit/s; nothing written")
        return 0
    _torque_off_for_eeprom(args, link, table, "the baud")
    _write_then_verify(link, sid, item, index)
    link.port.set_baud(new_baud)
    if _wait_for(link, sid) is None:
        raise DeviceError(f"ID {sid}: {old_baud} -> {new_baud} bit/s: no answer at {new_baud} bit/s")
    print(f"ID {sid}: {old_baud} -> {new_baud} bit/s: verified (answers at {new_baud} bit/s)")
    if args.baud is None and cfg.bus.baud != new_baud:  # (with --baud the file's value is not in cfg)
        say(f"note: bus.baud in {cfg.source} is {cfg.bus.baud}")
    return 0
