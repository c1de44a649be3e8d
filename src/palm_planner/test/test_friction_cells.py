"""Friction cells (friction_cells.py): joint motions over the cells' intervals, and plans for a
range that its own model has none for, valid for each friction of it alone."""
from __future__ import annotations

import math
import threading
import time
from pathlib import Path
from types import SimpleNamespace

from palm_planner.background import BuildLimit
from palm_planner.config import load_planner_settings
from palm_planner.friction import FrictionRange
from palm_planner.friction_cells import CellPlans, CellsStopped, _joint, plan_by_cells
from palm_planner.motions import CW, Motion
from palm_planner.part_io import load_part
from palm_planner.planning import Planner
from palm_planner.tracking import Outcome, Tracker

CONFIG = Path(__file__).resolve().parents[3] / "config"


def _motion(lo: float, hi: float, to: int) -> Motion:
    return Motion("full", CW, 0.5 * (lo + hi), lo, hi, {0: Outcome(frozenset([to])), 1: Outcome(frozenset(), "wedged")})


def test_joint_motions_cut_each_cells_intervals_at_the_others_ends():
    """Two cells of two states: a joint motion for every stretch where each cell's map is one
    motion's, runs of the same motions joined, none where a cell has no motion, none narrower
    than the margin allows; the second cell's states are shifted by the number of states."""
    a = [_motion(0.0, 1.0, 0), _motion(1.0, 3.0, 1)]
    b = [_motion(0.0, 2.0, 1), _motion(2.0, 2.5, 0), _motion(2.6, 3.0, 1)]
    joint = _joint(CW, [a, b], 2, 0.01, 0.0)
    assert [(m.phi_lo, m.phi_hi) for m in joint] == [(0.0, 1.0), (1.0, 2.0), (2.0, 2.5), (2.6, 3.0)]
    assert joint[1].phi == 1.5
    assert joint[1].transitions == {0: Outcome(frozenset([1])), 1: Outcome(frozenset(), "wedged"),
                                    2: Outcome(frozenset([3])), 3: Outcome(frozenset(), "wedged")}
    # b's motions on either side of 2.0 are different ones, so a's [1, 3] is cut there
    assert joint[2].transitions[2] == Outcome(frozenset([2]))
    wide = _joint(CW, [a, b], 2, 0.01, 0.3)      # half-width at least 0.3
    assert [(m.phi_lo, m.phi_hi) for m in wide] == [(0.0, 1.0), (1.0, 2.0)]


def test_the_trapezoid_at_0_to_0_2_is_planned_by_two_friction_cells_and_every_friction_keeps_the_plan():
    """The range [0, 0.2] as one has no plan for any goal of the trapezoid; the cells [0, 0.175]
    and [0.175, 0.2] each alone give plans for 3:left and 0:right (not 1:left, which the upper
    cell has none for). Each plan, tracked for one friction at a time across the range, never
    leaves a step's belief and ends in the goal."""
    part = load_part(CONFIG / "parts" / "trapezoid.yaml")
    limit, release = BuildLimit(1), threading.Event()
    other = limit.start(lambda: release.wait(30.0), "other", "something else")
    planner = Planner(part, load_planner_settings(CONFIG, mu_min=0.0, mu_max=0.2), limit)
    m = part.edge_count
    three_left, zero_right, one_left = 3, m + 0, 1
    # the cells' libraries count against the build limit: while it is full, no plan, and none proved impossible
    busy = planner.plan(three_left)
    assert busy.steps is None and not busy.unreachable and "busy: 1 motion library is being built" in busy.reason
    release.set()
    other.wait(30.0)
    plans = {p.goal: p for p in planner.plan_goals([three_left, zero_right, one_left])}
    assert plans[one_left].unreachable and "nor one for two friction cells" in plans[one_left].reason
    assert plans[one_left].steps is None and "friction cells" in plans[one_left].reason
    start = planner.settings.limits.start
    for goal in (three_left, zero_right):
        plan = plans[goal]
        assert plan.steps is not None
        assert plan.model["friction_cells"] == [[0.0, 0.175], [0.175, 0.2]]
        assert min(s.phi_margin_deg for s in plan.steps[1:]) >= math.degrees(planner.settings.min_margin)
        for mu in (0.0, 0.1, 0.17, 0.18, 0.2):
            tracker = Tracker(planner.mechanics, FrictionRange(mu, mu), planner.settings.fall_lag)
            belief = {q for q in plan.initial if tracker.can_rest(q, start)}
            for step in plan.steps:
                path = [(math.radians(a), math.radians(b)) for a, b in step.waypoints]
                outs = [tracker.track(q, path) for q in belief]
                assert not any(o.failure for o in outs), (goal, mu, step.phi_deg)
                belief = set().union(*(o.states for o in outs))
                assert belief <= set(step.belief), (goal, mu, step.phi_deg)
            assert belief == {goal}, (goal, mu)


