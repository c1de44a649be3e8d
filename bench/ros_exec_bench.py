"""Simulated-time speed-up of a full plan execution through the ROS suite: the simulator node
(frictionless pentagon) and the driver node on its clock, the frictionless homing plan to
2:left executed through /palm_driver/execute_plan after a random drop, at several `time_scale`
settings; writes the section "## ROS plan execution (bench/ros_exec_bench.py)" of
docs/benchmarks.md.

    .venv/bin/python bench/ros_exec_bench.py [--scales 1,3,10] [--no-write]

Speed-up: simulated seconds from sending the goal to its result (read from /clock) over the
wall seconds between the same two moments. Asked for K, the simulator paces itself to K; what
it and the driver can actually do on the machine shows where the figure falls short of K.
"""
from __future__ import annotations

import argparse
import datetime
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))

from bench_doc import code_version, machine_line, print_and_write  # noqa: E402
from ros_helpers import VENV_BIN, NodeProcess, RosSession, lease_domain  # noqa: E402

from palm_planner.config import load_planner_settings  # noqa: E402
from palm_planner.part_io import load_part  # noqa: E402
from palm_planner.plan_io import plan_document  # noqa: E402
from palm_planner.planning import Planner  # noqa: E402
from palm_planner.ros_convert import step_msgs  # noqa: E402

DOC = ROOT / "docs" / "benchmarks.md"
SECTION = "## ROS plan execution (bench/ros_exec_bench.py)"
CONFIG = ROOT / "config"
GOAL = 2   # 2:left


def run_once(scale: float, steps: list, seed: int) -> tuple[float, float, bool, str]:
    """(simulated s, wall s, success, message) of one execution at time_scale `scale`."""
    from palm_interfaces.action import ExecutePlan
    from palm_interfaces.srv import ResetPart
    from rclpy.action import ActionClient
    from rosgraph_msgs.msg import Clock

    domain = lease_domain()
    env = domain.env()
    sim = NodeProcess([VENV_BIN / "palm-sim-node", "--ros-args", "--params-file", CONFIG / "sim.yaml",
                       "-p", "mu:=0.0", "-p", f"time_scale:={scale!r}"], env, domain.log_dir / "sim.log")
    driver = NodeProcess([VENV_BIN / "palm-driver", "--ros-args", "--params-file", CONFIG / "driver.yaml",
                          "-p", "use_sim_time:=true"], env, domain.log_dir / "driver.log")
    session = RosSession(domain, "palm_exec_bench")
    try:
        clock = {}
        session.node.create_subscription(Clock, "/clock", lambda m: clock.__setitem__(
            "t", m.clock.sec + m.clock.nanosec * 1e-9), 10)
        session.wait_for_service(ResetPart, "/palm_sim/reset", process=sim)
        action = ActionClient(session.node, ExecutePlan, "/palm_driver/execute_plan")
        if not action.wait_for_server(timeout_sec=15.0):
            raise SystemExit("ros_exec_bench: no driver" + driver.describe())
        session.call(ResetPart, "/palm_sim/reset", ResetPart.Request(random_drop=True, seed=seed), timeout=30.0)
        time.sleep(0.5)
        sim0, wall0 = clock["t"], time.monotonic()
        handle = session.result(action.send_goal_async(ExecutePlan.Goal(steps=steps)), 15.0)
        result = session.result(handle.get_result_async(), 600.0).result
        sim1, wall1 = clock["t"], time.monotonic()
        action.destroy()
        return sim1 - sim0, wall1 - wall0, result.success, result.message
    finally:
        session.close()
        driver.stop()
        sim.stop()
        domain.release()


def section(rows: list, load: tuple[float, float]) -> str:
    lines = [SECTION, "",
             f"{datetime.date.today().isoformat()}, {machine_line()}, {code_version()}, load average "
             f"{load[0]:.1f} before, {load[1]:.1f} after (the machine is shared). The frictionless 6-step plan "
             "of the pentagon to 2:left, after a random drop, through the driver's action; simulated time from "
             "/clock. The simulated duration grows with the scale: when the driver's control ticks come late, "
             "its motion time advances by at most 0.1 s per tick (execution.MAX_TICK_S), so the motion "
             "slows down rather than run ahead of the device.", "",
             "| time_scale asked | simulated s | wall s | speed-up | result |", "| --- | --- | --- | --- | --- |"]
    for scale, sim_s, wall_s, ok, message in rows:
        lines.append(f"| {scale:g} | {sim_s:.1f} | {wall_s:.1f} | {sim_s / wall_s:.2f}x | "
                     f"{'done' if ok else 'aborted: ' + message} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scales", default="1,3,10", help="time_scale values, comma-separated (default 1,3,10)")
    ap.add_argument("--no-write", action="store_true", help="print the section, do not write docs/benchmarks.md")
    args = ap.parse_args()
    from palm_planner.ros_types import message_types

    part = load_part(CONFIG / "parts" / "pentagon.yaml")
    doc = plan_document(Planner(part, load_planner_settings(CONFIG, 0.0, 0.0)).plan(GOAL))
    steps = step_msgs(part, doc["steps"], message_types())
    load_start = os.getloadavg()[0]
    rows = []
    for scale in (float(s) for s in args.scales.split(",")):
        print(f"ros_exec_bench: time_scale {scale:g}", file=sys.stderr)
        rows.append((scale, *run_once(scale, steps, seed=1)))
    text = section(rows, (load_start, os.getloadavg()[0]))
    print_and_write(text, DOC, SECTION, not args.no_write)
    return 0


if __name__ == "__main__":
    sys.exit(main())
