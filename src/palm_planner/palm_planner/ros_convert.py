"""Translation between palm_interfaces messages and the planner library (CONTRACT section 5),
without ROS: messages are read by attribute and built with the classes in a MessageTypes, so
this module runs and is tested without rclpy; the nodes pass the palm_interfaces classes.

Everything a message carries is in radians and metres; the library's plans are in degrees and
part units. Every request problem is a PalmInputError whose message starts with "request:".
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from palm_planner.errors import PalmInputError
from palm_planner.friction import FrictionRange
from palm_planner.geometry import Part
from palm_planner.mechanics import PALM_NAMES
from palm_planner.part_io import part_from_mapping
from palm_planner.plan_io import DIRECTIONS, NORMAL_TOL_DEG

NORMAL_TOL = math.radians(NORMAL_TOL_DEG)
PLAN_HOMING = "/palm_planner/plan_homing"   # the planner node's service (CONTRACT section 5)


@dataclass(frozen=True)
class MessageTypes:
    """The message classes to build with: palm_interfaces and geometry_msgs in the nodes, any
    keyword-argument constructor (types.SimpleNamespace) in tests."""

    state: Callable[..., Any]       # palm_interfaces/msg/PalmState
    step: Callable[..., Any]        # palm_interfaces/msg/PlanStep
    point: Callable[..., Any]       # geometry_msgs/msg/Point
    request: Callable[..., Any]     # palm_interfaces/srv/PlanHoming.Request


def part_from_request(req: Any) -> Part:
    """The part of a PlanHoming request: outline and centre of mass in metres, z ignored."""
    name = req.part_name.strip() or "part"
    doc: dict[str, Any] = {"name": name, "units": "m", "vertices": [[p.x, p.y] for p in req.vertices]}
    if req.has_center_of_mass:
        doc["center_of_mass"] = [req.center_of_mass.x, req.center_of_mass.y]
    return part_from_mapping(doc, "request")


def state_from_msg(part: Part, msg: Any, what: str) -> int:
    """A PalmState as a state index; its normal is checked against the hull unless it is 0."""
    m = part.edge_count
    if msg.palm not in (0, 1):
        raise PalmInputError(f"request: {what} palm {msg.palm} must be LEFT (0) or RIGHT (1)")
    if msg.edge >= m:
        raise PalmInputError(f"request: {what} edge {msg.edge} is not an edge of the hull (0..{m - 1})")
    if not math.isfinite(msg.normal):
        raise PalmInputError(f"request: {what} normal is not a finite number")
    expected = float(part.normals[msg.edge])
    off = abs(math.remainder(msg.normal - expected, 2.0 * math.pi))
    if msg.normal != 0.0 and off > NORMAL_TOL:
        raise PalmInputError(f"request: {what} normal {msg.normal:.6f} rad does not match edge {msg.edge} "
                             f"({expected:.6f} rad); send 0 to skip this check")
    return msg.palm * m + msg.edge


def friction_from_request(req: Any, node_friction: FrictionRange) -> FrictionRange:
    """The request's friction range (checked), or the node's when the request asks for it."""
    if req.use_node_friction:
        return node_friction
    try:
        return FrictionRange(float(req.mu_min), float(req.mu_max))
    except PalmInputError as e:
        raise PalmInputError(f"request: {e}") from None


def state_msg(part: Part, q: int, types: MessageTypes) -> Any:
    m = part.edge_count
    return types.state(edge=q % m, palm=q // m, normal=float(part.normals[q % m]))


def step_msgs(part: Part, steps: list[dict], types: MessageTypes) -> list[Any]:
    """The steps of a palm-plan/1 document (its rounded, valid poses) in radians, as
    palm_interfaces/msg/PlanStep; the beliefs' normals are the hull's."""
    def state(s: dict) -> Any:
        return types.state(edge=s["edge"], palm=PALM_NAMES.index(s["palm"]), normal=float(part.normals[s["edge"]]))

    return [types.step(
        direction=DIRECTIONS.index(st["direction"]),
        phi=math.radians(st["phi_deg"]),
        waypoints_hinge=[math.radians(p) for p, _ in st["waypoints"]],
        waypoints_tilt=[math.radians(b) for _, b in st["waypoints"]],
        belief=[state(s) for s in st["belief"]],
        phi_margin=math.radians(st["phi_margin_deg"])) for st in steps]


def homing_request(part: Part, goal: int, initial: list[int] | None, friction: tuple[float, float] | None,
                   types: MessageTypes) -> Any:
    """A PlanHoming request for a part in any units (sent in metres); `initial` None: unknown;
    `friction` (mu_min, mu_max), unchecked (the planner node checks it), or None: the node's."""
    scale = part.metres_per_unit

    def point(x: float, y: float) -> Any:
        return types.point(x=float(x) * scale, y=float(y) * scale, z=0.0)

    return types.request(
        vertices=[point(x, y) for x, y in part.vertices],
        has_center_of_mass=part.com_given,
        center_of_mass=point(*part.center_of_mass) if part.com_given else types.point(x=0.0, y=0.0, z=0.0),
        goal=state_msg(part, goal, types),
        initial=[state_msg(part, q, types) for q in initial or []],
        mu_min=float(friction[0]) if friction else 0.0,
        mu_max=float(friction[1]) if friction else 0.0,
        use_node_friction=friction is None,
        part_name=part.name)


JOINT_NAMES = ("hinge", "tilt")   # CONTRACT section 1: hinge = phi, tilt = beta, radians (REP 103)


def joints_from_pose(phi_deg: float, beta_deg: float) -> tuple[float, float]:
    """(hinge, tilt) in radians for device pose (phi, beta) in degrees: the one place where the
    joint convention lives, used by the driver (setpoints) and the simulator node (joint states)."""
    return math.radians(phi_deg), math.radians(beta_deg)


def pose_from_joints(hinge: float, tilt: float) -> tuple[float, float]:
    """(phi, beta) in degrees for joint positions (hinge, tilt) in radians."""
    return math.degrees(hinge), math.degrees(tilt)
