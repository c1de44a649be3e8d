"""The planner node as a real process (CONTRACT section 5): it serves /palm_planner/plan_homing
with the library's plans, answers every bad request with success = false and goes on serving,
answers short requests while a long one plans, takes --params-file, and exits 0 on SIGINT and
SIGTERM, even in the middle of a request; palm-client plan from the command line."""
from __future__ import annotations

import json
import math
import signal
import subprocess
import time
from types import SimpleNamespace as NS

import pytest

from ros_helpers import ROOT, VENV_BIN, lease_domain

from palm_planner.config import load_planner_settings
from palm_planner.part_io import load_part
from palm_planner.plan_io import plan_document
from palm_planner.planning import Planner
from palm_planner.ros_convert import PLAN_HOMING, MessageTypes, homing_request, part_from_request

pytestmark = pytest.mark.e2e

CONFIG = ROOT / "config"
PENTAGON_FILE = CONFIG / "parts" / "pentagon.yaml"
PENTAGON = load_part(PENTAGON_FILE)
PENTAGON_M = part_from_request(homing_request(PENTAGON, 0, None, None, MessageTypes(NS, NS, NS, NS)))
NODE = VENV_BIN / "palm-planner-node"
CLIENT = VENV_BIN / "palm-client"


def planner_command(*ros_args: str) -> list:
    return [NODE, "--ros-args", "--params-file", CONFIG / "planner.yaml", *ros_args]


@pytest.fixture(scope="module")
def planner(ros, ros_domain, start_node, PlanHoming):
    """The planner node with config/planner.yaml, serving for the whole module."""
    node = start_node(planner_command(), ros_domain, "planner")
    ros.wait_for_service(PlanHoming, PLAN_HOMING, process=node)
    yield node
    assert node.stop(signal.SIGINT) == 0
    assert "Traceback" not in node.output()


def plan(ros, PlanHoming, request, timeout: float = 60.0):
    return ros.call(PlanHoming, PLAN_HOMING, request, timeout)


def library_document(goal: int, mu: tuple[float, float], initial=None) -> dict:
    """What the library plans for the part the node gets (the pentagon in metres)."""
    return plan_document(Planner(PENTAGON_M, load_planner_settings(CONFIG, *mu)).plan(goal, initial))


def test_node_and_service_names(ros, planner, PlanHoming):
    # node names travel on their own discovery topic: they may show up after the service does
    deadline = time.monotonic() + 15.0
    while "palm_planner" not in ros.node.get_node_names() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert "palm_planner" in ros.node.get_node_names()
    services = dict(ros.node.get_service_names_and_types())
    assert services[PLAN_HOMING] == ["palm_interfaces/srv/PlanHoming"]


