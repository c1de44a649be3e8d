"""How much friction each example part's plans can take, and what the range model costs.

For every example part: the goals planned for friction ranges [0, mu_max] (mu_max from 0.05 to
0.2), and for each narrow cell [mu, mu + 0.025] of [0, 0.2] alone. A plan for [0, mu_max] must
work for every friction in it; the range model tracks the whole range at once and so forgets,
from one step to the next, which friction took the part where (docs/benchmarks.md). Where
every cell has a plan for a goal and the range has none, a plan that keeps the cells apart
might exist (the planner looks for one with two cells: friction_cells.py); where some cell has
none, no plan for the range can exist under this model.

Run: .venv/bin/python bench/friction_cells.py [--parts NAME ...] [--jobs 2]; prints a
markdown section (paste it into docs/benchmarks.md).
"""
from __future__ import annotations

import argparse
import dataclasses
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from palm_planner.config import load_planner_settings
from palm_planner.mechanics import State
from palm_planner.part_io import load_part
from palm_planner.planning import Planner

ROOT = Path(__file__).resolve().parents[1]
CELL = 0.025
TOP = 0.2
RANGES = [(0.0, round(k * CELL, 3)) for k in range(2, round(TOP / CELL) + 1)]
CELLS = [(round(k * CELL, 3), round((k + 1) * CELL, 3)) for k in range(round(TOP / CELL))]
BUDGET_S = 600.0   # large, so that the answer does not depend on the machine's load


def planned(job: tuple[str, float, float, bool]) -> tuple[list[int], int, float]:
    """The goals planned for one part and friction range (by the range's model alone, or with
    the planner's fallbacks: two friction cells, every distinct map), their number, and the
    seconds taken."""
    name, lo, hi, fallbacks = job
    part = load_part(ROOT / "config" / "parts" / f"{name}.yaml")
    settings = dataclasses.replace(load_planner_settings(ROOT / "config", mu_min=lo, mu_max=hi),
                                   search_time_budget=BUDGET_S)
    t0 = time.perf_counter()
    planner = Planner(part, settings, fallbacks=fallbacks)
    plans = planner.plan_goals(planner.goal_states)
    return [p.goal for p in plans if p.steps is not None], len(plans), time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--parts", nargs="+", default=sorted(p.stem for p in (ROOT / "config" / "parts").glob("*.yaml")))
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    t0 = time.perf_counter()
    jobs = [(name, lo, hi, False) for name in args.parts for lo, hi in RANGES + CELLS]
    jobs += [(name, 0.0, TOP, True) for name in args.parts]
    with ProcessPoolExecutor(args.jobs) as pool:
        found = dict(zip(jobs, pool.map(planned, jobs)))
    wall = time.perf_counter() - t0
    print("#### Friction ranges and friction cells (bench/friction_cells.py)\n")
    print(f"Run {time.strftime('%Y-%m-%d')} on {args.jobs} processes, {wall:.0f} s wall. Goals planned (of all "
          f"goals) for each range [0, mu_max] by its own model alone, and for each cell of width {CELL:g} alone; "
          f"*every cell*: the goals planned in each cell of [0, {TOP:g}], which a plan keeping the cells apart "
          f"could reach at most; *planner*: [0, {TOP:g}] by the planner, whose fallbacks include two friction "
          "cells (friction_cells.py).\n")
    print("| part | " + " | ".join(f"[{lo:g}, {hi:g}]" for lo, hi in RANGES) + " | "
          + " | ".join(f"cell {lo:g}" for lo, _ in CELLS) + f" | every cell | planner, [0, {TOP:g}] |")
    print("|---|" + "---:|" * (len(RANGES) + len(CELLS)) + "---|---:|")
    for name in args.parts:
        part = load_part(ROOT / "config" / "parts" / f"{name}.yaml")
        cells = [f"{len(found[(name, lo, hi, False)][0])}/{found[(name, lo, hi, False)][1]}" for lo, hi in RANGES + CELLS]
        common = set.intersection(*(set(found[(name, lo, hi, False)][0]) for lo, hi in CELLS))
        names = ", ".join(str(State.from_index(g, part.edge_count)) for g in sorted(common)) or "none"
        full = found[(name, 0.0, TOP, True)]
        print(f"| {name} | " + " | ".join(cells) + f" | {names} | {len(full[0])}/{full[1]} |")
    print()
    print("Seconds per run (library and search): " + "; ".join(
        f"{name} {min(t for (n, *_), (_, _, t) in found.items() if n == name):.1f}-"
        f"{max(t for (n, *_), (_, _, t) in found.items() if n == name):.1f}" for name in args.parts) + ".")


if __name__ == "__main__":
    main()
