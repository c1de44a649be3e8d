"""Checking a plan before anything moves: every waypoint a pose the device may take, each step
starting where the one before ended, and the first step where the device is. Straight lines
between valid poses stay valid (the valid poses are a convex set in (phi, beta)), so checking
the waypoints checks every setpoint of the path. ROS-free: steps are read by attribute, as
palm_interfaces/msg/PlanStep (radians) has them.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from palm_driver.limits import DeviceLimits
from palm_driver.trajectory import Pose
from palm_planner.ros_convert import pose_from_joints

CONTINUITY_TOL_DEG = 1e-3   # a step starts where the one before ended, up to rounding


class PlanRejected(Exception):
    """The plan cannot be executed; the message says why, in one line."""


def step_waypoints(steps: Sequence[Any]) -> list[list[Pose]]:
    """Each PlanStep's waypoints as (phi_deg, beta_deg); PlanRejected when they are malformed."""
    if not steps:
        raise PlanRejected("the plan has no steps")
    out = []
    for k, step in enumerate(steps):
        hinge, tilt = list(step.waypoints_hinge), list(step.waypoints_tilt)
        if len(hinge) != len(tilt):
            raise PlanRejected(f"step {k}: {len(hinge)} hinge waypoints but {len(tilt)} tilt waypoints")
        if not hinge:
            raise PlanRejected(f"step {k}: no waypoints")
        if not all(math.isfinite(v) for v in hinge + tilt):
            raise PlanRejected(f"step {k}: a waypoint is not a finite number")
        out.append([pose_from_joints(h, t) for h, t in zip(hinge, tilt)])
    return out


def check_plan(steps: list[list[Pose]], limits: DeviceLimits, current: Pose | None,
               start_tolerance_deg: float) -> None:
    """PlanRejected with the reason unless the device may execute `steps` from pose `current`
    (None: not known, not checked)."""
    for k, points in enumerate(steps):
        for i, (phi, beta) in enumerate(points):
            error = limits.pose_error(phi, beta)
            if error:
                raise PlanRejected(f"step {k} waypoint {i}: {error}")
        if k > 0 and _distance(steps[k - 1][-1], points[0]) > CONTINUITY_TOL_DEG:
            raise PlanRejected(f"step {k} starts at {_fmt(points[0])}, not where step {k - 1} ended "
                               f"({_fmt(steps[k - 1][-1])})")
    if current is not None and _distance(current, steps[0][0]) > start_tolerance_deg:
        raise PlanRejected(f"the device is at {_fmt(current)}, the plan starts at {_fmt(steps[0][0])}; "
                           "bring the device to the plan's start pose first")


def _distance(a: Pose, b: Pose) -> float:
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


def _fmt(p: Pose) -> str:
    return f"(phi {p[0]:.2f}, beta {p[1]:.2f}) deg"
