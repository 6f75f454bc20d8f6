"""Benchmark: decoding one HID report with bridge.hid.decode, against two baselines in the same run.

- ``hand``: a hand-written decoder for exactly that layout (int.from_bytes, shifts, masks, the same
  PointerEvent): the floor for plain Python.
- ``hidtools``: hid-tools' own field extraction of the same report (``HidField.get_values`` of every
  field of the report, looked up with ``ReportDescriptor.get``), the independent parser the tests use.

Candidates and baselines run alternately (A B C A B C ...), ``--rounds`` rounds of ``--calls`` calls each,
after a warm-up; each round gives one per-call time (round time / calls); the script prints
the median per-call time with its min-max over rounds, and the median of the per-round ratios.

    uv run python bench/bench_hid_decode.py [--rounds 101] [--calls 2000]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import hidtools.hid

from bridge.hid import PointerEvent, PointerLayout, decode, parse_pointer_layout, read_descriptor_file

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "hid-descriptors"

CASES = {
    # 12-bit packed X/Y with a report ID: the hardest common layout
    "logitech_nano_receiver_c534_mouse": bytes.fromhex("02 05 00 fd 5f 00 ff 01"),
    # no report ID, 16-bit X/Y/wheel/pan
    "qmk_extended_hires_16bit": bytes.fromhex("81 00 00 01 80 ff 7f 88 ff 78 00"),
}


def hand_c534(report: bytes) -> PointerEvent:
    if len(report) != 8 or report[0] != 2:
        raise ValueError("not report 2")
    v = int.from_bytes(report, "little")
    x = (v >> 24) & 0xFFF
    y = (v >> 36) & 0xFFF
    w = (v >> 48) & 0xFF
    p = (v >> 56) & 0xFF
    return PointerEvent(
        2,
        x - 0x1000 if x & 0x800 else x,
        y - 0x1000 if y & 0x800 else y,
        w - 0x100 if w & 0x80 else w,
        p - 0x100 if p & 0x80 else p,
        (v >> 8) & 0xFFFF,
    )


def hand_qmk16(report: bytes) -> PointerEvent:
    if len(report) != 11:
        raise ValueError("not 11 bytes")
    v = int.from_bytes(report, "little")
    x = (v >> 24) & 0xFFFF
    y = (v >> 40) & 0xFFFF
    w = (v >> 56) & 0xFFFF
    p = (v >> 72) & 0xFFFF
    return PointerEvent(
        None,
        x - 0x10000 if x & 0x8000 else x,
        y - 0x10000 if y & 0x8000 else y,
        w - 0x10000 if w & 0x8000 else w,
        p - 0x10000 if p & 0x8000 else p,
        v & 0xFF,
    )


HAND = {"logitech_nano_receiver_c534_mouse": hand_c534, "qmk_extended_hires_16bit": hand_qmk16}


def hidtools_decoder(rd: hidtools.hid.ReportDescriptor) -> Callable[[bytes], object]:
    def run(report: bytes) -> object:
        data = list(report)
        rep = rd.get(data[0], len(data))
        if rep is None:
            raise ValueError("hid-tools: no such report")
        return [f.get_values(data) for f in rep.fields]

    return run


def per_call_us(fn: Callable[[bytes], object], report: bytes, calls: int) -> float:
    t0 = time.perf_counter_ns()
    for _ in range(calls):
        fn(report)
    return (time.perf_counter_ns() - t0) / calls / 1000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--rounds", type=int, default=101)
    ap.add_argument("--calls", type=int, default=2000)
    args = ap.parse_args()
    print(f"rounds={args.rounds} calls/round={args.calls} (hid-tools: calls/20)")
    for name, report in CASES.items():
        data = read_descriptor_file(DATA / f"{name}.txt")
        layout = parse_pointer_layout(data)
        rd = hidtools.hid.ReportDescriptor.from_bytes(list(data))

        def ours(r: bytes, layout: PointerLayout = layout) -> object:
            return decode(layout, r)

        fns: dict[str, tuple[Callable[[bytes], object], int]] = {
            "bridge.decode": (ours, args.calls),
            "hand-written": (HAND[name], args.calls),
            "hid-tools": (hidtools_decoder(rd), max(1, args.calls // 20)),
        }
        assert decode(layout, report) == HAND[name](report)
        for fn, calls in fns.values():  # warm-up
            per_call_us(fn, report, calls)
        times: dict[str, list[float]] = {k: [] for k in fns}
        for _ in range(args.rounds):
            for key, (fn, calls) in fns.items():
                times[key].append(per_call_us(fn, report, calls))
        print(f"\n{name}: report {report.hex(' ')} -> {decode(layout, report)}")
        for key, ts in times.items():
            med = statistics.median(ts)
            print(f"  {key:<14} median {med:7.3f} us/call  (min {min(ts):.3f}, max {max(ts):.3f})")
        ours_t = times["bridge.decode"]
        for key in ("hand-written", "hid-tools"):
            ratios = [a / b for a, b in zip(ours_t, times[key], strict=True)]
            print(
                f"  bridge.decode / {key:<12} median {statistics.median(ratios):6.3f}"
                f"  (min {min(ratios):.3f}, max {max(ratios):.3f})"
            )


if __name__ == "__main__":
    main()
