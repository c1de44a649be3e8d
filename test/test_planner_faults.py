"""Fault tests of the planner node as a real process (issue 6): a storm of 20 concurrent requests
is answered with the library's plans; after a planner killed in the middle of a request is
restarted, a client that waited for the service and sends again gets its answer; a request over
the node's search_time_budget_s is answered success = false, "timed out ...", and the node goes
on serving; palm-client sends its request again to a planner restarted while it waits, and ends
with exit status 2 soon after a planner goes away for good (not after --timeout)."""
from __future__ import annotations

import contextlib
import json
import signal
import subprocess
import time
from types import SimpleNamespace as NS

import pytest

from ros_helpers import ROOT, VENV_BIN, quiet_domain

from palm_planner.config import load_planner_settings
from palm_planner.part_io import load_part
from palm_planner.plan_io import plan_document
from palm_planner.planning import Planner
from palm_planner.ros_convert import PLAN_HOMING, MessageTypes, homing_request, part_from_request

pytestmark = pytest.mark.e2e

CONFIG = ROOT / "config"
PENTAGON = load_part(CONFIG / "parts" / "pentagon.yaml")
PENTAGON_M = part_from_request(homing_request(PENTAGON, 0, None, None, MessageTypes(NS, NS, NS, NS)))
COMMAND = [VENV_BIN / "palm-planner-node", "--ros-args", "--params-file", CONFIG / "planner.yaml"]
GOAL_SLOW = 2                # 2:left
GOALS = PENTAGON.stable_edges + [5 + e for e in PENTAGON.stable_edges]


def _library_steps() -> dict[int, list]:
    planner = Planner(PENTAGON_M, load_planner_settings(CONFIG, 0.0, 0.0))
    return {g: plan_document(planner.plan(g))["steps"] for g in GOALS}


def test_twenty_concurrent_requests_are_all_answered_with_the_librarys_plans(ros, ros_domain, start_node,
                                                                            PlanHoming, types):
    """20 clients (as 20 processes would be) with the services' default QoS, one request each,
    all sent at once: the node queues them (its request queue is deeper than the default 10).
    Fast DDS loses a response that the node sends before its response writer has matched the
    client's reader: a service's request and response topics are discovered independently, and
    40 new endpoints take seconds on a loaded machine (a fresh-clone run lost 7 of 20 with 2 s of
    settling, the planner's log showing every answer). So the clients settle for 5 s, and the
    requests unanswered after 15 s (each answer takes milliseconds) are sent again, up to 3
    times."""
    node = start_node(COMMAND, ros_domain, "planner-storm")
    ros.wait_for_service(PlanHoming, PLAN_HOMING, process=node)
    expected = _library_steps()
    goals = [GOALS[k % len(GOALS)] for k in range(20)]
    clients = [ros.node.create_client(PlanHoming, PLAN_HOMING) for _ in goals]
    for c in clients:
        assert c.wait_for_service(timeout_sec=30)
    time.sleep(5.0)    # wait_for_service sees the request side; the node must discover the response side too
    requests = [homing_request(PENTAGON, g, None, (0.0, 0.0), types) for g in goals]
    futures = [c.call_async(r) for c, r in zip(clients, requests)]
    responses: dict[int, object] = {}
    for attempt in range(4):
        for k, (c, r) in enumerate(zip(clients, requests)):
            if attempt and k not in responses:    # every unanswered request sent again, together
                c.remove_pending_request(futures[k])
                futures[k] = c.call_async(r)
        deadline = time.monotonic() + 15.0
        for k, f in enumerate(futures):
            if k not in responses:
                try:
                    responses[k] = ros.result(f, max(deadline - time.monotonic(), 0.01))
                except AssertionError:
                    pass
    assert len(responses) == len(goals), f"{len(goals) - len(responses)} of {len(goals)} unanswered after 4 sends"
    for k, g in enumerate(goals):
        response = responses[k]
        assert response.success, response.message
        assert json.loads(response.plan_json)["steps"] == expected[g]
    for c in clients:
        ros.node.destroy_client(c)
    assert node.stop(signal.SIGINT) == 0
    assert "Traceback" not in node.output()


