"""Planner speed: all-goals planning (motion library + one search) for the pentagon and for
random convex parts of 6, 12, 24 and 48 vertices, frictionless and with friction.

Run: .venv/bin/python bench/plan_bench.py [--quick] [--repeats N] [--budget-s S] [--no-write]
(or `make bench`). Each case runs in its own subprocess; the time measured is in-process
(`Planner(part, settings)` then `plan_goals(every goal)`), best of N repeats with a fresh
Planner each time (the Tracker's and ConeMechanics' caches are per instance, so each repeat is
cold). Process start and imports are not timed. A case that exceeds `--budget-s` is stopped
and reported as over budget. The library's sources are copied to a temporary directory at the
start and every case imports that copy, so edits made to the working tree during the run do
not mix versions. Once every part of a size is over budget for a friction value,
larger sizes are skipped for it. One cProfile run of the pentagon and of a 48-gon says where
the time goes. Writes the section "## Planner (bench/plan_bench.py)" of docs/benchmarks.md
and prints it; progress goes to stderr.

Targets (2-core machine): pentagon, all goals, <= 50 ms frictionless and <= 250 ms with
friction (mu_max = 0.2); 48-gon <= 3 s frictionless.
"""
from __future__ import annotations

import argparse
import cProfile
import datetime
import gc
import hashlib
import json
import math
import os
import pstats
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_doc import code_version, machine_line, print_and_write, probe_text, speed_probe

ROOT = Path(__file__).resolve().parent.parent
CONFIG_DIR = ROOT / "config"
PENTAGON_FILE = CONFIG_DIR / "parts" / "pentagon.yaml"
DOC = ROOT / "docs" / "benchmarks.md"
SECTION = "## Planner (bench/plan_bench.py)"
SIZES = (6, 12, 24, 48)
QUICK_SIZES = (6, 12)
PARTS_PER_SIZE = 3
MUS = (0.0, 0.2)
RADIUS_MM = 40.0
LIBRARY_SRC = ROOT / "src" / "palm_planner" / "palm_planner"
SNAPSHOT_ENV = "PLAN_BENCH_SNAPSHOT"
TARGETS = {("pentagon", 0.0): 0.050, ("pentagon", 0.2): 0.250, (48, 0.0): 3.0}
# where search.MAX_NODES is checked (the frictionless search expands a layer in one vectorised step)
NODE_CHECK = "checked once per belief expanded with friction, once per breadth-first layer without"


