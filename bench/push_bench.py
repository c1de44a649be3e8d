"""Changes of opening that close the cone, in the simulator and in the model, one friction at a time.

While the cone closes, the turning palm pushes a part that rests on the horizontal palm and the
part slides; with enough friction under it, it tips (`friction.push_tips`). For every example
part, both horizontal palms, every state the model holds at the start opening with that
friction, each target opening and each friction coefficient alone, the part is placed, the
change is run at the joint speed limits and the part settles; the observed state is compared
with the model's prediction for that friction alone (`FrictionRange(mu, mu)`), and with the
model without the push rule (the static friction model it replaced).

Run: .venv/bin/python bench/push_bench.py [--jobs 2]; writes the section "Pushed by a closing
palm" of docs/benchmarks.md to stdout (paste it in).

With --thresholds [--speeds 30 10 3 1] it measures instead, for every state the model tips
while the cone closes from 90 to 80 deg at some friction below THRESHOLD_MU_MAX, the smallest
friction that tips it: in the model (push_tips at the tracker's sample openings, on a grid of
THRESHOLD_STEP) and in the simulator with the joints at each speed (bisection on "the part
leaves its state", THRESHOLD_HALVINGS halvings).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from unittest import mock

import numpy as np

from palm_planner.friction import FrictionRange, push_tips
from palm_planner.mechanics import LEFT, PALM_NAMES, ConeMechanics, State, half_span
from palm_planner.part_io import load_part
from palm_planner.segments import VaryingOpening
from palm_planner.tracking import Tracker
from palm_sim.config import load_params
from palm_sim.executor import execute
from palm_sim.placement import place
from palm_sim.world import PalmWorld

ROOT = Path(__file__).resolve().parents[1]
START_DEG = 90.0
TARGETS_DEG = (80.0, 60.0, 40.0, 25.0)
MUS = (0.05, 0.1, 0.15, 0.2)


def _pose(side: int, phi_deg: float) -> tuple[float, float]:
    phi = math.radians(phi_deg)
    return phi, half_span(phi) if side == LEFT else -half_span(phi)


def _prediction(tracker: Tracker, q: int, path: list) -> str:
    out = tracker.track(q, path)
    m = tracker.mech.m
    return f"fails: {out.failure}" if out.failure else ",".join(str(State.from_index(s, m)) for s in sorted(out.states))


def cases(names: list[str]) -> list[dict]:
    """Every (part, side, state, target, mu) with the two predictions."""
    out = []
    for name in names:
        part = load_part(ROOT / "config" / "parts" / f"{name}.yaml")
        mech = ConeMechanics(part, 0.3)
        for mu in MUS:
            tracker = Tracker(mech, FrictionRange(mu, mu))
            static = Tracker(mech, FrictionRange(mu, mu))
            for side in (LEFT, 1 - LEFT):
                start = _pose(side, START_DEG)
                for q in range(side * mech.m, (side + 1) * mech.m):
                    if not tracker.can_rest(q, start):
                        continue
                    for target in TARGETS_DEG:
                        path = [start, _pose(side, target)]
                        new = _prediction(tracker, q, path)
                        with mock.patch.object(VaryingOpening, "push_tips", lambda *a: []):
                            old = _prediction(static, q, path)
                        out.append({"part": name, "mu": mu, "side": side, "q": q, "m": mech.m, "target": target,
                                    "new": new, "old": old})
    return out


def simulate(case: dict) -> str:
    """The state the part ends in (or "wedged", ...); the joints at config/device.yaml's speed
    limits, or at `case["speed"]` deg/s."""
    part = load_part(ROOT / "config" / "parts" / f"{case['part']}.yaml")
    device, sim = load_params(ROOT / "config")
    if "speed" in case:
        device = dataclasses.replace(device, hinge_speed_deg_s=case["speed"], tilt_speed_deg_s=case["speed"])
    world = PalmWorld(part, case["mu"], device, sim)
    m, q = case["m"], case["q"]
    place(world, q % m, PALM_NAMES[q // m], START_DEG, math.degrees(_pose(case["side"], START_DEG)[1]))
    world.settle()
    run = execute(world, [[(START_DEG, math.degrees(_pose(case["side"], START_DEG)[1])),
                           (case["target"], math.degrees(_pose(case["side"], case["target"])[1]))]])
    if run.final.kind != "state":
        return run.final.kind
    return str(State(run.final.edge, PALM_NAMES.index(run.final.palm)))


THRESHOLD_TARGET_DEG = 80.0
THRESHOLD_MU_MAX = 0.6
THRESHOLD_STEP = 0.0025
THRESHOLD_HALVINGS = 8


def model_thresholds(names: list[str]) -> list[dict]:
    """Every state resting at the start pose without friction that push_tips tips somewhere
    along the closing from START_DEG to THRESHOLD_TARGET_DEG (the tracker's sample openings),
    with the smallest friction on the THRESHOLD_STEP grid that does."""
    mus = np.arange(1, round(THRESHOLD_MU_MAX / THRESHOLD_STEP)) * THRESHOLD_STEP
    out = []
    for name in names:
        part = load_part(ROOT / "config" / "parts" / f"{name}.yaml")
        mech = ConeMechanics(part, 0.3)
        tracker = Tracker(mech, FrictionRange(0.0, 0.0))    # states at rest with any friction
        for side in (LEFT, 1 - LEFT):
            path = [_pose(side, START_DEG), _pose(side, THRESHOLD_TARGET_DEG)]
            seg = VaryingOpening(tracker, *path)
            cfg = mech.configure_many([seg.pose(u)[0] for u in seg.samples])
            tips = push_tips(cfg.contacts, cfg.contact_normals, cfg.phi, mech.palms == LEFT, mus).any(axis=1)
            for q in range(side * mech.m, (side + 1) * mech.m):
                if tracker.can_rest(q, path[0]) and tips[:, q].any():
                    out.append({"part": name, "side": side, "q": q, "m": mech.m, "target": THRESHOLD_TARGET_DEG,
                                "model": float(mus[np.argmax(tips[:, q])])})
    return out


def sim_threshold(case: dict) -> tuple[float, float, str]:
    """The simulator's tipping friction as a bracket (lo: stays, hi: leaves its state) after
    THRESHOLD_HALVINGS halvings of [0, THRESHOLD_MU_MAX], and what it ends in at hi."""
    start = str(State.from_index(case["q"], case["m"]))
    lo, hi = 0.0, THRESHOLD_MU_MAX
    end_hi = simulate({**case, "mu": hi})
    if end_hi == start:
        return lo, math.inf, end_hi
    for _ in range(THRESHOLD_HALVINGS):
        mid = 0.5 * (lo + hi)
        end = simulate({**case, "mu": mid})
        if end == start:
            lo = mid
        else:
            hi, end_hi = mid, end
    return lo, hi, end_hi


def thresholds_report(names: list[str], jobs: int, speeds: list[float]) -> None:
    t0 = time.perf_counter()
    states = model_thresholds(names)
    todo = [{**c, "speed": v} for c in states for v in speeds]
    with ProcessPoolExecutor(jobs) as pool:
        found = dict(zip(((c["part"], c["q"], c["speed"]) for c in todo), pool.map(sim_threshold, todo)))
    wall = time.perf_counter() - t0
    print("#### Friction that tips a pushed part (bench/push_bench.py --thresholds)\n")
    print(f"Run {time.strftime('%Y-%m-%d')} on {jobs} processes, {wall:.0f} s wall. Closing from {START_DEG:g} to "
          f"{THRESHOLD_TARGET_DEG:g} deg with the state's palm kept horizontal, every state the model tips on the way "
          f"at some friction below {THRESHOLD_MU_MAX:g}: the smallest friction that tips it in the model "
          f"(push_tips at the tracker's sample openings, on a {THRESHOLD_STEP:g} grid) and in the simulator "
          f"(bisection: the largest friction seen to keep the state - the smallest seen to leave it, and where the "
          f"part ends there), with the joints at each speed; 30 deg/s is config/device.yaml's limit.\n")
    print("| part | state | model (quasi-static) | " + " | ".join(f"simulator, {v:g} deg/s" for v in speeds) + " |")
    print("|---|---|---:|" + "---:|" * len(speeds))
    for c in states:
        cells = []
        for v in speeds:
            lo, hi, end = found[(c["part"], c["q"], v)]
            cells.append(f"{lo:.4f}-{hi:.4f} ({end})" if math.isfinite(hi) else f"none up to {THRESHOLD_MU_MAX:g}")
        print(f"| {c['part']} | {State.from_index(c['q'], c['m'])} | {c['model']:.4f} | " + " | ".join(cells) + " |")
    print()


def _agrees(prediction: str, observed: str) -> bool | None:
    """None where the model does not use the change from that state (it fails)."""
    if prediction.startswith("fails"):
        return None
    return observed in prediction.split(",")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--parts", nargs="+", default=sorted(p.stem for p in (ROOT / "config" / "parts").glob("*.yaml")))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--thresholds", action="store_true", help="the friction that tips each pushed state instead")
    ap.add_argument("--speeds", type=float, nargs="+", default=[30.0, 10.0, 3.0, 1.0],
                    help="joint speeds (deg/s) of the --thresholds runs")
    args = ap.parse_args()
    if args.thresholds:
        thresholds_report(args.parts, args.jobs, args.speeds)
        return
    t0 = time.perf_counter()
    todo = cases(args.parts)
    with ProcessPoolExecutor(args.jobs) as pool:
        observed = list(pool.map(simulate, todo, chunksize=8))
    wall = time.perf_counter() - t0
    print("## Pushed by a closing palm (bench/push_bench.py)\n")
    print(f"Run {time.strftime('%Y-%m-%d')} on {args.jobs} processes, {wall:.0f} s wall. From {START_DEG:g} deg "
          f"to each of {', '.join(f'{t:g}' for t in TARGETS_DEG)} deg with one palm kept horizontal, every state the "
          "model holds there with that friction, each friction alone; *agree*: the observed state is in the "
          "prediction (model with the push rule / without it); *tipped*: the part left its state in the "
          "simulator; *not used*: the model forbids the change from that state.\n")
    print("| part | mu | cases | tipped (sim) | agree, push model | agree, static model | not used (push / static) |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    wrong = []
    totals = {"new": Counter(), "old": Counter()}
    for name in args.parts:
        for mu in MUS:
            rows = [(c, o) for c, o in zip(todo, observed) if c["part"] == name and c["mu"] == mu]
            if not rows:
                continue
            tipped = sum(o != str(State.from_index(c["q"], c["m"])) for c, o in rows)
            new = Counter(_agrees(c["new"], o) for c, o in rows)
            old = Counter(_agrees(c["old"], o) for c, o in rows)
            wrong += [(c, o) for c, o in rows if _agrees(c["new"], o) is False]
            totals["new"].update(new)
            totals["old"].update(old)
            print(f"| {name} | {mu:g} | {len(rows)} | {tipped} | {new[True]}/{new[True] + new[False]} | "
                  f"{old[True]}/{old[True] + old[False]} | {new[None]} / {old[None]} |")
    new, old = totals["new"], totals["old"]
    print(f"| **all** | - | {len(todo)} | {sum(o != str(State.from_index(c['q'], c['m'])) for c, o in zip(todo, observed))} | "
          f"{new[True]}/{new[True] + new[False]} ({100 * new[True] / (new[True] + new[False]):.1f} %) | "
          f"{old[True]}/{old[True] + old[False]} ({100 * old[True] / (old[True] + old[False]):.1f} %) | "
          f"{new[None]} / {old[None]} |")
    print()
    for c, o in wrong:
        print(f"- disagrees: {c['part']} mu {c['mu']:g}, {State.from_index(c['q'], c['m'])} from {START_DEG:g} to {c['target']:g} deg: "
              f"predicted {c['new']}, observed {o}")


if __name__ == "__main__":
    main()
