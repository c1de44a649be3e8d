"""Agreement study: the simulator against the planner's transitions, motion by motion (issue 3).

For every example part (config/parts/*.yaml), every motion of the planner's library and every
state the model says can rest at the motion's start, the part is placed in that state, the
motion's path is run at the joint speed limits, the part settles, and the observed state is
compared with the planner's prediction:

- frictionless library (mu in [0, 0]), simulated at mu = 0: the predicted state (more than one
  where the planner's fall lag lets a fall end in more than one well);
- friction library (mu in [0, MU_MAX]), simulated at each --mu: the observed state must be in
  the predicted set.

Cases per library motion:
- `half`: the half tilt from the start pose, from every state that can rest there;
- `tilt`: a full tilt at the library opening, placed at the tilt's start (one palm
  horizontal), from every state of the motion's transition map;
- `change+tilt`: the same tilt preceded by its change of opening from the start opening with
  the same palm horizontal (as in a plan), from every state that can rest there; prediction:
  the tracker along the whole path.

A start state the model holds only with more friction than the simulated mu is not a case at
that mu. A start the model forbids the motion from (`failure`: may leave the palm, may end
wedged) is counted apart: the planner never uses that motion from that state.

Every disagreement is run again to find its cause, first match wins:
1. `start not held`: the placed start state did not stay in the simulator;
2. `wedged`: the part ended at rest on two vertices, flush on no palm;
3. `change of opening`: (change+tilt) after the change of opening alone the part was already
   in a state the model's opening change does not predict;
4. `critical opening`: the motion's opening is within the library's resolution of an opening
   where its transition map changes (margin below the resolution), where the model itself
   cannot tell the outcome;
5. `overshoot`: with twice the damping the simulator agrees: the falling part kept enough
   kinetic energy to pass a shallow well;
6. `tilt speed`: with the joints at a tenth of their speed limits the simulator agrees: the
   fall takes time while the tilt goes on (the model falls at a fixed pose);
7. `other`.

Run: .venv/bin/python bench/agreement.py [--parts NAME ...] [--mu 0.1 0.2] [--jobs 2]
Writes docs/agreement.md and docs/img/agreement.png (and, with --json, every case).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import time
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench_doc import planner_version

import palm_planner
from palm_planner.config import load_planner_settings
from palm_planner.friction import FrictionRange
from palm_planner.geometry import Part
from palm_planner.mechanics import LEFT, PALM_NAMES, RIGHT, ConeMechanics
from palm_planner.motions import CCW, CW, Motion, tilt_start
from palm_planner.part_io import load_part
from palm_planner.planning import Planner
from palm_planner.tracking import Outcome, Tracker
from palm_sim.config import DeviceParams, SimParams, load_params
from palm_sim.executor import execute
from palm_sim.placement import place
from palm_sim.world import PalmWorld

ROOT = Path(__file__).resolve().parents[1]
PLANNER_SOURCES = Path(palm_planner.__file__).resolve().parent   # the planner actually imported
MU_MAX = 0.2
DAMPING_FACTOR = 2.0     # the `overshoot` rerun
SLOW_FACTOR = 10.0       # the `tilt speed` rerun
CAUSES = ("start not held", "wedged", "change of opening", "critical opening", "overshoot", "tilt speed", "other")


@dataclass(frozen=True)
class Case:
    """One simulation: a start state, a path (degrees) and the model's prediction."""

    part: str
    library: str                 # "frictionless" | "friction"
    kind: str                    # "half" | "tilt" | "change+tilt"
    direction: str
    phi_deg: float               # the motion's opening
    margin_deg: float            # distance of the opening from a change of the transition map
    start: int                   # state index
    path: tuple[tuple[float, float], ...]
    predicted: frozenset[int]    # with the other labels of a rest flush on both palms
    failure: str | None
    mu: float                    # simulated friction
    after_change: frozenset[int] | None   # change+tilt: the model's states after the change


def _deg(pose: tuple[float, float]) -> tuple[float, float]:
    return math.degrees(pose[0]), math.degrees(pose[1])


