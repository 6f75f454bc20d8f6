"""Pointing at the world: where a place, the sun, the moon or a satellite is seen from the rig, and which
pan and tilt point at it (docs/look-at.md).

Pure, no I/O but the two readers named so (``read_tle_file``, ``Sky.load``): no clock, no logging; times
come in as timezone-aware datetimes or Julian dates, angles are radians, lengths metres.

- :mod:`~bridge.pointing.geodesy`: WGS84 geodetic -> ECEF -> ENU, ENU -> azimuth, elevation, range.
- :mod:`~bridge.pointing.site`: the ``[site]`` table as a :class:`Site`.
- :mod:`~bridge.pointing.poses`: the direct and flipped poses of a direction, joint and motion limits.
- :mod:`~bridge.pointing.planner`: the nearest pose for a look, the whole-pass plan for a track, refusals.
- :mod:`~bridge.pointing.track`: sampling a moving target into the planner's track, and the planned track
  in the compact form the daemon's loop follows (:class:`TrackPlan`).
- :mod:`~bridge.pointing.tle`: TLE files. :mod:`~bridge.pointing.sky`: SGP4, the sun and the moon (the
  optional extra ``track``; imported lazily, one clear error where it is missing).
"""

from __future__ import annotations

from bridge.pointing.geodesy import AzEl, enu_to_azel, geodetic_to_ecef, geodetic_to_enu
from bridge.pointing.planner import (
    Aim,
    Overrun,
    PassPlan,
    PlannedPose,
    Unreachable,
    joint_keyframes,
    plan_look,
    plan_pass,
)
from bridge.pointing.poses import MotionLimits, PanTiltLimits, Pose, azel_of_pose, direct_pose, flipped_pose
from bridge.pointing.site import Site
from bridge.pointing.tle import Tle, load_tle, parse_tle, read_tle_file, select_tle
from bridge.pointing.track import TrackPlan, plan_track, sample_track

__all__ = [
    "Aim",
    "AzEl",
    "MotionLimits",
    "Overrun",
    "PanTiltLimits",
    "PassPlan",
    "PlannedPose",
    "Pose",
    "Site",
    "Tle",
    "TrackPlan",
    "Unreachable",
    "azel_of_pose",
    "direct_pose",
    "enu_to_azel",
    "flipped_pose",
    "geodetic_to_ecef",
    "geodetic_to_enu",
    "joint_keyframes",
    "load_tle",
    "parse_tle",
    "plan_look",
    "plan_pass",
    "plan_track",
    "read_tle_file",
    "sample_track",
    "select_tle",
]
