"""palm_driver.client sends again what seems lost (Fast DDS drops a request the server's reader
has not matched yet, and a response sent before the server has discovered the client's
response reader):

- call_service: a server that never answers the first request but answers the second at once
  is answered within about RESEND_S, not after the call's timeout;
- execute_steps: a lost goal request, goal response or result response (a client class that
  loses them) still gets the goal run exactly once and its result back; a goal the server
  rejects is rejected at once (no copy sent)."""
from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

from ros_helpers import quiet_domain

from palm_driver import client as palm_client

pytestmark = pytest.mark.e2e


def test_a_request_left_unanswered_is_sent_again(tmp_path, monkeypatch):
    import rclpy
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from palm_interfaces.srv import ResetPart

    with quiet_domain(tmp_path / "log", "palm_test_resend") as (lease, _):
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=lease.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        server = rclpy.create_node("palm_test_lossy_server", context=context)
        requests, hang = [], threading.Event()

        def answer(request, response):
            requests.append(request.seed)
            if len(requests) == 1:
                hang.wait(60.0)          # the first answer never comes in time: as if lost
            response.success, response.message = True, f"answer {len(requests)}"
            return response

        server.create_service(ResetPart, "/palm_test/reset", answer, callback_group=ReentrantCallbackGroup())
        executor = MultiThreadedExecutor(num_threads=2, context=context)
        executor.add_node(server)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        try:
            monkeypatch.setenv("ROS_DOMAIN_ID", str(lease.domain_id))
            with palm_client.ros_node([], "palm_test_client") as node:   # as palm-client has its own
                started = time.monotonic()
                response = palm_client.call_service(node, ResetPart, "/palm_test/reset",
                                                    ResetPart.Request(random_drop=True, seed=7), wait=15.0, timeout=45.0)
                elapsed = time.monotonic() - started
        finally:
            hang.set()
            time.sleep(0.5)              # the first answer, now given, goes out before the server is destroyed
            executor.shutdown(timeout_sec=5.0)
            server.destroy_node()
            rclpy.try_shutdown(context=context)
            spinner.join(timeout=5.0)
        assert response.success and response.message == "answer 2"
        assert requests == [7, 7]
        assert palm_client.RESEND_S <= elapsed < palm_client.RESEND_S + 10.0, elapsed


def _lossy_client(losses: set[str]):
    """An ActionClient class that loses what `losses` names, once each: the first goal request
    ("request": never sent, its future never done), the first goal response ("response") or the
    first result response ("result"), as Fast DDS does before discovery has finished."""
    from rclpy.action import ActionClient
    from rclpy.task import Future

    class LossyActionClient(ActionClient):
        lost: list[str] = []

        def send_goal_async(self, goal, feedback_callback=None, goal_uuid=None):
            if "request" in losses and "request" not in self.lost:
                self.lost.append("request")
                return Future()
            return super().send_goal_async(goal, feedback_callback=feedback_callback, goal_uuid=goal_uuid)

        async def execute(self, taken_data):
            for kind, what in (("goal", "response"), ("result", "result")):
                if kind in taken_data and what in losses and what not in self.lost:
                    self.lost.append(what)
                    taken_data = {k: v for k, v in taken_data.items() if k != kind}
            await super().execute(taken_data)

    return LossyActionClient


@contextmanager
def _execute_plan_server(tmp_path, monkeypatch, execute, goal_callback=None) -> Iterator[None]:
    """An ExecutePlan action server under the driver's name, in the test process, in a quiet domain
    that palm_client's nodes join (ROS_DOMAIN_ID)."""
    import rclpy
    from rclpy.action import ActionServer
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from palm_interfaces.action import ExecutePlan

    with quiet_domain(tmp_path / "log", "palm_test_action") as (lease, _):
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=lease.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("palm_driver", context=context)
        server = ActionServer(node, ExecutePlan, palm_client.EXECUTE_PLAN, execute,
                              **({"goal_callback": goal_callback} if goal_callback else {}))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        monkeypatch.setenv("ROS_DOMAIN_ID", str(lease.domain_id))
        try:
            yield
        finally:
            executor.shutdown(timeout_sec=5.0)
            server.destroy()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
            spinner.join(timeout=5.0)


@pytest.mark.parametrize("losses, least_s", [
    ({"request"}, palm_client.GOAL_RESEND_S),
    ({"response"}, 0.0),
    ({"result"}, palm_client.RESULT_GRACE_S),
    ({"response", "result"}, palm_client.RESULT_GRACE_S),
], ids=["request", "response", "result", "response-and-result"])
def test_an_execution_survives_a_lost_goal_request_response_or_result(tmp_path, monkeypatch, losses, least_s):
    """Against an action server in the test that runs each goal at once: the goal runs exactly
    once and its result comes back, later by about the wait the lost message costs."""
    from palm_interfaces.action import ExecutePlan

    runs: list[bytes] = []

    def run(goal_handle):
        runs.append(bytes(goal_handle.goal_id.uuid))
        goal_handle.succeed()
        return ExecutePlan.Result(success=True, message=f"run {len(runs)}")

    lossy = _lossy_client(losses)
    monkeypatch.setattr(palm_client, "ActionClient", lossy)
    with _execute_plan_server(tmp_path, monkeypatch, run):
        with palm_client.ros_node([], "palm_test_client") as client_node:
            started = time.monotonic()
            result = palm_client.execute_steps(client_node, [], lambda fb: None, wait=20.0, timeout=30.0)
            elapsed = time.monotonic() - started
    assert sorted(lossy.lost) == sorted(losses)
    assert (result.success, result.message) == (True, "run 1")
    assert len(runs) == 1
    assert least_s <= elapsed < least_s + 15.0, elapsed


def test_a_goal_the_driver_rejects_is_rejected_at_once(tmp_path, monkeypatch):
    """The first copy's refusal is the goal's: no copy follows, and --wait is not waited out."""
    from rclpy.action import GoalResponse

    from palm_interfaces.action import ExecutePlan

    asked: list[int] = []

    def refuse(_request):
        asked.append(1)
        return GoalResponse.REJECT

    with _execute_plan_server(tmp_path, monkeypatch, lambda h: ExecutePlan.Result(), goal_callback=refuse):
        with palm_client.ros_node([], "palm_test_client") as client_node:
            started = time.monotonic()
            with pytest.raises(palm_client.ServiceError, match="rejected the goal"):
                palm_client.execute_steps(client_node, [], lambda fb: None, wait=20.0, timeout=30.0)
            elapsed = time.monotonic() - started
    assert asked == [1]
    assert elapsed < 10.0, elapsed        # discovery included; the wait was 20 s
