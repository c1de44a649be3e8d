"""Simulator speed: simulated seconds per wall-clock second for a pentagon executing tilts.

Run: PYTHONPATH=src/palm_planner:src/palm_sim python3 bench/sim_bench.py [--rate-hz HZ ...]
Headless, one process. Target: at least 200x real time at the default 600 Hz.
"""
from __future__ import annotations

import argparse
import time

from palm_planner.geometry import make_part
from palm_sim.config import SimParams
from palm_sim.executor import execute
from palm_sim.placement import place
from palm_sim.world import PalmWorld

PENTAGON = [[0, 0], [40, 0], [52, 30], [20, 50], [-10, 28]]   # mm


def tilt_plan(openings: list[float]) -> list[list[list[float]]]:
    """Alternate cw and ccw tilts at the given openings, each step starting where the last ended."""
    plan, pose = [], [90.0, 45.0]
    for k, phi in enumerate(openings):
        h = (180.0 - phi) / 2
        far = [phi, -h] if k % 2 == 0 else [phi, h]
        near = [phi, h] if k % 2 == 0 else [phi, -h]
        plan.append([pose, near, far])
        pose = far
    return plan


def bench(mu: float, rate_hz: float, repeats: int) -> tuple[float, float, str]:
    part = make_part(PENTAGON, units="mm", name="pentagon")
    plan = tilt_plan([100.0, 40.0, 130.0, 70.0])
    sim_s = wall_s = 0.0
    finals = []
    for _ in range(repeats):
        world = PalmWorld(part, mu, sim=SimParams(time_step_s=1.0 / rate_hz))
        place(world, 0, "left", 90.0, 45.0)
        t0 = time.perf_counter()
        run = execute(world, plan)
        wall_s += time.perf_counter() - t0
        sim_s += run.sim_time_s
        finals.append(" ".join(str(s.observed) for s in run.steps))
    return sim_s, wall_s, finals[-1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate-hz", type=float, nargs="+", default=[600.0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"{'mu':>4} {'rate Hz':>8} {'sim s':>8} {'wall s':>7} {'x real time':>11}  states after each step")
    for rate in args.rate_hz:
        for mu in (0.0, 0.2):
            sim_s, wall_s, states = bench(mu, rate, args.repeats)
            print(f"{mu:4.1f} {rate:8.0f} {sim_s:8.1f} {wall_s:7.2f} {sim_s / wall_s:11.0f}  {states}")


if __name__ == "__main__":
    main()
