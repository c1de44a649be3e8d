"""The all-goals plans executed the way the nodes execute them, without ROS.

bench/reliability.py runs plans with palm_sim's executor: each waypoint reached from rest to
rest at the joints' full speed limits. The nodes do something else: the driver streams
setpoints of its own trajectory (config/driver.yaml: speed_scale of the limits, rate_hz, a
settle dwell at each step's end) on the simulator's clock, and the simulator node advances the
physics in chunks (palm_sim.device.chunk_for: 10 ms of wall time, so 20 ms of simulated time
at 2x), its palms tracking the newest setpoint at their speed limits. Here that loop runs in
one process: palm_driver.execution.PlanExecution ticks at rate_hz of simulated time and its
setpoints reach palm_sim.device.SimDevice after `delay` chunks (what a loaded machine adds), at
each --time-scales value; every plan from --seeds random drops.

The CI run of 2026-12-21 failed here: the demo's plan to 2:left, from a drop that rests in
4:left, ended in 4:left through the nodes; the cw tilt at 139.74 deg sent the part to 0:right
where the model said 4:right. Its two pivots were 1.2 deg of tilt from a tie
(mechanics.pivot_gap). So each part is planned with planner.yaml's settings and, for
comparison, with a pivot tie band of --compare-tie-deg (default 0: none; planner.yaml's is 3);
where a run first left its plan's belief, the table gives the motion, the state it started
from and that state's pivot gap there.

Run: .venv/bin/python bench/driver_trials.py [--parts pentagon ...] [--seeds 10] [--mu-max X --mu Y] [--jobs 2]
Writes the section "## Driver-path trials" of docs/reliability.md (with friction, a section of its own).
"""
from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import os
import platform
import time
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import palm_planner
from bench_doc import planner_version, write_section
from palm_driver.execution import PlanExecution
from palm_driver.limits import DriverSettings, device_values, settings_from_values
from palm_planner.cli import parse_state
from palm_planner.config import load_planner_settings, read_params
from palm_planner.geometry import Part
from palm_planner.mechanics import State, pivot_gap
from palm_planner.part_io import load_part
from palm_planner.planning import Planner
from palm_sim.config import DeviceParams, SimParams, load_params
from palm_sim.device import SimDevice, chunk_for

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
SECTION = "## Driver-path trials"
MAX_SIM_S = 600.0          # a run that has not ended after this much simulated time counts as failed


def driver_settings() -> DriverSettings:
    """The driver node's settings from config/device.yaml and config/driver.yaml."""
    values = {**device_values(CONFIG), **read_params(CONFIG / "driver.yaml", "palm_driver")}
    return settings_from_values({k: v for k, v in values.items() if not isinstance(v, bool)})


def drive(part: Part, mu: float, steps: list[list[tuple[float, float]]], seed: int, time_scale: float,
          delay_chunks: int, settings: DriverSettings, sim_config: tuple[DeviceParams, SimParams]
          ) -> tuple[str, list[str], str]:
    """One drop and the plan's steps through the driver's execution and the simulator node's
    device (`sim_config`: palm_sim.config.load_params): (the state after the drop, the state
    seen at each completed step, how it ended)."""
    device = SimDevice(part, mu, *sim_config, chunk_for(time_scale))
    start = str(device.reset(True, 0, 0, seed))
    execution = PlanExecution(steps, settings, start=device.world.pose)
    tick = 1.0 / settings.rate_hz
    chunk = device.steps_per_chunk * device.world.dt
    sent: list[tuple[float, tuple[float, float]]] = []     # (time sent, setpoint) not yet applied
    seen: list[str] = []
    t_next, t0 = device.time, device.time
    while execution.outcome is None and device.time - t0 < MAX_SIM_S:
        while t_next <= device.time + 1e-9:
            out = execution.tick(t_next, device.world.pose)
            if out.setpoint is not None:
                sent.append((t_next, out.setpoint))
            if out.step_done is not None:
                seen.append(str(device.observation()))
            t_next += tick
        while sent and sent[0][0] <= device.time - delay_chunks * chunk + 1e-9:
            device.set_target(*sent.pop(0)[1])
        device.advance()
    outcome = execution.outcome.status if execution.outcome else f"not done after {MAX_SIM_S:g} s"
    return start, seen, outcome


