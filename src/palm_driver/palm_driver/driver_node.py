"""The driver node `palm_driver`: action /palm_driver/execute_plan (CONTRACT section 5).

A thin shell around execution.PlanExecution: a control timer on the node's clock (simulated with
use_sim_time) ticks it at rate_hz and streams its setpoints as [hinge, tilt] on
/palm_controller/commands (ros2_control's forward position controller); /joint_states feeds it the
joint positions; each completed step's belief goes to /palm/predicted_state (transient-local) and
to the goal's feedback. A wall-clock watchdog aborts when /joint_states goes stale (with sim time
a dead simulator also stops the clock, so that check cannot use it). /palm/estop (std_msgs/Bool,
true) aborts at once and refuses goals until released. /diagnostics says what the driver does and
why it last stopped. One goal at a time: a second is rejected while one runs; a plan that fails
the checks is accepted and aborted at once, the reason in the result's message.

It spins on a single-threaded executor, the goal's execute callback a coroutine that awaits a
future the control timer completes: rclpy 7's MultiThreadedExecutor re-offered ready callbacks in
a tight loop (the 100 Hz control timer dispatched ~2000 times a second, a core busy, setpoints
late under load); single-threaded, the driver takes ~14 % of a core while it streams.

    palm-driver [--ros-args --params-file config/driver.yaml -p use_sim_time:=true]
"""
from __future__ import annotations

import sys
import threading
import time
from pathlib import Path
from typing import Any, cast

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray

from palm_driver.execution import ABORTED, CANCELED, SUCCEEDED, Outcome, PlanExecution
from palm_driver.limits import device_values, settings_from_values
from palm_driver.plan_check import PlanRejected, check_plan, step_waypoints
from palm_driver.staleness import SilenceWatch
from palm_driver.trajectory import Pose
from palm_interfaces.action import ExecutePlan
from palm_interfaces.msg import Belief, PalmState
from palm_planner.node_runner import PalmNode, run_node
from palm_planner.ros_convert import JOINT_NAMES, joints_from_pose, pose_from_joints

NODE_NAME = "palm_driver"
WATCHDOG_PERIOD_S = 0.05
EXECUTE_PLAN = "/palm_driver/execute_plan"
COMMANDS = "/palm_controller/commands"
PREDICTED = "/palm/predicted_state"
OBSERVED = "/palm/observed_state"
ESTOP = "/palm/estop"

_DRIVER_DEFAULTS = {
    "rate_hz": 100.0, "tolerance_deg": 0.5, "arrive_timeout_s": 5.0, "joint_state_timeout_s": 1.0,
    "start_tolerance_deg": 1.0, "speed_scale": 0.8, "tracking_tolerance_deg": 5.0, "tracking_window_s": 0.5,
}


def _read_only(description: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, read_only=True, dynamic_typing=True)


