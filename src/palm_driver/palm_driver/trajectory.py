"""The setpoint path of one plan step: its waypoints joined by straight lines in (phi, beta), each
line travelled from rest to rest with a trapezoidal speed profile under both joints' speed and
acceleration limits (the joint that needs longest sets the pace; the other follows in proportion,
so the path stays on the line the planner checked). Degrees and seconds, ROS-free.
"""
from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

from palm_driver.limits import DeviceLimits

Pose = tuple[float, float]   # (phi_deg, beta_deg)
MIN_MOVE_DEG = 1e-9          # a joint moving less than this does not set the pace (no overflow)


@dataclass(frozen=True)
class Segment:
    """One straight line from `start` to `end`; s(t) in [0, 1] is the fraction covered."""

    start: Pose
    end: Pose
    accel: float       # fraction / s^2
    peak: float        # fraction / s, reached after t_acc
    t_acc: float
    duration: float

    @staticmethod
    def between(start: Pose, end: Pose, limits: DeviceLimits) -> Segment:
        spans = [abs(e - s) for s, e in zip(start, end)]
        if max(spans) < MIN_MOVE_DEG:     # nothing to travel: the end pose at once
            return Segment(start, end, 0.0, 0.0, 0.0, 0.0)
        v = min(lim / d for lim, d in zip(limits.speed, spans) if d >= MIN_MOVE_DEG)
        a = min(lim / d for lim, d in zip(limits.accel, spans) if d >= MIN_MOVE_DEG)
        t_acc = min(v / a, math.sqrt(1.0 / a))     # triangular when the line is too short to cruise
        peak = a * t_acc
        return Segment(start, end, a, peak, t_acc, 2.0 * t_acc + (1.0 - peak * t_acc) / peak)

    def fraction(self, t: float) -> float:
        if t >= self.duration:
            return 1.0
        if t <= 0.0:
            return 0.0
        a, ta = self.accel, self.t_acc
        if t < ta:
            return 0.5 * a * t * t
        if t <= self.duration - ta:
            return 0.5 * a * ta * ta + self.peak * (t - ta)
        return 1.0 - 0.5 * a * (self.duration - t) ** 2

    def at(self, t: float) -> Pose:
        if t >= self.duration - 1e-9:
            return self.end       # exactly the waypoint, whatever the rounding of the times
        if t <= 0.0:
            return self.start
        s = self.fraction(t)
        return (self.start[0] + s * (self.end[0] - self.start[0]), self.start[1] + s * (self.end[1] - self.start[1]))


@dataclass(frozen=True)
class Trajectory:
    """A step's segments back to back; `at(t)` is the setpoint t seconds into the step."""

    segments: tuple[Segment, ...]
    starts: tuple[float, ...]
    duration: float

    def at(self, t: float) -> Pose:
        k = max(0, bisect.bisect_right(self.starts, t) - 1)
        return self.segments[k].at(t - self.starts[k])

    @property
    def end(self) -> Pose:
        return self.segments[-1].end


def trajectory(waypoints: Sequence[Pose], limits: DeviceLimits) -> Trajectory:
    """The trajectory through `waypoints` (at least one; the first is where it starts)."""
    if not waypoints:
        raise ValueError("a trajectory needs at least one waypoint")
    points: list[Pose] = []
    for p, b in waypoints:
        pose = (float(p), float(b))
        if len(points) > 1 and max(abs(pose[0] - points[-1][0]), abs(pose[1] - points[-1][1])) < MIN_MOVE_DEG:
            points[-1] = pose     # the same pose to within rounding: one waypoint, reached exactly as the later
        else:
            points.append(pose)
    if len(points) == 1:
        points = points * 2
    segments = tuple(Segment.between(a, b, limits) for a, b in zip(points, points[1:]))
    starts, t = [], 0.0
    for seg in segments:
        starts.append(t)
        t += seg.duration
    return Trajectory(segments, tuple(starts), t)


def sample(traj: Trajectory, rate_hz: float) -> list[tuple[float, Pose]]:
    """(time, setpoint) every 1/rate_hz seconds from 0, and the end pose at the end time."""
    n = math.ceil(traj.duration * rate_hz - 1e-9)
    out = [(k / rate_hz, traj.at(k / rate_hz)) for k in range(n)]
    out.append((traj.duration, traj.end))
    return out