def _run(task: tuple) -> tuple:
    key, part, mu, steps, seed, scale, delay, settings, sim_config = task
    return key, seed, scale, delay, drive(part, mu, steps, seed, scale, delay, settings, sim_config)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=["pentagon", "trapezoid", "l_bracket", "right_triangle",
                                                   "rectangle", "square"])
    ap.add_argument("--seeds", type=int, default=10, help="random drops per plan (seeds 0..N-1)")
    ap.add_argument("--time-scales", default="1,2,3", help="simulated seconds per wall second, comma-separated")
    ap.add_argument("--delays", default="0,2", help="setpoint delays in simulator chunks, comma-separated")
    ap.add_argument("--compare-tie-deg", type=float, default=0.0, help="the pivot tie band to compare with (deg; default 0: none)")
    ap.add_argument("--mu-max", type=float, default=0.0, help="plans for friction [0, MU_MAX] (default 0)")
    ap.add_argument("--mu", type=float, default=0.0, help="friction of the simulated part (default 0)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default=str(ROOT / "docs" / "reliability.md"))
    args = ap.parse_args()
    scales = [float(x) for x in args.time_scales.split(",")]
    delays = [int(x) for x in args.delays.split(",")]
    base = load_planner_settings(CONFIG, 0.0, args.mu_max)
    models = {"planner.yaml": base, "compare": dataclasses.replace(base, pivot_tie=math.radians(args.compare_tie_deg))}
    settings = driver_settings()
    sim_config = load_params(CONFIG)
    t_start = time.monotonic()
    plans, tasks = {}, []
    for name in args.parts:
        part = load_part(CONFIG / "parts" / f"{name}.yaml")
        for model, s in models.items():
            planner = Planner(part, s)
            for plan in planner.plan_goals(planner.goal_states):
                if plan.steps is None:
                    continue
                key = (name, model, plan.goal)
                plans[key] = (planner, plan)
                steps = [[tuple(map(float, w)) for w in st.waypoints] for st in plan.steps]
                tasks += [(key, part, args.mu, steps, seed, sc, d, settings, sim_config)
                          for seed, sc, d in itertools.product(range(args.seeds), scales, delays)]
    t_plan = time.monotonic() - t_start
    results = defaultdict(list)
    with ProcessPoolExecutor(args.jobs) as pool:
        for key, seed, scale, delay, run in pool.map(_run, tasks, chunksize=4):
            results[key].append((seed, scale, delay, run))
    t_sim = time.monotonic() - t_start - t_plan
    write_report(args, models, plans, results, t_plan, t_sim, scales, delays)


def write_report(args, models, plans, results, t_plan: float, t_sim: float, scales, delays) -> None:
    # the band each model's plans were made with (planning.Planner applies none with friction)
    tie_deg = {m: next((pl.model["pivot_tie_deg"] for (_, mm, _), (_, pl) in plans.items() if mm == m),
                       math.degrees(s.pivot_tie)) for m, s in models.items()}
    section = SECTION if args.mu_max == 0 and args.mu == 0 else f"{SECTION}, plans for [0, {args.mu_max:g}] at mu {args.mu:g}"
    cells: dict = defaultdict(lambda: [0, 0])
    departures: Counter = Counter()
    for (name, model, goal), runs in results.items():
        planner, plan = plans[(name, model, goal)]
        m = planner.part.edge_count
        cls = {str(State.from_index(q, m)) for q in planner.goal_class(goal)}
        for seed, scale, delay, (start, seen, outcome) in runs:
            ok = outcome == "succeeded" and len(seen) == len(plan.steps) and seen[-1] in cls
            for k in ((name, model), ("all", model), (name, model, scale)):
                cells[k][0] += ok
                cells[k][1] += 1
            if ok:
                continue
            before = start
            for k, (step, now) in enumerate(zip(plan.steps, seen)):
                if now not in {str(State.from_index(q, m)) for q in step.belief}:
                    gap = "-"
                    if ":" in before:                 # a state, not 'moving', 'wedged' or 'fell'
                        coef = planner.mechanics.configure(math.radians(step.phi_deg)).margin_coef[
                            parse_state(before, m)]
                        gap = f"{math.degrees(float(pivot_gap(coef))):.2f}"
                    departures[(name, f"{tie_deg[model]:g}", f"{step.direction} {step.phi_deg:.2f}",
                                f"{step.phi_margin_deg:.2f}", before, now, gap)] += 1
                    break
                before = now
            else:
                departures[(name, f"{tie_deg[model]:g}", "-", "-", "-", f"{outcome}, seen {seen[-1:]}", "-")] += 1
    order = ["planner.yaml", "compare"]
    lines = [section, "",
             f"Generated by `bench/driver_trials.py` ({time.strftime('%Y-%m-%d')}, Python "
             f"{platform.python_version()}, {os.cpu_count()} cores shared with other work; {t_plan:.0f} s planning, "
             f"{t_sim:.0f} s simulating with {args.jobs} processes; {planner_version(Path(palm_planner.__file__).parent)}).",
             "",
             f"Each part's all-goals plans for friction [0, {args.mu_max:g}], executed as the nodes execute them (the driver's "
             "trajectories at its speed_scale, streamed on the simulator's clock; the simulator node's chunks; "
             "setpoints applied after a delay of "
             f"{' or '.join(str(d) for d in delays)} chunks), at {', '.join(f'{s:g}x' for s in scales)} real time, "
             f"from {args.seeds} seeded drops each, the simulated part at mu {args.mu:g}. Plans made with "
             f"planner.yaml's settings (pivot tie band {tie_deg['planner.yaml']:g} deg) and with a band of "
             f"{tie_deg['compare']:g} deg:", "",
             "| part | " + " | ".join(f"band {tie_deg[m]:g} deg" for m in order) + " |",
             "|---|" + "---:|" * len(order)]
    for name in list(args.parts) + ["all"]:
        row = []
        for model in order:
            s, n = cells[(name, model)]
            row.append(f"{s}/{n} ({100.0 * s / n:.1f} %)" if n else "-")
        lines.append(f"| {'**all**' if name == 'all' else name} | " + " | ".join(row) + " |")
    lines += ["", "By time scale (all parts):", "",
              "| time scale | " + " | ".join(f"band {tie_deg[m]:g} deg" for m in order) + " |",
              "|---:|" + "---:|" * len(order)]
    for sc in scales:
        row = []
        for model in order:
            s = sum(cells[(p, model, sc)][0] for p in args.parts)
            n = sum(cells[(p, model, sc)][1] for p in args.parts)
            row.append(f"{s}/{n}" if n else "-")
        lines.append(f"| {sc:g}x | " + " | ".join(row) + " |")
    lines += ["", "Where the failed runs first left their plan's belief (the pivot gap of the state the step "
              "started from, at the step's opening):", ""]
    if not departures:
        lines.append("Nowhere: every run ended in its goal.")
    else:
        lines += ["| part | band (deg) | motion | margin (deg) | from | observed | pivot gap (deg) | runs |",
                  "|---|---:|---|---:|---|---|---:|---:|"]
        for (name, band, motion, margin, before, now, gap), n in sorted(departures.items(), key=lambda kv: -kv[1]):
            lines.append(f"| {name} | {band} | {motion} | {margin} | {before} | {now} | {gap} | {n} |")
    write_section("\n".join(lines) + "\n", Path(args.out), section)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