def test_cells_that_cannot_be_had_in_time_stop_the_tries_and_say_why():
    """A cell planner that raises CellsStopped (its library still being built, or the build
    limit full) ends the tries: the plans found so far, and the reason."""
    def unavailable(lo: float, hi: float, deadline: float):
        raise CellsStopped(f"cell [{lo:g}, {hi:g}] not ready")

    result = plan_by_cells((0.0, 0.1, 0.2), [0, 1], {0: [0]}, unavailable, math.inf)
    assert result.plans == {} and result.stopped == "cell [0.1, 0.2] not ready"
    assert result.retry            # (asked again later, the cell may be ready)


def test_a_cell_search_stopped_with_time_left_is_no_reason_to_ask_again():
    """A cell's search that stops with time left stopped at its limit of beliefs and would
    again (a random 12-gon's cell [0.175, 0.2] at 665680 beliefs): `retry` is False, so the
    reason gives no advice to ask again or to allow more time. One the deadline stopped may
    get further with more."""
    class StoppedSearch:
        def __init__(self, lo: float, hi: float):
            self.library = SimpleNamespace(initial_states=[0, 1])
            self.settings = SimpleNamespace(friction=FrictionRange(lo, hi))

        def plan_goals(self, goals, initial, budget):
            return [SimpleNamespace(goal=g, steps=None, unreachable=False) for g in goals]

    def cells(deadline: float):
        return plan_by_cells((0.0, 0.1, 0.2), [0, 1], {0: [0]}, lambda lo, hi, _: StoppedSearch(lo, hi), deadline)

    with_time = cells(math.inf)
    assert with_time.stopped == "the search of cell [0.1, 0.2] stopped at its limit of beliefs" and not with_time.retry
    late = cells(time.monotonic() - 1.0)
    assert late.stopped == "the time budget ran out" and late.retry


def test_cell_planners_are_kept_for_a_next_request_only_where_it_may_get_further(monkeypatch):
    """After the tries stop, the cells' planners (a library each: rand12-s12000's held
    1.05 GB) are kept where time ran out, for the next request to go on with, and dropped
    where a cell's search stopped at its limit of beliefs: the next would stop there again."""
    import palm_planner.planning as planning

    part = load_part(CONFIG / "parts" / "trapezoid.yaml")
    planner = Planner(part, load_planner_settings(CONFIG, mu_min=0.0, mu_max=0.2))

    def busy():
        raise planning.BuildsBusy("not wanted here")

    monkeypatch.setattr(planner, "_complete_build", busy)
    for retry, kept in ((True, True), (False, False)):
        def tries(levels, initial, goals, cell_planner, deadline):
            planner._background[(0.175, 0.2)] = SimpleNamespace(done=True)    # a cell's planner, built
            return CellPlans({}, "the search of cell [0.175, 0.2] stopped", retry=retry)

        monkeypatch.setattr(planning, "plan_by_cells", tries)
        plan = planner.plan(3)
        assert plan.steps is None
        assert ((0.175, 0.2) in planner._background) == kept, retry
