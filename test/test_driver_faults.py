"""Fault tests of the driver node as a real process, with no simulator (issue 6): the test
process is the device. A fake device on the test's node publishes /joint_states (the driver's
joint names) at 100 Hz: the plan's start pose until the driver streams, then the newest setpoint
from /palm_controller/commands echoed back (a device that follows perfectly), or a pose the test
chooses. Deterministic where the simulator is not: nothing else publishes joint states.

- a joint state far (20 deg) from the setpoint mid-step aborts the goal on the tracking error,
  and no setpoint follows the abort;
- with monitor_observed, a /palm/observed_state that is not in a step's predicted belief aborts
  the goal once that step is done (after the first step, or after the second when the first's
  belief holds the observation), and no setpoint of the next step is sent;
- `palm-client execute` ends with exit status 2 soon after the driver is killed mid-plan (not
  after its --timeout);
- an e-stop mid-step, with the driver on a /clock the test publishes: held between two control
  cycles, the e-stop aborts the goal, and once the clock runs on at most one setpoint follows
  (none was seen); /diagnostics says so (e-stop engaged, then the stop as the last one).

The driver runs on the wall clock (no use_sim_time, but for the e-stop test) in a ROS domain of this
module's own."""
from __future__ import annotations

import math
import signal
import subprocess
import threading
import time

import pytest

from ros_helpers import ROOT, VENV_BIN, confirm_goal_path, quiet_domain

from palm_planner.config import load_planner_settings
from palm_planner.part_io import load_part
from palm_planner.plan_io import plan_document, write_json_atomic
from palm_planner.planning import Planner
from palm_planner.ros_convert import JOINT_NAMES

pytestmark = pytest.mark.e2e

CONFIG = ROOT / "config"
PENTAGON = load_part(CONFIG / "parts" / "pentagon.yaml")
GOAL = 2                 # 2:left, frictionless: step 0 a half tilt from 0 to +-45 deg (about 2 s)
EXECUTE_PLAN = "/palm_driver/execute_plan"
FAR_DEG = 20.0


@pytest.fixture(scope="module")
def msgs():
    from palm_interfaces.action import ExecutePlan
    from palm_interfaces.msg import PalmState
    from palm_planner.ros_types import message_types
    return ExecutePlan, PalmState, message_types()


@pytest.fixture(scope="module")
def plan_steps(msgs):
    from palm_planner.ros_convert import step_msgs
    doc = plan_document(Planner(PENTAGON, load_planner_settings(CONFIG, 0.0, 0.0)).plan(GOAL))
    return step_msgs(PENTAGON, doc["steps"], msgs[2])


@pytest.fixture(scope="module")
def quiet(tmp_path_factory):
    """A domain with no other node in it: a driver or simulator left over there would stream
    setpoints or joint states of its own."""
    with quiet_domain(tmp_path_factory.mktemp("ros-log-driver-faults"), "palm_test_driver_faults") as q:
        yield q


@pytest.fixture(scope="module")
def domain(quiet):
    return quiet[0]


@pytest.fixture(scope="module")
def session(quiet):
    return quiet[1]


class FakeDevice:
    """Joint states at 100 Hz: `hold(hinge, tilt)` publishes a fixed pose, `follow()` echoes the
    newest setpoint (holding the last pose until one arrives). Every setpoint is recorded with
    the monotonic time it arrived."""

    def __init__(self, node, start: tuple[float, float]):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        self._JointState = JointState
        self.lock = threading.Lock()
        self.pose = list(start)
        self.following = False
        self.commands: list[tuple[float, list[float]]] = []
        self._pub = node.create_publisher(JointState, "/joint_states", 10)
        self._sub = node.create_subscription(Float64MultiArray, "/palm_controller/commands", self._command, 100)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _command(self, msg) -> None:
        with self.lock:
            self.commands.append((time.monotonic(), list(msg.data)))
            if self.following:
                self.pose = list(msg.data)

    def _run(self) -> None:
        while not self._stop.wait(0.01):
            with self.lock:
                pose = list(self.pose)
            self._pub.publish(self._JointState(name=list(JOINT_NAMES), position=pose))

    def hold(self, hinge: float, tilt: float) -> None:
        with self.lock:
            self.following, self.pose = False, [hinge, tilt]

    def follow(self) -> None:
        with self.lock:
            self.following = True
            if self.commands:
                self.pose = list(self.commands[-1][1])

    def count(self) -> int:
        with self.lock:
            return len(self.commands)

    def last(self) -> list[float]:
        with self.lock:
            return list(self.commands[-1][1])

    def close(self, node) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        node.destroy_publisher(self._pub)
        node.destroy_subscription(self._sub)


