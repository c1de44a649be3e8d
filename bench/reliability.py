"""Reliability of the all-goals plans in the simulator (issue 3), in the layout of the paper's
Table 1 (successes / trials per goal).

For every example part (config/parts/*.yaml) and plan friction range [0, 0], [0, 0.1],
[0, 0.2], the planner's all-goals plans (from the unknown initial state) are each run from every
state of their initial belief, placed at the start pose, and from --drops seeded random drops,
at every simulated mu of --mu. A trial succeeds when the part ends in the goal (or its symmetry
class). Trials at a mu inside the plan's friction range count towards the target (>= 99 %);
the others show what friction does to plans not made for it.

Plans are cached in .cache/reliability/ under a hash of the part file, the friction range, the
config files and the planner's sources, so a rerun only plans what changed.

Run: .venv/bin/python bench/reliability.py [--parts NAME ...] [--drops 10] [--jobs 2]
Writes docs/reliability.md (and, with --json, every trial).
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import platform
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import palm_planner
from bench_doc import planner_version
from palm_planner.config import load_planner_settings
from palm_planner.geometry import Part
from palm_planner.mechanics import PALM_NAMES
from palm_planner.part_io import load_part
from palm_planner.plan_io import Plan, plan_document, plan_from_document
from palm_planner.planning import Planner
from palm_sim.config import load_params
from palm_sim.executor import run_trial

ROOT = Path(__file__).resolve().parents[1]
PLANNER_SOURCES = Path(palm_planner.__file__).resolve().parent   # the planner actually imported
CACHE = ROOT / ".cache" / "reliability"
RANGES = (0.0, 0.1, 0.2)               # plan friction ranges [0, x]
MUS = (0.0, 0.1, 0.2)                  # simulated friction for every plan
STEP_IN_RANGE = 0.05                    # ... and every multiple of this inside the plan's range


def plan_key(part_file: Path, mu_max: float) -> str:
    """Hash of everything the plans depend on."""
    h = hashlib.sha256()
    h.update(part_file.read_bytes())
    h.update(repr(mu_max).encode())
    for f in sorted((ROOT / "config").glob("*.yaml")) + sorted(PLANNER_SOURCES.glob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def all_goal_plans(part_file: Path, mu_max: float, budget_s: float) -> tuple[list[Plan], float | None]:
    """The part's all-goals plans for friction in [0, mu_max], from the cache or planned now
    (then with the planning time in seconds). The search gets `budget_s` instead of
    planner.yaml's budget: on a loaded machine that budget can stop a search that would have
    found plans, and the table should not depend on the load."""
    path = CACHE / f"{part_file.stem}-{mu_max:g}-{budget_s:g}-{plan_key(part_file, mu_max)}.json"
    if path.exists():
        docs = json.loads(path.read_text())
        return [plan_from_document(d, str(path)) for d in docs], None
    part = load_part(part_file)
    t0 = time.perf_counter()
    settings = load_planner_settings(ROOT / "config", mu_min=0.0, mu_max=mu_max)
    planner = Planner(part, dataclasses.replace(settings, search_time_budget=budget_s))
    plans = planner.plan_goals(planner.goal_states)
    took = time.perf_counter() - t0
    docs = [plan_document(p) for p in plans]
    CACHE.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(docs))
    return [plan_from_document(d, str(path)) for d in docs], took


def _plan_child(part_file: Path, mu_max: float, budget_s: float) -> None:
    all_goal_plans(part_file, mu_max, budget_s)          # writes the cache


def plan_all(tasks: list[tuple[Path, float]], budget_s: float, limit_s: float, jobs: int) -> dict:
    """all_goal_plans for every (part file, mu_max), up to `jobs` at once, each in a child
    process that is stopped after `limit_s` s wall (library and search together: the search
    budget alone does not bound building a friction library). Returns, per task, (plans,
    planning seconds or None if cached) or None where the limit stopped it."""
    import multiprocessing as mp
    ctx = mp.get_context("fork")
    out: dict = {}
    pending = list(tasks)
    running: dict = {}                                    # task -> (process, start time)
    while pending or running:
        while pending and len(running) < max(1, jobs):
            task = pending.pop(0)
            f, mu_max = task
            path = CACHE / f"{f.stem}-{mu_max:g}-{budget_s:g}-{plan_key(f, mu_max)}.json"
            if path.exists():
                out[task] = all_goal_plans(f, mu_max, budget_s)
                continue
            proc = ctx.Process(target=_plan_child, args=(f, mu_max, budget_s), daemon=True)
            proc.start()
            running[task] = (proc, time.perf_counter())
        for task, (proc, t0) in list(running.items()):
            proc.join(timeout=0.2)
            took = time.perf_counter() - t0
            f, mu_max = task
            if not proc.is_alive():
                del running[task]
                if proc.exitcode == 0:
                    out[task] = (all_goal_plans(f, mu_max, budget_s)[0], took)
                else:
                    print(f"{f.stem} [0, {mu_max:g}]: planning failed (exit {proc.exitcode})", flush=True)
                    out[task] = None
            elif took > limit_s:
                proc.terminate()
                proc.join(10)
                if proc.is_alive():
                    proc.kill()
                    proc.join()
                del running[task]
                print(f"{f.stem} [0, {mu_max:g}]: not planned, stopped after {limit_s:g} s", flush=True)
                out[task] = None
    return out


def simulated_mus(mu_max: float) -> list[float]:
    """The mu values a plan for [0, mu_max] is run at: MUS, and the range every STEP_IN_RANGE."""
    inside = [round(k * STEP_IN_RANGE, 9) for k in range(int(round(mu_max / STEP_IN_RANGE)) + 1)]
    return sorted(set(MUS) | set(inside))


def name(part: Part, q: int) -> str:
    m = part.edge_count
    return f"{q % m}:{PALM_NAMES[q // m]}"


def trial(task: tuple) -> dict:
    """Worker: one plan from one start at one mu; what was observed after every step."""
    part, steps, start_pose, initial, seed, mu, device, sim = task
    run = run_trial(part, mu, steps, start_pose, initial, seed, device, sim)
    return {"start_observed": str(run.initial), "observed": [str(s.observed) for s in run.steps],
            "settled": [s.settled for s in run.steps], "final": str(run.final), "sim_time_s": run.sim_time_s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=None, help="part names (default: every config/parts/*.yaml)")
    ap.add_argument("--drops", type=int, default=10, help="seeded random drops per plan and mu (default 10)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--search-budget-s", type=float, default=900.0, help="time budget of each search (default 900 s)")
    ap.add_argument("--plan-limit-s", type=float, default=600.0,
                    help="wall-time limit of planning one (part, range), library and search (default 600 s); "
                         "a (part, range) stopped by it has no plans in the report")
    ap.add_argument("--json", default=None, help="also write every trial here")
    ap.add_argument("--out", default=str(ROOT / "docs" / "reliability.md"))
    ap.add_argument("--render", metavar="JSON", default=None,
                    help="do not simulate: rewrite the report from trials written by --json (plans from the cache)")
    args = ap.parse_args()

    files = sorted((ROOT / "config" / "parts").glob("*.yaml"))
    if args.parts:
        files = [f for f in files if f.stem in args.parts]
    device, sim = load_params(ROOT / "config")
    t_start = time.perf_counter()
    plans: dict[tuple[str, float], list[Plan]] = {}
    planning: dict[tuple[str, float], float | None] = {}
    made = plan_all([(f, mu_max) for f in files for mu_max in RANGES], args.search_budget_s,
                    args.plan_limit_s, args.jobs)
    stopped = []                                          # (part, mu_max) the plan limit stopped
    for f in files:
        for mu_max in RANGES:
            got = made[(f, mu_max)]
            if got is None:
                stopped.append((f.stem, mu_max))
                plans[(f.stem, mu_max)], planning[(f.stem, mu_max)] = [], None
                continue
            plans[(f.stem, mu_max)], planning[(f.stem, mu_max)] = got
            found = sum(p.steps is not None for p in plans[(f.stem, mu_max)])
            print(f"{f.stem} [0, {mu_max:g}]: {found}/{len(plans[(f.stem, mu_max)])} goals with a plan"
                  + (f" ({got[1]:.0f} s)" if got[1] is not None else " (cached)"), flush=True)
    args.stopped = stopped
    t_plan = time.perf_counter() - t_start
    if args.render:
        doc = json.loads(Path(args.render).read_text())
        write_report(doc["trials"], plans, args, doc["times"])
        print(f"wrote {args.out} from {args.render}")
        return
    cases, tasks = [], []
    for (part_name, mu_max), ps in plans.items():
        for plan in ps:
            if plan.steps is None:
                continue
            steps = [[list(map(float, w)) for w in s.waypoints] for s in plan.steps]
            m = plan.part.edge_count
            starts = [(q, None) for q in plan.initial] + [(None, seed) for seed in range(args.drops)]
            for mu in simulated_mus(mu_max):
                for q, seed in starts:
                    cases.append((part_name, mu_max, plan, mu, q, seed))
                    tasks.append((plan.part, steps, plan.start_pose,
                                  (q % m, PALM_NAMES[q // m]) if q is not None else None, seed or 0, mu, device, sim))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(trial, tasks, chunksize=4))
    t_sim = time.perf_counter() - t0
    records = []
    for (part_name, mu_max, plan, mu, q, seed), res in zip(cases, results):
        part = plan.part
        goals = set(plan.goal_class) if plan.goal_class else {plan.goal}
        beliefs = [{name(part, s) for s in st.belief} for st in plan.steps]
        left = next((k for k, (o, b) in enumerate(zip(res["observed"], beliefs)) if o not in b), None)
        records.append({"part": part_name, "mu_max": mu_max, "goal": name(part, plan.goal), "mu": mu,
                        "initial": name(part, q) if q is not None else "drop", "seed": seed,
                        "success": res["final"] in {name(part, g) for g in goals},
                        "left_belief_at": left, **res})
    times = {"planning": t_plan, "simulation": t_sim, "total": time.perf_counter() - t_start,
             "replanned": [f"{p} [0, {mu:g}] ({t:.0f} s)" for (p, mu), t in planning.items() if t is not None]}
    if args.json:
        Path(args.json).write_text(json.dumps({"trials": records, "times": times}, indent=1))
    write_report(records, plans, args, times)
    print(f"{len(records)} trials; planning {t_plan:.0f} s, simulation {t_sim:.0f} s; wrote {args.out}")


def rate(s: int, n: int) -> str:
    return f"{s}/{n} ({100.0 * s / n:.1f} %)" if n else "-"


def in_range(r: dict) -> bool:
    return r["mu"] <= r["mu_max"] + 1e-12


def first_departure(r: dict, plan: Plan) -> str:
    """Where a failed trial first left the plan's belief: step, motion, observed vs belief."""
    part = plan.part
    k = r["left_belief_at"]
    if k is None:
        return f"drop landed outside the initial belief ({r['start_observed']})" if r["initial"] == "drop" \
            else f"start not held ({r['start_observed']})"
    st = plan.steps[k]
    return (f"step {k + 1} ({st.direction} {st.phi_deg:.2f}): {r['observed'][k]}, belief "
            f"{{{', '.join(name(part, q) for q in st.belief)}}}")