def _held_at(tracker: Tracker, q: int, pose: tuple[float, float], mu: float) -> bool:
    """The model holds q at this pose with friction mu (the nearest level of the tracker)."""
    reg = tracker.regions(pose[0])
    level = min(range(len(reg.levels)), key=lambda k: abs(reg.levels[k] - mu))
    return reg.held(level, q, pose[1]) and reg.cfg.reach[q] <= tracker.mech.palm_length


def _with_twins(mech: ConeMechanics, phi: float, states: frozenset[int]) -> frozenset[int]:
    """States and the other labels of the same rests (an edge flush on each palm)."""
    twins = mech.twins(phi)
    return frozenset(states).union(*(twins[q] for q in states)) if states else frozenset()


def _then_tilt(tracker: Tracker, motion: Motion, tilt: list, change: Outcome) -> Outcome:
    """The outcome of a change of opening followed by the motion's tilt, composed as the
    search does (the library's opening changes share their legs, so this is much cheaper
    than tracking the whole path from every state)."""
    if change.failure:
        return change
    ends: set[int] = set()
    for s in change.states:
        out = motion.transitions.get(s) or tracker.track(s, tilt)
        if out.failure:
            return out
        ends |= out.states
    return Outcome(frozenset(ends))


def library_cases(part: Part, label: str, friction: FrictionRange, mus: list[float]) -> tuple[list[Case], dict]:
    """Every case of one library, and facts about the library."""
    settings = load_planner_settings(ROOT / "config", mu_min=friction.mu_min, mu_max=friction.mu_max)
    t0 = time.perf_counter()
    # the planner's own tracker and library (its fall lag and pivot tie band; without the full
    # tilts it leaves out next to map changes, with them where no plan can start)
    planner = Planner(part, settings, defer_blocked=False)
    mech, tracker, lib = planner.mechanics, planner.tracker, planner.library
    info = {"build_s": time.perf_counter() - t0, "resolution_deg": math.degrees(settings.resolution),
            "motions": {d: len(lib.full[d]) for d in (CW, CCW)}, "fall_lag_deg": math.degrees(tracker.fall_lag),
            "pivot_tie_deg": math.degrees(tracker.pivot_tie)}
    home_phi = settings.limits.start[0]
    cases: list[Case] = []

    def add(motion: Motion, kind: str, path: list, starts: dict, after: dict | None = None) -> None:
        end_phi = path[-1][0]
        for mu in mus:
            for q, out in sorted(starts.items()):
                if _held_at(tracker, q, path[0], mu):
                    cases.append(Case(part.name, label, kind, motion.direction, math.degrees(motion.phi),
                                      math.degrees(motion.margin), q, tuple(_deg(p) for p in path),
                                      _with_twins(mech, end_phi, out.states), out.failure, mu,
                                      _with_twins(mech, path[1][0], after[q].states) if after else None))

    for motion in lib.half:
        add(motion, "half", motion.path_from(settings.limits.start), motion.transitions)
    for direction in (CW, CCW):
        landing_side = LEFT if direction == CW else RIGHT     # the palm horizontal at the tilt's start
        for motion in lib.full[direction]:
            add(motion, "tilt", motion.path_from(tilt_start(direction, motion.phi)), motion.transitions)
            home = tilt_start(direction, home_phi)
            path = motion.path_from(home)
            if len(path) > 2:
                starts = tracker.restable(home)
                after = {q: lib.opening_change(q, landing_side, home_phi, motion.phi) for q in starts}
                add(motion, "change+tilt", path, {q: _then_tilt(tracker, motion, path[1:], out)
                                                  for q, out in after.items()}, after)
    return cases, info


def _nearest_flush(world: PalmWorld) -> str:
    """The edge nearest to lying flush on a palm it touches, and how far off (for wedges)."""
    best = (math.inf, "")
    theta = world.part_pose[2]
    hull = world.hull_world()
    tol = world.sim.contact_tol * world.unit
    for palm in PALM_NAMES:
        _, n = world.palm_frame(palm)
        touching = hull @ n <= tol
        for i, a in enumerate(world.part.normals):
            if not (touching[i] or touching[(i + 1) % len(hull)]):
                continue
            outward = np.array([math.cos(a + theta), math.sin(a + theta)])
            off = math.degrees(math.acos(max(-1.0, min(1.0, -float(outward @ n)))))
            best = min(best, (off, f"{i}:{palm} {off:.1f} deg off flush"))
    return best[1]


