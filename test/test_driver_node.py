"""The driver and simulator nodes as real processes (CONTRACT section 5): a plan executed through
/palm_driver/execute_plan in simulation ends with the observed state equal to the goal (and
/palm/part_pose showing the goal edge on its palm, /palm/predicted_state giving a subscriber that
joins afterwards the last belief: it is transient-local); /palm_sim/reset places the part in
a given state and refuses one the part does not have; a bad plan is refused with the reason; a
second goal is refused while one runs; cancel stops the setpoints; an e-stop aborts, stops the setpoints and refuses goals until released; a dead simulator (no /joint_states) makes the driver abort within its timeout; both
nodes exit 0 on SIGINT."""
from __future__ import annotations

import math
import signal
import threading
import time

import pytest

from ros_helpers import ROOT, VENV_BIN, confirm_goal_path

from palm_planner.config import load_planner_settings
from palm_planner.part_io import load_part
from palm_planner.plan_io import plan_document
from palm_planner.planning import Planner

pytestmark = pytest.mark.e2e

CONFIG = ROOT / "config"
PENTAGON = load_part(CONFIG / "parts" / "pentagon.yaml")
GOAL = 2                       # 2:left, from seed 3's drop (2:left), clear of its plan's pivot tie (README)
TIME_SCALE = 3.0               # simulated seconds per wall second
JOINT_STATE_TIMEOUT_S = 1.0    # config/driver.yaml
EXECUTE_PLAN, RESET = "/palm_driver/execute_plan", "/palm_sim/reset"


@pytest.fixture(scope="module")
def msgs():
    from palm_interfaces.action import ExecutePlan
    from palm_interfaces.msg import PalmState
    from palm_interfaces.srv import ResetPart
    from palm_planner.ros_types import message_types
    return ExecutePlan, PalmState, ResetPart, message_types()


@pytest.fixture(scope="module")
def plan_steps(msgs):
    """The frictionless homing plan of the pentagon to 2:left, as PlanStep messages."""
    from palm_planner.ros_convert import step_msgs
    doc = plan_document(Planner(PENTAGON, load_planner_settings(CONFIG, 0.0, 0.0)).plan(GOAL))
    return step_msgs(PENTAGON, doc["steps"], msgs[3])


@pytest.fixture(scope="module")
def nodes(ros, ros_domain, start_node, msgs):
    """The simulator (frictionless, 3x real time) and the driver on its clock."""
    sim = start_node([VENV_BIN / "palm-sim-node", "--ros-args", "--params-file", CONFIG / "sim.yaml",
                      "-p", "mu:=0.0", "-p", f"time_scale:={TIME_SCALE}"], ros_domain, "sim")
    driver = start_node([VENV_BIN / "palm-driver", "--ros-args", "--params-file", CONFIG / "driver.yaml",
                         "-p", "use_sim_time:=true"], ros_domain, "driver")
    ros.wait_for_service(msgs[2], RESET, process=sim)
    yield sim, driver
    for node in (driver, sim):
        if node.alive:
            assert node.stop(signal.SIGINT) == 0, node.describe()
        assert "Traceback" not in node.output()


class Topics:
    """The latest observed state and joint state, and every setpoint ([hinge, tilt]) seen."""

    def __init__(self, ros, PalmState):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        from geometry_msgs.msg import PoseStamped
        self.observed = None
        self.joints = None
        self.part_pose = None
        self.commands: list[list[float]] = []
        self.lock = threading.Lock()
        ros.node.create_subscription(PalmState, "/palm/observed_state", self._observed, 10)
        ros.node.create_subscription(JointState, "/joint_states", self._joints, 10)
        ros.node.create_subscription(Float64MultiArray, "/palm_controller/commands", self._command, 100)
        ros.node.create_subscription(PoseStamped, "/palm/part_pose", self._part_pose, 10)

    def _observed(self, msg):
        self.observed = msg

    def _joints(self, msg):
        self.joints = list(msg.position)

    def _part_pose(self, msg):
        self.part_pose = msg

    def _command(self, msg):
        with self.lock:
            self.commands.append(list(msg.data))


@pytest.fixture(scope="module")
def topics(ros, msgs):
    return Topics(ros, msgs[1])


@pytest.fixture(scope="module")
def action(ros, nodes, msgs):
    from rclpy.action import ActionClient
    client = ActionClient(ros.node, msgs[0], EXECUTE_PLAN)
    assert client.wait_for_server(timeout_sec=15.0), nodes[1].describe()
    probe = confirm_goal_path(ros, client, msgs[0].Goal(steps=[]),
                              ready=lambda result: "no recent /joint_states" not in result.message)
    assert not probe.success, probe
    yield client
    client.destroy()