class DriverNode(PalmNode):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        config_dir = self.declare_parameter("config_dir", "", _read_only("directory of device.yaml")).value
        defaults = {**device_values(Path(config_dir) if config_dir else None), **_DRIVER_DEFAULTS}
        values = {k: self.declare_parameter(k, v, _read_only(k)).value for k, v in defaults.items()}
        self.monitor_observed = bool(self.declare_parameter(
            "monitor_observed", False, _read_only("abort when /palm/observed_state is not in the step's belief")).value)
        self.tracking = (float(values.pop("tracking_tolerance_deg")), float(values.pop("tracking_window_s")))
        self.settings = settings_from_values(values)

        self._lock = threading.Lock()                # for executors that run callbacks in parallel
        self._joints: Pose | None = None
        self._joints_heard = SilenceWatch(self.settings.joint_state_timeout_s, WATCHDOG_PERIOD_S)
        self._observed: Any = None
        self._busy = False                           # a goal is accepted and not finished
        self._execution: PlanExecution | None = None
        self._goal: Any = None
        self._steps: list[Any] = []
        self._done: Future | None = None          # completed when the running execution ends
        self._estop = False
        self._status = "idle"
        self._last_stop = ""

        self._commands = self.create_publisher(Float64MultiArray, COMMANDS, 10)
        self._predicted = self.create_publisher(
            Belief, PREDICTED, QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # depth 1: only the newest joint state matters, and a backlog would be read as lag
        self.create_subscription(JointState, "/joint_states", self._on_joint_state, 1)
        if self.monitor_observed:
            self.create_subscription(PalmState, OBSERVED, self._on_observed, 1)
        self.create_subscription(Bool, ESTOP, self._on_estop, 10)
        self.create_timer(1.0 / self.settings.rate_hz, self._control)
        self._wall = rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME)
        self.create_timer(WATCHDOG_PERIOD_S, self._watchdog, clock=self._wall)
        self.create_timer(1.0, self._publish_diagnostics, clock=self._wall)
        self._server = ActionServer(self, ExecutePlan, EXECUTE_PLAN, self._execute,
                                    goal_callback=self._on_goal, cancel_callback=lambda _: CancelResponse.ACCEPT)
        lim = self.settings.limits
        self.get_logger().info(
            f"serving {EXECUTE_PLAN}: setpoints at {self.settings.rate_hz:g} Hz on {COMMANDS}, speed "
            f"{lim.hinge_speed_deg_s:g}/{lim.tilt_speed_deg_s:g} deg/s, opening {lim.phi_min_deg:g}-"
            f"{lim.phi_max_deg:g} deg")

    # --- inputs ---------------------------------------------------------------------------

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            pos = dict(zip(msg.name, msg.position))
            hinge, tilt = pos[JOINT_NAMES[0]], pos[JOINT_NAMES[1]]
        except (KeyError, TypeError):
            return   # a joint state without both joints says nothing about the device
        self._joints = pose_from_joints(hinge, tilt)
        self._joints_heard.heard(time.monotonic())

    def _on_observed(self, msg: PalmState) -> None:
        self._observed = msg

    def _on_estop(self, msg: Bool) -> None:
        with self._lock:
            if msg.data and not self._estop:
                self.get_logger().error("e-stop: streaming stopped")
            self._estop = bool(msg.data)
            if self._estop:
                self._stop(lambda e: e.abort("e-stop"))

    # --- the goal ---------------------------------------------------------------------------

    def _on_goal(self, _request: Any) -> GoalResponse:
        with self._lock:
            if self._busy:
                self.get_logger().warning("goal rejected: a plan is executing")
                return GoalResponse.REJECT
            self._busy = True
            return GoalResponse.ACCEPT

    async def _execute(self, goal_handle: Any) -> Any:
        steps = list(goal_handle.request.steps)
        try:
            outcome = await self._run(goal_handle, steps)
            return self._finish(goal_handle, outcome, steps)
        finally:
            with self._lock:
                self._execution, self._goal, self._busy = None, None, False

    async def _run(self, goal_handle: Any, steps: list[Any]) -> Outcome:
        """Check the plan, hand it to the control timer and wait for its outcome."""
        try:
            with self._lock:
                if self._estop:
                    raise PlanRejected("e-stop is engaged: release it (false on /palm/estop) first")
                if self._joints is None or \
                        self._joints_heard.silent_for(time.monotonic()) > self.settings.joint_state_timeout_s:
                    raise PlanRejected("no recent /joint_states: the device's pose is not known")
                if self.monitor_observed and self.count_publishers(OBSERVED) == 0:
                    # without it every step would abort on "observed nothing" after moving the part
                    raise PlanRejected(f"monitor_observed is on and nothing publishes {OBSERVED}")
                waypoints = step_waypoints(steps)
                check_plan(waypoints, self.settings.limits, self._joints, self.settings.start_tolerance_deg)
                execution = PlanExecution(waypoints, self.settings, *self.tracking, start=self._joints)
                self._execution, self._goal, self._steps = execution, goal_handle, steps
                self._done = Future()
                self._status = f"executing step 0 of {len(steps)}"
        except PlanRejected as e:
            return Outcome(ABORTED, f"plan rejected: {e}", 0)
        self.get_logger().info(f"executing a plan of {len(steps)} steps")
        await self._done
        return cast(Outcome, execution.outcome)     # (_done completes once the execution has its outcome)

    def _finish(self, goal_handle: Any, outcome: Outcome, steps: list[Any]) -> Any:
        result = ExecutePlan.Result(success=outcome.status == SUCCEEDED, message=outcome.message)
        if outcome.steps_done > 0:
            result.final_belief = list(steps[outcome.steps_done - 1].belief)
        if outcome.status == SUCCEEDED:
            goal_handle.succeed()
            self.get_logger().info(f"plan done: {outcome.message}")
        elif outcome.status == CANCELED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
            self.get_logger().info(f"plan canceled: {outcome.message}")
        else:
            goal_handle.abort()
            self.get_logger().error(f"plan aborted: {outcome.message}")
        self._status = "idle"
        self._last_stop = f"{outcome.status}: {outcome.message}"
        return result

    def _stop(self, how: Any) -> None:
        """End the running execution (lock held) and wake its goal."""
        if self._goal is not None and self._execution is not None and self._execution.outcome is None:
            how(self._execution)
            self._finished()

    def _finished(self) -> None:
        if self._done is not None and not self._done.done():
            self._done.set_result(None)

    # --- timers -----------------------------------------------------------------------------

    def _control(self) -> None:
        with self._lock:
            ex, goal = self._execution, self._goal
            if goal is None or ex is None or ex.outcome is not None:
                return
            if goal.is_cancel_requested:
                self._stop(lambda e: e.cancel())
                return
            tick = ex.tick(self.get_clock().now().nanoseconds * 1e-9, self._joints, time.monotonic())
            if tick.setpoint is not None and not self._estop:
                self._commands.publish(Float64MultiArray(data=list(joints_from_pose(*tick.setpoint))))
            if tick.step_done is not None:
                self._step_done(tick.step_done, cast(Pose, tick.setpoint))   # (a step's end comes with its setpoint)
                if self.monitor_observed and tick.outcome is None:
                    self._check_observed(ex, tick.step_done)
            if tick.outcome is not None or ex.outcome is not None:
                self._finished()
            else:
                self._status = f"executing step {ex.step} of {ex.steps_total}"

    def _step_done(self, k: int, pose: Pose) -> None:
        step = self._steps[k]
        belief = Belief(step=k, steps_total=len(self._steps), states=list(step.belief))
        belief.header.stamp = self.get_clock().now().to_msg()
        self._predicted.publish(belief)
        hinge, tilt = joints_from_pose(*pose)
        self._goal.publish_feedback(ExecutePlan.Feedback(step=k, hinge=hinge, tilt=tilt, belief=list(step.belief)))

    def _check_observed(self, ex: PlanExecution, k: int) -> None:
        seen = self._observed
        belief = {(s.edge, s.palm) for s in self._steps[k].belief}
        if seen is None or seen.kind != PalmState.KIND_STATE or (seen.edge, seen.palm) not in belief:
            what = "nothing" if seen is None else (
                f"{seen.edge}:{'left' if seen.palm == PalmState.LEFT else 'right'}"
                if seen.kind == PalmState.KIND_STATE else {1: "moving", 2: "wedged", 3: "fell"}.get(seen.kind, "?"))
            ex.abort(f"step {k}: observed {what}, not in the predicted belief")

    def _watchdog(self) -> None:
        with self._lock:
            age = self._joints_heard.check(time.monotonic())   # every period, so it knows its own stalls
            if age is not None:
                self._stop(lambda e: e.abort(
                    f"/joint_states stale: none for {age:.2f} s (timeout {self.settings.joint_state_timeout_s:g} s)"))

    def _publish_diagnostics(self) -> None:
        level = DiagnosticStatus.OK
        if self._estop:
            level, message = DiagnosticStatus.ERROR, "e-stop engaged"
        elif self._status != "idle":
            message = self._status
        else:
            message = "idle"
            if self._last_stop.startswith(ABORTED):
                level = DiagnosticStatus.WARN
        status = DiagnosticStatus(level=level, name=f"{NODE_NAME}: execution", message=message,
                                  hardware_id="two-palm orienter",
                                  values=[KeyValue(key="last stop", value=self._last_stop)])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)

    def stop(self) -> bool:
        """End a running goal (the device holds the last setpoint)."""
        with self._lock:
            self._stop(lambda e: e.abort("driver shutting down"))
        return False


def main(argv: list[str] | None = None) -> int:
    """Run until SIGINT or SIGTERM; exit status 0, or 2 for bad parameters."""
    return run_node("palm-driver", DriverNode, lambda _: SingleThreadedExecutor(), argv)


if __name__ == "__main__":
    sys.exit(main())
