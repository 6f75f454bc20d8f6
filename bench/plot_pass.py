"""The plot of docs/look-at.md: one pass planned with and without the flip (pan and tilt against time).

    uv run python bench/plot_pass.py            # writes docs/look-at-pass.png and prints the figures

A target rises in the north-east (azimuth 30) and crosses the sky at 1 deg/s on a great circle that passes
0.5 deg from the zenith (a satellite almost straight overhead), sampled once a second. Two heads plan it
from pan -30, tilt 0 at 180 deg/s and 1440 deg/s^2: one whose tilt reaches 180 (the flip), one whose tilt
stops at 90 (pan -270..270 for both).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from bridge.pointing import MotionLimits, PanTiltLimits, Pose, plan_pass
from bridge.pointing.geodesy import enu_to_azel
from bridge.pointing.poses import angle_between, enu_of_pose

OUT = Path(__file__).resolve().parent.parent / "docs" / "look-at-pass.png"


def great_circle_pass(
    miss_deg: float, aos_az_deg: float, rate_deg_s: float
) -> list[tuple[float, float, float]]:
    d, a0 = math.radians(miss_deg), math.radians(aos_az_deg)
    out = []
    for k in range(int(178 / rate_deg_s) + 1):
        phi = math.radians(1.0 + rate_deg_s * k)
        x, y, z = math.cos(phi), math.sin(phi) * math.sin(d), math.sin(phi) * math.cos(d)
        az, el, _ = enu_to_azel(math.sin(a0) * x + math.cos(a0) * y, math.cos(a0) * x - math.sin(a0) * y, z)
        out.append((float(k), az, el))
    return out


def main() -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    samples = great_circle_pass(0.5, 30.0, 1.0)
    motion = MotionLimits(math.radians(180.0), math.radians(1440.0))
    heads = {
        "with the flip (tilt 0..180)": PanTiltLimits.from_degrees(-270.0, 270.0, 0.0, 180.0),
        "without (tilt 0..90)": PanTiltLimits.from_degrees(-270.0, 270.0, 0.0, 90.0),
    }
    fig, (ax_pan, ax_tilt, ax_err) = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    for (label, limits), style in zip(heads.items(), ("-", "--"), strict=True):
        plan = plan_pass(samples, current=Pose(math.radians(-30.0), 0.0), limits=limits, motion=motion)
        t = [p.t for p in plan.poses]
        pan = [math.degrees(p.pan) for p in plan.poses]
        tilt = [math.degrees(p.tilt) for p in plan.poses]
        err = [
            math.degrees(angle_between(enu_of_pose(p.pan, p.tilt), enu_of(az, el)))
            for p, (_, az, el) in zip(plan.poses, samples, strict=True)
        ]
        speed = max(abs(b - a) / (tb - ta) for a, b, ta, tb in zip(pan, pan[1:], t, t[1:], strict=False))
        print(
            f"{label}: pan {min(pan):.1f}..{max(pan):.1f} deg, tilt {min(tilt):.1f}..{max(tilt):.1f} deg, "
            f"fastest pan {speed:.1f} deg/s, largest pointing error {max(err):.3f} deg, "
            f"overruns: {[o.describe() for o in plan.overruns] or 'none'}"
        )
        ax_pan.plot(t, pan, style, label=label)
        ax_tilt.plot(t, tilt, style, label=label)
        ax_err.plot(t, err, style, label=label)
    ax_pan.set_ylabel("pan (deg)")
    ax_tilt.set_ylabel("tilt (deg)")
    ax_err.set_ylabel("pointing error (deg)")
    ax_err.set_xlabel("time (s)")
    ax_tilt.axhline(90.0, color="grey", linewidth=0.5)
    ax_pan.legend(loc="lower left")
    ax_pan.set_title("A pass 0.5 deg from the zenith, planned with and without the flip")
    for ax in (ax_pan, ax_tilt, ax_err):
        ax.grid(True, linewidth=0.3)
    fig.tight_layout()
    fig.savefig(OUT, dpi=90)
    print(f"wrote {OUT}")
    return 0


def enu_of(az: float, el: float) -> tuple[float, float, float]:
    return (math.cos(el) * math.sin(az), math.cos(el) * math.cos(az), math.sin(el))


if __name__ == "__main__":
    sys.exit(main())