def reset(ros, msgs, topics, plan_steps, seed: int):
    """Drop the part; return once /joint_states shows the plan's start pose, as the driver checks a
    plan's first pose against the newest joint state it has seen (then a moment for the driver,
    whose subscription receives the same messages)."""
    _, PalmState, ResetPart, _ = msgs
    response = ros.call(ResetPart, RESET, ResetPart.Request(random_drop=True, seed=seed), timeout=30.0)
    assert response.success, response.message
    start = (plan_steps[0].waypoints_hinge[0], plan_steps[0].waypoints_tilt[0])
    topics.joints = None
    deadline = time.monotonic() + 15.0
    while not (topics.joints and all(abs(a - b) <= 1e-3 for a, b in zip(topics.joints, start))):
        assert time.monotonic() < deadline, f"joint states {topics.joints} not at the start pose {start} after the reset"
        time.sleep(0.02)
    time.sleep(0.2)
    return response.observed


def send(ros, action, msgs, steps):
    """The accepted goal's handle, or None when the driver rejected it."""
    handle = ros.result(action.send_goal_async(msgs[0].Goal(steps=steps)), timeout=15.0)
    return handle if handle.accepted else None


def result(ros, handle, timeout: float):
    return ros.result(handle.get_result_async(), timeout)


def wait_until_the_setpoints_stop(topics, quiet_s: float = 1.5, within_s: float = 20.0) -> None:
    """Until no setpoint has arrived for `quiet_s`, then until /joint_states shows the palms at
    rest: the driver has stopped streaming and the device holds its last setpoint. Setpoints
    sent before a cancel or an e-stop can reach this process seconds late on a loaded machine
    (the CI saw 28 of them more than 3 s late), so the test waits for the stream's end instead
    of sleeping a fixed time; a driver that streams on never goes quiet and fails it."""
    deadline = time.monotonic() + within_s
    while True:
        with topics.lock:
            count = len(topics.commands)
        time.sleep(quiet_s)
        with topics.lock:
            if len(topics.commands) == count:
                break
        assert time.monotonic() < deadline, f"setpoints still arriving {within_s:g} s after the stop"
    before = topics.joints
    time.sleep(1.0)
    assert before is not None and max(abs(a - b) for a, b in zip(before, topics.joints)) <= 1e-6, \
        f"the palms moved after the setpoints stopped: {before} -> {topics.joints}"


def test_execution_in_simulation_ends_in_the_goal(ros, action, msgs, plan_steps, topics):
    PalmState = msgs[1]
    reset(ros, msgs, topics, plan_steps, seed=3)
    handle = send(ros, action, msgs, plan_steps)
    assert handle is not None
    res = result(ros, handle, 120.0)
    assert res.result.success, res.result.message
    assert [(s.edge, s.palm) for s in res.result.final_belief] == [(2, PalmState.LEFT)]
    time.sleep(0.5)
    seen = topics.observed
    assert seen is not None and seen.kind == PalmState.KIND_STATE
    assert (seen.edge, seen.palm) == (2, PalmState.LEFT)
    assert math.isclose(seen.normal, float(PENTAGON.normals[2]), abs_tol=1e-9)
    # /palm/part_pose: the part turned so that edge 2's outward normal points into the left palm
    pose = topics.part_pose
    assert pose is not None and pose.header.frame_id == "world"
    theta = 2 * math.atan2(pose.pose.orientation.z, pose.pose.orientation.w)
    normal = theta + float(PENTAGON.normals[2])                  # edge 2's outward normal in the world
    phi, beta = topics.joints                                     # hinge, tilt (rad)
    left_elevation = (math.pi - phi) / 2 - beta                   # CONTRACT section 1
    into_left_palm = math.atan2(-math.cos(left_elevation), -math.sin(left_elevation))
    assert abs(math.remainder(normal - into_left_palm, 2 * math.pi)) < math.radians(1.0), \
        (math.degrees(normal), math.degrees(into_left_palm))
    # /palm/predicted_state is transient-local: a subscriber that joins after the run gets the last belief
    assert_late_subscriber_gets_the_belief(ros, len(plan_steps) - 1, len(plan_steps), {(2, PalmState.LEFT)})


