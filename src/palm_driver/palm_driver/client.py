"""`palm-client`: the node suite's service and action from the command line, as
`ros2 service call` and `ros2 action send_goal` would be used (the ros2 command line is not
available from PyPI).

    palm-client plan PART.yaml --goal EDGE:PALM [--initial unknown|EDGE:PALM[,...]]
                [--mu-min X --mu-max X] [--out PLAN.json] [--wait S] [--timeout S] [--ros-args ...]
    palm-client execute PLAN.json [--wait S] [--timeout S] [--ros-args ...]

Exit status (CONTRACT section 4): plan: 0 done, 1 no plan exists (the plan file is still
written); execute: 0 the plan was executed, 1 the driver aborted it (or it was canceled); both:
2 bad input or usage, or no answer from the node (one line on stderr, nothing written).
--wait bounds each wait for the node to be there: at the start, and (plan) when the planner has
left the graph with a request unanswered; a plan request is sent again to a planner that comes
back (or replaces it), and when it is unanswered after 10 s and 20 s more (a response Fast DDS
lost), within --timeout in all. A driver that leaves the graph during an
execution ends the command at once (exit 2): its goal is not sent again.
Each subcommand is a parser (`add_*`) and a `run_*(args, ros_args)` function.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.action import ActionClient

from palm_interfaces.action import ExecutePlan
from palm_interfaces.srv import PlanHoming
from palm_planner.cli import parse_state, write_plan
from palm_planner.errors import PalmInputError
from palm_planner.part_io import load_part
from palm_planner.plan_io import plan_document, plan_from_document, read_plan
from palm_planner.ros_convert import PLAN_HOMING, homing_request, pose_from_joints, step_msgs
from palm_planner.ros_types import message_types


class ServiceError(Exception):
    """The service did not answer, or answered with a failure: exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        raise PalmInputError(f"usage: {message}")


def _seconds(value: str) -> float:
    try:
        v = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a number of seconds") from None
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"{value!r} must be a positive number of seconds")
    return v


def _friction(value: str) -> float:
    try:
        return float(value)   # the planner node checks the range and says what is wrong
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a number") from None


