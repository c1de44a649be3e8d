"""`palm-demo`: the suite end to end, what `make demo` runs.

    palm-demo [--part PART.yaml] [--goal EDGE:PALM] [--mu X] [--seeds 1,2,3] [--sim-time-scale K]

Starts palm-bringup in simulation (its output in a log file), requests a homing plan for the part
over /palm_planner/plan_homing, then for each seed drops the part at random (/palm_sim/reset)
and executes the plan through /palm_driver/execute_plan, printing after each step the predicted
belief beside the observed state. Exit status 0 only when every run ends in the goal; 1 when one
does not; 2 for bad input or a node that does not answer.

Friction: the plan is made for friction exactly `--mu` (default 0, frictionless) and the
simulator runs at that friction. Frictionless planning takes well under a second; a friction
range such as [0, 0.1] takes tens of seconds on a loaded machine (README, the pentagon table),
too long for a demonstration that also runs several executions. The default goal is 2:right,
whose frictionless plan (6 steps) keeps its full tilts at least 2.03 deg from a critical
opening and 4.7 deg from any pivot tie (README, "Pivot ties"); the plan to 2:left, the default
until 2026-12-21, took a drop resting in 4:left through cw 139.74, 1.2 deg from a tie, and ended
in 4:left in CI that day. Simulated
time runs at 2x: at 3x, delays of the setpoint
stream on this shared 2-core machine are three times longer in simulated time, the palms
move less smoothly and one drop in three ended elsewhere; at 2x three of three reach the goal.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from palm_driver.client import ServiceError, call_service, execute_steps, ros_node, state_text
from palm_driver.ros_domain import DomainLease, NoDomain, nodes_in_domain, quiet_lease
from palm_interfaces.msg import PalmState
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from palm_interfaces.srv import PlanHoming, ResetPart
from palm_planner.cli import parse_state
from palm_planner.config import find_config_dir
from palm_planner.errors import PalmInputError
from palm_planner.part_io import load_part
from palm_planner.ros_convert import PLAN_HOMING, homing_request
from palm_planner.ros_types import message_types

RESET = "/palm_sim/reset"
KINDS = {PalmState.KIND_MOVING: "moving", PalmState.KIND_WEDGED: "wedged", PalmState.KIND_FELL: "fell"}


def observed_text(msg: Any) -> str:
    if msg is None:
        return "nothing yet"
    return state_text(msg) if msg.kind == PalmState.KIND_STATE else KINDS.get(msg.kind, "?")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="palm-demo", description=__doc__.split("\n\n")[0])
    p.add_argument("--part", help="part file (default: config/parts/pentagon.yaml)")
    p.add_argument("--goal", default="2:right", help="goal state EDGE:PALM (default 2:right)")
    p.add_argument("--mu", type=float, default=0.0, help="friction of plan and simulator (default 0)")
    p.add_argument("--seeds", default="1,2,3", help="seeds of the random drops, one run each (default 1,2,3)")
    p.add_argument("--sim-time-scale", type=float, default=2.0, help="simulated seconds per wall second (default 2)")
    return p


def run_demo(args: argparse.Namespace, node: Any, out: Any = sys.stdout) -> bool:
    part = load_part(args.part)
    goal = parse_state(args.goal, part.edge_count)
    goal_text = f"{goal % part.edge_count}:{'left' if goal < part.edge_count else 'right'}"
    seeds = [int(s) for s in args.seeds.split(",")]
    t0 = time.monotonic()
    response = call_service(node, PlanHoming, PLAN_HOMING,
                            homing_request(part, goal, None, (args.mu, args.mu), message_types()), 15.0, 300.0)
    if not response.success:
        raise ServiceError(f"no plan: {response.message}")
    steps = response.steps
    print(f"plan for {part.name} to {goal_text} at mu {args.mu:g} from an unknown initial state: "
          f"{len(steps)} steps ({time.monotonic() - t0:.1f} s over {PLAN_HOMING})", file=out, flush=True)
    latest: dict[str, Any] = {}
    node.create_subscription(PalmState, "/palm/observed_state", lambda m: latest.__setitem__("seen", m), 10)
    node.create_subscription(JointState, "/joint_states", lambda m: latest.__setitem__("joints", m), 10)
    start = (steps[0].waypoints_hinge[0], steps[0].waypoints_tilt[0])
    reached = 0
    for seed in seeds:
        reset = call_service(node, ResetPart, RESET, ResetPart.Request(random_drop=True, seed=seed), 15.0, 60.0)
        print(f"\nrun with drop seed {seed}: the part came to rest in {observed_text(reset.observed)}",
              file=out, flush=True)
        wait_for_pose(node, latest, start, 10.0)
        t_run = time.monotonic()

        def feedback(fb: Any) -> None:
            predicted = ", ".join(state_text(s) for s in fb.belief)
            print(f"  step {fb.step + 1}/{len(steps)}: predicted {{{predicted}}}  observed "
                  f"{observed_text(latest.get('seen'))}", file=out, flush=True)

        result = execute_steps(node, list(steps), feedback, 15.0, 600.0)
        time.sleep(0.3)   # the newest observation after the last step's dwell
        final = latest.get("seen")
        ok = result.success and final is not None and final.kind == PalmState.KIND_STATE \
            and final.edge == goal % part.edge_count and final.palm == goal // part.edge_count
        reached += ok
        print(f"  {'goal reached' if ok else 'GOAL NOT REACHED'}: driver says '{result.message}', observed "
              f"{observed_text(final)} ({time.monotonic() - t_run:.1f} s)", file=out, flush=True)
    print(f"\n{reached}/{len(seeds)} runs ended in {goal_text}", file=out, flush=True)
    return reached == len(seeds)


def wait_for_pose(node: Any, latest: dict[str, Any], joints: tuple[float, float], timeout: float) -> None:
    """Until /joint_states shows the device at these joint positions (radians): the reset moved it
    there, and the driver checks a plan's first pose against the newest joint state it has seen,
    so a goal sent before that state arrived would be refused. Then a moment more for the driver,
    which receives the same messages on its own subscription."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + timeout
        latest.pop("joints", None)
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            msg = latest.get("joints")
            if msg is not None and len(msg.position) >= 2 and all(
                    abs(a - b) <= 1e-3 for a, b in zip(msg.position[:2], joints)):
                time.sleep(0.2)
                return
        raise ServiceError(f"the device did not reach its start pose within {timeout:g} s of the reset")
    finally:
        executor.remove_node(node)
        executor.shutdown()


