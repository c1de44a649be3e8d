"""Plan steps against their margin: how far a step's opening may be off before its outcome changes.

The contract's `phi_margin_deg` says how far `phi_deg` may be off before the step's outcome can
change. For every example part and friction range, the planner's all-goals plans are taken,
and each full tilt is redone from the pose before it (its change of opening included) with
its opening off by --step-deg steps up to min(its margin, --cap-deg), from every state of the
step's belief before it; a step is *off* at such an opening when some state may fail there
or end outside the step's belief. The cap defaults to planner.yaml's min_phi_margin_deg, the
margin the library keeps from every change it sees (the device is trusted that far); with a
larger cap the check asks for the whole margin each step claims.

With --from-off each step is redone at its own opening instead, from the end of the step
before it made off its opening by the same offsets (up to that step's margin): where the step's
change of opening starts then moves.

Plans made with two friction cells are left out (their beliefs are the cells' union, which
the range's own tracker cannot replay). Trackers use the planner's model (its tracker).

Run: .venv/bin/python bench/margin_bench.py [--parts NAME ...] [--mu 0 0.1 0.2] [--step-deg 0.05]
[--cap-deg C] [--from-off] [--jobs 2]; prints a markdown section (paste it into docs/benchmarks.md).
"""
from __future__ import annotations

import argparse
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import palm_planner
from bench_doc import machine_line, planner_version
from palm_planner.config import load_planner_settings
from palm_planner.mechanics import State
from palm_planner.motions import tilt_end, tilt_start
from palm_planner.part_io import load_part
from palm_planner.planning import Planner

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
WORST = 5       # off steps listed per case


def check(name: str, mu_max: float, step_deg: float, cap_deg: float | None, from_off: bool = False) -> dict:
    """Plans of one part and range, and every step redone off its opening (from_off: at its
    opening, from the end of the step before it redone off that step's opening)."""
    started = time.perf_counter()
    part = load_part(CONFIG / "parts" / f"{name}.yaml")
    settings = load_planner_settings(CONFIG, mu_min=0.0, mu_max=mu_max)
    planner = Planner(part, settings)
    plans = [p for p in planner.plan_goals(planner.goal_states) if p.steps and "friction_cells" not in p.model]
    cap = math.degrees(settings.min_margin) if cap_deg is None else cap_deg
    tracker, m = planner.tracker, part.edge_count
    steps = redone = steps_off = 0
    # per distinct step (direction, opening, margin, pose before it): (offset, state, why) where it is off
    off: dict[tuple, set] = {}
    for plan in plans:
        for k, step in enumerate(plan.steps[1:], start=1):
            steps += 1
            previous = plan.steps[k - 1]
            before = previous.belief
            start = tuple(math.radians(x) for x in step.waypoints[0])
            n = int(min((previous if from_off else step).phi_margin_deg, cap) / step_deg + 1e-9)
            hit = False
            for delta in (sign * j * step_deg for j in range(1, n + 1) for sign in (1, -1)):
                phi = math.radians(step.phi_deg + (0.0 if from_off else delta))
                if from_off:
                    start = tilt_end(previous.direction, math.radians(previous.phi_deg + delta))
                path = [start, tilt_start(step.direction, phi), tilt_end(step.direction, phi)]
                redone += 1
                for q in before:
                    out = tracker.track(q, path)
                    if out.failure or not out.states <= set(step.belief):
                        what = out.failure or "ends in " + ", ".join(str(State.from_index(s, m))
                                                                   for s in sorted(out.states - set(step.belief)))
                        key = (step.direction, round(step.phi_deg, 3), round(step.phi_margin_deg, 3),
                               tuple(round(x, 3) for x in step.waypoints[0]))
                        off.setdefault(key, set()).add((round(delta, 3), str(State.from_index(q, m)), what))
                        hit = True
                        break
            steps_off += hit
    return {"part": name, "mu_max": mu_max, "plans": len(plans), "steps": steps, "redone": redone,
            "steps_off": steps_off, "off": sorted((k, sorted(v)) for k, v in off.items()), "cap": cap,
            "seconds": time.perf_counter() - started}


def row(r: dict) -> str:
    shown = "; ".join(f"{d} {phi} deg (margin {margin}) from ({start[0]}, {start[1]}): off at "
                      + ", ".join(f"{delta:+g} ({q}: {what})" for delta, q, what in hits[:3])
                      for (d, phi, margin, start), hits in r["off"][:WORST])
    return (f"| {r['part']} | [0, {r['mu_max']:g}] | {r['plans']} | {r['steps']} | {r['redone']} | "
            f"{r['steps_off']} ({len(r['off'])} distinct) | {shown or '-'} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=sorted(p.stem for p in (CONFIG / "parts").glob("*.yaml")))
    ap.add_argument("--mu", nargs="+", type=float, default=[0.0, 0.1, 0.2], help="mu_max of each range [0, mu_max]")
    ap.add_argument("--step-deg", type=float, default=0.05, help="offsets of the opening this far apart, deg")
    ap.add_argument("--cap-deg", type=float, default=None,
                    help="largest offset, deg (default: planner.yaml's min_phi_margin_deg)")
    ap.add_argument("--from-off", action="store_true",
                    help="offsets of the step before instead: each step at its opening from the end of the "
                         "step before it off by up to that step's margin (the opening a change starts from)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    if not args.step_deg > 0 or (args.cap_deg is not None and not args.cap_deg > 0):
        ap.error("--step-deg and --cap-deg must be positive")
    started = time.time()
    cases = [(name, mu) for mu in args.mu for name in args.parts]
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(check, *zip(*cases), [args.step_deg] * len(cases), [args.cap_deg] * len(cases),
                                [args.from_off] * len(cases)))
    cap = results[0]["cap"] if results else args.cap_deg
    print(f"Run {time.strftime('%Y-%m-%d')} on {machine_line()}; "
          f"{planner_version(Path(palm_planner.__file__).parent)}; {args.jobs} processes, "
          f"{time.time() - started:.0f} s wall. Each full tilt of the all-goals plans redone "
          + (f"at its opening from the end of the step before it, that step's opening off by {args.step_deg:g} deg "
             f"steps up to min(that step's margin, {cap:g} deg)" if args.from_off else
             f"from the pose before it with its opening off by {args.step_deg:g} deg steps up to min(its margin, "
             f"{cap:g} deg)")
          + ", its change of opening included, from every state of the belief before it; *off*: steps from "
          "which some state may then fail or end outside the step's belief (plan steps, and distinct "
          "steps: direction, opening, margin and the pose before it, with the offsets and why).\n")
    print("| part | range | plans | plan steps checked | openings redone | steps off | where |")
    print("|---|---|---:|---:|---:|---:|---|")
    for r in results:
        print(row(r))
    print(f"\n{sum(r['steps_off'] for r in results)} plan steps off of {sum(r['steps'] for r in results)} "
          f"checked ({sum(len(r['off']) for r in results)} distinct).")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