def test_client_waiting_through_a_planner_restart_gets_an_answer(ros, ros_domain, start_node, PlanHoming, types):
    """SIGKILL during a request of several seconds (friction 0.6-0.65, a new motion library).
    The request in flight is answered by the new process in some runs and lost in others, and
    wait_for_service may still see the killed process (until its discovery lease runs out), so
    a request sent at once can be lost too: the client sends again after 20 s without an answer
    (the request takes about 4 s) and is answered by the new process."""
    request = homing_request(PENTAGON, 9, None, (0.6, 0.65), types)
    first = start_node(COMMAND, ros_domain, "planner-first")
    ros.wait_for_service(PlanHoming, PLAN_HOMING, process=first)
    in_flight = ros.call_async(PlanHoming, PLAN_HOMING, request)
    time.sleep(1.0)
    assert not in_flight.done(), "the request was answered before the kill: the test shows nothing"
    first.kill()
    second = start_node(COMMAND, ros_domain, "planner-second")
    try:
        ros.wait_for_service(PlanHoming, PLAN_HOMING, timeout=30, process=second)
        response = ros.call(PlanHoming, PLAN_HOMING, request, timeout=80.0, resend_s=20.0)
        assert response.status == PlanHoming.Response.STATUS_NO_PLAN and not response.success, response.message
        model = json.loads(response.plan_json)["model"]
        assert (model["mu_min"], model["mu_max"]) == (0.6, 0.65)
    finally:
        assert second.stop(signal.SIGINT) == 0


def test_a_request_over_the_time_budget_is_answered_timed_out(start_node, tmp_path, PlanHoming, types):
    """search_time_budget_s 0.3 s; the pentagon at friction 0-0.2 to 2:left takes a motion
    library of 1.2-3 s and a first search of 0.8 s or more (measured in the library on a fast
    machine, 2026-12-24: with a budget of 1 s that search's greedy fallback found a 14-step plan
    there, with 0.5 s and less it ran out). The first request is answered at its budget while the
    library is still being built: FAILED, "timed out before searching". The build goes on; asked
    again, the node answers each time within its budget (plus the time to answer), and once the
    library is cached the request runs out in the search: NO_PLAN, "timed out after"."""
    with quiet_domain(tmp_path / "log", "palm_test_budget") as (lease, session):
        try:
            node = start_node([*COMMAND, "-p", "search_time_budget_s:=0.3"], lease, "planner-budget")
            session.wait_for_service(PlanHoming, PLAN_HOMING, process=node)
            request = homing_request(PENTAGON, GOAL_SLOW, None, (0.0, 0.2), types)
            asked = time.monotonic()
            first = session.call(PlanHoming, PLAN_HOMING, request, timeout=120.0)
            first_s = time.monotonic() - asked
            assert not first.success
            assert first.message.startswith("timed out before searching for a plan to 2:left: motion library "
                                            "still being built after 0."), first.message
            assert first.status == PlanHoming.Response.STATUS_FAILED, first.message
            assert first_s < 10.0, first_s      # not the whole build (or a lost response's resend)
            again = first
            deadline = time.monotonic() + 120.0
            while again.message.startswith("timed out before searching") and time.monotonic() < deadline:
                asked = time.monotonic()
                again = session.call(PlanHoming, PLAN_HOMING, request, timeout=120.0)
                assert time.monotonic() - asked < 10.0, again.message
            assert not again.success
            assert again.message.startswith("timed out after"), again.message
            assert "time budget 0.3 s per request" in again.message, again.message
            assert again.status == PlanHoming.Response.STATUS_NO_PLAN, again.message
            assert json.loads(again.plan_json)["steps"] is None
            assert node.stop(signal.SIGINT) == 0, node.describe()
            assert "Traceback" not in node.output()
        finally:
            start_node.kill_in(lease)


