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
lost), within --timeout in all. An execute goal unanswered is sent again with the same goal id
(after 2 s, then 4 s more, ...) within --wait: the driver takes a goal id once, so the plan runs
once. A driver that leaves the graph during an execution ends the command at once (exit 2): its
goal is not sent again.
Each subcommand is a parser (`add_*`) and a `run_*(args, ros_args)` function.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any
from uuid import uuid4

import numpy as np
import rclpy
from action_msgs.msg import GoalStatus, GoalStatusArray
from rclpy.action import ActionClient
from rclpy.action.client import ClientGoalHandle
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_action_status_default
from unique_identifier_msgs.msg import UUID

from palm_interfaces.action import ExecutePlan
from palm_interfaces.srv import PlanHoming
from palm_planner.cli import parse_state, write_plan
from palm_planner.errors import OneLineParser, PalmInputError
from palm_planner.part_io import load_part
from palm_planner.plan_io import plan_document, plan_from_document, read_plan
from palm_planner.ros_convert import PLAN_HOMING, homing_request, pose_from_joints, step_msgs
from palm_planner.ros_types import message_types


class ServiceError(Exception):
    """The service did not answer, or answered with a failure: exit status 2."""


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
GOAL_RESEND_S = 2.0     # first wait before an unanswered goal is sent again (the same goal id; then twice as long)
RESULT_GRACE_S = 3.0    # how long a result may come after the driver lists its goal as ended
SPIN_S = 0.05
ENDED = (GoalStatus.STATUS_SUCCEEDED, GoalStatus.STATUS_CANCELED, GoalStatus.STATUS_ABORTED)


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
_REJECTED = f"{EXECUTE_PLAN} rejected the goal (is another plan executing?)"


class _GoalStatuses:
    """The driver's goal statuses by goal id, from its action's status topic (transient local:
    the newest list arrives however late this subscription matches)."""

    def __init__(self, node: Any):
        self.by_id: dict[bytes, int] = {}
        self.sub = node.create_subscription(GoalStatusArray, f"{EXECUTE_PLAN}/_action/status", self._on,
                                            qos_profile_action_status_default)

    def _on(self, msg: Any) -> None:
        for s in msg.status_list:
            self.by_id[bytes(s.goal_info.goal_id.uuid)] = s.status


def _send_goal(client: Any, executor: Any, statuses: _GoalStatuses, goal: Any, on_feedback: Any,
               wait: float) -> Any:
    """The driver's handle of `goal`, accepted; ServiceError when it is rejected or not answered
    within `wait`. Fast DDS drops a request the server's reader has not matched yet, and a
    response sent before the server has matched the client's reader (a test lost a goal
    response so, right after wait_for_server), so a goal unanswered after GOAL_RESEND_S (then
    twice that, ...) is sent again with the same goal id. An action server takes a goal id once,
    so the plan runs once whichever copy gets through; a later copy refused because an earlier
    one was accepted with its response lost is told by the driver's goal status, which then
    lists the id: the goal is followed from there."""
    goal_id = UUID(uuid=list(uuid4().bytes))
    key = bytes(goal_id.uuid)
    deadline = time.monotonic() + wait
    copies: list[Any] = []
    resend_in, resend_at = GOAL_RESEND_S, time.monotonic()
    refused_copy = False
    while True:
        now = time.monotonic()
        if now >= resend_at and not refused_copy:
            copies.append(client.send_goal_async(goal, feedback_callback=lambda msg: on_feedback(msg.feedback),
                                                 goal_uuid=goal_id))
            resend_at, resend_in = now + resend_in, 2 * resend_in
        executor.spin_once(timeout_sec=SPIN_S)
        for k, sent in enumerate(copies):
            if sent.done():
                if sent.result().accepted:
                    return sent.result()
                if k == 0:    # the first copy: a refusal of this goal, not of a copy of it
                    raise ServiceError(_REJECTED)
                refused_copy = True
        if key in statuses.by_id:
            return ClientGoalHandle(client, goal_id, ExecutePlan.Impl.SendGoalService.Response(accepted=True))
        if time.monotonic() > deadline:
            if refused_copy:
                raise ServiceError(_REJECTED)
            raise ServiceError(f"{EXECUTE_PLAN} did not answer the goal within {wait:g} s"
                               + (f" ({len(copies)} copies sent)" if len(copies) > 1 else ""))


def execute_steps(node: Any, steps: list[Any], on_feedback: Any, wait: float, timeout: float) -> Any:
    """Send the PlanStep messages to the driver's action and wait for the result (an
    ExecutePlan.Result; its `success` says whether the plan ran to the end). `on_feedback` gets
    each ExecutePlan.Feedback. ServiceError when the driver is not there, rejects the goal or
    does not finish within `timeout` (then the goal is canceled), or leaves the graph while the goal
    runs (killed: once its discovery lease runs out; the goal is not sent again). The goal is
    sent again while unanswered (`_send_goal`), and the result asked for again when the driver's
    status says the goal has ended and no result has come within RESULT_GRACE_S (a lost result)."""
    client = ActionClient(node, ExecutePlan, EXECUTE_PLAN)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    statuses = _GoalStatuses(node)
    try:
        if not client.wait_for_server(timeout_sec=wait):
            raise ServiceError(f"no action server {EXECUTE_PLAN} after {wait:g} s (is the driver running, "
                               "with the same ROS_DOMAIN_ID?)")
        handle = _send_goal(client, executor, statuses, ExecutePlan.Goal(steps=steps), on_feedback, wait)
        key = bytes(handle.goal_id.uuid)
        asked = [handle.get_result_async()]
        deadline = time.monotonic() + timeout
        ended_at = math.inf
        while not any(f.done() for f in asked) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=SPIN_S)
            now = time.monotonic()
            if statuses.by_id.get(key) in ENDED:
                ended_at = min(ended_at, now)
                if now - ended_at > RESULT_GRACE_S * len(asked):
                    asked.append(handle.get_result_async())
            elif not client.server_is_ready():
                # a goal is not sent again: the device has moved, the plan no longer starts where it is
                raise ServiceError(f"{EXECUTE_PLAN} went away during the execution: the result is unknown "
                                   "(the device holds the last setpoint it got)")
        done = next((f for f in asked if f.done()), None)
        if done is None:
            cancel = handle.cancel_goal_async()
            executor.spin_until_future_complete(cancel, timeout_sec=wait)
            raise ServiceError(f"{EXECUTE_PLAN} did not finish within {timeout:g} s: goal canceled")
        return done.result().result
    finally:
        node.destroy_subscription(statuses.sub)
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
    p = OneLineParser(prog="palm-client", description="Use the two-palm parts orienter's ROS 2 nodes from the "
                      "command line. Arguments after --ros-args go to ROS (remapping, ...).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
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
