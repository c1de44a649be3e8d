"""palm_driver.client.call_service sends a request again when its answer does not come (Fast
DDS drops a response sent before the server has discovered the client's response reader): a
server that never answers the first request but answers the second at once is answered
within about RESEND_S, not after the call's timeout."""
from __future__ import annotations

import threading
import time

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