def private_domain() -> DomainLease | None:
    """Unless ROS_DOMAIN_ID is set: a ROS domain no other run on this machine holds and no node
    talks in (ros_domain.quiet_lease), discovery on this host only, so that a demo never meets
    another demo's, a test's or an orphaned node. The held lease (None when the environment chose)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if "ROS_DOMAIN_ID" in os.environ:
        return None
    logs = Path(tempfile.gettempdir()) / "palm-demo-ros-log"
    lease = quiet_lease(lambda lease: nodes_in_domain(lease.domain_id), logs)
    os.environ.update(lease.env({}))   # for this process's node and the bringup's
    return lease


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        lease = private_domain()
    except NoDomain as e:
        print(f"palm-demo: {e}", file=sys.stderr)
        return 2
    config = find_config_dir()
    if args.part is None and config is not None:
        args.part = str(config / "parts" / "pentagon.yaml")
    log = Path(tempfile.gettempdir()) / "palm-demo-bringup.log"
    bringup = [sys.executable, "-m", "palm_driver.bringup", "--mu", repr(args.mu),
               "--sim-time-scale", repr(args.sim_time_scale)] + (["--part", args.part] if args.part else [])
    t0 = time.monotonic()
    with log.open("w") as f:
        proc = subprocess.Popen(bringup, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True)
    print(f"palm-demo: palm-bringup started in ROS domain {os.environ['ROS_DOMAIN_ID']} (node output in {log})",
          flush=True)
    status = 2
    try:
        with ros_node([], "palm_demo") as node:
            status = 0 if run_demo(args, node) else 1
    except (PalmInputError, ServiceError, ValueError) as e:
        print(f"palm-demo: {e}", file=sys.stderr)
    except KeyboardInterrupt:
        print("palm-demo: interrupted", file=sys.stderr)
        status = 130
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            rc = proc.wait(20.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait()
        print(f"palm-demo: bringup stopped (status {rc}); {time.monotonic() - t0:.0f} s in all", flush=True)
        if lease is not None:
            lease.release()
    return status


if __name__ == "__main__":
    sys.exit(main())
