"""Simulator speed: simulated seconds per wall-clock second for a pentagon executing tilts, and
the wall time of the pentagon's full trial table.

Run: .venv/bin/python bench/sim_bench.py [--rate-hz HZ ...] [--repeats N] [--drops N]
Headless. Targets (issue 3): at least 200x real time at the default 600 Hz (one process), and
the full trial table in at most 60 s: `palm-sim trials` of every all-goals plan of
config/parts/pentagon.yaml for friction in [0, 0.1], from every initial state and 15 random
drops (the paper's 15 trials per goal), at mu 0, 0.05 and 0.1, in parallel over the cores;
planning excluded (done first, untimed).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import tempfile
import time
from pathlib import Path

from palm_planner.config import load_planner_settings
from palm_planner.geometry import make_part
from palm_planner.part_io import load_part
from palm_planner.plan_io import plan_document, write_json_atomic
from palm_planner.planning import Planner
from palm_sim.cli import main as palm_sim
from palm_sim.config import SimParams
from palm_sim.executor import execute
from palm_sim.placement import place
from palm_sim.world import PalmWorld

ROOT = Path(__file__).resolve().parents[1]
PENTAGON = [[0, 0], [40, 0], [52, 30], [20, 50], [-10, 28]]   # mm
TABLE_MUS = ("0", "0.05", "0.1")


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


def trial_table(drops: int) -> dict:
    """Wall time of `palm-sim trials` over every all-goals plan of the example pentagon."""
    part = load_part(ROOT / "config" / "parts" / "pentagon.yaml")
    planner = Planner(part, load_planner_settings(ROOT / "config", mu_min=0.0, mu_max=0.1))
    plans = [p for p in planner.plan_goals(planner.goal_states) if p.steps is not None]
    trials = successes = 0
    sim_s = 0.0
    with tempfile.TemporaryDirectory(prefix="sim_bench_") as tmp:
        files = []
        for k, plan in enumerate(plans):
            files.append(Path(tmp) / f"plan{k}.json")
            write_json_atomic(files[-1], plan_document(plan))
        t0 = time.perf_counter()
        for f in files:
            argv = ["trials", str(f), "--drops", str(drops), "--out", str(f.with_suffix(".trials.json"))]
            for mu in TABLE_MUS:
                argv += ["--mu", mu]
            with contextlib.redirect_stdout(io.StringIO()):
                if palm_sim(argv) != 0:
                    raise RuntimeError(f"palm-sim trials failed on {f}")
        wall = time.perf_counter() - t0
        for f in files:
            doc = json.loads(f.with_suffix(".trials.json").read_text())
            trials += len(doc["trials"])
            successes += sum(t["success"] for t in doc["trials"])
            sim_s += sum(t["sim_time_s"] for t in doc["trials"])
    return {"plans": len(plans), "goals": len(planner.goal_states), "trials": trials, "successes": successes,
            "wall_s": wall, "sim_s": sim_s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate-hz", type=float, nargs="+", default=[600.0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--drops", type=int, default=15, help="random drops per plan and mu in the trial table")
    args = ap.parse_args()
    print(f"{'mu':>4} {'rate Hz':>8} {'sim s':>8} {'wall s':>7} {'x real time':>11}  states after each step")
    for rate in args.rate_hz:
        for mu in (0.0, 0.2):
            sim_s, wall_s, states = bench(mu, rate, args.repeats)
            print(f"{mu:4.1f} {rate:8.0f} {sim_s:8.1f} {wall_s:7.2f} {sim_s / wall_s:11.0f}  {states}")
    t = trial_table(args.drops)
    print(f"trial table: {t['plans']}/{t['goals']} goals with a plan, {t['trials']} trials "
          f"(mu {', '.join(TABLE_MUS)}; initial states + {args.drops} drops), {t['successes']} successes, "
          f"{t['sim_s']:.0f} simulated s in {t['wall_s']:.1f} s wall on {os.cpu_count()} cores "
          f"({t['sim_s'] / t['wall_s']:.0f}x real time overall)")


if __name__ == "__main__":
    main()
