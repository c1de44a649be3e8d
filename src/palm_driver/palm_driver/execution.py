"""Executing a checked plan, as a state machine the driver node ticks at rate_hz: each tick gives
the setpoint to stream (or none), the step that just completed, and the outcome once the goal
ends. ROS-free and clock-free: the node passes the time (its clock, simulated or not) and the
latest joint positions, so the same code is tested here without processes.

Per step: stream the trajectory through its waypoints (at speed_scale of the limits); then hold its end pose until the joints
are within tolerance_deg of it and settle_dwell_s has passed since they arrived (the step is
done), or abort after arrive_timeout_s. While moving, joints farther than tracking_tolerance_deg
from the setpoint abort the goal (the device does not follow). Every setpoint goes through the
limits' clamp, whatever the plan says.

The motion's own time advances by at most MAX_TICK_S per tick: a jump of the clock (a simulator
reset settles the part in no wall time) or a starved control loop slows the trajectory down
instead of skipping ahead of the device. 0.1 s of motion is 3 deg at 30 deg/s, within the 5 deg
tracking tolerance, and covers a simulator at 10x real time stepping its clock by 0.1 s.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from palm_driver.limits import DriverSettings
from palm_driver.trajectory import Pose, Trajectory, trajectory

MAX_TICK_S = 0.1
SUCCEEDED, ABORTED, CANCELED = "succeeded", "aborted", "canceled"


@dataclass(frozen=True)
class Outcome:
    status: str        # SUCCEEDED, ABORTED or CANCELED
    message: str
    steps_done: int


@dataclass(frozen=True)
class Tick:
    setpoint: Pose | None = None     # to publish now
    step_done: int | None = None     # index of the step that has just completed
    outcome: Outcome | None = None   # set once: the goal has ended


class PlanExecution:
    """One goal's execution; `tick` until it returns an outcome."""

    def __init__(self, steps: list[list[Pose]], settings: DriverSettings, tracking_tolerance_deg: float = 5.0,
                 tracking_window_s: float = 0.5, start: Pose | None = None):
        """`start`: where the device is. The plan's first pose may be up to the start tolerance
        away from it; the first step then moves there first, within the joint limits, instead
        of commanding that jump in one control cycle."""
        if start is not None and steps:
            steps = [[start, *steps[0]], *steps[1:]]
        self.settings = settings
        self.tracking_tolerance_deg = tracking_tolerance_deg
        self.tracking_window_s = tracking_window_s
        self._recent: deque[tuple[float, Pose]] = deque()   # (wall time, setpoint) of the last window
        self.max_tick_s = MAX_TICK_S
        self._last_now: float | None = None
        self._motion_t = 0.0      # motion time into the current step
        self._trajectories: list[Trajectory] = [trajectory(p, settings.motion_limits) for p in steps]
        self.step = 0
        self._started = False                  # the current step's motion has begun
        self._t_end: float | None = None       # time its last trajectory setpoint was sent
        self._t_arrived: float | None = None
        self.last_setpoint: Pose | None = None
        self.outcome: Outcome | None = None

    @property
    def steps_total(self) -> int:
        return len(self._trajectories)

    def abort(self, message: str) -> Outcome:
        """End the goal from outside (watchdog, e-stop); no setpoint follows."""
        if self.outcome is None:
            self.outcome = Outcome(ABORTED, message, self.step)
        return self.outcome

    def cancel(self) -> Outcome:
        """Stop in place: no setpoint follows (the device holds the last one)."""
        if self.outcome is None:
            self.outcome = Outcome(CANCELED, f"canceled during step {self.step}", self.step)
        return self.outcome

    def tick(self, now: float, joints: Pose | None, wall: float | None = None) -> Tick:
        """`now`: the control clock (simulated or not); `wall`: a wall clock, for the tracking
        check's delay allowance (default: `now`)."""
        wall = now if wall is None else wall
        if self.outcome is not None:
            return Tick(outcome=self.outcome)
        s = self.settings
        traj = self._trajectories[self.step]
        if not self._started:
            self._started, self._motion_t = True, 0.0
        elif self._last_now is not None:
            self._motion_t += min(max(0.0, now - self._last_now), self.max_tick_s)
        self._last_now = now
        t = self._motion_t
        if t < traj.duration:
            setpoint = traj.at(t)
            self._recent.append((wall, setpoint))
            while wall - self._recent[0][0] > self.tracking_window_s:
                self._recent.popleft()
            if joints is not None:
                error = min(_distance(joints, p) for _, p in self._recent)
                if error > self.tracking_tolerance_deg:
                    return Tick(outcome=self.abort(
                        f"step {self.step}: tracking error {error:.2f} deg exceeds {self.tracking_tolerance_deg:g} deg "
                        f"(joints {_fmt(joints)}, setpoint {_fmt(setpoint)})"))
            return self._send(setpoint)
        end = traj.end
        if self._t_end is None:
            self._t_end = now
        if joints is not None and _distance(joints, end) <= s.tolerance_deg:
            if self._t_arrived is None:
                self._t_arrived = now
            if now - self._t_arrived >= s.settle_dwell_s - 1e-9:
                done = self.step
                self.step += 1
                self._started, self._t_end, self._t_arrived = False, None, None
                if self.step == self.steps_total:
                    self.outcome = Outcome(SUCCEEDED, f"executed {self.steps_total} steps", self.step)
                    return Tick(setpoint=self._clamp(end), step_done=done, outcome=self.outcome)
                return Tick(setpoint=self._clamp(end), step_done=done)
        else:
            self._t_arrived = None
        if now - self._t_end > s.arrive_timeout_s + s.settle_dwell_s:
            where = "no joint states" if joints is None else f"joints at {_fmt(joints)}"
            return Tick(outcome=self.abort(
                f"step {self.step}: the device did not reach {_fmt(end)} within "
                f"{s.arrive_timeout_s:g} s ({where})"))
        return self._send(end)

    def _clamp(self, pose: Pose) -> Pose:
        return self.settings.limits.clamp(*pose)

    def _send(self, pose: Pose) -> Tick:
        self.last_setpoint = self._clamp(pose)
        return Tick(setpoint=self.last_setpoint)


def _distance(a: Pose, b: Pose) -> float:
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


def _fmt(p: Pose) -> str:
    return f"(phi {p[0]:.2f}, beta {p[1]:.2f}) deg"
