"""The frictionless search (frictionless_search.py, HomingSearch._search_frictionless): the
vectorised breadth-first search gives exactly the general search's plans; the pair-merging
fallback gives valid plans (replayed by the tracker from every initial state along their
waypoints) that are never shorter than the shortest; a fallback that finds nothing says the
search stopped, never that no plan exists. With a fall lag (planner.yaml's) the tilts map a
state to a set of states: the breadth-first search still gives the general search's plans,
and pair merging follows the tilts that are functions on the states of its pair."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from palm_planner import frictionless_search as fs
from palm_planner.config import load_planner_settings
from palm_planner.geometry import make_part
from palm_planner.part_io import load_part
from palm_planner.planning import Planner
from part_strategies import convex_parts, property_settings  # this folder is on sys.path (conftest.py)

CONFIG = Path(__file__).resolve().parents[3] / "config"
SETTINGS = load_planner_settings(CONFIG, mu_max=0.0)             # with planner.yaml's fall lag
# (fall lag, pivot tie band): maps that are functions, and planner.yaml's set-valued ones
MODELS = [(0.0, 0.0), (SETTINGS.fall_lag, SETTINGS.pivot_tie)]


def _planner(part, model: tuple[float, float] = MODELS[0]) -> Planner:
    return Planner(part, dataclasses.replace(SETTINGS, fall_lag=model[0], pivot_tie=model[1]))


def _steps_key(steps):
    return None if steps is None else [(s.motion.direction, s.motion.phi, s.motion.kind, s.belief) for s in steps]


def _both(planner: Planner, initial=None):
    """(fast search result, general search result) for every goal."""
    classes = {g: planner.goal_class(g) for g in planner.goal_states}
    init = planner.initial_belief(initial)
    fast = planner.search.search(init, classes)
    auto, planner.search.automaton = planner.search.automaton, None
    try:
        slow = planner.search.search(init, classes)
    finally:
        planner.search.automaton = auto
    return fast, slow


def _replay(planner: Planner, initial: list[int], goal: int, steps) -> None:
    """Every initial state, tracked alone along the plan's waypoints, ends in the goal class
    and stays inside every step's belief."""
    tracker = planner.tracker
    cls = set(planner.goal_class(goal))
    for q in initial:
        pose, cur = planner.settings.limits.start, {q}
        for step in steps:
            path = step.motion.path_from(pose)
            pose = path[-1]
            nxt = set()
            for r in cur:
                out = tracker.track(r, path)
                assert out.failure is None, (goal, q, out.failure)
                nxt |= out.states
            assert nxt <= set(step.belief), (goal, q)
            cur = nxt
        assert cur <= cls, (goal, q, cur)


NAMES = ["pentagon", "trapezoid", "l_bracket", "rectangle", "right_triangle"]


def test_the_square_uses_the_fast_search():
    """The square's library used to hold, at its singular openings 45 and 135 deg, tilts that
    kept the part balanced on a corner on the palm it started on (not a function into the
    landing palm, so the general search ran). Balancing where the other palm is horizontal is
    no rest (mechanics) and maps between changes closer than the resolution are no motions, so
    the automaton exists and gives the general search's plans."""
    planner = _planner(load_part(CONFIG / "parts" / "square.yaml"))
    assert planner.search.automaton is not None
    fast, slow = _both(planner)
    assert fast.exhausted and slow.exhausted and fast.nodes == slow.nodes
    assert {g: _steps_key(p) for g, p in fast.plans.items()} == {g: _steps_key(p) for g, p in slow.plans.items()}
    assert all(p.steps is not None for p in planner.plan_goals(planner.goal_states))


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("name", NAMES)
def test_fast_search_gives_the_general_searchs_plans(name, model):
    planner = _planner(load_part(CONFIG / "parts" / f"{name}.yaml"), model)
    assert planner.search.automaton is not None
    fast, slow = _both(planner)
    assert fast.exhausted and slow.exhausted and fast.nodes == slow.nodes
    for g in fast.plans:
        assert _steps_key(fast.plans[g]) == _steps_key(slow.plans[g]), g
    # known initial states too
    for q in planner.library.initial_states[:3]:
        fast, slow = _both(planner, [q])
        assert {g: _steps_key(p) for g, p in fast.plans.items()} == {g: _steps_key(p) for g, p in slow.plans.items()}


@property_settings(12)
@given(convex_parts(), st.sampled_from(MODELS))
def test_fast_search_gives_the_general_searchs_plans_on_random_parts(part, model):
    planner = _planner(part, model)
    if planner.search.automaton is None:      # (a state the search meets is moved by opening changes)
        return
    fast, slow = _both(planner)
    assert fast.exhausted == slow.exhausted
    for g in fast.plans:
        assert _steps_key(fast.plans[g]) == _steps_key(slow.plans[g]), g


def _polygon(n: int, seed: int) -> object:
    """A random convex n-gon close to a regular one (as bench/plan_bench.py makes them)."""
    rng = np.random.default_rng(seed)
    sector = 2 * math.pi / n
    ang = np.sort(np.arange(n) * sector + rng.uniform(-0.3, 0.3, n) * sector)
    rad = 40.0 + rng.uniform(-0.3, 0.3, n) * 40.0 * (1 - math.cos(sector / 2))
    return make_part(np.c_[rad * np.cos(ang), rad * np.sin(ang)], units="mm")