def log(msg: str) -> None:
    print(f"[plan_bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


# --- parts ---------------------------------------------------------------------------------
def random_outline(n: int, seed: int, radius: float = RADIUS_MM) -> list[list[float]]:
    """n points at sorted random angles around a circle (one per sector of 2 pi / n, jittered
    by up to +-30 % of the sector) with radial noise of up to +-30 % of the sagitta of a
    sector's chord, so that the hull usually keeps every point (the caller checks)."""
    import numpy as np
    rng = np.random.default_rng(seed)
    sector = 2.0 * math.pi / n
    angles = np.sort(np.arange(n) * sector + rng.uniform(-0.3, 0.3, n) * sector)
    sagitta = radius * (1.0 - math.cos(0.5 * sector))
    radii = radius + rng.uniform(-0.3, 0.3, n) * sagitta
    return [[float(r * math.cos(a)), float(r * math.sin(a))] for r, a in zip(radii, angles)]


def random_parts(n: int, count: int) -> list[dict]:
    """`count` parts whose hull has exactly n vertices; seeds n*1000, n*1000+1, ... (a seed is
    skipped when its hull loses a vertex)."""
    from palm_planner.errors import PalmInputError
    from palm_planner.geometry import make_part
    out, seed = [], n * 1000
    while len(out) < count:
        if seed > n * 1000 + 10_000:
            raise RuntimeError(f"no convex {n}-gon found in 10000 seeds")
        verts = random_outline(n, seed)
        try:
            part = make_part(verts, units="mm", name=f"rand{n}-s{seed}")
        except PalmInputError:
            part = None
        if part is not None and part.edge_count == n:
            out.append({"kind": "random", "name": part.name, "n": n, "seed": seed, "vertices": verts})
        seed += 1
    return out


def build_part(spec: dict):
    if spec["kind"] == "pentagon":
        from palm_planner.part_io import load_part
        return load_part(str(PENTAGON_FILE))
    from palm_planner.geometry import make_part
    return make_part(spec["vertices"], units="mm", name=spec["name"])


# --- one case, in the child process ---------------------------------------------------------
class BudgetExceeded(Exception):
    pass


def _alarm(_signum, _frame):
    raise BudgetExceeded()


def _arm(seconds: float) -> None:
    signal.setitimer(signal.ITIMER_REAL, max(seconds, 0.001))


def _disarm() -> None:
    signal.setitimer(signal.ITIMER_REAL, 0)


def one_run(part, settings, stage: list) -> dict:
    """One cold all-goals planning: a fresh Planner (library), then one search for every goal."""
    from palm_planner.planning import Planner
    stage[:] = ["library"]
    t0 = time.perf_counter()
    planner = Planner(part, settings)
    t1 = time.perf_counter()
    lib = planner.library
    stage[:] = ["search", {"library_s": t1 - t0, "motions_cw": len(lib.full["cw"]),
                           "motions_ccw": len(lib.full["ccw"]), "restable": len(lib.initial_states),
                           "deferred": lib.full_deferred,
                           "goals": len(planner.goal_states)}]
    results = []
    searched_s = []
    inner = planner.search.search

    def recording(*args, **kwargs):      # keeps the SearchResult (node count) and its time; negligible cost
        t = time.perf_counter()
        r = inner(*args, **kwargs)
        searched_s.append(time.perf_counter() - t)
        results.append(r)
        return r

    planner.search.search = recording
    plans = planner.plan_goals(planner.goal_states)
    t2 = time.perf_counter()
    lengths = sorted(len(p.steps) for p in plans if p.steps is not None)
    shortest = getattr(results[0], "shortest", None) if results else None
    return {**stage[1], "search_s": t2 - t1, "total_s": t2 - t0,
            "planned": sum(p.steps is not None for p in plans),
            # goals left without a plan that no search proved unreachable (the time budget or
            # the build limit stopped the search or a fallback first)
            "unanswered": sum(p.steps is None and not p.unreachable for p in plans),
            "nodes": results[0].nodes if results else None,
            "first_search_s": searched_s[0] if searched_s else None,
            "exhausted": results[0].exhausted if results else None,
            "fallback": bool(getattr(results[0], "fallback", False)) if results else False,
            "lengths": lengths,
            "shortest": (len(lengths) if shortest is None else
                         sum(1 for p in plans if p.steps is not None and p.goal in shortest))}


def _fn_label(key) -> str:
    filename, line, name = key
    if filename == "~":
        return name
    return f"{Path(filename).name}:{line}({name})"


def profile_summary(prof: cProfile.Profile, total: float) -> dict:
    """The top functions of a cProfile run, by cumulative and by own time."""
    stats = pstats.Stats(prof).stats   # key -> (cc, nc, tt, ct, callers)
    bench_file = Path(__file__).name
    rows = [(k, v) for k, v in stats.items()
            if not k[0].endswith(bench_file) and k[0] != "~"]
    by_cum = sorted(rows, key=lambda kv: kv[1][3], reverse=True)[:10]
    by_self = sorted(rows, key=lambda kv: kv[1][2], reverse=True)[:8]
    return {"profiled_total_s": total,
            "top_cum": [(_fn_label(k), v[1], v[3]) for k, v in by_cum],
            "top_self": [(_fn_label(k), v[1], v[2]) for k, v in by_self]}


PHASES = ("setup", "half tilts", "full tilts: grid maps", "full tilts: bisection",
          "full tilts: interval middles", "search setup", "search", "search: pair merging")
KINDS = ("held regions", "jam tables", "tracking", "array maps", "other")   # other: the planner's own code


class SectionTimer:
    """Wall time split by phase of the planning (what the planner is doing) and kind of work
    (the innermost of a few instrumented functions): a few perf_counter calls per instrumented
    call, so the overhead is small next to cProfile's."""

    def __init__(self):
        self.acc: dict[tuple[str, str], float] = {}
        self.calls: dict[tuple[str, str], int] = {}
        self.phase = ["setup"]
        self.kind = ["other"]
        self.changes_depth = 0
        self.grid_left = 0
        self.openings = {"fast": 0, "exact": 0}     # openings of array maps (frictionless library)
        self.region_openings = 0                   # openings whose Regions were made (Tracker._keep)
        self.t = time.perf_counter()

    def flush(self) -> None:
        now = time.perf_counter()
        key = (self.phase[-1], self.kind[-1])
        self.acc[key] = self.acc.get(key, 0.0) + now - self.t
        self.t = now

    def install(self) -> list:
        """Wrap the planner's methods (classes patched in this child process only)."""
        from palm_planner.motions import MotionLibrary
        from palm_planner.planning import Planner
        from palm_planner.search import HomingSearch
        from palm_planner import tracking
        timer, undo = self, []

        def wrap(cls, name, phase=None, kind=None, choose=None, before=None):
            orig = vars(cls).get(name)
            if orig is None or not callable(orig):
                return

            def wrapper(*args, **kwargs):
                if before:
                    before(args)
                ph = choose(args, kwargs) if choose else phase
                timer.flush()
                if ph:
                    timer.phase.append(ph)
                if kind:
                    timer.kind.append(kind(timer) if callable(kind) else kind)
                label = (name, ph or timer.phase[-1])
                timer.calls[label] = timer.calls.get(label, 0) + 1
                try:
                    return orig(*args, **kwargs)
                finally:
                    timer.flush()
                    if ph:
                        timer.phase.pop()
                    if kind:
                        timer.kind.pop()
            setattr(cls, name, wrapper)
            undo.append((cls, name, orig))

        def count_regions(args):
            timer.region_openings += len(args[1]) if isinstance(args[1], list) else 1

        def grid_size(args):
            lib = args[0]
            lo, hi = lib.limits.phi_min, lib.limits.phi_max
            timer.grid_left = (max(1, math.ceil((hi - lo) / lib.full_grid_step)) + 1) if hi - lo > lib.resolution else 0

        def tilt_phase(args, kwargs):
            if timer.changes_depth:
                return "full tilts: bisection"
            if timer.grid_left > 0:
                timer.grid_left -= 1
                return "full tilts: grid maps"
            return "full tilts: interval middles"

        orig_changes = MotionLibrary.__dict__.get("_changes")
        if orig_changes is not None:
            def changes(*args, **kwargs):
                timer.changes_depth += 1
                try:
                    return orig_changes(*args, **kwargs)
                finally:
                    timer.changes_depth -= 1
            MotionLibrary._changes = changes
            undo.append((MotionLibrary, "_changes", orig_changes))
        wrap(MotionLibrary, "_changes", phase="full tilts: bisection")
        wrap(MotionLibrary, "_state_changes", phase="full tilts: bisection")   # one state at a time
        wrap(MotionLibrary, "_half_motion", phase="half tilts")
        wrap(MotionLibrary, "_critical_motions", phase="full tilts: grid maps", before=grid_size)
        wrap(MotionLibrary, "tilt_map", choose=tilt_phase)
        wrap(HomingSearch, "__init__", phase="search setup")
        wrap(Planner, "plan_goals", phase="search")
        wrap(tracking.Tracker, "_regions", kind="held regions")
        wrap(tracking.Tracker, "prepare", kind="held regions")     # many openings at once
        # counted: its openings (a list of them, or one in older code)
        wrap(tracking.Tracker, "_keep", kind="held regions", before=count_regions)
        wrap(tracking.Tracker, "held_at", kind="held regions")     # bisection along opening changes
        wrap(tracking.Tracker, "reach_at", kind="held regions")
        wrap(tracking.Tracker, "track", kind="tracking")
        if hasattr(tracking, "Regions"):
            wrap(tracking.Regions, "jams", kind="jam tables")
        # the frictionless library (array maps over many openings) and search (pair merging)
        wrap(MotionLibrary, "_frictionless_half_motions", phase="half tilts")
        wrap(MotionLibrary, "_frictionless_full_motions", phase="full tilts: grid maps")
        wrap(MotionLibrary, "_sample_more", phase="full tilts: bisection")
        wrap(MotionLibrary, "_codes_at", choose=lambda a, kw: "full tilts: interval middles" if kw.get("exact") else None)
        wrap(MotionLibrary, "_codes", choose=lambda a, kw: "full tilts: interval middles" if kw.get("exact") else None)
        wrap(HomingSearch, "_merge_plans", phase="search: pair merging")
        try:
            from palm_planner import tiltmaps
            from palm_planner.mechanics import ConeMechanics

            def count(which):
                def before(args):
                    if timer.kind[-1] != "held regions":
                        timer.openings[which] += len(args[1])
                return before

            def maps_unless_regions(t: SectionTimer) -> str:
                # configure_many also serves the friction tracker's held regions: counted there
                return "held regions" if t.kind[-1] == "held regions" else "array maps"
            wrap(tiltmaps, "fast_configurations", kind="array maps", before=count("fast"))
            wrap(ConeMechanics, "configure_many", kind=maps_unless_regions, before=count("exact"))
            wrap(tiltmaps, "tilt_codes", kind="array maps")
        except ImportError:
            pass
        return undo


def sections_summary(timer: SectionTimer, total: float) -> dict:
    return {"total_s": total,
            "acc": [[ph, k, t] for (ph, k), t in timer.acc.items()],
            "calls": [[name, ph, n] for (name, ph), n in timer.calls.items()],
            "openings": timer.openings, "region_openings": timer.region_openings}


def run_case(spec: dict) -> dict:
    """Timing (best of repeats) or one profiled run, stopped at the budget."""
    from palm_planner.config import load_planner_settings
    import importlib
    import palm_planner
    importlib.import_module("palm_planner.planning")   # imported before any timing
    snap = os.environ.get(SNAPSHOT_ENV)
    if snap and not Path(palm_planner.__file__).resolve().is_relative_to(Path(snap).resolve()):
        raise RuntimeError(f"palm_planner imported from {palm_planner.__file__}, not the snapshot {snap}")
    signal.signal(signal.SIGALRM, _alarm)
    part = build_part(spec)
    settings = load_planner_settings(CONFIG_DIR, mu_max=spec["mu"])
    info = {"part": part.name, "vertices": part.edge_count, "stable": len(part.stable_edges),
            "mu_min": settings.friction.mu_min, "mu_max": settings.friction.mu_max}
    from palm_planner import search as search_module
    limits = {"max_nodes": getattr(search_module, "MAX_NODES", None),
              "search_time_budget_s": getattr(settings, "search_time_budget", None)}
    info["search_limits"] = {k: v for k, v in limits.items() if v is not None and math.isfinite(v)}
    budget = spec["budget_s"]
    start = time.perf_counter()
    stage = ["setup"]
    if spec.get("profile"):
        gc.collect()
        prof = cProfile.Profile()
        partial = False
        t0 = time.perf_counter()
        _arm(budget)
        try:
            prof.enable()
            try:
                one_run(part, settings, stage)
            finally:
                prof.disable()
        except BudgetExceeded:
            partial = True
        finally:
            _disarm()
        total = time.perf_counter() - t0
        return {**info, "profile": profile_summary(prof, total), "partial": partial, "stage": stage[0]}
    if spec.get("sections"):
        gc.collect()
        timer = SectionTimer()
        timer.install()
        partial = False
        t0 = timer.t = time.perf_counter()
        _arm(budget)
        try:
            res = one_run(part, settings, stage)
        except BudgetExceeded:
            partial, res = True, {}
        finally:
            _disarm()
        timer.flush()
        total = time.perf_counter() - t0
        return {**info, **res, "sections": sections_summary(timer, total), "partial": partial, "stage": stage[0]}
    runs = []
    over = None
    for r in range(spec["repeats"]):
        remaining = budget - (time.perf_counter() - start)
        if runs and runs[-1]["total_s"] > remaining:
            break                       # another repeat would not fit in the budget
        gc.collect()
        t0 = time.perf_counter()
        _arm(remaining)
        try:
            runs.append(one_run(part, settings, stage))
        except BudgetExceeded:
            if not runs:
                over = {"stage": stage[0], "elapsed_s": time.perf_counter() - t0,
                        **(stage[1] if len(stage) > 1 else {})}
            break
        finally:
            _disarm()
    if over is not None:
        return {**info, "over_budget": over}
    best = min(runs, key=lambda x: x["total_s"])
    return {**info, **best, "repeats_done": len(runs)}


# --- the parent ----------------------------------------------------------------------------
def spawn(spec: dict, budget: float) -> dict:
    """Run one case in a child process; a child that does not stop by itself is killed."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--case", json.dumps(spec)]
    env = dict(os.environ, PYTHONHASHSEED="0")
    snap = os.environ.get(SNAPSHOT_ENV)
    if snap:
        env["PYTHONPATH"] = snap + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    try:
        cp = subprocess.run(cmd, stdout=subprocess.PIPE, text=True, timeout=budget + 60, env=env)
    except subprocess.TimeoutExpired:
        return {"over_budget": {"stage": "unknown (killed)", "elapsed_s": budget + 60}}
    if cp.returncode != 0 or not cp.stdout.strip():
        return {"error": f"child exited with status {cp.returncode}"}
    return json.loads(cp.stdout.strip().splitlines()[-1])


def fmt_t(s: float | None) -> str:
    if s is None:
        return "-"
    if s < 1.0:
        return f"{s * 1000:.1f} ms" if s < 0.1 else f"{s * 1000:.0f} ms"
    return f"{s:.2f} s" if s < 100 else f"{s:.0f} s"


def row_md(spec: dict, res: dict, budget: float) -> str:
    name = spec["name"]
    mu = f"{spec['mu']:g}"
    if "error" in res:
        return f"| {name} | {spec.get('n', 5)} | | | {mu} | | error: {res['error']} | | | | | | |"
    head = f"| {name} | {res['vertices']} | {res['stable']} |"
    if "over_budget" in res:
        ob = res["over_budget"]
        if "library_s" in ob:       # the library was built; the search ran out of budget
            return (f"{head} {ob['restable']} | {mu} | {ob['motions_cw']}+{ob['motions_ccw']} | "
                    f"{fmt_t(ob['library_s'])} | > {fmt_t(budget - ob['library_s'])} | "
                    f"**over budget** (> {budget:g} s) | - | -/{ob['goals']} | | |")
        return (f"{head} - | {mu} | - | > {budget:g} s | - | **over budget** (> {budget:g} s, "
                f"stopped in the {ob['stage']}) | - | - | | |")
    nodes = f"{res['nodes']}" + ("" if res["exhausted"] else " (BFS stopped; pair merging)" if res.get("fallback")
                                 else " (stopped)")
    if res.get("unanswered"):
        # the search ran to its end without them (no plan under the margin) and a fallback
        # (friction cells, the library of every distinct map) stopped at the time budget or
        # at a cell search's limit of beliefs; or the search itself stopped
        first = res.get("first_search_s")
        nodes += (f" (searched to the end in {fmt_t(first)}: no plan under the margin; {res['unanswered']} goals "
                  "unanswered: a fallback stopped at the time budget or its limit of beliefs)"
                  if res["exhausted"] and first is not None
                  else f" ({res['unanswered']} goals unanswered: stopped by the time budget)")
    lengths = res.get("lengths")
    steps = (f"{lengths[0]}/{lengths[len(lengths) // 2]}/{lengths[-1]}" if lengths else "-") if lengths is not None else ""
    shortest = f"{res['shortest']}/{res['planned']}" if res.get("shortest") is not None else ""
    motions = ("none: no plan can start (half tilts only)" if res.get("deferred")
               else f"{res['motions_cw']}+{res['motions_ccw']}")
    return (f"{head} {res['restable']} | {mu} | {motions} | "
            f"{fmt_t(res['library_s'])} | {fmt_t(res['search_s'])} | **{fmt_t(res['total_s'])}** | "
            f"{nodes} | {res['planned']}/{res['goals']} | {steps} | {shortest} |")


def median_or_none(values: list[float | None]) -> float | None:
    """Median of the parts of a size; an over-budget part counts as larger than any finished
    one, so the median is known when at least half (rounded up) finished."""
    done = sorted(v for v in values if v is not None)
    if not values:
        return None
    m = statistics.median(done + [math.inf] * (len(values) - len(done)))
    return None if math.isinf(m) else m


def power_fit(points: list[tuple[int, float]]) -> tuple[float, float] | None:
    """Least-squares fit t = c * n^k in log-log; (k, c)."""
    pts = [(n, t) for n, t in points if t and t > 0 and math.isfinite(t)]
    if len(pts) < 2:
        return None
    xs = [math.log(n) for n, _ in pts]
    ys = [math.log(t) for _, t in pts]
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    k = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
    return k, math.exp(my - k * mx)


def breakdown_md(title: str, sec: dict, prof: dict) -> tuple[list[str], str]:
    """Markdown for one breakdown case and a one-line summary of it."""
    out, summary = [f"**{title}**", ""], f"{title}: no breakdown"
    if "sections" in sec:
        S = sec["sections"]
        tot = S["total_s"]
        acc = {(ph, k): t for ph, k, t in S["acc"]}
        calls = {(name, ph): n for name, ph, n in S["calls"]}
        note = (f"; stopped at the budget in the {sec['stage']}, so these are the first {fmt_t(tot)}"
                if sec["partial"] else "")
        out += [f"Sections of one instrumented run ({fmt_t(tot)}{note}; rows: what the planner is "
                "doing, columns: innermost kind of work, *array maps* being the frictionless library's "
                "numpy maps over many openings, *other* the planner's own code outside "
                "the held-region, jam-table, tracking and array-map functions):", "",
                "| phase | " + " | ".join(KINDS) + " | total | share | tilt maps | trackings |",
                "|---|" + "---:|" * (len(KINDS) + 4)]
        phase_tot = {}
        for ph in PHASES:
            row = [acc.get((ph, k), 0.0) for k in KINDS]
            t = sum(row)
            phase_tot[ph] = t
            out.append(f"| {ph} | " + " | ".join(fmt_t(x) for x in row) + f" | {fmt_t(t)} | "
                       f"{100 * t / tot:.0f} % | {calls.get(('tilt_map', ph), 0) or ''} | "
                       f"{calls.get(('track', ph), 0) or ''} |")
        kind_tot = {k: sum(acc.get((ph, k), 0.0) for ph in PHASES) for k in KINDS}
        out.append("| **all** | " + " | ".join(f"{fmt_t(kind_tot[k])} ({100 * kind_tot[k] / tot:.0f} %)"
                                                for k in KINDS)
                   + f" | {fmt_t(tot)} | 100 % | {sum(n for (nm, _), n in calls.items() if nm == 'tilt_map')} "
                   f"| {sum(n for (nm, _), n in calls.items() if nm == 'track')} |")
        # the openings _keep made Regions of (runs before it had _keep: one _regions per opening)
        regions = S.get("region_openings") or sum(n for (nm, _), n in calls.items() if nm == "_regions")
        op = S.get("openings") or {}
        arrays = (f"; array maps at {op.get('fast', 0)} openings with the sampling numbers and "
                  f"{op.get('exact', 0)} with configure's" if sum(op.values()) else "")
        out += ["", f"Held regions were computed at {regions} distinct openings{arrays}"
                + (f"; the search visited {sec['nodes']} beliefs" if sec.get("nodes") is not None else "")
                + ".", ""]
        top_ph = sorted(phase_tot.items(), key=lambda kv: kv[1], reverse=True)[:2]
        top_k = max(kind_tot.items(), key=lambda kv: kv[1])
        top_kind = top_k[0] if top_k[0] != "other" else "the planner's own code"
        summary = (f"{title}{' (first ' + fmt_t(tot) + ', stopped at the budget)' if sec['partial'] else ''}: "
                   + ", ".join(f"{ph} {100 * t / tot:.0f} %" for ph, t in top_ph)
                   + f"; by kind, {top_kind} "
                   f"{100 * top_k[1] / tot:.0f} %")
    else:
        out += [f"Sections: failed ({sec.get('error', sec.get('over_budget', 'no result'))}).", ""]
    if "profile" in prof:
        P = prof["profile"]
        note = (f", stopped at the budget in the {prof['stage']}" if prof["partial"] else "")
        out += [f"cProfile of another run ({fmt_t(P['profiled_total_s'])} with profiler overhead{note}):", "",
                "| top functions by cumulative time | calls | cumulative |", "|---|---:|---:|"]
        tot_p = P["profiled_total_s"]
        out += [f"| `{label}`" + (" (overcounted: recursive calls still open when the run was stopped)"
                                  if prof["partial"] and t > 1.001 * tot_p else "") + f" | {n} | {fmt_t(t)} |"
                for label, n, t in P["top_cum"]]
        out += ["", "| top functions by own time | calls | own time |", "|---|---:|---:|"]
        out += [f"| `{label}` | {n} | {fmt_t(t)} |" for label, n, t in P["top_self"]]
        out.append("")
        summary += "; most own time in " + ", ".join(
            f"`{label}` ({100 * t / tot_p:.0f} % of the profiled run)" for label, n, t in P["top_self"][:3])
    else:
        out += [f"cProfile: failed ({prof.get('error', prof.get('over_budget', 'no result'))}).", ""]
    return out, summary


def snapshot_library(dest: Path) -> str:
    """Copy the library's sources as they are now into dest/palm_planner, so every case of the
    run measures the same code while others edit the working tree; their sha256."""
    pkg = dest / "palm_planner"
    pkg.mkdir(parents=True)
    h = hashlib.sha256()
    for f in sorted(LIBRARY_SRC.glob("*.py")):
        data = f.read_bytes()
        h.update(f.name.encode() + b"\0" + data)
        (pkg / f.name).write_bytes(data)
    return h.hexdigest()[:12]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="pentagon and 6/12 vertices only, 1 repeat")
    ap.add_argument("--repeats", type=int, default=3, help="best of this many cold runs (default 3)")
    ap.add_argument("--budget-s", type=float, default=120.0, help="time budget per case, s (default 120)")
    ap.add_argument("--mu", type=float, action="append", choices=MUS,
                    help="measure only this mu_max (repeatable; default: all of %s). The figures of a "
                         "mu_max not measured are carried over from the markdown file, marked as the "
                         "previous run's" % ", ".join(f"{m:g}" for m in MUS))
    ap.add_argument("--no-profile", action="store_true", help="skip the cProfile breakdown runs")
    ap.add_argument("--no-write", action="store_true", help="print the section, do not write docs/benchmarks.md")
    ap.add_argument("--out", type=Path, default=DOC, help="markdown file to update (default docs/benchmarks.md)")
    ap.add_argument("--results-json", type=Path, help="also write the raw results (JSON) here")
    ap.add_argument("--render", type=Path, metavar="JSON",
                    help="do not measure: rebuild the section from raw results written by --results-json")
    ap.add_argument("--case", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.case:
        print(json.dumps(run_case(json.loads(args.case))))
        return 0
    if args.render:
        return publish(json.loads(args.render.read_text()), args)

    with tempfile.TemporaryDirectory(prefix="plan_bench_") as snap:
        version = f"library at {code_version('src/palm_planner/palm_planner')}"
        digest = snapshot_library(Path(snap))
        os.environ[SNAPSHOT_ENV] = snap
        sys.path.insert(0, snap)
        log(f"measuring a snapshot of the library ({version}; sources sha256 {digest}) in {snap}")
        return bench(args, f"{version} (sources sha256 {digest}, copied at the start of the run)")


def bench(args, version: str) -> int:
    repeats = 1 if args.quick else args.repeats
    sizes = QUICK_SIZES if args.quick else SIZES
    budget = args.budget_s
    started = time.time()
    load_start = os.getloadavg()[0]
    probe_start = speed_probe()
    parts = [{"kind": "pentagon", "name": "pentagon", "n": 5}]
    for n in sizes:
        parts += random_parts(n, PARTS_PER_SIZE)
    mus = tuple(m for m in MUS if m in set(args.mu)) if args.mu else MUS
    log(f"{len(parts)} parts x {len(mus)} friction ranges, best of {repeats}, budget {budget:g} s per case")

    results: list[tuple[dict, dict]] = []
    over_sizes: dict[float, int] = {}       # mu -> smallest size where every part was over budget
    for mu in mus:
        for part in parts:
            n = part["n"]
            spec = {**part, "mu": mu, "repeats": repeats, "budget_s": budget}
            if part["kind"] == "random" and mu in over_sizes and n > over_sizes[mu]:
                results.append((spec, {"skipped": over_sizes[mu]}))
                log(f"{part['name']} mu_max={mu:g}: skipped (every {over_sizes[mu]}-gon was over budget)")
                continue
            log(f"{part['name']} mu_max={mu:g} ...")
            res = spawn(spec, budget)
            results.append((spec, res))
            if "over_budget" in res:
                log(f"  over budget (> {budget:g} s) in the {res['over_budget']['stage']}")
            elif "error" in res:
                log(f"  {res['error']}")
            else:
                log(f"  library {fmt_t(res['library_s'])}, search {fmt_t(res['search_s'])}, total "
                    f"{fmt_t(res['total_s'])}, {res['planned']}/{res['goals']} goals, "
                    f"{res['repeats_done']} repeats")
            if part["kind"] == "random":
                same = [r for s, r in results if s["kind"] == "random" and s["n"] == n and s["mu"] == mu]
                if len(same) == PARTS_PER_SIZE and all("over_budget" in r for r in same):
                    over_sizes[mu] = n

    profiles = []
    if not args.no_profile:
        big = [p for p in parts if p["n"] == max(sizes)][0] if not args.quick else None
        for part in [parts[0]] + ([big] if big else []):
            for mu in mus:
                base = {**part, "mu": mu, "repeats": 1, "budget_s": budget}
                log(f"breakdown of {part['name']} mu_max={mu:g}: sections ...")
                sec = spawn({**base, "sections": True}, budget)
                log(f"breakdown of {part['name']} mu_max={mu:g}: cProfile ...")
                prof = spawn({**base, "profile": True}, budget)
                profiles.append((part, mu, sec, prof))

    run = {"meta": {"date": datetime.date.today().isoformat(), "machine": machine_line(), "version": version,
                    "elapsed_s": time.time() - started, "load": [load_start, os.getloadavg()[0]],
                    "speed_probe_ms": [probe_start, speed_probe()],
                    "repeats": repeats, "budget_s": budget, "quick": args.quick, "sizes": list(sizes),
                    "mus": list(mus)},
           "results": results, "profiles": profiles}
    if args.results_json:
        args.results_json.write_text(json.dumps(run, indent=1))
        log(f"raw results in {args.results_json}")
    return publish(run, args)


CARRIED = "### mu_max {mu:g}: figures of an earlier run (not measured in the run above)"


def carried_block(old: str, mu: float) -> list[str]:
    """The figures for one mu_max in an earlier version of the section (its header line, table
    rows, target, medians, growth sentences and breakdowns), verbatim, for a run that does not
    measure that mu_max; from that earlier version's own carried subsection if it has one."""
    lines = old.splitlines()
    head = CARRIED.format(mu=mu)
    if head in lines:
        i = lines.index(head) + 1
        j = next((k for k in range(i, len(lines)) if lines[k].startswith("### ")), len(lines))
        return [ln for ln in lines[i:j]]
    tag = f"{mu:g}"
    out = []
    run = next((ln for ln in lines if ln.startswith("Run ")), None)
    if run:
        out += ["From this earlier run: " + run[4:], ""]
    table = [ln for ln in lines if ln.startswith("| part |") or (ln.startswith("|---|") and ln.count("|") > 8)][:2]
    rows = [ln for ln in lines if ln.startswith("| ") and not ln.startswith("| part |")
            and len(ln.split("|")) > 6 and ln.split("|")[5].strip() == tag and ln.count("|") > 8]
    if rows:
        out += table + rows + [""]
    targets = [ln for ln in lines if ln.startswith("- ") and f"mu_max {tag}," in ln]
    if targets:
        out += ["Targets then:", ""] + targets + [""]
    med = [ln for ln in lines if ln.startswith(f"| {tag} | ")]
    if med:
        mh = [ln for ln in lines if ln.startswith("| mu_max | time |")][:1]
        out += mh + ["|---|---|" + "---:|" * (mh[0].count("|") - 3 if mh else 5)] + med + [""]
    grow = next((ln for ln in lines if ln.startswith("How cost grows")), "")
    k = grow.find(f"With mu_max {tag},")
    if k >= 0:
        nxt = grow.find("With mu_max", k + 5)
        out += [grow[k:nxt if nxt > 0 else len(grow)].strip(), ""]
    i = 0
    while i < len(lines):
        if lines[i].startswith("**") and lines[i].endswith(f", mu_max {tag}**"):
            j = i + 1
            while j < len(lines) and not lines[j].startswith("**") and not lines[j].startswith("Where the time goes, in short") \
                    and not lines[j].startswith("#"):
                j += 1
            out += lines[i:j]
            i = j
        else:
            i += 1
    return out


def publish(run: dict, args) -> int:
    text = report(run)
    measured = run["meta"].get("mus", list(MUS))
    missing = [m for m in MUS if m not in measured]
    if missing and not args.no_write and args.out.exists():
        doc = args.out.read_text()
        start = doc.find(SECTION)
        if start >= 0:
            nxt = doc.find("\n## ", start + len(SECTION))
            old = doc[start:len(doc) if nxt < 0 else nxt + 1]
            for mu in missing:
                block = carried_block(old, mu)
                if block:
                    text = text.rstrip("\n") + "\n\n" + CARRIED.format(mu=mu) + "\n\n" + "\n".join(block).rstrip("\n") + "\n"
    if print_and_write(text, args.out, SECTION, not args.no_write):
        log(f"wrote {args.out}")
    return 0


def search_limits_text(results) -> str:
    """The planner's own search limits, as the cases reported them."""
    lims = next((r["search_limits"] for _, r in results if r.get("search_limits")), None)
    if not lims:
        return f"node limit search.MAX_NODES, {NODE_CHECK}, or time budget " \
               "search_time_budget_s of config/planner.yaml, checked once per belief expanded"
    out = []
    if "max_nodes" in lims:
        out.append(f"search.MAX_NODES = {lims['max_nodes']} beliefs, {NODE_CHECK}")
    if "search_time_budget_s" in lims:
        out.append(f"search_time_budget_s = {lims['search_time_budget_s']:g} s, checked once per belief expanded")
    return " or ".join(out)


def probe_sentence(meta: dict) -> str:
    """The machine's speed during the run (bench_doc.speed_probe), where the run measured it."""
    probe = meta.get("speed_probe_ms")
    if not probe:
        return ""
    return "; " + probe_text(*probe)


def report(run: dict) -> str:
    meta, results, profiles = run["meta"], run["results"], run["profiles"]
    repeats, budget, quick, sizes, load = (meta["repeats"], meta["budget_s"], meta["quick"],
                                           meta["sizes"], meta["load"])
    out = [SECTION, "",
           f"Run {meta['date']}{' (--quick)' if quick else ''} on {meta['machine']}; "
           f"{meta['version']}; {meta['elapsed_s']:.0f} s wall clock for the whole benchmark "
           f"(1-minute load average {load[0]:.2f} at the start, {load[1]:.2f} at the end; other "
           f"processes on the machine share its cores){probe_sentence(meta)}.", "",
           "Each row: every goal state (both palms x every statically stable edge) of one part, planned "
           "from every state that can rest at the start pose: `Planner(part, settings)` (the motion "
           "library, the expensive part) then one `plan_goals(goals)` search. In-process, imports and "
           f"process start excluded; best of {repeats} cold runs (a fresh Planner each time, so no cache "
           f"survives). Budget {budget:g} s per case. Settings from config/ (phi 20-160 deg, start "
           "phi 90 beta 0, resolution 0.05 deg, mu_min 0) with mu_max as given. Random parts: convex "
           f"{'/'.join(map(str, sizes))}-gons, one point per sector of a {RADIUS_MM:g} mm circle with jittered "
           "angle (+-30 % of the sector) and radial noise (+-30 % of the sector chord's sagitta, so "
           "that all n points stay on the hull: the larger parts are close to regular polygons), seeds "
           "n*1000+k kept when the hull has all n vertices. "
           "*beliefs searched* is the search's node count; *(stopped)*: the search gave up at its own "
           f"limit ({search_limits_text(results)}) before answering every goal, so its time there is "
           "that limit (plus the layer it was in), not the cost of an answer; *(BFS stopped; pair "
           "merging)*: frictionless, the belief space was too big for the whole breadth-first search, "
           "which searched a first part of it, and greedy pair merging planned the goals it left (the "
           "time is then the cost of those answers).", "",
           "*plan steps*: shortest/median/longest plan of the goals planned; *shortest plans*: how many "
           "of them are shortest plans (found by a breadth-first search that ran to its answer; the "
           "others come from greedy pair merging: valid, not always shortest).", "",
           "| part | vertices | stable edges | restable at start | mu_max | library motions (cw+ccw) "
           "| library | search | total | beliefs searched | goals with a plan | plan steps | shortest plans |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for spec, res in results:
        if "skipped" in res:
            out.append(f"| {spec['name']} | {spec['n']} | | | {spec['mu']:g} | skipped: every "
                       f"{res['skipped']}-gon was over budget | | | | | | | |")
        else:
            out.append(row_md(spec, res, budget))
    out.append("")

    # targets
    def total_of(spec, res):
        return res.get("total_s") if "total_s" in res else None

    lines = ["Targets:", ""]
    for (who, mu), limit in TARGETS.items():
        if mu not in meta.get("mus", list(MUS)):
            lines.append(f"- {'pentagon' if who == 'pentagon' else f'{who}-gon'}, mu_max {mu:g}: not measured in "
                         "this run (see the earlier run's figures below)")
            continue
        sel = [(s, r) for s, r in results if s["mu"] == mu and
               ((who == "pentagon" and s["kind"] == "pentagon") or (s["kind"] == "random" and s["n"] == who))]
        label = "pentagon" if who == "pentagon" else f"{who}-gon"
        if not sel:
            lines.append(f"- {label}, mu_max {mu:g}, all goals <= {fmt_t(limit)}: not run")
            continue
        ok, desc, incomplete = True, [], False
        for s, r in sel:
            t = total_of(s, r)
            if t is None:
                ok = False
                desc.append(f"{s['name']} " + ("skipped" if "skipped" in r else f"over budget (> {budget:g} s)"))
            else:
                ok &= t <= limit
                desc.append(f"{s['name']} {fmt_t(t)}, {r['planned']}/{r['goals']} goals planned")
                if r["planned"] < r["goals"]:
                    incomplete = True
        verdict = ("met" if ok and not incomplete else "time met, but not every goal has a plan" if ok
                   else "NOT met" + (", and not every goal has a plan" if incomplete else ""))
        lines.append(f"- {label}, mu_max {mu:g}, all goals <= {fmt_t(limit)}: **{verdict}** ({'; '.join(desc)})")
    out += lines + [""]

    # scaling
    def cases(n, mu):
        return [r for sp, r in results if sp["kind"] == "random" and sp["n"] == n and sp["mu"] == mu]

    def built(n, mu):
        """The cases of a size whose library has its full tilts (not those where no plan can
        start: their half tilts alone are no measure of the library's cost)."""
        return [r for r in cases(n, mu) if not r.get("deferred")]

    def value(r, key):
        if key in r:
            return r[key]
        return r.get("over_budget", {}).get(key)   # library time of a run whose search ran over

    out += ["Medians over the three random parts of each size (a part over budget counts as slower "
            "than the others; a part no plan can start from is left out; '-' where fewer than two of "
            "three have the figure), and a least-squares "
            "fit t = c n^k to the medians:", "",
            "| mu_max | time | " + " | ".join(f"n={n}" for n in sizes) + " | k |",
            "|---|---|" + "---:|" * len(sizes) + "---:|"]
    fits: dict = {}
    mus = meta.get("mus", list(MUS))
    for mu in mus:
        for key, what in (("total_s", "total"), ("library_s", "library"), ("search_s", "search")):
            med = {n: median_or_none([value(r, key) for r in built(n, mu)]) for n in sizes}
            f = power_fit([(n, t) for n, t in med.items() if t is not None])
            fits[(mu, key)] = (f, med)
            out.append(f"| {mu:g} | {what} | " + " | ".join(fmt_t(med[n]) for n in sizes)
                       + f" | {'-' if f is None else f'{f[0]:.2f}'} |")
    out.append("")

    para = []
    for mu in mus:
        bits = []
        for key, what in (("total_s", "total"), ("library_s", "library")):
            f, med = fits[(mu, key)]
            known = [n for n in sizes if med[n] is not None]
            if f is None:
                bits.append(f"the {what} has a median at " + (f"n = {known[0]} only ({fmt_t(med[known[0]])})"
                                                              if known else "no size") + ", so no fit")
                continue
            steps = ", ".join(f"{a}->{b} x{med[b] / med[a]:.1f} (k {math.log(med[b] / med[a]) / math.log(b / a):.1f})"
                              for a, b in zip(known, known[1:]))
            bits.append(f"the {what} grows about as n^{f[0]:.1f} over n = {', '.join(map(str, known))} "
                        f"(step by step {steps})")
        over = []
        for n in sizes:
            rs = cases(n, mu)
            k_over = sum("over_budget" in r for r in rs)
            k_skip = sum("skipped" in r for r in rs)
            if k_skip:
                over.append(f"n = {n} skipped")
            elif k_over:
                where = sorted({r["over_budget"]["stage"] for r in rs if "over_budget" in r})
                over.append(f"n = {n}: {k_over} of {len(rs)} over the budget (in the {' / '.join(where)})")
        planned = []
        for n in sizes:
            done = [r for r in cases(n, mu) if "total_s" in r]
            if done:
                lim = sum(1 for r in done if r.get("exhausted") is False and not r.get("fallback"))
                merged = sum(1 for r in done if r.get("exhausted") is False and r.get("fallback"))
                planned.append(f"n = {n} {sum(r['planned'] for r in done)}/{sum(r['goals'] for r in done)}"
                               + (f" ({lim} of {len(done)} searches stopped at their limit)" if lim else "")
                               + (f" ({merged} of {len(done)} by pair merging after a partial breadth-first "
                                  "search)" if merged else ""))
        # sizes where every part finished and every search answered (ran to its end, or pair
        # merging answered what a partial breadth-first search left: then the time is an answer's)
        answered = [n for n in sizes if built(n, mu) and all("total_s" in r and (r.get("exhausted") or r.get("fallback"))
                                                             and not r.get("unanswered") for r in built(n, mu))]
        complete = answered
        stopped = [n for n in sizes if any("total_s" in r and (r.get("exhausted") is False and not r.get("fallback")
                                                               or r.get("unanswered")) for r in cases(n, mu))]
        notes = []
        deferred = {n: [r for r in cases(n, mu) if r.get("deferred")] for n in sizes}
        for n, rs in deferred.items():
            if rs:
                notes.append(f"at n = {n} {len(rs)} of {len(cases(n, mu))} parts have no plan from the unknown "
                             "initial state because neither half tilt is allowed from it, so only their half "
                             f"tilts were built ({fmt_t(min(r['total_s'] for r in rs))}-"
                             f"{fmt_t(max(r['total_s'] for r in rs))}): left out of the medians and fits")
        if stopped:
            notes.append(f"at n = {', '.join(map(str, stopped))} some searches (or, where a search found no plan, "
                         "the fallbacks after it: friction cells, the library of every distinct map) stopped at "
                         "their limit, so the "
                         "search and total medians there are capped by that limit (an answer would cost more) "
                         "and a fit through them is not the growth of the cost of an answer")
        if len(complete) >= 2:
            f_c = power_fit([(n, fits[(mu, "total_s")][1][n]) for n in complete])
            cheap = all(r["search_s"] < 0.01 * r["total_s"] for n in complete for r in built(n, mu))
            notes.append(f"over the sizes where every search answered (n = {', '.join(map(str, complete))}) "
                         f"the total grows as n^{f_c[0]:.1f}"
                         + (", and there the search is under 1 % of it: the total is the library" if cheap else ""))
        para.append(f"With mu_max {mu:g}, " + "; ".join(bits) + "."
                    + (" " + "; ".join(over) + ", so the fit leaves those sizes out." if over else "")
                    + (" " + "; ".join(notes).capitalize()[0] + "; ".join(notes)[1:] + "." if notes else "")
                    + (" Goals planned by the parts that finished: " + ", ".join(planned) + "." if planned else ""))
    out += ["How cost grows with the number of vertices: " + " ".join(para), ""]

    # where the time goes
    if profiles:
        out += ["### Where the time goes", ""]
        summary = []
        for part, mu, sec, prof in profiles:
            lines, line = breakdown_md(f"{part['name']}, mu_max {mu:g}", sec, prof)
            out += lines
            summary.append(line)
        out += ["Where the time goes, in short (largest phases; largest kind of work; functions with the "
                "most own time under cProfile): " + ". ".join(summary) + ".", ""]
    return "\n".join(out).rstrip("\n") + "\n"


if __name__ == "__main__":
    sys.exit(main())