def assert_late_subscriber_gets_the_belief(ros, step: int, steps_total: int, states: set) -> None:
    from palm_interfaces.msg import Belief
    from rclpy.qos import DurabilityPolicy, QoSProfile
    got: list = []
    sub = ros.node.create_subscription(Belief, "/palm/predicted_state", got.append,
                                       QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    try:
        deadline = time.monotonic() + 10.0
        while not got:
            assert time.monotonic() < deadline, "no belief on /palm/predicted_state for a late subscriber"
            time.sleep(0.05)
        belief = got[-1]
        assert (belief.step, belief.steps_total) == (step, steps_total)
        assert {(s.edge, s.palm) for s in belief.states} == states
    finally:
        ros.node.destroy_subscription(sub)


def test_a_bad_plan_is_refused_with_the_reason(ros, action, msgs, plan_steps, topics):
    bad = [type(plan_steps[0])(waypoints_hinge=[math.pi / 2, math.pi / 2], waypoints_tilt=[0.0, math.radians(60)])]
    reset(ros, msgs, topics, plan_steps, seed=1)
    handle = send(ros, action, msgs, bad)
    res = result(ros, handle, 30.0).result
    assert not res.success
    assert "plan rejected" in res.message and "below horizontal" in res.message


def test_second_goal_refused_and_cancel_stops_the_setpoints(ros, action, msgs, plan_steps, topics):
    reset(ros, msgs, topics, plan_steps, seed=2)
    handle = send(ros, action, msgs, plan_steps)
    assert handle is not None
    time.sleep(1.0)
    second = send(ros, action, msgs, plan_steps)
    if second is not None:
        pytest.fail(f"second goal accepted; the first ended: {result(ros, handle, 5.0).result.message}")
    ros.result(handle.cancel_goal_async(), timeout=15.0)
    res = result(ros, handle, 30.0)
    from action_msgs.msg import GoalStatus
    assert res.status == GoalStatus.STATUS_CANCELED
    wait_until_the_setpoints_stop(topics)


def test_estop_aborts_stops_the_setpoints_and_refuses_goals_until_released(ros, action, msgs, plan_steps, topics):
    from std_msgs.msg import Bool
    estop = ros.node.create_publisher(Bool, "/palm/estop", 10)
    reset(ros, msgs, topics, plan_steps, seed=6)
    handle = send(ros, action, msgs, plan_steps)
    assert handle is not None
    time.sleep(1.0)
    try:
        estop.publish(Bool(data=True))
        res = result(ros, handle, 15.0).result
        assert not res.success and res.message == "e-stop"
        wait_until_the_setpoints_stop(topics)
        with topics.lock:
            seen = len(topics.commands)
        refused = result(ros, send(ros, action, msgs, plan_steps), 15.0).result
        assert not refused.success and "e-stop is engaged" in refused.message
        time.sleep(1.0)
        with topics.lock:
            assert topics.commands[seen:] == []
    finally:
        estop.publish(Bool(data=False))   # also when an assertion failed: the next tests need the driver
        time.sleep(0.5)
    reset(ros, msgs, topics, plan_steps, seed=6)
    again = send(ros, action, msgs, plan_steps)
    ros.result(again.cancel_goal_async(), timeout=15.0)
    assert "e-stop" not in result(ros, again, 15.0).result.message


def test_reset_places_the_part_in_a_given_state_and_refuses_one_it_does_not_have(ros, action, msgs, nodes):
    """/palm_sim/reset without random_drop: the part placed in the state asked (2:left rests at the
    start pose), settled and observed there; a state the part does not have is refused with the reason.
    (`action`: the driver is up too, so that the module's teardown stops a started driver even when
    this test runs alone.)"""
    _, PalmState, ResetPart, _ = msgs
    placed = ros.call(ResetPart, RESET, ResetPart.Request(random_drop=False, state=PalmState(edge=2, palm=PalmState.LEFT)),
                      timeout=30.0)
    assert placed.success, placed.message
    assert (placed.observed.kind, placed.observed.edge, placed.observed.palm) == (PalmState.KIND_STATE, 2, PalmState.LEFT)
    assert math.isclose(placed.observed.normal, float(PENTAGON.normals[2]), abs_tol=1e-9)
    for state, words in ((PalmState(edge=7, palm=PalmState.LEFT), "edge 7 does not exist"),
                         (PalmState(edge=1, palm=2), "must be LEFT (0) or RIGHT (1)")):
        refused = ros.call(ResetPart, RESET, ResetPart.Request(random_drop=False, state=state), timeout=30.0)
        assert not refused.success and refused.message.startswith("reset: ") and words in refused.message, \
            refused.message


def test_the_driver_aborts_when_joint_states_stop(ros, action, msgs, plan_steps, nodes, topics):
    sim, driver = nodes
    reset(ros, msgs, topics, plan_steps, seed=4)
    handle = send(ros, action, msgs, plan_steps)
    assert handle is not None
    time.sleep(1.0)
    sim.kill()
    killed = time.monotonic()
    res = result(ros, handle, 15.0).result
    waited = time.monotonic() - killed
    assert not res.success and "/joint_states stale" in res.message, res.message
    assert waited < JOINT_STATE_TIMEOUT_S + 2.0, waited
    assert driver.alive