def simulate(task: tuple) -> dict:
    """Worker: the case's path from its start state; `split` runs a change+tilt as two steps
    (change, settle, tilt) to see the state after the change."""
    part, case, device, sim, split = task
    m = part.edge_count
    q = case.start
    steps = [list(case.path[:2]), list(case.path[1:])] if split else [list(case.path)]
    world = PalmWorld(part, case.mu, device, sim)
    place(world, q % m, PALM_NAMES[q // m], *case.path[0])
    world.settle()
    run = execute(world, steps)
    return {"start": str(run.initial), "steps": [str(s.observed) for s in run.steps],
            "final": str(run.final), "settled": bool(run.steps and run.steps[-1].settled),
            "wedge": _nearest_flush(world) if run.final.kind == "wedged" else None}


def measure_falls(task: tuple) -> list[dict]:
    """Worker: a frictionless full tilt streamed to the palms in 10 ms setpoints (at the tilt
    speed limit), sampling the part's orientation in the cone frame; for every fall (the
    orientation changing by more than 0.5 deg) from a state the model knows, the tilt the
    palms covered between the model's exit from that state and the end of the fall."""
    part, case, device, sim = task
    m = part.edge_count
    cfg = ConeMechanics(part, device.palm_length).configure(math.radians(case.phi_deg))
    world = PalmWorld(part, 0.0, device, sim)
    place(world, case.start % m, PALM_NAMES[case.start // m], *case.path[0])
    world.settle()
    (phi, _), (_, beta_end) = case.path
    samples = [(world.pose[1], world.part_pose[2] - math.radians(world.pose[1]))]
    still = 0
    while still < 20 and world.time < 60.0:       # to the end, then until 0.2 s without turning
        world.drive_toward(phi, beta_end, 0.01)
        samples.append((world.pose[1], world.part_pose[2] - math.radians(world.pose[1])))
        at_end = abs(world.pose[1] - beta_end) < 1e-9
        still = still + 1 if at_end and abs(samples[-1][1] - samples[-2][1]) < 1e-5 else 0
    beta = np.array([b for b, _ in samples])
    psi = np.degrees(np.unwrap([p for _, p in samples]))
    moving = np.abs(np.diff(psi)) > 0.02          # > 2 deg/s relative to the cone
    sign = 1.0 if beta_end > case.path[0][1] else -1.0
    falls, i = [], 0
    while i < len(moving):
        if not moving[i]:
            i += 1
            continue
        j = i
        while j < len(moving) and moving[j:j + 5].any():
            j += 1
        if abs(psi[j] - psi[i]) > 0.5:
            off = np.abs(np.mod(np.degrees(cfg.psi) - psi[i] + 180.0, 360.0) - 180.0)
            q = int(np.argmin(off))
            exit_deg = math.degrees(cfg.hi[q] if sign > 0 else cfg.lo[q])
            if off[q] < 1.0 and math.isfinite(exit_deg):
                falls.append({"part": case.part, "phi_deg": case.phi_deg, "direction": case.direction,
                              "left": q, "lag_deg": float(sign * (beta[j] - exit_deg))})
        i = j + 1
    return falls


def state_name(part: Part, q: int) -> str:
    m = part.edge_count
    return f"{q % m}:{PALM_NAMES[q // m]}"


def _pool_map(tasks: list[tuple], jobs: int) -> list[dict]:
    if not tasks:
        return []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(simulate, tasks, chunksize=max(1, min(8, len(tasks) // (4 * jobs)))))


def diagnose(cases: list[Case], results: list[dict], parts: dict[str, Part], device: DeviceParams,
             sim: SimParams, resolution_deg: float, jobs: int) -> list[dict]:
    """Reruns of the disagreements (split, more damping, slower joints) and the cause of each."""
    damped = dataclasses.replace(sim, linear_damping_per_s=sim.linear_damping_per_s * DAMPING_FACTOR,
                                 angular_damping_per_s=sim.angular_damping_per_s * DAMPING_FACTOR)
    slow = dataclasses.replace(device, **{k: getattr(device, k) / SLOW_FACTOR for k in (
        "hinge_speed_deg_s", "tilt_speed_deg_s", "hinge_accel_deg_s2", "tilt_accel_deg_s2")})
    variants = {"split": (device, sim, True), "damped": (device, damped, False), "slow": (slow, sim, False)}
    tasks, keys = [], []
    for i, c in enumerate(cases):
        for v, (dev, sp, split) in variants.items():
            if v == "split" and c.kind != "change+tilt":
                continue
            tasks.append((parts[c.part], c, dev, sp, split))
            keys.append((i, v))
    reruns: dict[int, dict[str, dict]] = defaultdict(dict)
    for (i, v), res in zip(keys, _pool_map(tasks, jobs)):
        reruns[i][v] = res
    out = []
    for i, (c, r) in enumerate(zip(cases, results)):
        part = parts[c.part]
        agrees = {v: res["final"] in {state_name(part, q) for q in c.predicted} for v, res in reruns[i].items()}
        after = reruns[i].get("split", {}).get("steps", [None])[0]
        if r["start"] != state_name(part, c.start):
            cause = "start not held"
        elif r["final"] == "wedged":
            cause = "wedged"
        elif c.after_change is not None and after not in {state_name(part, q) for q in c.after_change}:
            cause = "change of opening"
        elif c.margin_deg < resolution_deg:
            cause = "critical opening"
        elif agrees["damped"]:
            cause = "overshoot"
        elif agrees["slow"]:
            cause = "tilt speed"
        else:
            cause = "other"
        out.append({"cause": cause, "after_change": after, "damped": reruns[i]["damped"]["final"],
                    "slow": reruns[i]["slow"]["final"]})
    return out


def rate(a: int, n: int) -> str:
    return f"{a}/{n} ({100.0 * a / n:.1f} %)" if n else "-"


def figure(rows: dict, parts: list[str], columns: list[str], path: Path) -> None:
    """Grouped bars: agreement rate per part and simulated friction."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 4.0))
    width = 0.8 / len(columns)
    for k, col in enumerate(columns):
        vals = [100.0 * rows[(p, col)][0] / rows[(p, col)][1] if rows[(p, col)][1] else np.nan for p in parts]
        ax.bar(np.arange(len(parts)) + (k - (len(columns) - 1) / 2) * width, vals, width, label=col)
    ax.axhline(98.0, color="k", lw=0.8, ls="--", label="98 % (frictionless target)")
    ax.set_xticks(np.arange(len(parts)), parts)
    ax.set_ylim(90, 100.5)
    ax.set_ylabel("agree (%)")
    ax.set_title("Simulator vs planner transitions, every library motion and start state")
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=len(columns) + 1)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def build_cases(parts: dict, tasks: list, limit_s: float, jobs: int) -> tuple[dict, list]:
    """library_cases of every (part, library), up to `jobs` at once, each in a child process
    stopped after `limit_s` s wall (a friction library's opening changes, tracked from every
    start state to every library opening, can take far longer than the library itself).
    Returns {(part, label): (cases, info)} and the (part, label) the limit stopped."""
    import multiprocessing as mp
    ctx = mp.get_context("fork")
    built, stopped, pending, running = {}, [], list(tasks), {}
    while pending or running:
        while pending and len(running) < max(1, jobs):
            pname, label, friction, mus = pending.pop(0)
            pool = ctx.Pool(1)
            running[(pname, label)] = (pool, pool.apply_async(library_cases, (parts[pname], label, friction, mus)),
                                       time.perf_counter())
        for key, (pool, res, t0) in list(running.items()):
            res.wait(0.2)
            if res.ready():
                built[key] = res.get()
                pool.close()
                pool.join()
                del running[key]
                print(f"{key[0]} {key[1]}: {len(built[key][0])} cases, library {built[key][1]['build_s']:.1f} s, "
                      f"cases {time.perf_counter() - t0:.0f} s", flush=True)
            elif time.perf_counter() - t0 > limit_s:
                pool.terminate()
                pool.join()
                del running[key]
                stopped.append(key)
                print(f"{key[0]} {key[1]}: stopped after {limit_s:g} s", flush=True)
    return built, stopped


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=None, help="part names (default: every config/parts/*.yaml)")
    ap.add_argument("--mu", type=float, nargs="*", default=[0.1, 0.2],
                    help="friction values simulated against the friction library (none: frictionless study only)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--damping", type=float, default=None, help="override sim.yaml's damping rates (1/s at r_g = 1 m)")
    ap.add_argument("--library-limit-s", type=float, default=900.0,
                    help="wall-time limit of building one library's cases (default 900 s); a library "
                         "stopped by it is left out of the report, which says so")
    ap.add_argument("--json", default=None, help="also write every case here")
    ap.add_argument("--out", default=str(ROOT / "docs" / "agreement.md"))
    ap.add_argument("--figure", default=str(ROOT / "docs" / "img" / "agreement.png"))
    args = ap.parse_args()

    files = sorted((ROOT / "config" / "parts").glob("*.yaml"))
    parts = {f.stem: load_part(f) for f in files if not args.parts or f.stem in args.parts}
    device, sim = load_params(ROOT / "config")
    if args.damping is not None:
        sim = dataclasses.replace(sim, linear_damping_per_s=args.damping, angular_damping_per_s=args.damping)
    t_start = time.perf_counter()
    cases: list[Case] = []
    libs: dict[tuple[str, str], dict] = {}
    tasks = [(pname, label, friction, mus) for pname in parts
             for label, friction, mus in (("frictionless", FrictionRange(0.0, 0.0), [0.0]),
                                          ("friction", FrictionRange(0.0, MU_MAX), args.mu)) if mus]
    built, stopped = build_cases(parts, tasks, args.library_limit_s, args.jobs)
    for pname, label, _, _ in tasks:
        if (pname, label) not in built:
            continue
        more, info = built[(pname, label)]
        cases += more
        libs[(pname, label)] = info
    args.stopped = stopped
    t_sim = time.perf_counter()
    results = _pool_map([(parts[c.part], c, device, sim, False) for c in cases], args.jobs)
    sim_s = time.perf_counter() - t_sim
    agree = [c.failure is None and r["final"] in {state_name(parts[c.part], q) for q in c.predicted}
             for c, r in zip(cases, results)]
    bad = [i for i, (c, ok) in enumerate(zip(cases, agree)) if c.failure is None and not ok]
    t_diag = time.perf_counter()
    t_falls = time.perf_counter()
    fall_cases = [c for c in cases if c.library == "frictionless" and c.kind == "tilt"]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        falls = [f for fs in pool.map(measure_falls, [(parts[c.part], c, device, sim) for c in fall_cases],
                                      chunksize=4) for f in fs]
    falls_s = time.perf_counter() - t_falls
    resolution = next(iter(libs.values()))["resolution_deg"]
    diags = dict(zip(bad, diagnose([cases[i] for i in bad], [results[i] for i in bad], parts, device, sim,
                                   resolution, args.jobs)))
    diag_s = time.perf_counter() - t_diag
    records = []
    for i, (c, r, ok) in enumerate(zip(cases, results, agree)):
        part = parts[c.part]
        records.append({"part": c.part, "library": c.library, "kind": c.kind, "direction": c.direction,
                        "phi_deg": round(c.phi_deg, 4), "margin_deg": round(c.margin_deg, 4),
                        "start": state_name(part, c.start), "mu": c.mu,
                        "path": [[round(v, 4) for v in p] for p in c.path],
                        "predicted": sorted(state_name(part, q) for q in c.predicted), "failure": c.failure,
                        "observed_start": r["start"], "observed": r["final"], "settled": r["settled"],
                        "wedge": r["wedge"], "agree": ok, **diags.get(i, {})})
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=1))
    total = time.perf_counter() - t_start
    write_report(records, libs, list(parts), args, sim, device, resolution, falls,
                 {"total": total, "sim": sim_s, "diag": diag_s, "falls": falls_s})
    print(f"{len(records)} cases, {len(bad)} disagreements; simulation {sim_s:.0f} s, reruns {diag_s:.0f} s, "
          f"total {total:.0f} s; wrote {args.out} and {args.figure}")


def write_report(records: list[dict], libs: dict, parts: list[str], args: argparse.Namespace, sim: SimParams,
                 device: DeviceParams, resolution_deg: float, falls: list[dict], times: dict) -> None:
    columns = ["mu 0 (frictionless)"] + [f"mu {mu:g} (friction library)" for mu in args.mu]

    def column(r: dict) -> str:
        return columns[0] if r["library"] == "frictionless" else f"mu {r['mu']:g} (friction library)"

    rows: dict = defaultdict(lambda: [0, 0])
    excluded: dict = defaultdict(int)
    kinds: dict = defaultdict(lambda: [0, 0])
    for r in records:
        if r["failure"] is not None:
            excluded[(r["part"], column(r))] += 1
            continue
        for key in ((r["part"], column(r)), ("all", column(r))):
            rows[key][0] += r["agree"]
            rows[key][1] += 1
        kinds[(r["kind"], column(r))][0] += r["agree"]
        kinds[(r["kind"], column(r))][1] += 1
    figure(rows, parts, columns, Path(args.figure))
    lines = ["# Agreement of the simulator with the planner's transitions", "",
             f"Generated by `bench/agreement.py` ({time.strftime('%Y-%m-%d')}, {platform.python_version()}, "
             f"{os.cpu_count()} cores shared with other work; {times['total']:.0f} s wall: "
             f"{times['sim']:.0f} s simulating the cases, {times['diag']:.0f} s rerunning the disagreements, "
             f"{times['falls']:.0f} s timing falls; {planner_version(PLANNER_SOURCES)}). "
             f"Simulator settings from config/sim.yaml and config/device.yaml: "
             f"{1 / sim.time_step_s:.0f} Hz, damping {sim.linear_damping_per_s:g} /s at r_g = 1 m, joints at "
             f"their speed limits, settle {sim.settle_time_s:g} s at rest after the motion.", "",
             "Every motion of the planner's library for each example part (the half tilts from the start "
             "pose; every full cw/ccw tilt at its library opening, placed at the tilt's start, and again "
             "preceded by its change of opening from the start opening), from every state the model lets "
             "rest at the motion's start, is simulated and the observed end state compared with the "
             "planner's: at mu 0 with the frictionless library, at mu "
             + ", ".join(f"{mu:g}" for mu in args.mu) + f" with the library for friction in [0, {MU_MAX:g}] "
             "(the observed state must be in the predicted set, at mu 0 too). Rests flush on two palms count under "
             "either label. Starts the model forbids the motion from (it may leave the palm or end "
             "wedged; the planner never uses them) are not counted; their number is in brackets.", ""]
    stopped = getattr(args, "stopped", [])
    if stopped:
        lines += ["**Left out**: building the cases of "
                  + ", ".join(f"the {lab} library of the {p}" for p, lab in stopped)
                  + f" (its opening changes from the start opening, tracked from every start state) took "
                  f"longer than this run's {args.library_limit_s:g} s wall-time limit; those cells are '-' and "
                  "the 'all' row does not include them.", ""]
    lines += ["![agreement per part and friction](img/agreement.png)", "",
             "| part | library motions (cw+ccw), frictionless / friction | "
             + " | ".join(columns) + " |", "|---|---|" + "---:|" * len(columns)]
    for p in parts + ["all"]:
        lib = ("-" if p == "all" else
               " / ".join(f"{libs[(p, lab)]['motions'][CW]}+{libs[(p, lab)]['motions'][CCW]}"
                          for lab in ("frictionless", "friction") if (p, lab) in libs))
        cells = []
        for col in columns:
            a, n = rows[(p, col)]
            ex = sum(v for (pp, cc), v in excluded.items() if cc == col and (pp == p or p == "all"))
            cells.append(rate(a, n) + (f" [{ex}]" if ex else ""))
        name = "**all**" if p == "all" else p
        lines.append(f"| {name} | {lib} | " + " | ".join(cells) + " |")
    a, n = rows[("all", columns[0])]
    multi = sum(len(r["predicted"]) > 1 for r in records if r["library"] == "frictionless" and r["failure"] is None)
    lag = next(iter(libs.values()))["fall_lag_deg"]
    tie = max(v["pivot_tie_deg"] for v in libs.values())
    lines += ["", f"Frictionless agreement over the example parts' libraries: **{100.0 * a / n:.1f} %** "
              f"({a}/{n}; target >= 98 %). "
              + (f"The planner's model includes a fall lag of {lag:g} deg "
                 "(planner.yaml fall_time_s at the tilt speed limit; see the last section): a falling part may "
                 "also land where a well opens within that much more tilt"
                 + (f", and in its frictionless libraries a state left within {tie:g} deg of a pivot tie may fall "
                    "either way (planner.yaml pivot_tie_deg, README)" if tie else "")
                 + f"; so {multi} of the {n} frictionless predictions hold more than one state." if lag else
                 "The planner's model has no fall lag (a part that loses its state falls at that pose; "
                 "see the last section for how long falls take in the simulator): every frictionless "
                 f"prediction is one rest ({multi} of the {n} under two labels, flush on both palms)."), "",
              "By kind of case:", "", "| kind | " + " | ".join(columns) + " |", "|---|" + "---:|" * len(columns)]
    for kind in ("half", "tilt", "change+tilt"):
        lines.append(f"| {kind} | " + " | ".join(rate(*kinds[(kind, col)]) for col in columns) + " |")
    bad = [r for r in records if r["failure"] is None and not r["agree"]]
    lines += ["", "## Disagreements by cause", "",
              "Each disagreement was run again: split after the change of opening (change+tilt), with "
              f"{DAMPING_FACTOR:g}x the damping, and with the joints at 1/{SLOW_FACTOR:g} of their speed and "
              "acceleration limits; the cause is the first that applies of: the start state did not hold; "
              "the part ended wedged (two vertices, flush on no palm); the change of opening alone already "
              "took the part out of the model's prediction; the opening is within the library's resolution "
              f"({resolution_deg:g} deg) of a change of the transition map; more damping agrees "
              "(overshoot); slower joints agree (tilt speed); other.", "",
              "| cause | " + " | ".join(columns) + " |", "|---|" + "---:|" * len(columns)]
    counts = Counter((r["cause"], column(r)) for r in bad)
    for cause in CAUSES:
        if any(counts[(cause, col)] for col in columns):
            lines.append(f"| {cause} | " + " | ".join(str(counts[(cause, col)]) for col in columns) + " |")
    lines += ["", "## Every disagreement", "",
              "| part | mu | kind | motion | margin (deg) | start | predicted | observed | after change | "
              "2x damping | slow joints | cause |", "|---|---:|---|---|---:|---|---|---|---|---|---|---|"]
    for r in sorted(bad, key=lambda r: (r["part"], r["library"] != "frictionless", r["mu"], r["cause"],
                                        r["direction"], r["phi_deg"], r["kind"], r["start"])):
        obs = r["observed"] + (f" ({r['wedge']})" if r["wedge"] else "")
        lines.append(f"| {r['part']} | {r['mu']:g} | {r['kind']} | {r['direction']} {r['phi_deg']:.3f} | "
                     f"{r['margin_deg']:.3f} | {r['start']} | {', '.join(r['predicted'])} | {obs} | "
                     f"{r['after_change'] or '-'} | {r['damped']} | {r['slow']} | {r['cause']} |")
    lags = np.array([f["lag_deg"] for f in falls])
    lines += ["", "## How long falls take (the planner's fall lag)", "",
              "The quasi-static model lets a part that loses its state fall at that pose. In the simulator "
              "it leaves its balance from rest and takes time to fall, while the palms turn on. Every "
              "frictionless library tilt (cases `tilt` at mu 0), streamed to the palms at the tilt speed "
              f"limit ({device.tilt_speed_deg_s:g} deg/s), was sampled every 10 ms; for each fall from a "
              "state the model knows, the tilt covered between the model's exit from it and the end of the "
              f"fall. {len(lags)} falls ({times['falls']:.0f} s):", "",
              "| part | falls | median (deg) | 90 % | 99 % | max |", "|---|---:|---:|---:|---:|---:|"]
    for p in parts + ["all"]:
        v = lags if p == "all" else np.array([f["lag_deg"] for f in falls if f["part"] == p])
        if v.size:
            q50, q90, q99 = np.percentile(v, [50, 90, 99])
            lines.append(f"| {'**all**' if p == 'all' else p} | {v.size} | {q50:.1f} | {q90:.1f} | {q99:.1f} | "
                         f"{v.max():.1f} |")
    path = Path(args.out)
    old = path.read_text() if path.exists() else ""
    keep = old[old.find("\n## Notes"):] if "\n## Notes" in old else ""
    path.write_text("\n".join(lines) + "\n" + keep)


if __name__ == "__main__":
    main()