@pytest.mark.parametrize("goal, initial", [(9, None), (0, None), (4, [6, 2])])
def test_plan_is_the_librarys(ros, planner, PlanHoming, types, goal, initial):
    response = plan(ros, PlanHoming, homing_request(PENTAGON, goal, initial, (0.0, 0.0), types))
    assert response.success and response.status == PlanHoming.Response.STATUS_PLANNED, response.message
    doc = json.loads(response.plan_json)
    assert doc == library_document(goal, (0.0, 0.0), initial)
    assert len(response.steps) == len(doc["steps"]) > 0
    for msg, step in zip(response.steps, doc["steps"]):
        assert msg.direction == (msg.CW if step["direction"] == "cw" else msg.CCW)
        assert msg.phi == pytest.approx(math.radians(step["phi_deg"]), abs=1e-12)
        assert list(msg.waypoints_hinge) == [math.radians(p) for p, _ in step["waypoints"]]
        assert list(msg.waypoints_tilt) == [math.radians(b) for _, b in step["waypoints"]]
        assert [(s.edge, s.palm) for s in msg.belief] == [(b["edge"], ("left", "right").index(b["palm"]))
                                                          for b in step["belief"]]
        for s in msg.belief:
            assert s.normal == pytest.approx(float(PENTAGON.normals[s.edge]), abs=1e-12)
    last = response.steps[-1].belief
    assert [(s.edge, s.palm) for s in last] == [(goal % 5, goal // 5)]


def _bad_requests(types):
    P = types.point
    return {
        "empty outline": (dict(vertices=[]), "fewer than 3 points"),
        "self-intersecting": (dict(vertices=[P(x=0.0, y=0.0), P(x=0.05, y=0.05), P(x=0.05, y=0.0),
                                             P(x=0.0, y=0.05)]), "self-intersecting"),
        "NaN vertex": (dict(vertices=[P(x=0.0, y=0.0), P(x=math.nan, y=0.0), P(x=0.0, y=0.05)]),
                       "not a finite number"),
        "goal not a state": (dict(goal=types.state(edge=5, palm=0)), "goal edge 5 is not an edge"),
        "goal on no palm": (dict(goal=types.state(edge=1, palm=2)), "must be LEFT (0) or RIGHT (1)"),
        "goal normal": (dict(goal=types.state(edge=1, palm=0, normal=2.0)), "does not match edge 1"),
        "mu_min > mu_max": (dict(mu_min=0.2, mu_max=0.1), "mu_min (0.2) is greater than mu_max (0.1)"),
        "mu_max >= 1": (dict(mu_max=1.5), "must be below 1"),
        "NaN friction": (dict(mu_min=math.nan), "mu_min must be a finite number"),
        "initial state that cannot rest": (dict(initial=[types.state(edge=3, palm=0)]), "cannot rest"),
    }


def test_bad_requests_answer_false_and_the_node_keeps_serving(ros, planner, PlanHoming, types):
    for case, (changes, words) in _bad_requests(types).items():
        request = homing_request(PENTAGON, 9, None, (0.0, 0.0), types)
        for k, v in changes.items():
            setattr(request, k, v)
        response = plan(ros, PlanHoming, request)
        assert not response.success, case
        assert response.status == PlanHoming.Response.STATUS_BAD_REQUEST, case
        assert words in response.message and "\n" not in response.message, (case, response.message)
        assert response.plan_json == "" and len(response.steps) == 0
    assert planner.alive
    response = plan(ros, PlanHoming, homing_request(PENTAGON, 9, None, (0.0, 0.0), types))
    assert response.success


def test_short_requests_are_answered_while_a_long_one_plans(ros, planner, PlanHoming, types):
    """Friction 0.6-0.65 takes seconds (a new motion library, then an exhaustive search) and has
    no plan for the pentagon; frictionless requests sent after it are answered before it."""
    long = ros.call_async(PlanHoming, PLAN_HOMING, homing_request(PENTAGON, 9, None, (0.6, 0.65), types))
    time.sleep(0.5)
    shorts = [ros.call_async(PlanHoming, PLAN_HOMING, homing_request(PENTAGON, g, None, (0.0, 0.0), types))
              for g in PENTAGON.stable_edges + [5 + e for e in PENTAGON.stable_edges]]
    for g, f in zip(PENTAGON.stable_edges + [5 + e for e in PENTAGON.stable_edges], shorts):
        response = ros.result(f, timeout=120)   # the order, not the time, is the point
        assert response.success, response.message
        assert json.loads(response.plan_json)["steps"] == library_document(g, (0.0, 0.0))["steps"]
    assert not long.done(), "the long request finished first: the test shows nothing"
    response = ros.result(long, timeout=120)
    assert response.status == PlanHoming.Response.STATUS_NO_PLAN and not response.success
    doc = json.loads(response.plan_json)
    assert doc["steps"] is None and doc["reason"] in response.message
    assert (doc["model"]["mu_min"], doc["model"]["mu_max"]) == (0.6, 0.65)


def _client(domain, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(CLIENT), "plan", str(PENTAGON_FILE), *args], env=domain.env(), cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def test_client_writes_what_palm_plan_writes(ros_domain, planner, tmp_path):
    out, expected = tmp_path / "plan.json", tmp_path / "expected.json"
    run = _client(ros_domain, "--goal", "4:right", "--mu-min", "0", "--mu-max", "0", "--out", str(out))
    assert run.returncode == 0, run.stderr
    assert "goal 4:right" in run.stdout
    subprocess.run([str(VENV_BIN / "palm-plan"), str(PENTAGON_FILE), "--goal", "4:right", "--mu-min", "0",
                    "--mu-max", "0", "--out", str(expected)], cwd=ROOT, check=True, capture_output=True)
    assert json.loads(out.read_text()) == json.loads(expected.read_text())


def test_client_exit_statuses(ros_domain, planner, tmp_path):
    out = tmp_path / "plan.json"
    no_plan = _client(ros_domain, "--goal", "4:right", "--mu-min", "0.6", "--mu-max", "0.65", "--out", str(out))
    assert no_plan.returncode == 1, no_plan.stderr
    assert json.loads(out.read_text())["steps"] is None
    bad = _client(ros_domain, "--goal", "4:right", "--mu-min", "0.3", "--mu-max", "0.1", "--out", str(tmp_path / "x"))
    assert bad.returncode == 2
    assert bad.stderr == "palm-client: request: mu_min (0.3) is greater than mu_max (0.1)\n"
    assert not (tmp_path / "x").exists()
    usage = _client(ros_domain, "--goal", "7:left")
    assert usage.returncode == 2 and usage.stderr.count("\n") == 1 and "edges 0..4" in usage.stderr


def test_client_without_a_planner_exits_2(tmp_path):
    empty = lease_domain(tmp_path)
    try:
        run = _client(empty, "--goal", "4:right", "--wait", "1")
    finally:
        empty.release()
    assert run.returncode == 2
    assert run.stderr == f"palm-client: no service {PLAN_HOMING} after 1 s (is the node running, with the same ROS_DOMAIN_ID?)\n"


def test_params_file_and_bad_parameters(start_node, tmp_path, PlanHoming, types):
    """A node in a domain of its own, with its limits from a parameter file; bad parameters
    stop it at once with exit status 2 and one line."""
    from ros_helpers import RosSession

    params = tmp_path / "narrow.yaml"
    params.write_text("palm_planner:\n  ros__parameters:\n    mu_max: 0\n    phi_min_deg: 89.0\n"
                      "    phi_max_deg: 91\n    start_pose:\n      phi_deg: 90.0\n")
    domain = lease_domain(tmp_path / "log")
    session = RosSession(domain, "palm_test_params")
    try:
        node = start_node([NODE, "--ros-args", "--params-file", params], domain, "planner-narrow")
        session.wait_for_service(PlanHoming, PLAN_HOMING, process=node)
        response = session.call(PlanHoming, PLAN_HOMING, homing_request(PENTAGON, 9, None, None, types))
        assert response.status == PlanHoming.Response.STATUS_NO_PLAN, response.message
        model = json.loads(response.plan_json)["model"]
        assert (model["mu_max"], model["phi_min_deg"], model["phi_max_deg"]) == (0.0, 89.0, 91.0)
        assert node.stop(signal.SIGTERM) == 0
    finally:
        session.close()
        start_node.kill_in(domain)
        domain.release()
    bad = subprocess.run([str(NODE), "--ros-args", "-p", "phi_resolution_deg:=0.0"], env=domain.env(), cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines()[-1] == "palm-planner-node: parameter: phi_resolution_deg must be positive"
    bad = subprocess.run([str(NODE), "--ros-args", "-p", "max_builds:=0"], env=domain.env(), cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines()[-1] == "palm-planner-node: parameter: max_builds must be a positive integer, got 0"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_in_the_middle_of_a_request_exits_0(start_node, tmp_path, PlanHoming, types, sig):
    from ros_helpers import RosSession

    domain = lease_domain(tmp_path / "log")
    session = RosSession(domain, "palm_test_signal")
    try:
        node = start_node(planner_command(), domain, f"planner-{sig.name}")
        session.wait_for_service(PlanHoming, PLAN_HOMING, process=node)
        pending = session.call_async(PlanHoming, PLAN_HOMING, homing_request(PENTAGON, 9, None, None, types))
        time.sleep(1.0)
        assert not pending.done()
        started = time.monotonic()
        assert node.stop(sig, timeout=10) == 0
        assert time.monotonic() - started < 5
    finally:
        session.close()
        start_node.kill_in(domain)
        domain.release()
    output = node.output()
    assert "Traceback" not in output and "stopping with 1 request(s) unanswered" in output
