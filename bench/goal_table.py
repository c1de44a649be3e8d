"""Markdown table of every goal of a part: plan length, openings and smallest margin, for the
frictionless model and a friction range (the README's pentagon table comes from here)."""
from __future__ import annotations

import argparse
import dataclasses
import time

from palm_planner.config import load_planner_settings
from palm_planner.mechanics import PALM_NAMES
from palm_planner.part_io import load_part
from palm_planner.planning import Planner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("part", nargs="?", default="config/parts/pentagon.yaml")
    ap.add_argument("--mu-max", type=float, nargs="+", default=[0.0, 0.2])
    ap.add_argument("--budget-s", type=float, default=600.0,
                    help="search time budget per friction range (large, so that the table does not "
                         "depend on how loaded the machine is while the exhaustive search runs)")
    args = ap.parse_args()
    part = load_part(args.part)
    m = part.edge_count
    rows = {}
    timing = []
    for mu in args.mu_max:
        t0 = time.perf_counter()
        settings = dataclasses.replace(load_planner_settings(mu_min=0.0, mu_max=mu), search_time_budget=args.budget_s)
        planner = Planner(part, settings)
        plans = planner.plan_goals(planner.goal_states)
        timing.append(f"mu_max {mu:g}: {time.perf_counter() - t0:.2f} s")
        for p in plans:
            rows.setdefault(p.goal, {})[mu] = p
    head = "| goal | normal_deg | " + " | ".join(f"mu 0-{mu:g}: steps (openings, deg) | min margin" for mu in args.mu_max) + " |"
    print(head)
    print("|" + "---|" * (2 + 2 * len(args.mu_max)))
    for g in sorted(rows):
        cells = [f"{g % m}:{PALM_NAMES[g // m]}", f"{part.normal_deg[g % m]:.1f}"]
        for mu in args.mu_max:
            p = rows[g][mu]
            if p.steps is None:
                cells += ["no plan", "-"]
            else:
                ops = ", ".join(f"{s.direction} {s.phi_deg:.1f}" for s in p.steps)
                cells += [f"{len(p.steps)} ({ops})", f"{min(s.phi_margin_deg for s in p.steps):.2f}"]
        print("| " + " | ".join(cells) + " |")
    print("\n(" + "; ".join(timing) + ", library and search)")


if __name__ == "__main__":
    main()
