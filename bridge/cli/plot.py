"""Plots of sampled paths (matplotlib, an optional extra: ``uv sync --extra plot``).

Imported only by the commands that write plots, never at CLI start-up.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from bridge.keyframes import Keyframes
from bridge.rotation.gimbal import pan_tilt_from_quat, quat_from_pan_tilt, unwrap_pan
from bridge.rotation.quaternion import rotate


def _forward(q: Any) -> Any:
    return rotate(np.asarray(q, dtype=np.float64), np.array([1.0, 0.0, 0.0]))


def plot_tour(samples: Any, keyframes: Keyframes, path: Path, title: str = "", joints: Any = None) -> None:
    """Write a PNG: pan and tilt (deg) over time, and the pointing direction on the unit sphere.
    ``joints``: the planned joint tour of az/el keyframes (its keyframes' joints are the markers)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key_t = np.asarray(keyframes.times)
    if joints is not None:
        key_q = quat_from_pan_tilt(joints.pans, joints.tilts)
        key_pt = np.degrees(np.stack((joints.pans, joints.tilts), axis=-1))
    else:
        key_q = np.asarray(keyframes.quats)
        key_pt = np.degrees(pan_tilt_from_quat(key_q))
    fig = plt.figure(figsize=(12, 5.5))
    try:
        ax_pan = fig.add_subplot(2, 2, 1)
        ax_tilt = fig.add_subplot(2, 2, 3, sharex=ax_pan)
        # Plotted continuous (no 360 deg jumps), whether or not the CSV was unwrapped.
        pan_deg = np.degrees(unwrap_pan(np.asarray(samples.pan, dtype=np.float64)))
        ax_pan.plot(samples.t, pan_deg, color="tab:blue", lw=1.5, label="path")
        # Keyframe pans shown on the same branch as the nearest sample, so markers sit on the curve.
        idx = np.clip(np.searchsorted(samples.t, key_t), 0, len(samples.t) - 1)
        near = pan_deg[idx]
        key_pan = key_pt[:, 0] + 360.0 * np.round((near - key_pt[:, 0]) / 360.0)
        ax_pan.plot(key_t, key_pan, "o", color="tab:red", ms=4, label="keyframes")
        ax_pan.set_ylabel("pan (deg)")
        ax_pan.legend(loc="best", fontsize=8)
        ax_pan.grid(True, alpha=0.3)
        ax_tilt.plot(samples.t, np.degrees(samples.tilt), color="tab:green", lw=1.5)
        ax_tilt.plot(key_t, key_pt[:, 1], "o", color="tab:red", ms=4)
        ax_tilt.set_ylabel("tilt (deg)")
        ax_tilt.set_xlabel("t (s)")
        ax_tilt.grid(True, alpha=0.3)

        ax3 = fig.add_subplot(1, 2, 2, projection="3d")
        u = np.linspace(0.0, 2.0 * math.pi, 48)
        v = np.linspace(-math.pi / 2, math.pi / 2, 24)
        ax3.plot_wireframe(
            np.outer(np.cos(v), np.cos(u)),
            np.outer(np.cos(v), np.sin(u)),
            np.outer(np.sin(v), np.ones_like(u)),
            color="0.85",
            lw=0.4,
        )
        d = _forward(samples.q)
        ax3.plot(d[:, 0], d[:, 1], d[:, 2], color="tab:blue", lw=2)
        dk = _forward(key_q)
        ax3.scatter(dk[:, 0], dk[:, 1], dk[:, 2], color="tab:red", s=18, depthshade=False)
        ax3.quiver(0, 0, 0, 1.2, 0, 0, color="k", lw=1, arrow_length_ratio=0.08)
        ax3.text(1.25, 0, 0, "+x (pan 0)", fontsize=7)
        ax3.set_xlabel("x (forward)")
        ax3.set_ylabel("y (left)")
        ax3.set_zlabel("z (up)")
        ax3.set_box_aspect((1, 1, 1))
        ax3.set_title("pointing direction d = q (1, 0, 0)", fontsize=9)
        if title:
            fig.suptitle(title)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)


def plot_telemetry(rows: list[str], path: Path, title: str = "") -> None:
    """Write a PNG of telemetry CSV rows (``t,target_pan,target_tilt,goal_pan,goal_tilt,present_pan,
    present_tilt``, degrees): commanded and present pan and tilt over time, with the target."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = [r.split(",") for r in rows if r]
    t = [float(c[0]) for c in cells]

    def col(i: int) -> list[float]:
        return [float(c[i]) if c[i] else math.nan for c in cells]

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    try:
        for ax, (name, base) in zip(axes, (("pan", 1), ("tilt", 2)), strict=True):
            ax.plot(t, col(base), label="target", lw=1.0, color="tab:gray")
            ax.plot(t, col(base + 2), label="commanded (goal)", lw=1.6, color="tab:blue")
            ax.plot(t, col(base + 4), label="present", lw=1.0, ls="--", color="tab:orange")
            ax.set_ylabel(f"{name} (deg)")
            ax.grid(True, alpha=0.3)
            ax.legend(loc="best", fontsize=8)
        axes[-1].set_xlabel("time (s)")
        if title:
            fig.suptitle(title)
        fig.tight_layout()
        fig.savefig(path, format="png", dpi=100)
    finally:
        plt.close(fig)
