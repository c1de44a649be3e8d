"""Completeness of the friction motion library: which distinct transition maps its sampling
grid misses, measured against a library sampled at every `phi_resolution_deg`.

With friction the library samples each tilt's map on a grid of openings (motions.py,
`full_grid_step`) and bisects every change it sees down to the resolution; a map that comes
and goes between two grid points is not seen. With a smallest margin the grid is
2 min_phi_margin_deg - phi_resolution_deg (0.45 deg), fine enough for every map the margin
lets the library keep; the library of every distinct map (margin 0, the planner's fallback)
samples every `grid_step` (1 deg). Frictionless maps are sampled at the resolution itself
(tiltmaps), which is too slow with friction. This script builds, for each example part,
both libraries twice, with the product's grid and with a grid as fine as the resolution (the
reference), and reports:

- distinct maps per direction in each, and the reference's maps the product lacks (with the
  opening intervals they hold over);
- product motions whose interval holds a change the reference finds more than one resolution
  step inside it (the motion's margin is then smaller than it says);
- whether that costs plans: all-goals search with each complete library, goals planned and
  plan lengths.

Run: .venv/bin/python bench/grid_bench.py [--mu-max 0.2] [--parts NAME ...] [--no-write]
Writes the section "## Friction library completeness (bench/grid_bench.py)" of
docs/benchmarks.md.
"""
from __future__ import annotations

import argparse
import datetime
import inspect
import math
import sys
import time
from pathlib import Path

from bench_doc import code_version, machine_line, print_and_write

ROOT = Path(__file__).resolve().parent.parent
PARTS_DIR = ROOT / "config" / "parts"
DOC = ROOT / "docs" / "benchmarks.md"
SECTION = "## Friction library completeness (bench/grid_bench.py)"
SEARCH_BUDGET_S = 600.0   # large, so that the answer does not depend on how loaded the machine is
PARTS = ("pentagon", "l_bracket", "right_triangle", "trapezoid", "rectangle", "square")


