"""The simulator node `palm_sim`: the simulated device behind ROS (CONTRACT section 5).

A thin shell around device.SimDevice. A loop thread advances the physics in chunks of simulated
time (10 ms, or 10 ms of wall time when faster than real time: device.chunk_for), paced to
`time_scale` simulated seconds per wall second (as fast as it can when the machine is slower), and
after each chunk publishes /clock, /joint_states (hinge, tilt),
/palm/observed_state and /palm/part_pose. /palm_controller/commands ([hinge, tilt], radians) sets
the pose the palms track; ~/reset (palm_interfaces/srv/ResetPart) puts the device at the start
pose and the part in a state or drops it. Parameters: part_file, mu, time_scale, seed (of the
drop at start), and the numerics of config/sim.yaml.

    palm-sim-node [--ros-args --params-file config/sim.yaml -p part_file:=PART.yaml]
"""
from __future__ import annotations

import dataclasses
import math
import sys
import threading
import time
from pathlib import Path
from typing import Any, cast

import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from palm_interfaces.msg import PalmState
from palm_interfaces.srv import ResetPart
from palm_planner.config import find_config_dir, read_params
from palm_planner.errors import PalmInputError
from palm_planner.node_runner import PalmNode, run_node
from palm_planner.part_io import load_part
from palm_planner.ros_convert import JOINT_NAMES, joints_from_pose, pose_from_joints
from palm_sim.config import SimParams, load_params, params_from_mapping
from palm_sim.device import SimDevice, chunk_for
from palm_sim.observer import Observation
from palm_sim.world import PALMS

NODE_NAME = "palm_sim"
_KINDS = {"moving": PalmState.KIND_MOVING, "wedged": PalmState.KIND_WEDGED, "fell": PalmState.KIND_FELL}


def _read_only(description: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, read_only=True, dynamic_typing=True)


def state_msg(seen: Observation) -> PalmState:
    if seen.kind == "state":
        normal_deg = cast(float, seen.normal_deg)       # (`observe` sets it for every state)
        return PalmState(edge=seen.edge, palm=PALMS.index(seen.palm), normal=math.radians(normal_deg),
                         kind=PalmState.KIND_STATE)
    return PalmState(kind=_KINDS[seen.kind])


def _stamp(t: float) -> Time:
    sec = math.floor(t)
    return Time(sec=sec, nanosec=min(999_999_999, round((t - sec) * 1e9)))