SLOW = ["--goal", "2:left", "--mu-min", "0", "--mu-max", "0.2"]    # 1.2-3 s of motion library, 0.8 s or more of search


@contextlib.contextmanager
def _palm_client(lease, out, *args: str):
    """palm-client as a process, killed on the way out if it still runs (a failed assertion
    would otherwise leave it waiting for a planner, up to its --timeout)."""
    client = subprocess.Popen([str(VENV_BIN / "palm-client"), "plan", str(CONFIG / "parts" / "pentagon.yaml"), *SLOW,
                               "--out", str(out), *args], env=lease.env(), cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        yield client
    finally:
        if client.poll() is None:
            client.kill()
            client.communicate()


def _kill_mid_request(planner, client: subprocess.Popen) -> None:
    """Kill the planner once it has logged the client's request as received (the request takes
    2 s or more, so it is in flight). Killing it at a fixed time after the client's node showed up
    sometimes came before the request was sent (CI, 2026-12-21): the client then waited for a
    service, a different path with a different message."""
    deadline = time.monotonic() + 60.0
    while "plan_homing: request received" not in planner.output():
        assert time.monotonic() < deadline, "the planner did not log the request" + planner.describe()
        assert client.poll() is None, client.communicate()
        time.sleep(0.05)
    assert client.poll() is None, client.communicate()
    planner.kill()


def test_palm_client_sends_again_to_a_restarted_planner(start_node, tmp_path):
    """Before: the request in flight was lost with the killed planner and palm-client gave up
    after --timeout. Now it sends again when a new planner appears (or when the killed one has
    left the graph and one is back) and writes the new planner's plan."""
    from palm_interfaces.srv import PlanHoming
    out = tmp_path / "plan.json"
    with quiet_domain(tmp_path / "log", "palm_test_client_restart") as (lease, session):
        try:
            first = start_node(COMMAND, lease, "planner-client-first")
            session.wait_for_service(PlanHoming, PLAN_HOMING, process=first)
            with _palm_client(lease, out, "--wait", "30", "--timeout", "300") as client:
                _kill_mid_request(first, client)
                second = start_node(COMMAND, lease, "planner-client-second")
                stdout, stderr = client.communicate(timeout=300)
            assert client.returncode == 0, stderr
            assert "goal 2:left" in stdout
            doc = json.loads(out.read_text())
            assert doc["steps"] and doc["goal"]["edge"] == 2 and doc["goal"]["palm"] == "left"
            assert second.stop(signal.SIGINT) == 0, second.describe()
        finally:
            start_node.kill_in(lease)


def test_palm_client_exits_2_soon_after_the_planner_goes_away(start_node, tmp_path):
    """Killed and not restarted: the planner leaves the graph when its discovery lease runs out
    (about 20 s), palm-client waits --wait 5 s more for it and ends with exit status 2 and one
    line, long before its --timeout of 300 s."""
    from palm_interfaces.srv import PlanHoming
    out = tmp_path / "plan.json"
    with quiet_domain(tmp_path / "log", "palm_test_client_gone") as (lease, session):
        try:
            planner = start_node(COMMAND, lease, "planner-client-gone")
            session.wait_for_service(PlanHoming, PLAN_HOMING, process=planner)
            with _palm_client(lease, out, "--wait", "5", "--timeout", "300") as client:
                _kill_mid_request(planner, client)
                killed = time.monotonic()
                stdout, stderr = client.communicate(timeout=300)
                waited = time.monotonic() - killed
        finally:
            start_node.kill_in(lease)
        assert client.returncode == 2, (stdout, stderr)
        assert stderr == (f"palm-client: {PLAN_HOMING} went away with the request unanswered and was not back "
                          "within 5 s\n")
        assert waited < 120.0, waited
        assert not out.exists()
