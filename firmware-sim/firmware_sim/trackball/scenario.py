"""Turn a motion script or a hid-recorder recording into the timed reports a trackball sends."""

from __future__ import annotations

from collections.abc import Sequence

from hidtools.hid import ReportDescriptor

from firmware_sim.errors import SimInputError
from firmware_sim.trackball.encoder import ReportEncoder
from firmware_sim.trackball.motion import ScriptLine
from firmware_sim.trackball.recording import Recording
from firmware_sim.trackball.umockdev_fixture import TimedReport


def reports_from_motion(lines: Sequence[ScriptLine], encoder: ReportEncoder) -> list[TimedReport]:
    """The reports of each script line, encoded by ``encoder``; ``raw`` lines pass unchanged.

    One report per line, or several at the line's time for a device that spreads one motion over
    several reports (:meth:`ReportEncoder.encode_all`).
    """
    out: list[TimedReport] = []
    for line in lines:
        if line.raw is not None:
            out.append(TimedReport(line.t, line.raw))
        else:
            assert line.step is not None
            out.extend(TimedReport(line.t, r) for r in encoder.encode_all(line.step, line.where))
    return out


def input_report_sizes(descriptor: bytes) -> dict[int | None, int]:
    """Input report sizes in bytes (report ID byte included) by report ID (``None``: unnumbered)."""
    rd = ReportDescriptor.from_bytes(list(descriptor))
    return {(rid if rid >= 0 else None): int(rep.size) for rid, rep in rd.input_reports.items()}


def reports_from_recording(rec: Recording, descriptor: bytes) -> list[TimedReport]:
    """The recording's events, times relative to its first event, each checked against the descriptor."""
    sizes = input_report_sizes(descriptor)
    numbered = None not in sizes
    t0 = rec.events[0].t
    out: list[TimedReport] = []
    for ev in rec.events:
        rid: int | None = ev.data[0] if numbered else None
        if rid not in sizes:
            raise SimInputError(f"{ev.where}: report ID {rid} is not an input report of the descriptor")
        if len(ev.data) != sizes[rid]:
            label = "the unnumbered input report" if rid is None else f"input report {rid}"
            raise SimInputError(f"{ev.where}: {len(ev.data)} bytes, but {label} has {sizes[rid]}")
        out.append(TimedReport(ev.t - t0, ev.data))
    return out
