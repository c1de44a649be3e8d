"""The `palm-sim` command: execute a palm-plan/1 file in the physics simulator.

    palm-sim trials PLAN.json [--mu X]... [--drops N] [--seed S] [--jobs J] --out TRIALS.json
    palm-sim run PLAN.json --initial EDGE:PALM|drop [--mu X] [--seed S] [--movie RUN.gif [--movie-fps N]]

`trials` measures a plan (CONTRACT section 4): every state of the plan's `initial` placed at the
start pose, and N random drops, for each friction value, in parallel processes; it writes a
palm-trials/1 file and prints a summary table. `run` executes the plan once and shows, after each
step, the observed state beside the plan's belief.

Exit status: 0 done (failed trials are measurements, not errors), 1 the plan file holds no plan
(`steps: null`; `trials` still writes a trials file, with no trials), 2 bad input or usage (one
line on stderr, nothing written), 3 internal error (a bug: the traceback and one line on
stderr), 130 interrupted.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, cast

import numpy as np

from palm_planner.errors import PalmInputError, internal_error, one_line
from palm_planner.geometry import Part
from palm_planner.mechanics import PALM_NAMES
from palm_planner.plan_io import Plan, PlanStep, read_plan, state_json, write_json_atomic
from palm_sim.config import DeviceParams, SimParams, load_params
from palm_sim.executor import Run, run_step, run_trial
from palm_sim.observer import Observation, observe
from palm_sim.placement import drop, place
from palm_sim.world import PalmWorld

TRIALS_FORMAT = "palm-trials/1"
PROG = "palm-sim"

TRIALS_HELP = """\
What a trial is:
  placed   the part is put exactly in one state of the plan's "initial" at the plan's
           start pose (edge flush on its palm, pushed into the V) and left to settle;
           then every step of the plan is executed as the driver does (waypoints joined
           by straight lines, joint speed limits, a settle dwell after each step).
  drop     the part is released motionless at a random orientation and position above
           the V at the start pose and left to settle, wherever it ends: in a state,
           wedged on two vertices, or fallen out. The plan is then executed from there
           all the same (a fallen part stays fallen). The trial records "initial":
           "drop", the numpy seed and "dropped_into": the observation after settling
           (a state object, or "wedged", "moving" or "fell"). Drop i uses seed S+i and
           the same seeds are used for every friction value, so the values are compared
           on the same drops. `palm-sim run PLAN --initial drop --seed K` replays one.

Success: the final observation is a state and that state is the plan's goal, or one of
its "goal_class" when the plan has one. A fall, a wedge or a part still moving at the
end is a failure with "final": null ("outcome" says which).

Friction: each --mu value in turn (repeatable); default the plan's model.mu_min and
model.mu_max (one value when they are equal). Palm length: the plan's model.palm_length
when it has one, else config/device.yaml; numerics from config/sim.yaml (see --config).