@contextmanager
def ros_node(ros_args: list[str], name: str = "palm_client") -> Iterator[Any]:
    """An rclpy context and node for one command, shut down however the command ends."""
    context = rclpy.Context()
    rclpy.init(args=["palm-client", *ros_args], context=context)
    node = rclpy.create_node(name, context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


POLL_S = 0.5      # how often a pending call looks at the graph for its server
RESEND_S = 10.0   # first wait before a request seemingly lost is sent again (each next wait twice as long)
RESENDS = 2       # ... at most this often: the planner holds a thread for each copy until it answers


def call_service(node: Any, srv_type: Any, name: str, request: Any, wait: float, timeout: float) -> Any:
    """The response to one service call; ServiceError when there is none in time.

    Waits up to `wait` s for the service. While the answer is pending, a server that leaves the
    graph (killed: once its discovery lease runs out) is waited for again, up to `wait` s, and
    the request sent again; so is a server that joins (a restarted node seen before the killed
    one has left). A request unanswered after RESEND_S, and again after twice that more, is
    sent again too (at most RESENDS times): Fast DDS drops a response sent before the server has
    discovered the client's response reader, which a client that sends right after
    wait_for_service meets on a loaded machine (the planner answers an equal request still in
    progress with that one's answer, so a slow plan is not planned twice). Only for idempotent
    requests (a plan request is; a reset with a seed is): the first answer counts. `timeout`
    bounds the whole call from the first request."""
    client = node.create_client(srv_type, name)
    if not client.wait_for_service(timeout_sec=wait):
        raise ServiceError(f"no service {name} after {wait:g} s (is the node running, "
                           "with the same ROS_DOMAIN_ID?)")
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + timeout
        future, servers, sent = client.call_async(request), node.count_services(name), 1
        resend_in, resend_at, resends = RESEND_S, time.monotonic() + RESEND_S, 0
        while not future.done():
            left = deadline - time.monotonic()
            if left <= 0:
                raise ServiceError(f"{name} did not answer within {timeout:g} s"
                                   + (f" ({sent} requests: sent again when unanswered or when its server went away or "
                                      "was replaced)" if sent > 1 else ""))
            executor.spin_until_future_complete(future, timeout_sec=min(POLL_S, left))
            if future.done():
                break
            now_servers = node.count_services(name)
            if now_servers == 0:
                if not client.wait_for_service(timeout_sec=min(wait, max(deadline - time.monotonic(), 0.01))):
                    raise ServiceError(f"{name} went away with the request unanswered and was not back "
                                       f"within {wait:g} s")
            elif now_servers <= servers:
                servers = now_servers
                if time.monotonic() < resend_at or resends >= RESENDS:
                    continue
                resends += 1
                resend_in *= 2
            client.remove_pending_request(future)
            future, servers, sent = client.call_async(request), node.count_services(name), sent + 1
            resend_at = time.monotonic() + resend_in
    finally:
        executor.shutdown()
    if future.exception() is not None:
        raise ServiceError(f"{name} failed: {future.exception()}")
    return future.result()


EXECUTE_PLAN = "/palm_driver/execute_plan"   # the driver node's action (CONTRACT section 5)


def execute_steps(node: Any, steps: list[Any], on_feedback: Any, wait: float, timeout: float) -> Any:
    """Send the PlanStep messages to the driver's action and wait for the result (an
    ExecutePlan.Result; its `success` says whether the plan ran to the end). `on_feedback` gets
    each ExecutePlan.Feedback. ServiceError when the driver is not there, rejects the goal or
    does not finish within `timeout` (then the goal is canceled), or leaves the graph while the goal
    runs (killed: once its discovery lease runs out; the goal is not sent again)."""
    client = ActionClient(node, ExecutePlan, EXECUTE_PLAN)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        if not client.wait_for_server(timeout_sec=wait):
            raise ServiceError(f"no action server {EXECUTE_PLAN} after {wait:g} s (is the driver running, "
                               "with the same ROS_DOMAIN_ID?)")
        sent = client.send_goal_async(ExecutePlan.Goal(steps=steps),
                                      feedback_callback=lambda msg: on_feedback(msg.feedback))
        executor.spin_until_future_complete(sent, timeout_sec=wait)
        if not sent.done():
            raise ServiceError(f"{EXECUTE_PLAN} did not answer the goal within {wait:g} s")
        handle = sent.result()
        if not handle.accepted:
            raise ServiceError(f"{EXECUTE_PLAN} rejected the goal (is another plan executing?)")
        done = handle.get_result_async()
        deadline = time.monotonic() + timeout
        while not done.done() and time.monotonic() < deadline:
            executor.spin_until_future_complete(done, timeout_sec=min(POLL_S, max(deadline - time.monotonic(), 0.0)))
            if not done.done() and not client.server_is_ready():
                # a goal is not sent again: the device has moved, the plan no longer starts where it is
                raise ServiceError(f"{EXECUTE_PLAN} went away during the execution: the result is unknown "
                                   "(the device holds the last setpoint it got)")
        if not done.done():
            cancel = handle.cancel_goal_async()
            executor.spin_until_future_complete(cancel, timeout_sec=wait)
            raise ServiceError(f"{EXECUTE_PLAN} did not finish within {timeout:g} s: goal canceled")
        return done.result().result
    finally:
        executor.shutdown()
        client.destroy()


def add_execute(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("execute", help="execute a plan file through the driver node's action")
    p.add_argument("plan", help="plan file (palm-plan/1 JSON, CONTRACT section 3)")
    p.add_argument("--wait", type=_seconds, default=10.0, help="how long to wait for the driver, s (default 10)")
    p.add_argument("--timeout", type=_seconds, default=600.0, help="how long the execution may take, s (default 600)")
    p.set_defaults(run=run_execute)


def state_text(state: Any) -> str:
    return f"{state.edge}:{'left' if state.palm == 0 else 'right'}"


def run_execute(args: argparse.Namespace, ros_args: list[str]) -> int:
    plan = read_plan(args.plan)
    if plan.steps is None:
        raise PalmInputError(f"{args.plan}: the file holds no plan (steps: null)")
    steps = step_msgs(plan.part, plan_document(plan)["steps"], message_types())

    def feedback(fb: Any) -> None:
        phi, beta = pose_from_joints(fb.hinge, fb.tilt)
        print(f"step {fb.step + 1}/{len(steps)} done at phi {phi:.1f} beta {beta:.1f} deg: predicted "
              f"{{{', '.join(state_text(s) for s in fb.belief)}}}", flush=True)

    with ros_node(ros_args) as node:
        result = execute_steps(node, steps, feedback, args.wait, args.timeout)
    final = ", ".join(state_text(s) for s in result.final_belief)
    print(f"{'done' if result.success else 'failed'}: {result.message}; final belief {{{final}}}")
    return 0 if result.success else 1


def add_plan(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="request a homing plan from the planner node")
    p.add_argument("part", help="part file (YAML, CONTRACT section 2)")
    p.add_argument("--goal", required=True, metavar="EDGE:PALM", help="the goal state")
    p.add_argument("--initial", default="unknown", metavar="unknown|EDGE:PALM[,EDGE:PALM...]",
                   help="initial belief (default: every state that can rest at the start pose)")
    p.add_argument("--mu-min", type=_friction, help="lowest friction the plan must work for (with --mu-max; "
                   "default: the node's parameters)")
    p.add_argument("--mu-max", type=_friction, help="highest friction the plan must work for (with --mu-min)")
    p.add_argument("--out", metavar="FILE", help="write the plan JSON here (default: stdout)")
    p.add_argument("--wait", type=_seconds, default=10.0, help="how long to wait for the service, s (default 10)")
    p.add_argument("--timeout", type=_seconds, default=300.0, help="how long to wait for the plan, s (default 300)")
    p.set_defaults(run=run_plan)


def run_plan(args: argparse.Namespace, ros_args: list[str]) -> int:
    if (args.mu_min is None) != (args.mu_max is None):
        raise PalmInputError("give --mu-min and --mu-max together, or neither (the node's friction range)")
    if args.out and not Path(args.out).resolve().parent.is_dir():
        raise PalmInputError(f"--out {args.out}: the directory does not exist")
    part = load_part(args.part)
    goal = parse_state(args.goal, part.edge_count)
    initial = None
    if args.initial.strip() != "unknown":
        initial = [parse_state(s, part.edge_count) for s in args.initial.split(",")]
    friction = None if args.mu_min is None else (args.mu_min, args.mu_max)
    request = homing_request(part, goal, initial, friction, message_types())
    with ros_node(ros_args) as node:
        response = call_service(node, PlanHoming, PLAN_HOMING, request, args.wait, args.timeout)
    planned, no_plan = PlanHoming.Response.STATUS_PLANNED, PlanHoming.Response.STATUS_NO_PLAN
    if response.status not in (planned, no_plan):
        raise ServiceError(response.message)
    plan = plan_from_document(json.loads(response.plan_json), PLAN_HOMING)
    if plan.part.edge_count != part.edge_count or not np.allclose(plan.part.hull, part.hull_m):
        raise ServiceError(f"{PLAN_HOMING} answered for a hull that is not the part file's")
    # the same plan, naming the part as its file does (units and all), as palm-plan writes it
    write_plan(replace(plan, part=part), args.out)
    return 0 if response.status == planned else 1


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="palm-client", description="Use the two-palm parts orienter's ROS 2 nodes from the "
                "command line. Arguments after --ros-args go to ROS (remapping, ...).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    add_plan(sub)
    add_execute(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    try:
        args = build_parser().parse_args(argv[:len(argv) - len(ros_args)])
        return args.run(args, ros_args)
    except (PalmInputError, ServiceError) as e:
        print(f"palm-client: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("palm-client: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