def write_report(records: list[dict], plans: dict, args: argparse.Namespace, times: dict) -> None:
    parts = sorted({p for p, _ in plans})
    mus = sorted({r["mu"] for r in records})
    cell: dict = defaultdict(lambda: [0, 0])
    for r in records:
        where = "in" if in_range(r) else "out"     # (not a bool: False == 0.0 would be the mu 0 key)
        for key in ((r["part"], r["mu_max"], r["mu"]), ("all", r["mu_max"], r["mu"]),
                    (r["part"], r["mu_max"], where), ("all", r["mu_max"], where),
                    ("all", "any", where), (r["part"], r["mu_max"], r["goal"], where)):
            cell[key][0] += r["success"]
            cell[key][1] += 1
    lines = ["# Reliability of the all-goals plans in the simulator", "",
             f"Generated by `bench/reliability.py` ({time.strftime('%Y-%m-%d')}, Python {platform.python_version()}, "
             f"{os.cpu_count()} cores shared with other work): {len(records)} trials, "
             f"{times['simulation']:.0f} s wall simulating, {times['planning']:.0f} s planning "
             + (f"(planned now: {', '.join(times['replanned'])})" if times['replanned'] else "(plans from the cache)")
             + f"; {planner_version(PLANNER_SOURCES)}.", "",
             "For every example part and plan friction range [0, 0], [0, 0.1], [0, 0.2] the planner's "
             "all-goals plans (from the unknown initial state, default settings but a search budget of "
             f"{args.search_budget_s:g} s so the load of the machine does not stop a search) are run in the "
             "simulator from every state of their initial belief (placed at the start pose and settled) and "
             f"from {args.drops} seeded random drops (seeds 0..{args.drops - 1}, the same for every mu), at "
             f"mu {', '.join(f'{m:g}' for m in MUS)} and every {STEP_IN_RANGE:g} inside the plan's range. "
             "Success: the part ends in the goal (or its symmetry class). Trials at a mu inside the "
             "plan's range count towards the target, >= 99 % (the paper: 55 of 60 on its device); "
             "the others (in italics) show plans used outside the friction they were made for.", "",
             "## Summary", "",
             "| part | plans for mu in | goals with a plan | " + " | ".join(f"mu {m:g}" for m in mus)
             + " | **in range** |", "|---|---|---:|" + "---:|" * len(mus) + "---:|"]
    for p in parts + ["all"]:
        for mu_max in RANGES:
            ps = [pl for (pp, mm), v in plans.items() if mm == mu_max and (p == "all" or pp == p) for pl in v]
            found = sum(pl.steps is not None for pl in ps)
            if p != "all" and (p, mu_max) in getattr(args, "stopped", []):
                lines.append(f"| {p} | [0, {mu_max:g}] | not planned (stopped after {args.plan_limit_s:g} s) | "
                             + " | ".join("-" for _ in mus) + " | **-** |")
                continue
            cells = []
            for m in mus:
                s, n = cell[(p, mu_max, m)]
                text = rate(s, n) if n else "-"
                cells.append(text if m <= mu_max + 1e-12 or not n else f"*{text}*")
            label = "**all**" if p == "all" else p
            lines.append(f"| {label} | [0, {mu_max:g}] | {found}/{len(ps)} | " + " | ".join(cells)
                         + f" | **{rate(*cell[(p, mu_max, 'in')])}** |")
    s, n = cell[("all", "any", "in")]
    lines += ["", f"All plans at a mu inside their range: **{rate(s, n)}** (target >= 99 %).", ""]
    stopped = getattr(args, "stopped", [])
    if stopped:
        lines += [f"Not planned (planning the part's all-goals plans for the range took longer than the "
                  f"{args.plan_limit_s:g} s wall-time limit of this run, library and search together; "
                  "no trials, and the 'all' rows do not include them): "
                  + ", ".join(f"{pp} [0, {mm:g}]" for pp, mm in stopped) + ".", ""]
    no_plan = sorted({(pp, mm, pl.reason) for (pp, mm), v in plans.items() for pl in v if pl.steps is None})
    if no_plan:
        lines += ["Goals without a plan:", ""]
        for pp, mm, reason in no_plan:
            count = sum(pl.steps is None and pl.reason == reason for pl in plans[(pp, mm)])
            lines.append(f"- {pp}, [0, {mm:g}], {count} goal(s): {reason}")
        lines.append("")
    lines += ["## Per goal (Table 1 of the paper)", "",
              "Successes / trials at the mu values inside the plan's range (placed initial states and drops "
              "together); '-' where the goal has no plan.", ""]
    for p in parts:
        goals = sorted({r["goal"] for r in records if r["part"] == p} |
                       {name(pl.part, pl.goal) for mm in RANGES for pl in plans[(p, mm)]},
                       key=lambda g: (g.split(":")[1], int(g.split(":")[0])))
        lines += [f"### {p}", "", "| goal | " + " | ".join(f"plan for [0, {mm:g}]" for mm in RANGES) + " |",
                  "|---|" + "---:|" * len(RANGES)]
        for g in goals:
            cells = []
            for mm in RANGES:
                pl = next((pl for pl in plans[(p, mm)] if name(pl.part, pl.goal) == g), None)
                cells.append("not planned" if pl is None else "-" if pl.steps is None
                             else f"{rate(*cell[(p, mm, g, 'in')])}, {len(pl.steps)} steps")
            lines.append(f"| {g} | " + " | ".join(cells) + " |")
        lines.append("")
    plan_of = {(pp, mm, name(pl.part, pl.goal)): pl for (pp, mm), v in plans.items() for pl in v}
    failed = [r for r in records if in_range(r) and not r["success"]]
    lines += ["## Failures inside the plan's friction range", ""]
    if not failed:
        lines.append("None.")
    else:
        lines += ["| part | plan for | goal | mu | start | first left the belief | final |",
                  "|---|---|---|---:|---|---|---|"]
        for r in failed:
            start = r["initial"] if r["initial"] != "drop" else f"drop {r['seed']} ({r['start_observed']})"
            lines.append(f"| {r['part']} | [0, {r['mu_max']:g}] | {r['goal']} | {r['mu']:g} | {start} | "
                         f"{first_departure(r, plan_of[(r['part'], r['mu_max'], r['goal'])])} | {r['final']} |")
    outside = [r for r in records if not in_range(r) and not r["success"]]
    lines += ["", "## Failures outside the plan's friction range", "",
              f"{len(outside)} of {sum(not in_range(r) for r in records)} trials. Where they first left the "
              "plan's belief, by what the part did there:", ""]
    kinds: dict = defaultdict(int)
    for r in outside:
        k = r["left_belief_at"]
        obs = r["observed"][k] if k is not None else r["start_observed"]
        what = "fell" if obs == "fell" else "wedged" if obs == "wedged" else "moving" if obs == "moving" else \
            "ended in a state outside the belief" if k is not None else "start outside the initial belief"
        kinds[(r["mu_max"], r["mu"], what)] += 1
    lines += ["| plan for | mu | what happened | trials |", "|---|---:|---|---:|"]
    for (mm, m, what), n in sorted(kinds.items()):
        lines.append(f"| [0, {mm:g}] | {m:g} | {what} | {n} |")
    path = Path(args.out)
    old = path.read_text() if path.exists() else ""
    kept = [old.find(h) for h in ("\n## Notes", "\n## Faults") if h in old]   # the hand-written sections
    keep = old[min(kept):] if kept else ""
    path.write_text("\n".join(lines) + "\n" + keep)


if __name__ == "__main__":
    main()