Output: {"format": "palm-trials/1", "trials": [{"initial": <state> | "drop", "mu",
"final": <state> | null, "success", "outcome", "observed": [per step], "in_belief":
[per step: observed state in the plan's belief of that step], ...}], "success_rate",
"summary": [per mu]}, written atomically. A table of successes/trials per friction value
(placed initial states, drops, all) is printed to stdout.

A plan file with "steps": null (no plan exists): a trials file with "trials": [] and
"success_rate": null is written, one line on stderr, exit status 1.

Exit status: 0 done (even if trials failed), 1 no plan in the file, 2 bad input or usage."""

RUN_HELP = """\
Executes the plan once, from the state --initial placed at the plan's start pose (or from
a random drop with --initial drop and --seed), and prints one row per step: the device
pose at the end of the step, the observed state, the plan's belief for that step and
whether the observed state is in it; then whether the final state is the goal.
--movie writes the run as a movie (.gif; .mp4 where ffmpeg is installed): palms and part
sampled every 1/N simulated seconds (--movie-fps, default 10), the predicted belief and
the observed state of each step, the predicted states drawn dashed at each step's end.
--mu defaults to the plan's model.mu_min. Exit status: 0 done (whatever the outcome),
1 no plan in the file, 2 bad input or usage."""


class UsageError(Exception):
    """A command-line mistake; its message is one line."""


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (no usage dump) and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {' '.join(message.split())}")


# --- argument types ----------------------------------------------------------------------------

def _mu(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"friction coefficient must be a number, got {text!r}") from None
    if not (math.isfinite(x) and x >= 0):
        raise argparse.ArgumentTypeError(f"friction coefficient must be finite and >= 0, got {text!r}")
    return x


def _int_at_least(lo: int):
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}") from None
        if n < lo:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {n}")
        return n
    return parse


def _initial(text: str) -> tuple[int, str] | None:
    """EDGE:PALM, or 'drop' (None)."""
    if text.strip().lower() == "drop":
        return None
    edge, sep, palm = text.partition(":")
    try:
        e = int(edge)
    except ValueError:
        e = -1
    if not sep or e < 0 or palm.strip().lower() not in PALM_NAMES:
        raise argparse.ArgumentTypeError(f"expected EDGE:PALM (e.g. 2:left) or 'drop', got {text!r}")
    return e, palm.strip().lower()


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Execute palm-plan/1 plans in the two-palm physics simulator.")
    sub = parser.add_subparsers(dest="command", metavar="{trials,run}", required=True)

    t = sub.add_parser("trials", help="measure a plan: placed initial states and random drops, per friction value",
                       description="Execute PLAN from every state of its initial belief and from N random drops,\n"
                                   "for each friction value, in parallel; write a palm-trials/1 file.",
                       epilog=TRIALS_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    t.add_argument("plan", metavar="PLAN.json", help="a palm-plan/1 file")
    t.add_argument("--mu", type=_mu, action="append", metavar="X",
                   help="friction coefficient (repeatable); default: the plan's mu_min and mu_max")
    t.add_argument("--drops", type=_int_at_least(0), default=0, metavar="N",
                   help="random drops per friction value (default 0)")
    t.add_argument("--seed", type=_int_at_least(0), default=0, metavar="S",
                   help="seed of the first drop; drop i uses S+i (default 0)")
    t.add_argument("--jobs", type=_int_at_least(1), default=None, metavar="J",
                   help="parallel processes (default: the number of CPUs)")
    t.add_argument("--config", metavar="DIR", default=None,
                   help="directory with device.yaml and sim.yaml (default: the repository's config/)")
    t.add_argument("--out", required=True, metavar="TRIALS.json", help="where to write the palm-trials/1 file")

    r = sub.add_parser("run", help="execute a plan once and compare each step with the plan's belief",
                       description="Execute PLAN once and show each step's observed state beside the plan's belief.",
                       epilog=RUN_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("plan", metavar="PLAN.json", help="a palm-plan/1 file")
    r.add_argument("--initial", type=_initial, required=True, metavar="EDGE:PALM|drop",
                   help="state the part starts in at the start pose (e.g. 0:left), or 'drop'")
    r.add_argument("--mu", type=_mu, default=None, metavar="X",
                   help="friction coefficient (default: the plan's model.mu_min)")
    r.add_argument("--seed", type=_int_at_least(0), default=0, metavar="S",
                   help="numpy seed of the drop for --initial drop (default 0)")
    r.add_argument("--config", metavar="DIR", default=None,
                   help="directory with device.yaml and sim.yaml (default: the repository's config/)")
    r.add_argument("--movie", metavar="MOVIE", default=None,
                   help="write a movie of the run: .gif, or .mp4 where ffmpeg is installed")
    r.add_argument("--movie-fps", type=_int_at_least(1), default=None, metavar="N",
                   help="movie frames per simulated second (default 10, at most 60)")
    return parser


# --- helpers -----------------------------------------------------------------------------------

def _model_number(plan: Plan, key: str, source: str, positive: bool = False) -> float | None:
    """model[key] as a float (None when absent); bad values are bad input."""
    if key not in plan.model or plan.model[key] is None:
        return None
    v = plan.model[key]
    ok = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) and (v > 0 if positive else v >= 0)
    if not ok:
        raise PalmInputError(f"{source}: model.{key} must be a finite number {'> 0' if positive else '>= 0'}, got {v!r}")
    return float(v)


def _params(plan: Plan, source: str, config: str | None) -> tuple[DeviceParams, SimParams]:
    if config is not None and not Path(config).is_dir():
        raise PalmInputError(f"--config {config}: not a directory")
    device, sim = load_params(Path(config) if config is not None else None)
    length = _model_number(plan, "palm_length", source, positive=True)
    if length is not None:
        device = dataclasses.replace(device, palm_length=length)
    return device, sim


def _default_mus(plan: Plan, source: str) -> list[float]:
    lo, hi = _model_number(plan, "mu_min", source), _model_number(plan, "mu_max", source)
    mus = [x for x in (lo, hi) if x is not None]
    if not mus:
        raise PalmInputError(f"{source}: the plan's model has no mu_min or mu_max; give --mu")
    return mus


def _dedupe(values: Sequence[float]) -> list[float]:
    out: list[float] = []
    for v in values:
        if v not in out:
            out.append(v)
    return out


def _state_name(part: Part, q: int) -> str:
    m = part.edge_count
    return f"{q % m}:{PALM_NAMES[q // m]}"


def _index(part: Part, obs: Observation) -> int | None:
    # (a state's edge is set: Observation checks it)
    return PALM_NAMES.index(obs.palm) * part.edge_count + cast(int, obs.edge) if obs.kind == "state" else None


def _obs_json(obs: Observation) -> dict | str:
    """A state object, or the kind ('moving', 'wedged', 'fell')."""
    return cast(dict, obs.as_state()) if obs.kind == "state" else obs.kind     # (a state's object: not None)


def _goal_set(plan: Plan) -> set[int]:
    return set(plan.goal_class) if plan.goal_class else {plan.goal}


def _waypoints(plan: Plan) -> list[list[list[float]]]:
    return [[[float(p), float(b)] for p, b in s.waypoints] for s in plan.steps or []]


def _check_out(path: str) -> None:
    p = Path(path)
    if p.is_dir():
        raise PalmInputError(f"--out {path}: is a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise PalmInputError(f"--out {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise PalmInputError(f"--out {path}: directory {parent} is not writable")


# --- trials ------------------------------------------------------------------------------------

def _trial(task: tuple) -> Run:
    """Top-level (picklable) worker: one run_trial."""
    part, mu, steps, start, initial, seed, device, sim = task
    return run_trial(part, mu, steps, start, initial, seed, device, sim)


def _run_all(tasks: list[tuple], jobs: int) -> list[Run]:
    if jobs <= 1 or len(tasks) <= 1:
        return [_trial(t) for t in tasks]
    workers = min(jobs, len(tasks))
    chunk = max(1, len(tasks) // (workers * 4))
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(_trial, tasks, chunksize=chunk))


def _trial_record(plan: Plan, mu: float, q: int | None, seed: int | None, run: Run) -> dict:
    part = plan.part
    beliefs = [set(s.belief) for s in plan.steps or []]
    observed = [o.observed for o in run.steps]
    final = run.final
    fq = _index(part, final)
    rec: dict = {"initial": state_json(part, q) if q is not None else "drop", "mu": mu,
                 "final": final.as_state(), "success": fq is not None and fq in _goal_set(plan),
                 "outcome": final.kind}
    if q is None:
        rec["seed"] = seed
        rec["dropped_into"] = _obs_json(run.initial)
    else:
        rec["start_observed"] = _obs_json(run.initial)
    rec["observed"] = [_obs_json(o) for o in observed]
    rec["in_belief"] = [_index(part, o) in b for o, b in zip(observed, beliefs)]
    rec["settled"] = [o.settled for o in run.steps]
    rec["steps_run"] = len(run.steps)
    rec["sim_time_s"] = round(run.sim_time_s, 6)
    return rec


def _summary(mus: list[float], trials: list[dict]) -> list[dict]:
    rows = []
    for mu in mus:
        placed = [t for t in trials if t["mu"] == mu and t["initial"] != "drop"]
        drops = [t for t in trials if t["mu"] == mu and t["initial"] == "drop"]
        rows.append({"mu": mu,
                     "placed_successes": sum(t["success"] for t in placed), "placed_trials": len(placed),
                     "drop_successes": sum(t["success"] for t in drops), "drop_trials": len(drops)})
    return rows


def _ratio(s: int, n: int) -> str:
    return f"{s}/{n} ({100.0 * s / n:.0f}%)" if n else "-"


def _table(plan: Plan, summary: list[dict]) -> str:
    part = plan.part
    goal = ",".join(_state_name(part, q) for q in sorted(_goal_set(plan)))
    lines = [f"plan for {part.name}: {len(plan.steps or [])} step(s), goal {goal}",
             f"{'mu':>8}  {'placed initial states':>22}  {'random drops':>16}  {'all':>16}"]
    tot = [0, 0, 0, 0]
    for r in summary:
        vals = (r["placed_successes"], r["placed_trials"], r["drop_successes"], r["drop_trials"])
        tot = [a + b for a, b in zip(tot, vals)]
        lines.append(f"{r['mu']:>8.3f}  {_ratio(vals[0], vals[1]):>22}  {_ratio(vals[2], vals[3]):>16}  "
                     f"{_ratio(vals[0] + vals[2], vals[1] + vals[3]):>16}")
    if len(summary) > 1:
        lines.append(f"{'all':>8}  {_ratio(tot[0], tot[1]):>22}  {_ratio(tot[2], tot[3]):>16}  "
                     f"{_ratio(tot[0] + tot[2], tot[1] + tot[3]):>16}")
    return "\n".join(lines)


def cmd_trials(args: argparse.Namespace) -> int:
    _check_out(args.out)
    plan = read_plan(args.plan)
    source = str(args.plan)
    mus = _dedupe(args.mu if args.mu else _default_mus(plan, source))
    if plan.steps is None:
        doc: dict[str, Any] = {"format": TRIALS_FORMAT, "plan": source, "trials": [], "success_rate": None,
                               "reason": plan.reason or "no plan"}
        write_json_atomic(args.out, doc)
        print(f"{PROG}: {source}: the file holds no plan ({one_line(plan.reason or 'steps: null')}); "
              f"wrote {args.out} with no trials", file=sys.stderr)
        return 1
    device, sim = _params(plan, source, args.config)
    steps = _waypoints(plan)
    m = plan.part.edge_count
    cases: list[tuple[float, int | None, int | None]] = []
    for mu in mus:
        cases += [(mu, q, None) for q in plan.initial]
        cases += [(mu, None, args.seed + i) for i in range(args.drops)]
    tasks = [(plan.part, mu, steps, plan.start_pose,
              (q % m, PALM_NAMES[q // m]) if q is not None else None, seed or 0, device, sim)
             for mu, q, seed in cases]
    runs = _run_all(tasks, args.jobs or os.cpu_count() or 1)
    trials = [_trial_record(plan, mu, q, seed, run) for (mu, q, seed), run in zip(cases, runs)]
    successes = sum(t["success"] for t in trials)
    summary = _summary(mus, trials)
    doc = {"format": TRIALS_FORMAT, "plan": source,
           "goal": state_json(plan.part, plan.goal),
           "trials": trials,
           "success_rate": successes / len(trials) if trials else None,
           "mu": mus, "drops": args.drops, "seed": args.seed, "summary": summary}
    if plan.goal_class:
        doc["goal_class"] = [state_json(plan.part, q) for q in plan.goal_class]
    write_json_atomic(args.out, doc)
    print(_table(plan, summary))
    print(f"wrote {len(trials)} trials to {args.out}")
    return 0


# --- run ---------------------------------------------------------------------------------------

def cmd_run(args: argparse.Namespace) -> int:
    if args.movie_fps is not None and not args.movie:
        raise PalmInputError("--movie-fps needs --movie")
    if args.movie:
        from palm_sim import movie   # matplotlib only for a movie
        movie.check_movie_output(args.movie)
        fps = movie.MOVIE_FPS if args.movie_fps is None else args.movie_fps
        if fps > movie.MAX_FPS:
            raise PalmInputError(f"--movie-fps {fps}: at most {movie.MAX_FPS}")
    plan = read_plan(args.plan)
    source = str(args.plan)
    part = plan.part
    if args.initial is not None and args.initial[0] >= part.edge_count:
        raise PalmInputError(f"--initial {args.initial[0]}:{args.initial[1]}: the hull has edges "
                             f"0..{part.edge_count - 1}")
    if plan.steps is None:
        print(f"{PROG}: {source}: the file holds no plan ({one_line(plan.reason or 'steps: null')})",
              file=sys.stderr)
        return 1
    mu = args.mu if args.mu is not None else _model_number(plan, "mu_min", source)
    if mu is None:
        raise PalmInputError(f"{source}: the plan's model has no mu_min; give --mu")
    device, sim = _params(plan, source, args.config)
    world = movie.RecordingWorld(part, mu, device, sim, fps=fps) if args.movie else PalmWorld(part, mu, device, sim)
    phi0, beta0 = plan.start_pose
    if args.initial is None:
        drop(world, np.random.default_rng(args.seed), phi0, beta0)
        start = f"a random drop (seed {args.seed})"
    else:
        place(world, args.initial[0], args.initial[1], phi0, beta0)
        world.settle()
        start = f"{args.initial[0]}:{args.initial[1]} placed"

    def names(qs: Sequence[int]) -> str:
        return ",".join(_state_name(part, q) for q in qs)

    goal = _goal_set(plan)
    print(f"plan for {part.name}: {len(plan.steps)} step(s), goal {names(sorted(goal))}, mu {mu:g}, "
          f"start {start} at ({phi0:g}, {beta0:g})")
    header = f"{'step':>5}  {'dir':>4}  {'pose (phi, beta)':>18}  {'observed':>10}  {'in belief':>9}  belief"
    print(header)
    obs = observe(world)
    story: list[tuple[float, PlanStep | None, Observation]] = [(world.time, None, obs)]
    q = _index(part, obs)
    print(f"{'start':>5}  {'':>4}  {f'({phi0:.1f}, {beta0:.1f})':>18}  {str(obs):>10}  "
          f"{'yes' if q in plan.initial else 'no':>9}  {names(plan.initial)}", flush=True)
    for k, step in enumerate(plan.steps, 1):
        outcome = run_step(world, step.waypoints)
        obs = outcome.observed
        story.append((outcome.time_s, step, obs))
        q = _index(part, obs)
        phi, beta = world.pose
        print(f"{k:>5}  {step.direction:>4}  {f'({phi:.1f}, {beta:.1f})':>18}  {str(obs):>10}  "
              f"{'yes' if q in step.belief else 'no':>9}  {names(step.belief)}", flush=True)
        if obs.kind == "fell":
            print(f"the part fell off in step {k}; the rest of the plan is not run")
            break
    q = _index(part, obs)
    print(f"final: {obs} - {'goal reached' if q in goal else 'goal NOT reached'} "
          f"(simulated {world.time:.2f} s)")
    if args.movie:
        title = f"{part.name}: plan to {names(sorted(goal))}, mu {mu:g}, start {start}"
        frames = cast(movie.RecordingWorld, world).frames      # (with --movie, a RecordingWorld)
        n = movie.write_movie(args.movie, plan, device.palm_length, frames, story, fps, title)
        print(f"movie of {n} frames ({fps} per simulated second) written to {args.movie}")
    return 0


# --- entry point -------------------------------------------------------------------------------

def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        try:
            args = parser.parse_args(list(argv) if argv is not None else None)
        except SystemExit as e:          # --help (status 0)
            return int(e.code or 0) if not isinstance(e.code, str) else 2
        return cmd_trials(args) if args.command == "trials" else cmd_run(args)
    except UsageError as e:
        print(one_line(e), file=sys.stderr)
        return 2
    except PalmInputError as e:
        print(f"{PROG}: {one_line(e)}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"{PROG}: {one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:      # a bug: exit 3, not the 1 that says no plan exists
        return internal_error(PROG, e)


if __name__ == "__main__":
    sys.exit(main())