def log(msg: str) -> None:
    print(f"[grid_bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def map_key(motion) -> tuple:
    """A motion's transition map as a comparable value."""
    return tuple(sorted((q, tuple(sorted(o.states)), o.failure) for q, o in motion.transitions.items()))


def build(part, settings, grid_deg: float, min_margin: float):
    """The library with the given grid and smallest margin, its build time, and the all-goals
    search over it: (library, seconds, {goal: plan length or None})."""
    from palm_planner.mechanics import ConeMechanics
    from palm_planner.motions import MotionLibrary
    from palm_planner.search import HomingSearch
    from palm_planner.tracking import Tracker
    mech = ConeMechanics(part, settings.limits.palm_length)
    tracker = Tracker(mech, settings.friction, settings.fall_lag)
    t0 = time.perf_counter()
    lib = MotionLibrary(tracker, settings.limits, settings.resolution, grid_step=math.radians(grid_deg),
                        min_margin=min_margin)
    seconds = time.perf_counter() - t0
    m = part.edge_count
    goals = {p * m + e: [p * m + s for s in part.symmetric_edges(e)] for p in (0, 1) for e in part.stable_edges}
    result = HomingSearch(lib).search(list(lib.initial_states), goals, SEARCH_BUDGET_S)
    if not result.exhausted:
        raise RuntimeError(f"{part.name}: the search stopped after {SEARCH_BUDGET_S:g} s without answering every goal")
    lengths = {g: None if steps is None else len(steps) for g, steps in result.plans.items()}
    return lib, seconds, lengths


def why_missed(motion, prod, direction: str) -> str:
    """What the product library has over a reference motion's interval whose map it lacks."""
    lo, hi = motion.phi_lo, motion.phi_hi
    inner = [(a, b) for a, b in prod.unresolved[direction] if lo < a and b < hi]
    if inner:
        return ("the product finds changes closer together than the resolution inside it, at "
                + ", ".join(f"{math.degrees(a):.3f}-{math.degrees(b):.3f}" for a, b in inner) + " deg")
    narrow = [(a, b) for a, b in prod.narrow[direction] if min(b, hi) - max(a, lo) > 0.5 * (hi - lo)]
    if narrow:
        return ("the product measures it " + ", ".join(f"{math.degrees(a):.3f}-{math.degrees(b):.3f}" for a, b in narrow)
                + " deg, too narrow for the margin")
    return "not explained"


def compare(name: str, mu_max: float, grid_deg: float, min_margin: float) -> dict:
    from palm_planner.config import load_planner_settings
    from palm_planner.part_io import load_part
    part = load_part(PARTS_DIR / f"{name}.yaml")
    settings = load_planner_settings(ROOT / "config", mu_min=0.0, mu_max=mu_max)
    res_deg = math.degrees(settings.resolution)
    log(f"{name} [0, {mu_max:g}], margin {math.degrees(min_margin):g} deg: grid_step {grid_deg:g} deg")
    prod, t_prod, plans_prod = build(part, settings, grid_deg, min_margin)
    log(f"{name} [0, {mu_max:g}], margin {math.degrees(min_margin):g} deg: grid {res_deg:g} deg (reference)")
    ref, t_ref, plans_ref = build(part, settings, res_deg, min_margin)
    row = {"part": name, "mu": mu_max, "t_prod": t_prod, "t_ref": t_ref, "dirs": {},
           "grid": math.degrees(prod.full_grid_step), "plans_prod": plans_prod, "plans_ref": plans_ref}
    for d in ("cw", "ccw"):
        r_maps = {map_key(mv) for mv in ref.full[d]}
        p_maps = {map_key(mv) for mv in prod.full[d]}
        missed = r_maps - p_maps
        missed_at = [(math.degrees(mv.phi_lo), math.degrees(mv.phi_hi), why_missed(mv, prod, d))
                     for mv in ref.full[d] if map_key(mv) in missed]
        cuts = sorted({mv.phi_lo for mv in ref.full[d]} | {mv.phi_hi for mv in ref.full[d]}
                      | {x for ab in ref.unresolved[d] + ref.narrow[d] for x in ab})
        inside = [mv for mv in prod.full[d]
                  if any(mv.phi_lo + settings.resolution < c < mv.phi_hi - settings.resolution for c in cuts)]
        # their margins as claimed and as far as the nearest change the reference finds inside
        overstated = [(math.degrees(mv.margin), math.degrees(min(abs(c - mv.phi) for c in cuts
                                                                  if mv.phi_lo < c < mv.phi_hi)))
                      for mv in inside]
        row["dirs"][d] = {"ref": len(r_maps), "prod": len(p_maps), "missed": len(missed), "missed_at": missed_at,
                          "not_in_ref": len(p_maps - r_maps), "motions": len(prod.full[d]), "cut_inside": len(inside),
                          "overstated": overstated}
    return row


def plan_cell(plans: dict) -> str:
    lengths = sorted(v for v in plans.values() if v is not None)
    got = f"{len(lengths)}/{len(plans)}"
    return got + (f" ({lengths[0]}/{lengths[len(lengths) // 2]}/{lengths[-1]} steps)" if lengths else "")


def table(rows: list[dict], margin_deg: float, res_deg: float) -> list[str]:
    """One library's table, the list of the maps it missed, and whether that cost plans."""
    which = ("every distinct map (min_phi_margin_deg 0)" if margin_deg == 0 else
             f"the product's library (min_phi_margin_deg {margin_deg:g}: the maps of intervals at least "
             f"{2 * margin_deg + res_deg:g} deg wide as measured)")
    out = [f"### {which[0].upper() + which[1:]}, grid {rows[0]['grid']:.3g} deg", "",
           "| part | mu_max | distinct maps cw | missed cw | not in ref cw | change inside cw | "
           "distinct maps ccw | missed ccw | not in ref ccw | change inside ccw | plans (product) | "
           "plans (reference) | library (product) | library (reference) |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        cells = [r["part"], f"{r['mu']:g}"]
        for d in ("cw", "ccw"):
            x = r["dirs"][d]
            cells += [f"{x['ref']} / {x['prod']}", str(x["missed"]), str(x["not_in_ref"]),
                      f"{x['cut_inside']}/{x['motions']}"]
        cells += [plan_cell(r["plans_prod"]), plan_cell(r["plans_ref"]), f"{r['t_prod']:.2f} s", f"{r['t_ref']:.2f} s"]
        out.append("| " + " | ".join(cells) + " |")
    out.append("")
    missed = [(r["part"], r["mu"], d, a, b, why) for r in rows for d in ("cw", "ccw")
              for a, b, why in r["dirs"][d]["missed_at"]]
    total = sum(r["dirs"][d]["ref"] for r in rows for d in ("cw", "ccw"))
    n_missed = sum(r["dirs"][d]["missed"] for r in rows for d in ("cw", "ccw"))
    line = f"Missed: {n_missed} of {total} distinct maps of the reference libraries"
    if missed:
        widest = max(b - a for _, _, _, a, b, _ in missed)
        line += (f", which hold there over {len(missed)} intervals of openings (a map may recur), the widest "
                 f"{widest:.2f} deg: " + "; ".join(f"{p} [0, {mu:g}] {d} {a:.2f}-{b:.2f} deg ({b - a:.2f} wide"
                                                   + ("" if margin_deg == 0 else f"; {why}") + ")"
                                                   for p, mu, d, a, b, why in missed))
    out += [line + ".", ""]
    over = [(r["part"], d, c, t) for r in rows for d in ("cw", "ccw") for c, t in r["dirs"][d]["overstated"]]
    if over:
        below = [x for x in over if margin_deg > 0 and x[3] < margin_deg]
        out += [f"Change inside: {len(over)} product motions, whose margin is smaller than they say (as far as "
                "the nearest change the reference finds inside the interval)"
                + (f"; {len(below)} of them closer than min_phi_margin_deg {margin_deg:g} to a change, so the "
                   "library would have left them out had it seen it" if margin_deg > 0 else "")
                + ". The five that lose the most, claimed -> measured: "
                + "; ".join(f"{p} {d} {c:.2f} -> {t:.2f} deg" for p, d, c, t in
                            sorted(over, key=lambda x: x[3] - x[2])[:5]) + ".", ""]
    same = all(r["plans_prod"] == r["plans_ref"] for r in rows)
    out += ["Plans: " + ("every goal has the same plan length with both libraries (the maps the "
                         "product misses cost no goal its plan and no plan a step)." if same else
                         "the libraries give different plan lengths for some goals (see the table)."), ""]
    return out


def render(tables: list[tuple[float, list[dict]]], res_deg: float, wall: float) -> str:
    out = [SECTION, "",
           f"Run {datetime.date.today().isoformat()} on {machine_line()}; library at {code_version()}; "
           f"{wall:.0f} s wall clock.", "",
           "Each part's friction library built with the product's grid and with a reference grid of "
           f"{res_deg:g} deg (the resolution), other settings from config/: the product's library (with "
           "the smallest margin of planner.yaml) and the library of every distinct map (margin 0, which "
           "the planner builds for goals the margin leaves without a plan). *distinct maps*: per "
           "direction, reference / product; *missed*: distinct maps of the reference that the product "
           "library lacks (the intervals of openings they hold over in the reference); *not in ref*: "
           "maps of the product that the reference lacks (at the product's interval middle the map "
           "differs from every reference interval's: the map changes there on a scale below the "
           "resolution, or between two of the reference's samples); "
           f"*change inside*: product motions whose interval holds a change that the reference finds "
           f"more than {res_deg:g} deg inside it (the motion's margin is smaller than it says). "
           "*plans*: all-goals search from the unknown initial state with each library, "
           "goals planned (shortest/median/longest steps). A map the reference keeps at about the "
           "smallest width the margin admits (twice the margin plus the resolution: each end is known "
           "to half the resolution, which a margin takes off) may be a little narrower as the product "
           "measures it, and so be left out there.", ""]
    for margin_deg, rows in tables:
        out += table(rows, margin_deg, res_deg)
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mu-max", type=float, nargs="+", default=[0.2])
    ap.add_argument("--parts", nargs="+", default=list(PARTS))
    ap.add_argument("--grid-deg", type=float, default=None, help="the product library's grid_step (default: motions.py's)")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT / "src" / "palm_planner"))
    from palm_planner.config import load_planner_settings
    from palm_planner.motions import MotionLibrary
    if args.grid_deg is None:
        args.grid_deg = math.degrees(inspect.signature(MotionLibrary).parameters["grid_step"].default)
    settings = load_planner_settings(ROOT / "config")
    res_deg = math.degrees(settings.resolution)
    t0 = time.perf_counter()
    tables = [(math.degrees(margin), [compare(p, mu, args.grid_deg, margin) for mu in args.mu_max for p in args.parts])
              for margin in (settings.min_margin, 0.0)]
    text = render(tables, res_deg, time.perf_counter() - t0)
    print_and_write(text, DOC, SECTION, not args.no_write)


if __name__ == "__main__":
    main()
