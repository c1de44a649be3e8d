"""Memory of a process that plans one part after another, as the planner node does: does what a
planning kept go when its Planner goes?

Each round plans every example part (all goals, from the unknown initial state) with a fresh
Planner, dropped before the next, in one process with the cyclic collector as the planner leaves
it (paused while planning, `gc_pause`); the resident set size (VmRSS) is read after each
planning. A planner that made reference cycles kept everything its tracker held until a full
collection, which the pause all but never brings: the process then grows with every part.

A second measure, in a process of its own: the example parts' planners all kept, as the node's
cache (8 planners) keeps them, each after its planning and `forget()` (as HomingService does
after a request): what a kept planner holds.

Run: .venv/bin/python bench/memory_bench.py [--rounds 3] [--mu-max 0.2] [--no-write]
Writes the section "## Memory over many plannings (bench/memory_bench.py)" of docs/benchmarks.md.
"""
from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
import time
from pathlib import Path

from bench_doc import code_version, machine_line, print_and_write

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "benchmarks.md"
SECTION = "## Memory over many plannings (bench/memory_bench.py)"
PARTS = ("pentagon", "l_bracket", "right_triangle", "trapezoid", "rectangle", "square")


def rss_mb() -> float:
    """This process's resident set size, MB (VmRSS)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--mu-max", type=float, default=0.2)
    ap.add_argument("--no-write", action="store_true", help="print the section, leave docs/benchmarks.md")
    ap.add_argument("--kept", action="store_true", help="only the kept planners' measure, as JSON (the subprocess)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "src" / "palm_planner"))
    from palm_planner.config import load_planner_settings
    from palm_planner.part_io import load_part
    from palm_planner.planning import Planner

    settings = load_planner_settings(ROOT / "config", mu_max=args.mu_max)
    parts = [load_part(ROOT / "config" / "parts" / f"{name}.yaml") for name in PARTS]
    start = rss_mb()
    if args.kept:
        kept, kept_rows = [], []
        for part in parts:
            planner = Planner(part, settings)
            planner.plan_goals(planner.goal_states)
            planner.forget()
            kept.append(planner)
            kept_rows.append((part.name, rss_mb()))
        print(json.dumps({"start": start, "rows": kept_rows}))
        return 0
    t0 = time.monotonic()
    run = subprocess.run([sys.executable, __file__, "--kept", "--mu-max", str(args.mu_max)], check=True,
                         capture_output=True, text=True)
    kept_run = json.loads(run.stdout)
    rows = []
    for r in range(1, args.rounds + 1):
        for part in parts:
            planner = Planner(part, settings)
            planner.plan_goals(planner.goal_states)
            del planner
            rows.append((r, part.name, rss_mb()))
            print(f"round {r} {part.name}: {rows[-1][2]:.0f} MB", file=sys.stderr, flush=True)
    wall = time.monotonic() - t0
    ends = [max(mb for rr, _, mb in rows if rr == r) for r in range(1, args.rounds + 1)]
    lines = [SECTION, "",
             f"Run {datetime.date.today().isoformat()} on {machine_line()}; {code_version()}; {wall:.0f} s wall.",
             "",
             f"{args.rounds} rounds of planning every example part (all goals, friction 0-{args.mu_max:g}) in one "
             "process, a fresh Planner each time, dropped before the next; resident set size after each planning "
             f"(before the first: {start:.0f} MB, the imports).",
             "",
             "| part | " + " | ".join(f"round {r}" for r in range(1, args.rounds + 1)) + " |",
             "|---|" + "---:|" * args.rounds]
    for name in PARTS:
        lines.append(f"| {name} | " + " | ".join(f"{mb:.0f} MB" for _, n, mb in rows if n == name) + " |")
    lines += ["", "Largest resident set per round: " + ", ".join(f"{mb:.0f} MB" for mb in ends)
              + f"; growth from the first round to the last: {ends[-1] - ends[0]:+.0f} MB.",
              "", "Every planner kept, as the node's cache keeps them (after `forget()`, as the node does after a request; "
              "a process of its own; before the first: "
              f"{kept_run['start']:.0f} MB): resident set after each part's planning, "
              + ", ".join(f"{name} {mb:.0f} MB" for name, mb in kept_run["rows"]) + "."]
    text = "\n".join(lines) + "\n"
    print_and_write(text, DOC, SECTION, not args.no_write)
    return 0


if __name__ == "__main__":
    sys.exit(main())
