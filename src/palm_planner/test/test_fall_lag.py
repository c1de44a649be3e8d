"""The fall lag (planner.yaml fall_time_s): without it (and without a minimum margin or a pivot tie band) the
model is the one before either existed, bit for bit (libraries, plans and friction-aware tilts of the example parts against
data/lag_free_model.json, written by the code of commit 5589f65; the square's library since 545f213, where exact pivot
ties fall both ways: its maps at exactly 45 and 135 deg, where it balances on a corner, are set-valued; the friction-aware
tilts since session 21, where a state is no longer left over the tilt before a region that holds it again, each outcome
the same or fewer states); with it (and planner.yaml's band, when set) every plan of the
example parts is valid under the set-valued model (each initial state, tracked alone along
the plan's waypoints by the lagged tracker, stays inside every step's belief and ends in the
goal class)."""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

import pytest

from palm_planner.config import load_planner_settings
from palm_planner.friction import FrictionRange
from palm_planner.mechanics import ConeMechanics
from palm_planner.motions import CCW, CW
from palm_planner.part_io import load_part
from palm_planner.planning import Planner
from palm_planner.tracking import Outcome, Tracker

HERE = Path(__file__).resolve().parent
CONFIG = HERE.parents[2] / "config"
PARTS = ["pentagon", "trapezoid", "l_bracket", "rectangle", "square", "right_triangle"]
BEFORE = json.loads((HERE / "data" / "lag_free_model.json").read_text())


def _outcome(o: Outcome) -> list:
    return [sorted(o.states), o.failure]


def _planner(name: str, lag: float, min_margin: float | None = None, tie: float | None = None) -> Planner:
    """The part's frictionless planner with this fall lag (and planner.yaml's minimum margin and
    pivot tie band, unless given)."""
    settings = load_planner_settings(CONFIG, mu_min=0.0, mu_max=0.0)
    settings = dataclasses.replace(settings, fall_lag=lag,
                                   min_margin=settings.min_margin if min_margin is None else min_margin,
                                   pivot_tie=settings.pivot_tie if tie is None else tie)
    return Planner(load_part(CONFIG / "parts" / f"{name}.yaml"), settings)


@pytest.mark.parametrize("name", PARTS)
def test_without_a_fall_lag_library_and_plans_are_as_before(name):
    planner = _planner(name, 0.0, min_margin=0.0, tie=0.0)
    lib = planner.library
    motions = [[mo.kind, mo.direction, mo.phi, mo.phi_lo, mo.phi_hi,
                sorted((q, _outcome(o)) for q, o in mo.transitions.items())]
               for mo in lib.half + lib.full[CW] + lib.full[CCW]]
    plans = [[p.goal, None if p.steps is None else [[s.direction, round(s.phi_deg, 9), s.belief] for s in p.steps]]
             for p in planner.plan_goals(planner.goal_states)]
    assert hashlib.sha256(json.dumps(motions).encode()).hexdigest() == BEFORE[name]["library_sha256"]
    assert plans == BEFORE[name]["plans"]


def test_without_a_fall_lag_friction_aware_tilts_are_as_before():
    """The general tracker (pentagon, friction 0-0.2), full tilts both ways at seven openings."""
    tracker = Tracker(ConeMechanics(load_part(CONFIG / "parts" / "pentagon.yaml"), 0.3), FrictionRange(0.0, 0.2))
    for key, want in BEFORE["pentagon_friction_0.2_tilts"].items():
        deg, direction = key.split("-")
        phi = math.radians(float(deg))
        h = 0.5 * (math.pi - phi)
        a, b = (h, -h) if direction == "cw" else (-h, h)
        got = {str(q): _outcome(tracker.track(q, [(phi, a), (phi, b)])) for q in tracker.restable((phi, a))}
        assert got == want, key


@pytest.mark.parametrize("name", PARTS)
def test_with_the_fall_lag_every_plan_is_valid_under_the_set_valued_model(name):
    lag = load_planner_settings(CONFIG).fall_lag
    assert lag > 0
    planner = _planner(name, lag)
    tracker = planner.tracker
    init = planner.initial_belief(None)
    for plan in planner.plan_goals(planner.goal_states):
        assert plan.steps is not None, (name, plan.goal, plan.reason)
        cls = set(planner.goal_class(plan.goal))
        for q in init:
            cur = {q}
            for step in plan.steps:
                path = [(math.radians(p), math.radians(b)) for p, b in step.waypoints]
                nxt: set[int] = set()
                for r in cur:
                    out = tracker.track(r, path)
                    assert out.failure is None, (name, plan.goal, q, out.failure)
                    nxt |= out.states
                assert nxt <= set(step.belief), (name, plan.goal, q)
                cur = nxt
            assert cur <= cls, (name, plan.goal, q, cur)
