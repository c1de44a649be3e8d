"""`palm-plan`: homing plans for a part file (CONTRACT section 4).

Exit status: 0 done, 1 no plan exists for (some) goal (the file is still written), 2 bad input
or usage, an output that cannot be written included (one line on stderr, nothing written), 3
internal error (a bug: the traceback and one line on stderr, nothing written), 130
interrupted. A reader that closes the output early (`palm-plan ... | head`) ends it quietly
with 141, as the shell reports a tool that SIGPIPE stopped (plan files are written whole or
not at all, so nothing is half-written).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from palm_planner.config import load_planner_settings
from palm_planner.errors import OneLineParser, PalmInputError, internal_error, one_line
from palm_planner.mechanics import PALM_NAMES
from palm_planner.part_io import load_part
from palm_planner.plan_io import GOALS_FORMAT, Plan, plan_document, write_json_atomic
from palm_planner.planning import Planner


EXIT_READER_GONE = 128 + 13   # the shell's status of a tool stopped by SIGPIPE


def parse_state(text: str, edge_count: int) -> int:
    """`EDGE:PALM` -> state index."""
    edge, sep, palm = text.strip().partition(":")
    if not sep or not edge.strip().isdigit() or palm.strip() not in PALM_NAMES:
        raise PalmInputError(f"state {text!r} must be EDGE:PALM with PALM left or right, e.g. 3:left")
    e = int(edge)
    if e >= edge_count:
        raise PalmInputError(f"state {text!r}: the hull has edges 0..{edge_count - 1}")
    return PALM_NAMES.index(palm.strip()) * edge_count + e


def _friction(value: str) -> float:
    try:
        v = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a number") from None
    if not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"{value!r} must be a finite number >= 0")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="palm-plan", description="Plan tilts of the two-palm cone that bring a part to a goal "
                      "state from an unknown (or known) initial state, with no sensors.")
    p.add_argument("part", help="part file (YAML, CONTRACT section 2)")
    goal = p.add_mutually_exclusive_group()
    goal.add_argument("--goal", metavar="EDGE:PALM", help="the goal state")
    goal.add_argument("--all-goals", action="store_true", help="plan every goal state (needs --out)")
    p.add_argument("--initial", default="unknown", metavar="unknown|EDGE:PALM[,EDGE:PALM...]",
                   help="initial belief (default: every state that can rest at the start pose)")
    p.add_argument("--mu-min", type=_friction, help="lowest friction the plan must work for (default: config)")
    p.add_argument("--mu-max", type=_friction, help="highest friction the plan must work for (default: config)")
    p.add_argument("--out", metavar="FILE", help="write the plan JSON here (default: stdout)")
    p.add_argument("--config", metavar="DIR", help="directory of device.yaml and planner.yaml (default: ./config)")
    p.add_argument("--draw", metavar="PICTURE", help="draw the plan of --goal, one panel per step (.png, .svg, .pdf)")
    p.add_argument("--draw-graph", metavar="PICTURE", help="draw the single-state transition graph")
    p.add_argument("--draw-regions", metavar="PICTURE", help="draw every state's equivalence region in (phi, beta)")
    return p


def write_plan(plan: Plan, out: str | None) -> None:
    """The plan document to `out` and its summary to stdout; without `out`, the document to
    stdout and the summary to stderr (palm-plan's and palm-client's output)."""
    doc = plan_document(plan)
    if out:
        write_json_atomic(out, doc)
        print(summary(plan))
    else:
        json.dump(doc, sys.stdout, indent=1)
        sys.stdout.write("\n")
        print(summary(plan), file=sys.stderr)


def summary(plan: Plan) -> str:
    """A table of steps and beliefs for people."""
    part = plan.part
    m = part.edge_count

    def states(qs: list[int]) -> str:
        return " ".join(f"{q % m}:{PALM_NAMES[q // m]}" for q in qs)

    goal = states([plan.goal])
    lines = [f"part {part.name}: goal {goal}"
             + (f" (symmetry class {states(plan.goal_class)}: these states look the same)" if plan.goal_class else "")]
    lines.append(f"  start  phi {plan.start_pose[0]:6.1f}  beta {plan.start_pose[1]:6.1f}   belief {states(plan.initial)}")
    if plan.steps is None:
        lines.append(f"  no plan: {plan.reason}")
        return "\n".join(lines)
    cells = plan.model.get("friction_cells")
    if cells:
        lines.append("  planned for the friction cells " + " and ".join(f"[{lo:g}, {hi:g}]" for lo, hi in cells)
                     + " each alone (the range as one had no plan); beliefs are their union")
    lines.append("  step  dir   phi_deg  margin_deg  belief after the step")
    for k, st in enumerate(plan.steps, 1):
        lines.append(f"  {k:4d}  {st.direction:<4s} {st.phi_deg:8.2f}  {st.phi_margin_deg:10.2f}  {states(st.belief)}")
    return "\n".join(lines)


def run(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if args.draw and not args.goal:
        raise PalmInputError("--draw needs --goal: it draws that goal's plan")
    if not (args.goal or args.all_goals or args.draw_graph or args.draw_regions):
        raise PalmInputError("usage: one of --goal, --all-goals, --draw-graph or --draw-regions is required")
    pictures = [(flag, path) for flag, path in (("--draw", args.draw), ("--draw-graph", args.draw_graph),
                                                ("--draw-regions", args.draw_regions)) if path]
    if pictures:
        from palm_planner.drawing import check_output   # matplotlib only when a picture is asked for
        for flag, path in pictures:
            check_output(path, flag)
    if args.all_goals and not args.out:
        raise PalmInputError("--all-goals needs --out FILE")
    if args.out and not Path(args.out).resolve().parent.is_dir():
        raise PalmInputError(f"--out {args.out}: the directory does not exist")
    if args.out and Path(args.out).is_dir():
        raise PalmInputError(f"--out {args.out}: is a directory, not a file to write")
    part = load_part(args.part)
    if args.config and not Path(args.config).is_dir():
        raise PalmInputError(f"--config {args.config}: not a directory")
    settings = load_planner_settings(Path(args.config) if args.config else None, args.mu_min, args.mu_max)
    planner = Planner(part, settings, asked_again=False)     # (one call, then the process ends)
    initial = None
    if args.initial.strip() != "unknown":
        initial = [parse_state(s, part.edge_count) for s in args.initial.split(",")]
    if args.all_goals:
        plans = planner.plan_goals(planner.goal_states, planner.initial_belief(initial))
        write_json_atomic(args.out, {"format": GOALS_FORMAT, "plans": [plan_document(p) for p in plans]})
        print("\n\n".join(summary(p) for p in plans))
        found = sum(p.steps is not None for p in plans)
        print(f"\n{found} of {len(plans)} goals have a homing plan; written to {args.out}")
        _draw(args, planner, initial, None, plans)
        return 0 if found == len(plans) else 1
    if not args.goal:
        _draw(args, planner, initial, None, None)
        return 0
    plan = planner.plan(parse_state(args.goal, part.edge_count), initial)
    write_plan(plan, args.out)
    _draw(args, planner, initial, plan, None)
    return 0 if plan.steps is not None else 1


def _draw(args: argparse.Namespace, planner: Planner, initial: list[int] | None, plan: Plan | None,
          plans: list[Plan] | None) -> None:
    """The pictures asked for (paths checked already); the graph marks the goals that
    `plans` (or, without them, a search for every goal) reach."""
    if not (args.draw or args.draw_graph or args.draw_regions):
        return
    from palm_planner import drawing
    if args.draw:
        drawing.plan_picture(planner, plan, args.draw)
    if args.draw_graph:
        plans = plans or planner.plan_goals(planner.goal_states, planner.initial_belief(initial))
        drawing.graph_picture(planner.with_full_tilts(), plans, args.draw_graph)
    if args.draw_regions:
        drawing.regions_picture(planner.with_full_tilts(), args.draw_regions)
    for path in (args.draw, args.draw_graph, args.draw_regions):
        if path:
            print(f"picture written to {path}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    try:
        status = run(argv)
        sys.stdout.flush()       # here, so that a reader gone before the last write is met below
        return status
    except PalmInputError as e:
        print(f"palm-plan: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader is gone: what is left unwritten goes nowhere, also at the interpreter's exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_READER_GONE
    except OSError as e:        # an output that cannot be written (a full disk, a device that refuses it)
        print(f"palm-plan: {one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("palm-plan: interrupted", file=sys.stderr)
        return 130
    except Exception as e:      # a bug: exit 3, not the 1 that says no plan exists
        return internal_error("palm-plan", e)


if __name__ == "__main__":
    sys.exit(main())
