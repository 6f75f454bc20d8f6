"""``bridge hid monitor`` / ``bridge hid record``: live input from a HID pointing device (hidraw).

``monitor`` prints one line per decoded report until Ctrl-C (or ``--count`` / ``--duration``), plus a
line when input is lost or resumed: a pointer's counts, or a multi-axis controller's, joystick's or
game pad's deflections of the axes the report carries, its hat and buttons.
``record OUT`` writes the device's descriptor and every report,
timestamped, in hid-recorder's text format (``R:``, ``N:``, ``I:``, ``E:`` lines), which
``firmware-sim trackball build --recording`` and hid-tools' ``hid-replay`` read back.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from bridge.cli._say import say

from ._one_line import add_parser

if TYPE_CHECKING:
    from bridge.clock import Clock
    from bridge.hid.source import HidBackend, HidrawSource

WAIT_SLICE_S = 0.5


def register(sub: argparse._SubParsersAction[Any]) -> None:
    m = add_parser(sub, "monitor", help="print decoded reports of a live device until Ctrl-C")
    _device_args(m)
    m.add_argument(
        "--json", action="store_true", help="one JSON object per report (keys as 'hid decode', + t)"
    )
    m.set_defaults(func=_monitor)

    r = add_parser(sub, "record", help="record a live device in hid-recorder's text format")
    r.add_argument("out", type=Path, help="output file ('-' for stdout)")
    _device_args(r)
    r.set_defaults(func=_record)


def _device_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--device",
        default=None,
        help="selector: VID:PID[:SERIAL], serial:S, path:P, name:N, usage:U (mouse, multi-axis, joystick, "
        "gamepad, PAGE:USAGE)",
    )
    p.add_argument("--duration", type=float, default=None, help="stop after S seconds")
    p.add_argument("--count", type=int, default=None, help="stop after N reports")


# Hooks the tests replace (the fake backend and its clock).
def _backend() -> HidBackend | None:
    return None  # None: the real hidraw module


def _clock() -> Clock | None:
    return None  # None: the system clock


def _open_source(args: argparse.Namespace, keep_raw: bool) -> HidrawSource | None:
    from bridge.errors import InputError
    from bridge.hid.select import DEFAULT_SELECTOR, parse_selector
    from bridge.hid.source import HidrawSource, HidSourceError

    if args.duration is not None and not args.duration > 0:
        raise InputError(f"--duration {args.duration}: must be > 0 seconds")
    if args.count is not None and args.count <= 0:
        raise InputError(f"--count {args.count}: must be > 0")
    selector = DEFAULT_SELECTOR if args.device is None else parse_selector(args.device)
    src = HidrawSource(selector, _backend(), _clock(), keep_raw=keep_raw)
    try:
        src.open()
    except HidSourceError as exc:
        say(f"bridge: error: {exc}")
        return None
    assert src.device is not None
    kind = f" ({src.kind}: {' '.join(src.axis_layout.axis_names)})" if src.axis_layout is not None else ""
    say(f"reading {src.device.describe()}{kind} (Ctrl-C to stop)")
    return src


def _loop(src: HidrawSource, args: argparse.Namespace, handle: Any) -> None:
    """Wait/drain until the count or duration is reached; ``handle(batch, t0)`` returns reports used."""
    clock = src.clock
    t0 = clock.monotonic()
    seen = 0
    while True:
        timeout = WAIT_SLICE_S
        if args.duration is not None:
            left = args.duration - (clock.monotonic() - t0)
            if left <= 0:
                return
            timeout = min(timeout, left)
        src.wait(timeout)
        seen += handle(src.drain(), t0)
        if args.count is not None and seen >= args.count:
            return


def event_json(t: float, ev: Any) -> str:
    from bridge.hid.decode import button_numbers

    return json.dumps(
        {"t": round(t, 6), "report_id": ev.report_id, "dx": ev.dx, "dy": ev.dy, "wheel": ev.wheel,
         "hwheel": ev.hwheel, "buttons": button_numbers(ev.buttons)}
    )  # fmt: skip


def event_text(t: float, ev: Any) -> str:
    from bridge.hid.decode import button_numbers

    rid = "-" if ev.report_id is None else f"0x{ev.report_id:02x}"
    return (
        f"{t:10.6f}  id={rid}  dx={ev.dx:6d} dy={ev.dy:6d} wheel={ev.wheel:4d} hwheel={ev.hwheel:4d}"
        f"  buttons={button_numbers(ev.buttons)}"
    )


def axis_event_json(t: float, ev: Any) -> str:
    from bridge.cli.hid_offline import axis_event_dict

    return json.dumps({"t": round(t, 6), **axis_event_dict(ev)})


def axis_event_text(t: float, ev: Any) -> str:
    from bridge.hid.axes import HAT_NAMES
    from bridge.hid.decode import button_numbers

    rid = "-" if ev.report_id is None else f"0x{ev.report_id:02x}"
    parts = [f"{t:10.6f}  id={rid}"]
    if ev.deflections:
        parts.append(" ".join(f"{name}={d:+.3f}" for name, d in ev.deflections.items()))
    if ev.hat is not None:
        parts.append(f"hat={HAT_NAMES[ev.hat]}")
    if ev.button_mask:
        parts.append(f"buttons={button_numbers(ev.buttons)}")
    return "  ".join(parts)


def _monitor(args: argparse.Namespace) -> int:
    src = _open_source(args, keep_raw=False)
    if src is None:
        return 1
    out = sys.stdout

    def handle(batch: Any, t0: float) -> int:
        if batch.lost:
            out.write('{"event": "lost"}\n' if args.json else "# input lost\n")
        if batch.resumed and src.device is not None:
            path = src.device.path_str
            out.write(
                json.dumps({"event": "resumed", "path": path}) + "\n"
                if args.json
                else f"# input resumed: {path}\n"
            )
        n = 0
        for t, ev in zip(batch.event_times, batch.events, strict=True):
            out.write((event_json if args.json else event_text)(t - t0, ev) + "\n")
            n += 1
            if args.count is not None and n >= args.count:
                break
        for t, aev in zip(batch.axis_event_times, batch.axis_events, strict=True):
            if args.count is not None and n >= args.count:
                break
            out.write((axis_event_json if args.json else axis_event_text)(t - t0, aev) + "\n")
            n += 1
        out.flush()
        return n

    try:
        _loop(src, args, handle)
    finally:
        src.close()
    return 0


# -- hid-recorder's text format ------------------------------------------------------------------------


def recorder_header(
    descriptor: bytes, name: str, bus: int, vendor_id: int, product_id: int, source: str
) -> str:
    """The ``R:``/``N:``/``I:`` block hid-recorder writes before the events."""
    return (
        f"# {name}\n"
        f"# recorded by bridge hid record from {source}\n"
        f"R: {len(descriptor)} {' '.join(f'{b:02x}' for b in descriptor)}\n"
        f"N: {name}\n"
        f"I: {bus:x} {vendor_id:04x} {product_id:04x}\n"
    )


def recorder_event(t: float, data: bytes) -> str:
    """One ``E: <sec>.<usec> <len> <hex bytes>`` line (time since the first event)."""
    usec_total = max(0, round(t * 1_000_000))
    sec, usec = divmod(usec_total, 1_000_000)
    return f"E: {sec:06d}.{usec:06d} {len(data)} {' '.join(f'{b:02x}' for b in data)}\n"


def _record(args: argparse.Namespace) -> int:
    if str(args.out) != "-":
        from ._paths import check_output_path

        check_output_path(args.out, "OUT")  # bad input (exit 2) before looking for a device
    src = _open_source(args, keep_raw=True)
    if src is None:
        return 1
    assert src.device is not None
    dev = src.device
    name = " ".join(s for s in (dev.manufacturer, dev.product) if s) or "unknown device"
    with contextlib.ExitStack() as stack:  # unwinds in reverse: the summary, the file, the device
        stack.callback(src.close)
        fh: IO[str]
        if str(args.out) == "-":
            fh = sys.stdout
        else:
            try:
                fh = stack.enter_context(open(args.out, "w", encoding="utf-8"))
            except OSError as exc:
                from bridge.errors import InputError

                raise InputError(f"OUT {args.out}: cannot write: {exc.strerror or exc}") from None
        first: list[float] = []
        written = 0

        def handle(batch: Any, t0: float) -> int:
            nonlocal written
            if batch.lost:
                fh.write("# input lost\n")
            if batch.resumed and src.device is not None:
                fh.write(f"# input resumed: {src.device.path_str}\n")
            n = 0
            for rep in batch.raw:
                if args.count is not None and written >= args.count:
                    break
                if not first:
                    first.append(rep.t)
                fh.write(recorder_event(rep.t - first[0], rep.data))
                written += 1
                n += 1
            fh.flush()
            return n

        stack.callback(lambda: say(f"recorded {written} reports to {args.out}"))
        fh.write(
            recorder_header(src.descriptor, name, dev.linux_bus, dev.vendor_id, dev.product_id, dev.path_str)
        )
        fh.flush()
        _loop(src, args, handle)
    return 0