class SimNode(PalmNode):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        config_dir = self.declare_parameter("config_dir", "", _read_only("directory of device.yaml and sim.yaml")).value
        cdir = Path(config_dir) if config_dir else find_config_dir()
        device, sim_defaults = load_params(cdir)
        sim_file = read_params(cdir / "sim.yaml") if cdir is not None and (cdir / "sim.yaml").is_file() else {}
        default_part = str(cdir / "parts" / "pentagon.yaml") if cdir is not None else ""
        part_file = self.declare_parameter("part_file", default_part, _read_only("the part (YAML, CONTRACT section 2)")).value
        mu = float(self.declare_parameter("mu", float(sim_file.get("mu", 0.1)), _read_only("friction coefficient")).value)
        self.time_scale = float(self.declare_parameter(
            "time_scale", float(sim_file.get("time_scale", 1.0)), _read_only("simulated seconds per wall second")).value)
        seed = int(self.declare_parameter("seed", 0, _read_only("seed of the drop at start")).value)
        numerics = {f.name: self.declare_parameter(f.name, getattr(sim_defaults, f.name), _read_only(f.name)).value
                    for f in dataclasses.fields(SimParams)}
        if not (math.isfinite(self.time_scale) and self.time_scale > 0):
            raise PalmInputError(f"parameter time_scale must be positive, got {self.time_scale!r}")
        if not part_file:
            raise PalmInputError("parameter part_file: no part file given and no config/parts/pentagon.yaml found")
        self.part = load_part(part_file)
        self.device = SimDevice(self.part, mu, device, params_from_mapping(SimParams, numerics),
                                chunk_for(self.time_scale))
        self._lock = threading.Lock()
        self.device.reset(True, 0, 0, seed)

        self._clock = self.create_publisher(Clock, "/clock", 10)
        self._joints = self.create_publisher(JointState, "/joint_states", 10)
        self._observed = self.create_publisher(PalmState, "/palm/observed_state", 10)
        self._pose = self.create_publisher(PoseStamped, "/palm/part_pose", 10)
        # one executor thread for both: while a reset settles the part, the loop waits for it anyway
        self.create_subscription(Float64MultiArray, "/palm_controller/commands", self._on_command, 1)
        self.create_service(ResetPart, "~/reset", self._on_reset)
        self._running = True
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._rebase = False
        self.get_logger().info(
            f"simulating {self.part.name} at mu {mu:g}, {self.time_scale:g}x real time; observed "
            f"{self.device.observation()} after the drop (seed {seed})")

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> bool:
        self._running = False
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        return False

    def _on_command(self, msg: Float64MultiArray) -> None:
        if len(msg.data) != 2:
            self.get_logger().warning(f"command ignored: {len(msg.data)} values, want [hinge, tilt]",
                                      throttle_duration_sec=5.0)
            return
        # no lock: the loop thread holds it nearly all the time; set_target replaces one tuple
        inside = self.device.set_target(*pose_from_joints(msg.data[0], msg.data[1]))
        if not inside:
            self.get_logger().warning("command outside the joint limits or valid poses: clamped (or ignored)",
                                      throttle_duration_sec=5.0)

    def _on_reset(self, request: Any, response: Any) -> Any:
        try:
            with self._lock:
                seen = self.device.reset(request.random_drop, request.state.edge, request.state.palm, request.seed)
                self._rebase = True
        except PalmInputError as e:
            response.success, response.message = False, f"reset: {e}"
            return response
        response.success = seen.kind == "state"
        response.message = f"observed {seen}" + ("" if response.success else ": the part is in no state")
        response.observed = state_msg(seen)
        self.get_logger().info(f"reset ({'drop, seed %d' % request.seed if request.random_drop else 'placed'}): "
                               f"{response.message}")
        return response

    def _loop(self) -> None:
        wall0, sim0 = time.monotonic(), self.device.time
        while self._running and rclpy.ok(context=self.context):
            with self._lock:
                if self._rebase:   # a reset settled the part in no wall time: pace from here
                    wall0, sim0, self._rebase = time.monotonic(), self.device.time, False
                self.device.advance()
                try:
                    self._publish()
                except Exception:
                    if rclpy.ok(context=self.context):
                        raise
                    return   # SIGINT or SIGTERM shut the context down between the check and the publish
                ahead = (self.device.time - sim0) / self.time_scale - (time.monotonic() - wall0)
            if ahead > 0:
                time.sleep(ahead)
            elif ahead < -1.0:     # far behind (a busy machine): do not race to catch up
                wall0, sim0 = time.monotonic(), self.device.time

    def _publish(self) -> None:
        d = self.device
        stamp = _stamp(d.time)
        self._clock.publish(Clock(clock=stamp))
        js = JointState(name=list(JOINT_NAMES), position=list(joints_from_pose(*d.world.pose)))
        js.header.stamp = stamp
        self._joints.publish(js)
        observed = state_msg(d.observation())
        self._observed.publish(observed)
        x, y, theta = d.world.part_pose
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = stamp, "world"
        pose.pose.position.x, pose.pose.position.y = x, y
        pose.pose.orientation.z, pose.pose.orientation.w = math.sin(theta / 2), math.cos(theta / 2)
        self._pose.publish(pose)


def main(argv: list[str] | None = None) -> int:
    """Run until SIGINT or SIGTERM; exit status 0, or 2 for bad parameters or part file."""
    return run_node("palm-sim-node", SimNode, lambda _: SingleThreadedExecutor(), argv)


if __name__ == "__main__":
    sys.exit(main())
