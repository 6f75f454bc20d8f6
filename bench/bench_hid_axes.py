"""Benchmark: decoding one axis-device report (bridge.hid.axis_decode.decode_axes) against the pointer
decoder on a mouse report and against hid-tools' extraction of the same report, in the same run.

- ``axes``: ``decode_axes`` of a DualShock 4 report (6 axes, hat, 14 buttons) and of a SpaceNavigator
  report 2 (3 axes), each giving raw values and deflections;
- ``pointer``: ``bridge.hid.decode.decode`` of a Logitech c534 report (the trackball path, the baseline);
- ``hidtools``: ``HidField.get_values`` of every field of the DualShock 4 report (the independent parser).

Run alternately (A B C ...), ``--rounds`` rounds of ``--calls`` calls each after a warm-up; prints the
median per-call time with its min-max over rounds and the median of the per-round ratios to ``pointer``.

    uv run python bench/bench_hid_axes.py [--rounds 51] [--calls 2000]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import hidtools.hid

from bridge.hid import decode, parse_pointer_layout, read_descriptor_file
from bridge.hid.axis_decode import decode_axes
from bridge.hid.axis_layout import parse_axis_layout

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "hid-descriptors"
DS4 = DATA / "axes" / "sony_dualshock4_usb_054c_05c4.txt"
SPACENAV = DATA / "axes" / "3dconnexion_spacenavigator_046d_c626.txt"
C534 = DATA / "logitech_nano_receiver_c534_mouse.txt"


def candidates() -> dict[str, Callable[[], object]]:
    ds4 = parse_axis_layout(read_descriptor_file(DS4))
    sn = parse_axis_layout(read_descriptor_file(SPACENAV))
    c534 = parse_pointer_layout(read_descriptor_file(C534))
    r_ds4 = bytes([1, 255, 0, 128, 128, 0x08, 0x20, 0]) + bytes(56)
    r_sn = bytes.fromhex("02 00 00 e2 ff af 00")
    r_c534 = bytes.fromhex("02 05 00 fd 5f 00 ff 01")
    rd = hidtools.hid.ReportDescriptor.from_bytes(list(read_descriptor_file(DS4)))
    fields = rd.input_reports[1].fields
    as_list = list(r_ds4)
    return {
        "pointer c534": lambda: decode(c534, r_c534),
        "axes DS4": lambda: decode_axes(ds4, r_ds4),
        "axes SpaceNavigator": lambda: decode_axes(sn, r_sn),
        "hidtools DS4": lambda: [f.get_values(as_list) for f in fields],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=51)
    ap.add_argument("--calls", type=int, default=2000)
    args = ap.parse_args()
    cands = candidates()
    for f in cands.values():  # warm-up
        for _ in range(args.calls):
            f()
    per_call: dict[str, list[float]] = {k: [] for k in cands}
    for _ in range(args.rounds):
        for name, f in cands.items():
            t0 = time.perf_counter()
            for _ in range(args.calls):
                f()
            per_call[name].append((time.perf_counter() - t0) / args.calls * 1e6)
    base = per_call["pointer c534"]
    print(f"{args.rounds} rounds x {args.calls} calls; us per call: median (min-max); ratio to pointer c534")
    for name, times in per_call.items():
        ratios = [t / b for t, b in zip(times, base, strict=True)]
        print(
            f"  {name:<20} {statistics.median(times):7.2f} ({min(times):.2f}-{max(times):.2f})"
            f"  x{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f})"
        )


if __name__ == "__main__":
    main()
