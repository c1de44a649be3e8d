"""The planner node `palm_planner`: serves /palm_planner/plan_homing (CONTRACT section 5).

A thin shell: ROS parameters become PlannerSettings (config.settings_from_params), requests go
to homing_service.HomingService, whose replies fill the responses. Parameter defaults are the
values of config/device.yaml and config/planner.yaml (directory: parameter `config_dir`, else
found as palm-plan finds it); `--ros-args --params-file FILE` and `-p NAME:=VALUE` override them.

    palm-planner-node [--ros-args --params-file config/planner.yaml]
"""
from __future__ import annotations

import sys
import threading
import traceback
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.qos import QoSProfile, qos_profile_services_default

from palm_interfaces.srv import PlanHoming
from palm_planner.config import planner_params, settings_from_params
from palm_planner.errors import PalmInputError
from palm_planner.node_runner import PalmNode, run_node
from palm_planner.homing_service import BAD_REQUEST, FAILED, HomingService, Reply
from palm_planner.ros_types import message_types

NODE_NAME = "palm_planner"
# Requests waiting for an executor thread: the services default (10) drops the rest of a burst
REQUEST_QUEUE = QoSProfile(**{**{k: getattr(qos_profile_services_default, k)
                                 for k in ("history", "reliability", "durability")}, "depth": 1000})

_DESCRIPTIONS = {
    "palm_length": "length of each palm from the hinge, m",
    "phi_min_deg": "smallest opening angle phi the plans use, deg",
    "phi_max_deg": "largest opening angle phi the plans use, deg",
    "start_pose.phi_deg": "opening phi of the pose every plan starts from, deg",
    "start_pose.beta_deg": "tilt beta of the pose every plan starts from, deg",
    "mu_min": "lowest friction coefficient a plan must work for (requests with use_node_friction)",
    "mu_max": "highest friction coefficient a plan must work for (requests with use_node_friction)",
    "phi_resolution_deg": "how finely critical openings are located, deg",
    "search_time_budget_s": "one request (motion library and search) gives up after this long, s",
    "tilt_speed_deg_s": "tilt (beta) joint speed limit, deg/s (the tilt a fall may take, with fall_time_s)",
    "fall_time_s": "a part that loses its state during a tilt lands within this long, s",
    "min_phi_margin_deg": "full tilts closer than this to a change of their transition map are not used, deg",
    "pivot_tie_deg": "frictionless plans: a state left where its two pivots fail within this tilt of each other "
                     "may fall either way, deg",
}


def _read_only(description: str) -> ParameterDescriptor:
    # read-only: the settings are fixed at start; integers are accepted where floats are meant
    return ParameterDescriptor(description=description, read_only=True, dynamic_typing=True)


class PlannerNode(PalmNode):
    """Serves ~/plan_homing; requests run on a reentrant callback group, so a multi-threaded
    executor answers a short request while a long one is still planning."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        config_dir = self.declare_parameter(
            "config_dir", "", _read_only("directory of device.yaml and planner.yaml for the defaults")).value
        defaults = planner_params(Path(config_dir) if config_dir else None)
        values = {name: self.declare_parameter(name, default, _read_only(_DESCRIPTIONS[name])).value
                  for name, default in defaults.items()}
        cache_size = self.declare_parameter(
            "cache_size", 8, _read_only("motion libraries kept (one per part and settings)")).value
        self.executor_threads = self.declare_parameter(
            "executor_threads", 4, _read_only("requests answered at once")).value
        max_vertices = self.declare_parameter(
            "max_vertices", 64, _read_only("most outline points a request may have")).value
        max_states = self.declare_parameter(
            "max_states", 128, _read_only("most initial states a request may list")).value
        max_builds = self.declare_parameter(
            "max_builds", 2, _read_only("motion libraries built at once (a request needing another is refused)")).value
        for name, value in (("cache_size", cache_size), ("executor_threads", self.executor_threads),
                            ("max_vertices", max_vertices), ("max_states", max_states), ("max_builds", max_builds)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise PalmInputError(f"parameter: {name} must be a positive integer, got {value!r}")
        self.homing = HomingService(settings_from_params(values), cache_size, max_vertices, max_states, max_builds)
        self.types = message_types()
        self._busy = 0
        self._busy_lock = threading.Lock()
        self.create_service(PlanHoming, "~/plan_homing", self._plan_homing, qos_profile=REQUEST_QUEUE,
                            callback_group=ReentrantCallbackGroup())
        f = self.homing.settings.friction
        self.get_logger().info(
            f"serving {self.resolve_service_name('~/plan_homing')}: friction {f.mu_min:g}-{f.mu_max:g} unless a "
            f"request sets it, openings {values['phi_min_deg']:g}-{values['phi_max_deg']:g} deg")

    def stop(self) -> bool:
        """Requests still being answered are abandoned: their threads cannot be interrupted."""
        busy = self._busy
        if busy:
            self.get_logger().warning(f"stopping with {busy} request(s) unanswered")
        return busy > 0

    def _plan_homing(self, request: Any, response: Any) -> Any:
        with self._busy_lock:
            self._busy += 1
        try:
            # a request can take seconds: this line says it arrived, the reply's line how it ended
            self.get_logger().info(f"plan_homing: request received (part {request.part_name[:60]!r}, "
                                   f"{len(request.vertices)} points, goal edge {request.goal.edge} palm {request.goal.palm})")
            reply = self.homing.handle(request, self.types)
        except Exception as e:  # a planner bug must not stop the node: log it, answer, keep serving
            self.get_logger().error(f"plan_homing failed:\n{traceback.format_exc()}")
            reply = Reply(FAILED, f"planner failed: {type(e).__name__}: {e}")
        finally:
            with self._busy_lock:
                self._busy -= 1
        # rclpy refuses two severities from one line of code, hence two calls
        if reply.status in (BAD_REQUEST, FAILED):
            self.get_logger().warning(f"plan_homing: {reply.message}")
        else:
            self.get_logger().info(f"plan_homing: {reply.message}")
        return reply.fill(response)


def main(argv: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; exit status 0, or 2 for bad parameters."""
    return run_node("palm-planner-node", PlannerNode,
                    lambda node: MultiThreadedExecutor(num_threads=node.executor_threads), argv)


if __name__ == "__main__":
    sys.exit(main())