class SimClock:
    """/clock from the test, for a driver with use_sim_time: while running it advances 10 ms every
    10 ms of wall time (one control cycle at 100 Hz); paused, it stands still and the driver's
    control timer does not fire."""

    def __init__(self, node):
        from rosgraph_msgs.msg import Clock
        self._Clock = Clock
        self._pub = node.create_publisher(Clock, "/clock", 10)
        self._ns = 1_000_000_000
        self._running = threading.Event()
        self._running.set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        from builtin_interfaces.msg import Time
        while not self._stop.wait(0.01):
            if self._running.is_set():
                self._ns += 10_000_000
                self._pub.publish(self._Clock(clock=Time(sec=self._ns // 10**9, nanosec=self._ns % 10**9)))

    def pause(self) -> None:
        self._running.clear()

    def run(self) -> None:
        self._running.set()

    def close(self, node) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        node.destroy_publisher(self._pub)


@pytest.fixture
def sim_clock(session):
    c = SimClock(session.node)
    yield c
    c.close(session.node)


class Diagnostics:
    """The newest status of the driver's execution on /diagnostics (published at 1 Hz)."""

    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray
        self.lock = threading.Lock()
        self.status = None
        self.sub = node.create_subscription(DiagnosticArray, "/diagnostics", self._on, 10)

    def _on(self, msg) -> None:
        for status in msg.status:
            if status.name == "palm_driver: execution":
                with self.lock:
                    self.status = status

    def now(self) -> tuple[bytes, str, dict[str, str]] | None:
        """(level, message, values) of the newest status, or None before the first."""
        with self.lock:
            s = self.status
        return None if s is None else (s.level, s.message, {kv.key: kv.value for kv in s.values})


def wait_until_quiet(device, quiet_s: float, within_s: float) -> int:
    """Until no setpoint has arrived for `quiet_s`; the count then."""
    deadline = time.monotonic() + within_s
    while True:
        count = device.count()
        time.sleep(quiet_s)
        if device.count() == count:
            return count
        assert time.monotonic() < deadline, f"setpoints still arriving {within_s:g} s after the clock stopped"


def start_pose(plan_steps) -> tuple[float, float]:
    return plan_steps[0].waypoints_hinge[0], plan_steps[0].waypoints_tilt[0]


@pytest.fixture
def device(session, plan_steps):
    d = FakeDevice(session.node, start_pose(plan_steps))
    yield d
    d.close(session.node)


@pytest.fixture
def driver(session, domain, start_node, msgs, device, request):
    """A driver node (extra -p arguments from the test's `driver_params` marker), its action client."""
    from rclpy.action import ActionClient
    marker = request.node.get_closest_marker("driver_params")
    extra = [a for p in (marker.args if marker else ()) for a in ("-p", p)]
    node = start_node([VENV_BIN / "palm-driver", "--ros-args", "--params-file", CONFIG / "driver.yaml", *extra],
                      domain, "driver-faults")
    client = ActionClient(session.node, msgs[0], EXECUTE_PLAN)
    assert client.wait_for_server(timeout_sec=20.0), node.describe()
    # a plan with no steps, until the driver answers it and has heard the fake device's joint
    # states (it checks them first): then the goal, its response and its result get through
    probe = confirm_goal_path(session, client, msgs[0].Goal(steps=[]),
                              ready=lambda result: "no recent /joint_states" not in result.message)
    assert not probe.success, probe
    yield node, client
    client.destroy()
    if node.alive:
        assert node.stop(signal.SIGINT) == 0, node.describe()
    assert "Traceback" not in node.output(), node.describe()


def send(session, client, msgs, steps, feedback: list):
    handle = session.result(client.send_goal_async(msgs[0].Goal(steps=steps),
                                                   feedback_callback=lambda m: feedback.append(m.feedback)),
                            timeout=20.0)
    assert handle.accepted
    return handle


def wait_for(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"{what} not within {timeout:g} s"
        time.sleep(0.02)


def assert_no_setpoint_follows(device, grace: float = 1.0, watch: float = 2.0) -> None:
    """No setpoint during `watch` s, after `grace` s for those already on their way."""
    time.sleep(grace)
    seen = device.count()
    time.sleep(watch)
    assert device.count() == seen, f"{device.count() - seen} setpoints after the abort"


def test_a_joint_state_far_from_the_setpoint_aborts_on_the_tracking_error(session, msgs, plan_steps, device,
                                                                           driver):
    node, client = driver
    device.follow()
    feedback: list = []
    handle = send(session, client, msgs, plan_steps, feedback)
    result = handle.get_result_async()
    wait_for(lambda: device.count() >= 50, 15.0, "50 setpoints of step 0")   # about 0.5 s of motion
    assert not result.done(), f"aborted while the device followed: {result.result().result.message}"
    hinge, tilt = device.last()
    assert _sense(plan_steps[0]) * math.degrees(tilt) > 2.0, "not yet moving: the test would show nothing"
    # a foreign joint state 20 deg off on the hinge, and the device no longer follows
    device.hold(hinge + math.radians(FAR_DEG), tilt)
    res = session.result(result, timeout=15.0).result
    assert not res.success
    assert res.message.startswith("step 0: tracking error"), res.message
    error = float(res.message.split("tracking error ")[1].split(" deg")[0])
    assert FAR_DEG - 5.0 < error < FAR_DEG + 5.0, res.message   # the foreign pose, not a lag of the device
    assert feedback == []
    assert_no_setpoint_follows(device)
    assert node.alive


def _observe(session, msgs, edge: int, palm: int):
    """Publish /palm/observed_state (a state of kind KIND_STATE) at 20 Hz until the stop event is set."""
    PalmState = msgs[1]
    pub = session.node.create_publisher(PalmState, "/palm/observed_state", 10)
    stop = threading.Event()
    msg = PalmState(edge=edge, palm=palm, normal=float(PENTAGON.normals[edge]), kind=PalmState.KIND_STATE)

    def run():
        while not stop.wait(0.05):
            pub.publish(msg)
    thread = threading.Thread(target=run, daemon=True)
    thread.start()

    def close():
        stop.set()
        thread.join(timeout=2.0)
        session.node.destroy_publisher(pub)
    return close


def _states(belief) -> set[tuple[int, int]]:
    return {(s.edge, s.palm) for s in belief}


def _sense(step) -> int:
    """The sign of the tilt during a step's motion: -1 for cw (beta falls), +1 for ccw."""
    return -1 if step.direction == step.CW else 1


def _leaving_at(plan_steps, k: int) -> tuple[int, int]:
    """A state of the pentagon in every belief before step k's and not in step k's."""
    states = [(e, palm) for palm in (0, 1) for e in PENTAGON.stable_edges]
    return next(s for s in states if s not in _states(plan_steps[k].belief)
                and all(s in _states(plan_steps[j].belief) for j in range(k)))


@pytest.mark.driver_params("monitor_observed:=true")
@pytest.mark.parametrize("aborted_after", [0, 1], ids=["after-step-0", "after-step-1"])
def test_monitor_observed_aborts_when_the_observed_state_is_not_in_the_belief(session, msgs, plan_steps, device,
                                                                              driver, aborted_after):
    """A state in no belief of step 0 (the half tilt leaves every edge on one palm): aborted after
    the first step. One in step 0's belief but not in step 1's: aborted after the second."""
    node, client = driver
    observed = _leaving_at(plan_steps, aborted_after)
    assert observed not in _states(plan_steps[aborted_after].belief)
    assert all(observed in _states(plan_steps[k].belief) for k in range(aborted_after))
    device.follow()
    close = _observe(session, msgs, *observed)
    try:
        # the driver refuses plans while it sees no publisher of /palm/observed_state
        wait_for(lambda: session.node.count_subscribers("/palm/observed_state") >= 1, 15.0,
                 "the driver's /palm/observed_state subscription")
        time.sleep(1.0)
        feedback: list = []
        handle = send(session, client, msgs, plan_steps, feedback)
        res = session.result(handle.get_result_async(), timeout=60.0).result
        assert not res.success
        palm = "left" if observed[1] == 0 else "right"
        assert res.message == (f"step {aborted_after}: observed {observed[0]}:{palm}, not in the predicted belief"), \
            res.message
        # the aborted step itself was done (feedback for it), the next one never began
        assert [f.step for f in feedback] == list(range(aborted_after + 1))
        assert _states(res.final_belief) == _states(plan_steps[aborted_after].belief)
        end = (plan_steps[aborted_after].waypoints_hinge[-1], plan_steps[aborted_after].waypoints_tilt[-1])
        assert all(abs(a - b) < 1e-6 for a, b in zip(device.last(), end)), (device.last(), end)
        assert_no_setpoint_follows(device)
        assert all(abs(a - b) < 1e-6 for a, b in zip(device.last(), end)), (device.last(), end)
    finally:
        close()
    assert node.alive


def test_palm_client_execute_exits_2_soon_after_the_driver_is_killed(session, domain, plan_steps, device, driver,
                                                                      tmp_path):
    """Before: palm-client waited for the result until --timeout (600 s by default). Now it sees
    the driver leave the graph (its discovery lease runs out, about 20 s) and ends with exit 2."""
    node, _ = driver
    plan_file = tmp_path / "plan.json"
    write_json_atomic(plan_file, plan_document(Planner(PENTAGON, load_planner_settings(CONFIG, 0.0, 0.0)).plan(GOAL)))
    device.follow()
    client = subprocess.Popen([str(VENV_BIN / "palm-client"), "execute", str(plan_file), "--wait", "15",
                               "--timeout", "600"], env=domain.env(), cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: device.count() >= 50 or client.poll() is not None, 60.0, "50 setpoints")
        assert client.poll() is None, client.communicate()
        node.kill()
        killed = time.monotonic()
        stdout, stderr = client.communicate(timeout=300)
    finally:
        if client.poll() is None:
            client.kill()
    waited = time.monotonic() - killed
    assert client.returncode == 2, (stdout, stderr)
    assert stderr == (f"palm-client: {EXECUTE_PLAN} went away during the execution: the result is unknown "
                      "(the device holds the last setpoint it got)\n")
    assert waited < 120.0, waited


@pytest.mark.driver_params("monitor_observed:=true")
def test_monitor_observed_without_an_observer_refuses_the_plan(session, msgs, plan_steps, device, driver):
    node, client = driver
    device.follow()
    res = session.result(send(session, client, msgs, plan_steps, []).get_result_async(), timeout=20.0).result
    assert not res.success
    assert res.message == "plan rejected: monitor_observed is on and nothing publishes /palm/observed_state"
    assert device.count() == 0
    assert node.alive


@pytest.mark.driver_params("use_sim_time:=true")
def test_estop_mid_step_stops_the_setpoints_within_one_control_cycle(session, msgs, plan_steps, sim_clock, device,
                                                                     driver):
    """The driver's control cycles run on the test's /clock, so the e-stop can arrive between two of
    them whatever the delivery delays: the clock is held, the setpoints already sent are waited
    out, the e-stop is published and /diagnostics awaited until it says the driver has it, then
    the clock runs on (2 s, 200 cycles): the goal ends with "e-stop" and at most one setpoint
    follows (the issue: none after the next cycle). Before that, holding and running the clock
    once without an e-stop shows that the clock is what paces the stream."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from std_msgs.msg import Bool
    node, client = driver
    diagnostics = Diagnostics(session.node)
    estop = session.node.create_publisher(Bool, "/palm/estop", 10)
    device.follow()
    handle = send(session, client, msgs, plan_steps, [])
    result = handle.get_result_async()
    wait_for(lambda: device.count() >= 50, 15.0, "50 setpoints of step 0")
    wait_for(lambda: (diagnostics.now() or (b"", ""))[1].startswith("executing step 0 of"), 5.0,
             "/diagnostics saying step 0 is executing")
    # the clock paces the stream: held, the setpoints stop; run again, they go on
    sim_clock.pause()
    held = wait_until_quiet(device, 0.5, 10.0)
    sim_clock.run()
    wait_for(lambda: device.count() >= held + 10, 5.0, "setpoints once the clock runs again")
    sim_clock.pause()
    before = wait_until_quiet(device, 0.5, 10.0)
    hinge, tilt = device.last()
    assert _sense(plan_steps[0]) * math.degrees(tilt) > 2.0, "not yet moving: the test would show nothing"
    assert not result.done(), f"the goal ended before the e-stop: {result.result().result.message}"
    try:
        estop.publish(Bool(data=True))
        # the driver has it (its 1 Hz wall-clock status says so) before the next control cycle
        wait_for(lambda: (diagnostics.now() or (b"", ""))[:2] == (DiagnosticStatus.ERROR, "e-stop engaged"), 5.0,
                 "/diagnostics saying e-stop engaged")
        sim_clock.run()
        res = session.result(result, timeout=15.0).result
        assert not res.success and res.message == "e-stop", res.message
        time.sleep(2.0)
        after = device.count() - before
        assert after <= 1, f"{after} setpoints after the e-stop, over 2 s of control cycles"
    finally:
        estop.publish(Bool(data=False))
    wait_for(lambda: (diagnostics.now() or (b"", ""))[:2] == (DiagnosticStatus.WARN, "idle"), 5.0,
             "/diagnostics saying idle (warning: the last goal aborted) after the release")
    assert diagnostics.now()[2]["last stop"] == "aborted: e-stop"
    assert node.alive
    session.node.destroy_publisher(estop)
    session.node.destroy_subscription(diagnostics.sub)
