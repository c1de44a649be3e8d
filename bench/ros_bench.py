"""Latency of the planner node's service /palm_planner/plan_homing for the pentagon, with the
motion library cache cold and warm, and of one `palm-client plan` command; writes the section
"## ROS planner service (bench/ros_bench.py)" of docs/benchmarks.md.

    .venv/bin/python bench/ros_bench.py [--quick] [--no-write]

The node runs as its own process (palm-planner-node with config/planner.yaml) in a ROS domain
of its own; the requests come from an rclpy node in this process. Latency is from sending the
request to having the response. Cold: every request names a new part (same outline), so the
node builds a motion library for it. Warm: the same part, goals cycling over its ten states.
"""
from __future__ import annotations

import argparse
import datetime
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))

from bench_doc import code_version, machine_line, print_and_write, probe_text, speed_probe  # noqa: E402
from ros_helpers import VENV_BIN, NodeProcess, RosSession, lease_domain  # noqa: E402

from palm_planner.part_io import load_part  # noqa: E402
from palm_planner.ros_convert import PLAN_HOMING, homing_request  # noqa: E402

DOC = ROOT / "docs" / "benchmarks.md"
SECTION = "## ROS planner service (bench/ros_bench.py)"
PENTAGON = ROOT / "config" / "parts" / "pentagon.yaml"
TARGET_WARM_P50 = 0.020   # s (issue 4)


def percentile(values: list[float], q: float) -> float:
    """The smallest value with at least q of the values at or below it."""
    s = sorted(values)
    return s[max(0, math.ceil(q * len(s)) - 1)]


def ms(seconds: float) -> str:
    return f"{seconds * 1e3:.1f} ms" if seconds < 1 else f"{seconds:.2f} s"


def measure(session: RosSession, PlanHoming, types, mu: tuple[float, float], cold: int, warm: int) -> dict:
    part = load_part(PENTAGON)
    goals = [p * part.edge_count + e for p in (0, 1) for e in part.stable_edges]

    def call(goal: int, name: str) -> float:
        req = homing_request(part, goal, None, mu, types)
        req.part_name = name
        started = time.perf_counter()
        response = session.call(PlanHoming, PLAN_HOMING, req, timeout=600)
        took = time.perf_counter() - started
        if response.status not in (PlanHoming.Response.STATUS_PLANNED, PlanHoming.Response.STATUS_NO_PLAN):
            raise SystemExit(f"ros_bench: the planner refused the request: {response.message}")
        return took

    run = f"{os.getpid()}-{mu[1]:g}"
    cold_s = [call(goals[k % len(goals)], f"pentagon-cold-{run}-{k}") for k in range(cold)]
    call(goals[0], f"pentagon-warm-{run}")              # builds the library the warm requests use
    warm_s = [call(goals[k % len(goals)], f"pentagon-warm-{run}") for k in range(warm)]
    return {"mu": mu, "cold": cold_s, "warm": warm_s}


def client_seconds(domain, runs: int) -> tuple[list[float], list[float]]:
    """Wall time of `palm-client plan` for the frictionless pentagon, and of a run that stops at a
    missing part file (the start: the interpreter, rclpy and the planner library)."""
    def timed(part: str, check: bool) -> float:
        started = time.perf_counter()
        subprocess.run([str(VENV_BIN / "palm-client"), "plan", part, "--goal", "4:right", "--mu-min", "0",
                        "--mu-max", "0", "--out", os.devnull], env=domain.env(), cwd=ROOT, check=check,
                       capture_output=True)
        return time.perf_counter() - started

    whole = [timed(str(PENTAGON), True) for _ in range(runs)]
    start = [timed(str(ROOT / "no-such-part.yaml"), False) for _ in range(runs)]
    return whole, start


def section(results: list[dict], client: tuple[list[float], list[float]], load: tuple[float, float],
            probe: tuple[float, float]) -> str:
    lines = [SECTION, "",
             f"Run {datetime.date.today()} on {machine_line()}; {code_version()}; 1-minute load average "
             f"{load[0]:.2f} at the start, {load[1]:.2f} at the end (other engineers' processes share the cores); "
             f"{probe_text(*probe)}.",
             "",
             "The planner node as its own process (palm-planner-node, config/planner.yaml, Fast DDS over "
             "localhost), requests from an rclpy node in the benchmark's process; latency from sending the "
             "request to having the response, the pentagon from an unknown initial state. *Cold*: each request "
             "names a new part (same outline), so the node builds its motion library first. *Warm*: the same "
             "part again, goals cycling over its ten states (the library is cached; the search runs every time).",
             "",
             "| friction | cache | requests | p50 | p95 | max |",
             "|---|---|---:|---:|---:|---:|"]
    for r in results:
        for kind in ("cold", "warm"):
            v = r[kind]
            lines.append(f"| {r['mu'][0]:g}-{r['mu'][1]:g} | {kind} | {len(v)} | {ms(statistics.median(v))} | "
                         f"{ms(percentile(v, 0.95))} | {ms(max(v))} |")
    warm0 = statistics.median(results[0]["warm"])
    verdict = "met" if warm0 <= TARGET_WARM_P50 else "**NOT met**"
    lines += ["",
              f"Target: p50 <= {TARGET_WARM_P50 * 1e3:g} ms with the cache warm: {verdict} for the frictionless "
              f"pentagon ({ms(warm0)}). With friction the search dominates and is not cached: each warm request "
              "searches the belief graph again (its per-motion tables are kept with the library, so repeated "
              "searches are faster than the first).",
              "",
              f"`palm-client plan` (a new process: start, discovery, one frictionless request, the plan file): "
              f"median {ms(statistics.median(client[0]))} over {len(client[0])} runs, of which "
              f"{ms(statistics.median(client[1]))} is the start alone (a run that stops at a missing part file: "
              "the interpreter, rclpy and the planner library, scipy.optimize the largest import)."]
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="frictionless only, fewer requests")
    ap.add_argument("--no-write", action="store_true", help="print the section, do not write docs/benchmarks.md")
    args = ap.parse_args()
    from palm_interfaces.srv import PlanHoming

    from palm_planner.ros_types import message_types

    load_start = os.getloadavg()[0]
    probe_start = speed_probe()
    domain = lease_domain()
    node = NodeProcess([VENV_BIN / "palm-planner-node", "--ros-args", "--params-file", ROOT / "config" / "planner.yaml"],
                       domain.env(), domain.log_dir / "planner.log")
    session = RosSession(domain, "palm_ros_bench")
    try:
        session.wait_for_service(PlanHoming, PLAN_HOMING, process=node)
        types = message_types()
        cases = [((0.0, 0.0), 5, 50)] if args.quick else [((0.0, 0.0), 20, 200), ((0.0, 0.05), 2, 20)]
        results = []
        for mu, cold, warm in cases:
            print(f"ros_bench: friction {mu[0]:g}-{mu[1]:g}: {cold} cold, {warm} warm requests", file=sys.stderr)
            results.append(measure(session, PlanHoming, types, mu, cold, warm))
        client = client_seconds(domain, 2 if args.quick else 5)
    finally:
        session.close()
        node.stop()
        domain.release()
    text = section(results, client, (load_start, os.getloadavg()[0]), (probe_start, speed_probe()))
    print_and_write(text, DOC, SECTION, not args.no_write)
    return 0


if __name__ == "__main__":
    sys.exit(main())