@pytest.mark.parametrize("name", ["pentagon", "trapezoid"])
def test_pair_merging_plans_are_valid_and_never_shorter(name, monkeypatch):
    """Force the fallback (no breadth-first search beyond the first layer): its plans replay
    into the goal from every initial state and are at least as long as the shortest."""
    planner = _planner(load_part(CONFIG / "parts" / f"{name}.yaml"))
    shortest = {g: len(p) for g, p in planner.search.search(
        planner.initial_belief(None), {g: planner.goal_class(g) for g in planner.goal_states}).plans.items() if p}
    monkeypatch.setattr(fs, "EXACT_BELIEFS", 0)
    monkeypatch.setattr(fs, "PREFIX_BELIEFS", 2)
    monkeypatch.setattr(fs, "PREFIX_IMAGES", 0)
    init = planner.initial_belief(None)
    res = planner.search.search(init, {g: planner.goal_class(g) for g in planner.goal_states})
    assert not res.exhausted and res.fallback
    planned = {g: p for g, p in res.plans.items() if p is not None}
    assert planned
    for g, steps in planned.items():
        assert len(steps) >= shortest[g]
        _replay(planner, init, g, steps)


@pytest.mark.parametrize("name", ["pentagon", "trapezoid"])
def test_with_set_valued_tilts_pair_merging_follows_the_tilts_that_are_functions(name, monkeypatch):
    """With planner.yaml's fall lag and pivot tie band some tilts map a state to several:
    pair merging's functions leave exactly those out (-1, as a tilt not allowed), and a
    breadth-first search stopped after its first layer still gets valid plans from them; the
    planner's general greedy search, which follows sets, gives valid plans too."""
    planner = _planner(load_part(CONFIG / "parts" / f"{name}.yaml"), MODELS[1])
    auto = planner.search.automaton
    multi = 0
    for bits, f in zip(auto.bits, auto.f):
        for j, e in np.ndindex(bits.shape):
            b = int(bits[j, e])
            allowed = not b & int(fs._FAIL)
            if allowed and bin(b).count("1") > 1:
                multi += 1
            assert f[j, e] == (b.bit_length() - 1 if allowed and bin(b).count("1") == 1 else -1)
    assert multi > 0                                   # the model has set-valued tilts here
    monkeypatch.setattr(fs, "EXACT_BELIEFS", 0)
    monkeypatch.setattr(fs, "PREFIX_BELIEFS", 2)
    monkeypatch.setattr(fs, "PREFIX_IMAGES", 0)
    init = planner.initial_belief(None)
    classes = {g: planner.goal_class(g) for g in planner.goal_states}
    res = planner.search.search(init, classes)
    assert not res.exhausted and res.fallback
    planned = {g: p for g, p in res.plans.items() if p is not None}
    assert planned
    for g, steps in planned.items():
        _replay(planner, init, g, steps)
    greedy = planner.search.greedy(init, classes, 30.0)
    for g, steps in greedy.items():
        _replay(planner, init, g, steps)


@pytest.mark.parametrize("model", MODELS)
def test_a_24_gon_gets_a_valid_plan_for_every_goal(model):
    """Too big for the whole breadth-first search; pair merging plans every goal, with
    planner.yaml's set-valued tilts too (their band used to leave it no functions at all)."""
    planner = _planner(_polygon(24, 7), model)
    plans = planner.plan_goals(planner.goal_states)
    assert all(p.steps is not None for p in plans)
    init = planner.initial_belief(None)
    result = planner.search.search(init, {g: planner.goal_class(g) for g in planner.goal_states})
    for g in planner.goal_states[:: max(1, len(planner.goal_states) // 3)]:
        _replay(planner, init, g, result.plans[g])


def test_a_fallback_that_finds_nothing_says_the_search_stopped(monkeypatch):
    planner = _planner(load_part(CONFIG / "parts" / "pentagon.yaml"))
    monkeypatch.setattr(fs, "EXACT_BELIEFS", 0)
    monkeypatch.setattr(fs, "PREFIX_BELIEFS", 2)
    monkeypatch.setattr(fs, "PREFIX_IMAGES", 0)
    monkeypatch.setattr(fs.FrictionlessSearch, "merge", lambda *a, **k: None)
    monkeypatch.setattr(fs.FrictionlessSearch, "beam_merge", lambda *a, **k: None)
    plans = planner.plan_goals(planner.goal_states)
    missing = [p for p in plans if p.steps is None]
    assert missing
    for p in missing:
        assert p.reason.startswith("search stopped") and "no homing sequence" not in p.reason


def test_symmetric_part_merges_into_its_class():
    """A square: its states merge only up to symmetry; the fallback plans the goal classes."""
    planner = _planner(load_part(CONFIG / "parts" / "rectangle.yaml"))
    engine = fs.FrictionlessSearch(planner.search.automaton)
    m = planner.part.edge_count
    classes = np.arange(m) % planner.part.edge_shift
    palm, edges = 1, np.array(sorted({r % m for q in planner.library.initial_states
                                      for r in planner.library.half[0].transitions[q].states}))
    merged = engine.merge(palm, edges, classes, math.inf)
    assert merged is not None
    _, _, end = merged
    assert len(set(classes[end])) == 1
