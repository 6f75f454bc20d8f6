"""``bridge replay FILE --dry-run``: preview an orientation tour as CSV (and a plot).

The dry run samples the interpolated orientation path at ``t = t0 + k / HZ`` for every ``k`` with
``t <= t_last`` and writes ``t,qw,qx,qy,qz,pan_deg,tilt_deg`` rows. It is the path itself: no speed
or joint limits are applied. ``pan_deg`` is ``atan2(d_y, d_x)`` of the forward vector ``d = q (1, 0, 0)``,
in ``[-180, 180]`` as atan2 gives it; ``--unwrap-pan`` makes it continuous instead (each value nearest the
previous one). Live replay on the servos needs the servo bus and is not available yet; without
``--dry-run`` the command refuses (exit 2) and nothing moves. The full contract: ``docs/conventions.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import logging
import math
import sys
from pathlib import Path
from typing import IO, Any

from bridge.errors import InputError

from ._one_line import add_parser
from ._paths import atomic_output, check_output_path

log = logging.getLogger(__name__)

CSV_HEADER = "t,qw,qx,qy,qz,pan_deg,tilt_deg"
PLOT_INSTALL_HINT = (
    "--plot needs matplotlib, which is an optional extra: install it with `uv sync --extra plot` "
    "(or, from the checkout, `pip install '.[plot]'`)"
)


def _positive_rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0.0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a positive number of Hz, got {text!r}")
    return value


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = add_parser(
        sub,
        "replay",
        help="replay an orientation tour (keyframes); --dry-run previews it as CSV",
        description=(
            "Replay orientation keyframes (CSV t,qw,qx,qy,qz or t,pan_deg,tilt_deg; JSON Lines "
            '{"t":..,"q":[w,x,y,z]} or {"t":..,"pan_deg":..,"tilt_deg":..}). With --dry-run, sample the '
            "interpolated path at t0 + k/HZ up to the last keyframe and write CSV "
            f"({CSV_HEADER}) to stdout or --output; nothing moves. The path itself: no speed or joint "
            "limits. Quaternions: each slerp/nlerp segment starts at its first key as written (normalized) "
            "and ends at the short-way sign of the next key, so q may change sign where the file's keys do "
            "(q and -q are one orientation); squad output is sign-continuous. pan_deg = atan2(d_y, d_x) and "
            "tilt_deg = atan2(d_z, hypot(d_x, d_y)) of the forward vector d = q (1,0,0); pan_deg is atan2's "
            "own value in [-180, 180] unless --unwrap-pan. At tilt +-90 the pan comes from the camera's up "
            "vector. Two keys exactly 180 deg apart: see docs/conventions.md."
        ),
    )
    p.add_argument("file", metavar="FILE", help="keyframe file (.csv or .jsonl)")
    p.add_argument("--dry-run", action="store_true", help="sample the path and write CSV; touch no servo")
    p.add_argument("--rate", type=_positive_rate, default=50.0, metavar="HZ", help="sample rate (default 50)")
    p.add_argument(
        "--interp",
        choices=("slerp", "nlerp", "squad"),
        default="slerp",
        help="slerp (default) or nlerp between neighbours, or squad (C1 spline through all keyframes)",
    )
    p.add_argument(
        "--unwrap-pan",
        action="store_true",
        help="write pan_deg continuous (nearest the previous row; may pass +-180), not atan2's [-180, 180]",
    )
    p.add_argument("--output", "-o", metavar="OUT.csv", help="write the CSV here instead of stdout")
    p.add_argument(
        "--plot", metavar="OUT.png", help="also write a PNG: pan/tilt over time and the path on the sphere"
    )
    p.set_defaults(func=_run)


def write_csv(samples: Any, out: IO[str]) -> None:
    """Write the dry-run CSV (header exactly ``t,qw,qx,qy,qz,pan_deg,tilt_deg``).

    Floats use Python's shortest round-trip repr; ``+ 0.0`` turns negative zeros into ``0.0``.
    """
    import numpy as np

    out.write(CSV_HEADER + "\n")
    q = (samples.q + 0.0).tolist()
    pan = (np.degrees(samples.pan) + 0.0).tolist()
    tilt = (np.degrees(samples.tilt) + 0.0).tolist()
    rows = zip(samples.t.tolist(), q, pan, tilt, strict=True)
    out.writelines(f"{t!r},{r[0]!r},{r[1]!r},{r[2]!r},{r[3]!r},{p!r},{k!r}\n" for t, r, p, k in rows)


def _run(args: argparse.Namespace) -> int:
    if not args.dry_run:
        raise InputError(
            "live replay on servos is not available yet (it needs the servo bus); "
            "use --dry-run to preview the tour"
        )
    # Checked before any work, so nothing is half-written when the extra is missing.
    if args.plot is not None and importlib.util.find_spec("matplotlib") is None:
        raise InputError(PLOT_INSTALL_HINT)

    # Every output path is checked before any work, so bad input writes nothing.
    out_path = None if args.output is None else check_output_path(args.output, "--output")
    plot_path = None if args.plot is None else check_output_path(args.plot, "--plot")

    from bridge.keyframes import load_keyframes
    from bridge.tour import TooManySamplesError, sample

    keyframes = load_keyframes(args.file)
    if not math.isfinite(keyframes.times[-1] - keyframes.times[0]):
        raise InputError(f"{args.file}: the keyframe times span more seconds than a float holds")
    try:
        samples = sample(keyframes, args.rate, args.interp, unwrap=args.unwrap_pan)
    except TooManySamplesError as exc:
        raise InputError(f"--rate: {exc}; lower the rate") from None
    log.info(
        "%s: %d keyframes, %d samples at %g Hz (%s)",
        args.file,
        len(keyframes),
        len(samples.t),
        args.rate,
        args.interp,
    )
    # The plot is rendered first (to a temporary file), so a failing plot leaves no CSV behind; each
    # file appears whole under its name or not at all (an error or Ctrl-C removes the temporary file).
    with contextlib.ExitStack() as stack:
        if plot_path is not None:
            from bridge.plot import plot_tour

            tmp_plot = stack.enter_context(atomic_output(plot_path, "--plot", suffix=".png"))
            try:
                plot_tour(
                    samples,
                    keyframes,
                    tmp_plot,
                    title=f"{Path(args.file).name} ({args.interp}, {args.rate:g} Hz)",
                )
            except OSError as exc:
                raise InputError(f"--plot {args.plot}: cannot write: {exc.strerror or exc}") from None
        if out_path is None:
            write_csv(samples, sys.stdout)
            sys.stdout.flush()
        else:
            tmp_csv = stack.enter_context(atomic_output(out_path, "--output"))
            with tmp_csv.open("w", encoding="utf-8", newline="") as fh:
                write_csv(samples, fh)
    return 0
