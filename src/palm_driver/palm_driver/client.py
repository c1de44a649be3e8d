"""`palm-client`: the node suite's service (and later action) from the command line, as
`ros2 service call` would be used (the ros2 command line is not available from PyPI).

    palm-client plan PART.yaml --goal EDGE:PALM [--initial unknown|EDGE:PALM[,...]]
                [--mu-min X --mu-max X] [--out PLAN.json] [--wait S] [--timeout S] [--ros-args ...]

Exit status (CONTRACT section 4): 0 done, 1 no plan exists (the plan file is still written),
2 bad input or usage, or no answer from the service (one line on stderr, nothing written).
Each subcommand is a parser (`add_*`) and a `run_*(args, ros_args)` function.
"""
from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from palm_interfaces.srv import PlanHoming
from palm_planner.cli import parse_state, summary
from palm_planner.errors import PalmInputError
from palm_planner.part_io import load_part
from palm_planner.plan_io import plan_document, plan_from_document, write_json_atomic
from palm_planner.ros_convert import PLAN_HOMING, homing_request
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


def call_service(node: Any, srv_type: Any, name: str, request: Any, wait: float, timeout: float) -> Any:
    """The response to one service call; ServiceError when there is none in time."""
    client = node.create_client(srv_type, name)
    if not client.wait_for_service(timeout_sec=wait):
        raise ServiceError(f"no service {name} after {wait:g} s (is the node running, "
                           "with the same ROS_DOMAIN_ID?)")
    future = client.call_async(request)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    executor.spin_until_future_complete(future, timeout_sec=timeout)
    executor.shutdown()
    if not future.done():
        raise ServiceError(f"{name} did not answer within {timeout:g} s")
    if future.exception() is not None:
        raise ServiceError(f"{name} failed: {future.exception()}")
    return future.result()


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
    plan = replace(plan, part=part)
    doc = plan_document(plan)
    if args.out:
        write_json_atomic(args.out, doc)
        print(summary(plan))
    else:
        json.dump(doc, sys.stdout, indent=1)
        sys.stdout.write("\n")
        print(summary(plan), file=sys.stderr)
    return 0 if response.status == planned else 1


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="palm-client", description="Use the two-palm parts orienter's ROS 2 nodes from the "
                "command line. Arguments after --ros-args go to ROS (remapping, ...).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    add_plan(sub)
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
