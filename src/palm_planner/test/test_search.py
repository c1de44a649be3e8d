"""Homing search (search.py, planning.py): plans replayed along their waypoints by the tracker
end in the goal and stay inside every step's belief; plans are as short as an independent
breadth-first search says; symmetric parts plan symmetry classes; a known initial state never
needs a longer plan; the transition graph."""
from __future__ import annotations

import dataclasses
import json
import math
import random
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from palm_planner import motions
from palm_planner import search as search_module
from palm_planner.bitsets import bits, bitset_words, mask_of, unpack_masks
from palm_planner.config import PlannerSettings, load_planner_settings
from palm_planner.errors import PalmInputError
from palm_planner.friction import FrictionRange
from palm_planner.geometry import make_part
from palm_planner.mechanics import LEFT, RIGHT, ConeMechanics
from palm_planner.motions import (CCW, CW, FINE_DIVISIONS, MotionLibrary, _halvings, landing_palm, tilt_end,
                                  tilt_start)
from palm_planner.part_io import load_part
from palm_planner.plan_io import Plan, plan_document, plan_from_document
from palm_planner.planning import Planner
from palm_planner.search import HomingSearch, transition_graph
from palm_planner.segments import SAMPLE_STEP
from palm_planner.tracking import OutOfTime, Outcome, Tracker
from part_strategies import WEDGED_AT_START  # this folder is on sys.path (conftest.py)

ROOT = Path(__file__).resolve().parents[3]
CONFIG = ROOT / "config"
PARTS = CONFIG / "parts"
FRICTIONS = [0.0, 0.1, 0.2]
PALM_PLAN = ROOT / ".venv" / "bin" / "palm-plan"
SLOW = (0.1, 0.2)     # friction-aware searches take seconds: run by palm-plan in the background

_jobs: dict = {}
_tmp = tempfile.TemporaryDirectory(prefix="palm-search-test-")


@pytest.fixture(scope="module", autouse=True)
def _background_plans():
    """Start the slow friction-aware pentagon searches (palm-plan --all-goals) at once, in
    parallel with the fast tests; the replay tests read their documents. Their time budget is
    raised so that the exhaustive search always finishes (on a loaded machine the default
    budget's greedy fallback gave other plans, or none)."""
    config = Path(_tmp.name) / "config"      # the budget of a busy CI machine, not of a user
    shutil.copytree(CONFIG, config)
    planner_yaml = config / "planner.yaml"
    planner_yaml.write_text(re.sub(r"search_time_budget_s: *[0-9.]+", "search_time_budget_s: 900.0",
                                   planner_yaml.read_text()))
    for mu in SLOW:
        out = Path(_tmp.name) / f"goals-{mu}.json"
        _jobs[mu] = (subprocess.Popen([str(PALM_PLAN), str(PARTS / "pentagon.yaml"), "--all-goals",
                                       "--mu-min", "0", "--mu-max", str(mu), "--out", str(out),
                                       "--config", str(config)],
                                      cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True), out)
    yield
    for proc, _ in _jobs.values():
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    _tmp.cleanup()


def _goals_document(mu: float) -> dict:
    proc, out = _jobs[mu]
    _, err = proc.communicate(timeout=1200)
    assert proc.returncode in (0, 1), err
    return json.loads(out.read_text())


_planners: dict = {}


def planner_for(name: str, mu_max: float, mu_min: float = 0.0) -> Planner:
    key = (name, mu_min, mu_max)
    if key not in _planners:
        settings = load_planner_settings(CONFIG, mu_min=mu_min, mu_max=mu_max)
        planner = Planner(load_part(PARTS / f"{name}.yaml"), settings)
        _planners[key] = planner
    return _planners[key]


_plans: dict = {}


def all_plans(name: str, mu_max: float):
    """Every goal's plan: planned here when frictionless, else read from palm-plan's document."""
    key = (name, mu_max)
    if key not in _plans:
        if mu_max in SLOW and name == "pentagon":
            _plans[key] = [plan_from_document(d) for d in _goals_document(mu_max)["plans"]]
        else:
            p = planner_for(name, mu_max)
            _plans[key] = p.plan_goals(p.goal_states)
    return _plans[key]


_trackers: dict = {}


def tracker_for(name: str, mu_max: float) -> Tracker:
    """The planner's tracker for this part and friction (the same model, built on its own)."""
    key = (name, mu_max)
    if key not in _trackers:
        settings = load_planner_settings(CONFIG, mu_min=0.0, mu_max=mu_max)
        mech = ConeMechanics(load_part(PARTS / f"{name}.yaml"), settings.limits.palm_length)
        _trackers[key] = Tracker(mech, settings.friction)
    return _trackers[key]


def _radians(path):
    return [(math.radians(p), math.radians(b)) for p, b in path]


# ---------------------------------------------------------------- replaying plans

def _replay(tracker: Tracker, plan, waypoints_of):
    """Track every state of each step's previous belief along the step's waypoints; returns
    the problems found (empty: the plan is what it says)."""
    problems = []
    belief = set(plan.initial)
    for k, step in enumerate(plan.steps):
        path = _radians(waypoints_of(k, step))
        reached = set()
        for q in sorted(belief):
            out = tracker.track(q, path)
            if out.failure:
                problems.append(f"step {k} from {q}: {out.failure}")
            reached |= out.states
        if not reached <= set(step.belief):
            problems.append(f"step {k}: reached {sorted(reached)} outside belief {step.belief}")
        belief = set(step.belief)
    goal = set(plan.goal_class or [plan.goal])
    if not belief <= goal:
        problems.append(f"last belief {sorted(belief)} is not inside the goal {sorted(goal)}")
    return problems


def test_written_waypoints_replay_like_the_planned_ones():
    """The document rounds waypoints to 1e-6 deg (towards valid poses): the device executes
    those, and they must give the same beliefs (the friction-aware replays at the end of
    this file use palm-plan's documents)."""
    tracker = tracker_for("pentagon", 0.0)
    for plan in all_plans("pentagon", 0.0):
        doc = plan_document(plan)
        found = _replay(tracker, plan, lambda k, step: doc["steps"][k]["waypoints"])
        assert not found, (plan.goal, found)


def test_search_tracks_opening_changes_of_leaning_states():
    """A state on the palm that is not horizontal leans on a palm that turns while the opening
    changes: the search must track it (it may move, or wedge), not assume it stays put. The
    state on the horizontal palm with a statically stable edge does stay put. (A coarse
    library, 10 deg grid, keeps this fast: only its openings matter here.)"""
    settings = load_planner_settings(CONFIG, mu_min=0.0, mu_max=0.1)
    tracker = tracker_for("pentagon", 0.1)
    lib = MotionLibrary(tracker, settings.limits, math.radians(1.0), math.radians(10.0))
    search, m = HomingSearch(lib), tracker.mech.m
    phi_from = lib.limits.start[0]
    changed = 0
    moves = list(enumerate(lib.full[CCW]))[::3]      # right palm horizontal, as after a cw tilt
    for q in range(2 * m):
        moved, banned = search._change_rows(q, RIGHT, phi_from, math.inf)
        for i, motion in moves:
            out = lib.opening_change(q, RIGHT, phi_from, motion.phi)
            assert banned[i] == bool(out.failure), (q, math.degrees(motion.phi))
            if not out.failure:
                assert set(np.flatnonzero(moved[i]).tolist()) == out.states, (q, math.degrees(motion.phi))
            if q < m:                           # states on the left palm: leaning
                changed += bool(out.failure) or out.states != {q}
            elif (search.opening_invariant[RIGHT] >> q) & 1:   # stable edges on the horizontal palm
                assert out.states == frozenset([q]) and not banned[i]
    assert changed, "some opening change moves or wedges a leaning state"


@pytest.mark.parametrize("mu_max", [0.0, 0.2])
def test_the_states_taken_as_unmoved_by_changes_of_opening_are_unmoved(mu_max):
    """`opening_invariant`: the search does not track these states through changes of opening.
    With friction a closing palm's push may tip a statically stable edge (the pentagon's 3:left
    from mu 0.092 at 90 deg), so it is not among them; frictionless it is. Every state that is
    stays put closing the cone from the largest opening to the smallest and opening it back."""
    settings = load_planner_settings(CONFIG, mu_min=0.0, mu_max=mu_max)
    tracker = tracker_for("pentagon", mu_max)
    lib = MotionLibrary(tracker, settings.limits, math.radians(1.0), math.radians(10.0))
    search = HomingSearch(lib)
    assert bool((search.opening_invariant[LEFT] >> 3) & 1) is (mu_max == 0.0)
    lo, hi = lib.limits.phi_min, lib.limits.phi_max
    for side in (LEFT, RIGHT):
        for q in bits(search.opening_invariant[side]):
            for a, b in ((hi, lo), (lo, hi)):
                assert lib.opening_change(q, side, a, b).states == {q}, (q, side, math.degrees(a), math.degrees(b))


def image_one_by_one(search: HomingSearch, belief: int, side, phi, motion) -> int | None:
    """The belief after one motion, state by state: each state moved by the change of opening
    (none before a half tilt, or for a state no change moves) to the motion's opening or to any
    grid opening within its margin, then the motion's outcome of every state it may be in;
    None where some state has no outcome or a failure."""
    out = 0
    ends = [motion.phi] + [k * SAMPLE_STEP for k in range(math.ceil((motion.phi - motion.margin) / SAMPLE_STEP),
                                                           math.floor((motion.phi + motion.margin) / SAMPLE_STEP) + 1)]
    for q in bits(belief):
        if side is None or phi is None or (search.opening_invariant[side] >> q) & 1:
            moved = 1 << q
        else:
            changes = [Outcome(frozenset([q])) if e == phi else search.library.opening_change(q, side, phi, e)
                       for e in ends]
            moved = None if any(c.failure for c in changes) else mask_of(set().union(*(c.states for c in changes)))
        if moved is None:
            return None
        for r in bits(moved):
            step = motion.transitions.get(r)
            if step is None or step.failure:
                return None
            out |= mask_of(step.states)
    return out


def test_full_tilts_imaged_at_once_are_the_images_one_by_one():
    """HomingSearch._images (numpy over the motions, as _children uses it) gives the belief
    each full tilt gives, state by state, failures included, from beliefs with leaning states and
    without, at the start opening and at library openings. (The coarse library of the test
    above keeps this fast.)"""
    settings = load_planner_settings(CONFIG, mu_min=0.0, mu_max=0.1)
    tracker = tracker_for("pentagon", 0.1)
    lib = MotionLibrary(tracker, settings.limits, math.radians(1.0), math.radians(10.0))
    search, n = HomingSearch(lib), tracker.mech.n_states
    rng = random.Random(7)
    refused = 0
    for side in (LEFT, RIGHT):
        moves = search._moves(side)
        for phi in [lib.limits.start[0], None] + [m.phi for m in moves[::4]]:
            for _ in range(6):
                belief = rng.randrange(1, 1 << n)
                if phi is None:
                    belief &= search.opening_invariant[side]
                    if not belief:
                        continue
                want = [image_one_by_one(search, belief, side, phi, motion) for motion in moves]
                assert search._images(belief, side, phi, math.inf) == want
                refused += want.count(None)
    for _ in range(12):                          # the half tilts, from the start pose
        belief = rng.randrange(1, 1 << n)
        want = [image_one_by_one(search, belief, None, None, motion) for motion in lib.half]
        assert search._images(belief, None, None, math.inf) == want
        refused += want.count(None)
    assert refused, "some belief has a tilt it must not be used from"


@pytest.mark.parametrize("mu_max", [0.1, 0.2])
def test_an_opening_change_leg_by_leg_is_the_change_tracked_in_one_segment(mu_max):
    """The library tracks opening changes between grid openings and reuses the outcomes from
    each grid opening on; that must be what tracking the whole change at once gives."""
    settings = load_planner_settings(CONFIG, mu_min=0.0, mu_max=mu_max)
    tracker = tracker_for("pentagon", mu_max)
    lib = MotionLibrary(tracker, settings.limits, math.radians(1.0), math.radians(10.0))
    phis = sorted({m.phi for d in (CW, CCW) for m in lib.full[d]})
    rng = random.Random(11)
    compared = moved = 0
    for _ in range(12):
        a, b = rng.sample(phis, 2)
        side = rng.choice([LEFT, RIGHT])
        direction = CW if side == LEFT else CCW          # tilt_start has that palm horizontal
        start, end = tilt_start(direction, a), tilt_start(direction, b)
        for q in tracker.restable(start):
            whole = tracker.track(q, [start, end])
            assert lib.opening_change(q, side, a, b) == whole, (q, side, math.degrees(a), math.degrees(b))
            compared += 1
            moved += whole.failure is not None or whole.states != frozenset([q])
    assert compared > 50 and moved, (compared, moved)


# ---------------------------------------------------------------- shortest plans

def _bfs_lengths(planner: Planner, goals: dict[int, set[int]], max_depth: int) -> dict[int, int | None]:
    """Independent breadth-first search over beliefs with the library's motions: the first
    step is a half tilt from the start pose, each later one a full tilt in the direction the
    horizontal palm allows, preceded by the change of opening (tracked for every state that is
    not a statically stable edge lying on the horizontal palm)."""
    lib = planner.library
    mech = planner.mechanics
    m = mech.m
    part = mech.part
    change_cache: dict = {}

    def opening_change(q, side, phi_from, phi_to):
        if phi_from == phi_to or (q // m == side and part.is_statically_stable(q % m)):
            return frozenset([q])
        key = (q, side, phi_from, phi_to)
        if key not in change_cache:
            out = lib.opening_change(q, side, phi_from, phi_to)
            change_cache[key] = None if out.failure else out.states
        return change_cache[key]

    def image(belief, side, phi, motion):
        states = set()
        for q in belief:
            moved = {q} if motion.kind == "half" else opening_change(q, side, phi, motion.phi)
            if moved is None:
                return None
            for r in moved:
                out = motion.transitions.get(r)
                if out is None or out.failure:
                    return None
                states |= out.states
        return frozenset(states)

    def key(belief, side, phi):
        fixed = all(q // m == side and part.is_statically_stable(q % m) for q in belief)
        return belief, side, None if fixed else phi

    found: dict[int, int | None] = {g: None for g in goals}
    frontier = [(frozenset(lib.initial_states), None, None)]
    seen = {key(*frontier[0])}
    for depth in range(1, max_depth + 1):
        nxt = []
        for belief, side, phi in frontier:
            moves = lib.half if side is None else lib.full[CW if side == LEFT else CCW]
            for motion in moves:
                img = image(belief, side, phi, motion)
                if not img:
                    continue
                node = (img, landing_palm(motion.direction), motion.phi)
                k = key(*node)
                if k in seen:
                    continue
                seen.add(k)
                nxt.append(node)
                for g, cls in goals.items():
                    if found[g] is None and img <= cls:
                        found[g] = depth
        if all(v is not None for v in found.values()):
            break
        frontier = nxt
    return found


@pytest.mark.parametrize("name", ["pentagon", "square", "rectangle", "trapezoid"])
def test_plans_are_as_short_as_a_brute_force_search_finds(name):
    """Frictionless (with friction the opening changes of leaning states cost seconds each
    search: the brute force would pay for all of them again)."""
    planner = planner_for(name, 0.0)
    plans = all_plans(name, 0.0)
    goals = {p.goal: set(planner.goal_class(p.goal)) for p in plans}
    longest = max(len(p.steps) for p in plans if p.steps is not None)
    lengths = _bfs_lengths(planner, goals, longest)
    for p in plans:
        assert len(p.steps) == lengths[p.goal], (p.goal, len(p.steps), lengths[p.goal])


# ---------------------------------------------------------------- symmetric parts

@pytest.mark.parametrize("name,order", [("square", 4), ("rectangle", 2)])
def test_symmetric_parts_plan_symmetry_classes(name, order):
    planner = planner_for(name, 0.0)
    part = planner.part
    assert part.symmetry_order == order
    plans = all_plans(name, 0.0)
    assert plans
    for plan in plans:
        m = part.edge_count
        palm = plan.goal // m
        expected = sorted(palm * m + (plan.goal % m + k * (m // order)) % m for k in range(order))
        assert plan.goal_class is not None and sorted(plan.goal_class) == expected
        assert plan.steps is not None, plan.goal
        assert set(plan.steps[-1].belief) <= set(plan.goal_class)
        assert not _replay(planner.tracker, plan, lambda k, step: step.waypoints)


def test_asymmetric_part_has_no_goal_class():
    for plan in all_plans("pentagon", 0.0):
        assert plan.goal_class is None
        assert plan.steps[-1].belief == [plan.goal]


def test_rectangle_first_tilt_keeps_the_box_flush():
    """The rectangle at the start pose (phi 90) is flush on both palms; the half tilt leaves it
    in place, so after a cw half tilt every edge may be the one on the right palm (two long
    edges, two short ones), not only the long ones."""
    planner = planner_for("rectangle", 0.0)
    half_cw = next(m for m in planner.library.half if m.direction == CW)
    ends = set().union(*(o.states for o in half_cw.transitions.values()))
    assert ends == {4, 5, 6, 7}


# ---------------------------------------------------------------- known initial states

@pytest.mark.parametrize("name", ["pentagon", "rectangle"])
def test_a_known_initial_state_never_needs_a_longer_plan(name):
    planner = planner_for(name, 0.0)
    unknown = {p.goal: p for p in all_plans(name, 0.0)}
    for q in planner.library.initial_states:
        for plan in planner.plan_goals(planner.goal_states, [q]):
            assert plan.initial == [q]
            ref = unknown[plan.goal]
            if ref.steps is None:
                continue
            assert plan.steps is not None and len(plan.steps) <= len(ref.steps), (q, plan.goal)
            assert not _replay(planner.tracker, plan, lambda k, step: step.waypoints)


def test_the_initial_belief_is_every_state_that_rests_at_the_start_pose():
    planner = planner_for("pentagon", 0.0)
    start = planner.settings.limits.start
    assert planner.initial_belief(None) == planner.mechanics.stable_states(*start)
    for plan in all_plans("pentagon", 0.0):
        assert plan.initial == planner.initial_belief(None)


# ---------------------------------------------------------------- the transition graph

@pytest.mark.parametrize("name", ["square", "pentagon"])
def test_library_motions_lie_in_resolved_intervals(name):
    """Two changes of the transition map closer than the resolution leave no motion between
    them: such a map is not resolved and a device cannot aim at it. The square has one at its
    singular openings 45 and 135 deg (balanced on a corner), the pentagon two changes 0.03 deg
    apart near 145.3 deg; the simulator disagreed with half of the motions placed there."""
    lib = planner_for(name, 0.0).library
    for direction in (CW, CCW):
        for motion in lib.full[direction]:
            assert motion.phi_hi - motion.phi_lo >= lib.resolution
            assert motion.margin >= 0.5 * lib.resolution, math.degrees(motion.phi)


# (n, masks): up to 8 sets of states below n, n up to 130 (more than 64 states: the 48-gons have 96)
SETS_OF_STATES = st.integers(1, 130).flatmap(
    lambda n: st.tuples(st.just(n), st.lists(st.integers(0, (1 << n) - 1), max_size=8)))


@given(SETS_OF_STATES)
def test_unpacked_masks_hold_the_states_of_each_mask(case):
    """bitsets.unpack_masks: row i is True exactly at the states of masks[i]."""
    n, masks = case
    rows = unpack_masks(masks, n)
    assert rows.shape == (len(masks), n) and rows.dtype == bool
    assert [tuple(np.flatnonzero(row).tolist()) for row in rows] == [bits(m) for m in masks]


@given(SETS_OF_STATES)
def test_bitset_words_read_back_as_the_masks_and_unite_word_by_word(case):
    """bitsets.bitset_words: each row's words, read little-endian, are its mask, and the union
    of rows word by word is the union of their masks (as HomingSearch._images takes it)."""
    n, masks = case
    words = bitset_words(unpack_masks(masks, n))
    assert words.shape == (len(masks), (n + 63) // 64)
    assert [int.from_bytes(row.tobytes(), "little") for row in words] == masks
    union = np.bitwise_or.reduce(words, axis=0) if masks else np.zeros((n + 63) // 64, dtype="<u8")
    assert int.from_bytes(union.tobytes(), "little") == mask_of(q for m in masks for q in bits(m))


@given(st.lists(st.tuples(st.floats(20.0, 160.0), st.floats(0.005, 3.0)), min_size=1, max_size=6),
       st.floats(0.005, 0.05))
def test_all_bisection_levels_at_once_are_the_midpoints_bisection_takes(brackets, fine):
    """motions._halvings: the points halving each bracket (of its own width) until its parts are
    no wider than `fine`, as repeated halving makes them (each the mean of its neighbours, bit
    for bit)."""
    a = np.radians(np.array([lo for lo, _ in brackets]))
    b = a + np.radians(np.array([w for _, w in brackets]))
    fine = math.radians(fine)
    expected = []
    work = list(zip(a.tolist(), b.tolist()))
    while work:
        lo, hi = work.pop()
        if hi - lo > fine * (1.0 + 1e-9):
            mid = 0.5 * (lo + hi)
            expected.append(mid)
            work += [(lo, mid), (mid, hi)]
    assert sorted(_halvings(a, b, fine).tolist()) == sorted(expected)


def test_a_friction_library_map_holds_wherever_it_was_sampled_in_its_interval():
    """The general library bisects each changing state on its own; every map it keeps is the
    map at each grid opening inside its interval, and the intervals tile the range with the
    unresolved and narrow ones (none overlap, none is left out)."""
    lib = planner_for("pentagon", 0.2).library
    lo, hi = lib.limits.phi_min, lib.limits.phi_max
    n = math.ceil((hi - lo) / lib.full_grid_step)
    grid = [lo + (hi - lo) * k / n for k in range(n + 1)]
    for direction in (CW, CCW):
        for motion in lib.full[direction]:
            for p in (p for p in grid if motion.phi_lo < p < motion.phi_hi):
                assert lib.tilt_map(direction, p) == motion.transitions, (direction, math.degrees(p))
        spans = sorted([(m.phi_lo, m.phi_hi) for m in lib.full[direction]]
                       + lib.unresolved[direction] + lib.narrow[direction])
        assert spans[0][0] == lo and spans[-1][1] == hi
        assert all(b == c for (_, b), (c, _) in zip(spans[:-1], spans[1:]))


@pytest.mark.parametrize("mu_max", [0.0, 0.2])
def test_a_motions_margin_is_its_half_width_less_the_error_of_its_ends(mu_max):
    """A motion's margin is how far its opening may be off for certain: its interval's ends are
    cut in the middle of a change's last bracket, so the margin is the half-width less half
    that bracket (the resolution with friction; frictionless a quarter of the sample step)."""
    lib = planner_for("pentagon", mu_max).library
    error = 0.5 * (lib.resolution if mu_max else min(lib.grid_step, lib.resolution) / FINE_DIVISIONS)
    assert lib.full[CW] and lib.full[CCW]
    for motion in lib.full[CW] + lib.full[CCW]:
        assert motion.end_error == pytest.approx(error)
        assert motion.margin == pytest.approx(min(motion.phi - motion.phi_lo, motion.phi_hi - motion.phi) - error)
    assert all(motion.end_error == 0.0 for motion in lib.half)     # (their ends are openings the map was seen at)


@pytest.mark.parametrize("name", ["pentagon", "trapezoid"])
def test_a_frictionless_motions_map_holds_at_both_ends_of_its_margin(name):
    """Frictionless, every map is sampled at the resolution and each change bisected to a
    quarter of it, so at phi +- margin the map is the motion's. (With the half-width as the
    margin, 30 of the pentagon's 70 ends were its neighbours' maps: each end is a cut.)"""
    lib = planner_for(name, 0.0).library
    for direction in (CW, CCW):
        for motion in lib.full[direction]:
            for phi in (motion.phi - motion.margin, motion.phi + motion.margin):
                assert lib.tilt_map(direction, phi) == motion.transitions, (direction, math.degrees(phi))


def test_a_friction_library_with_a_margin_has_every_map_its_margin_admits():
    """The grid a friction library samples at is fine enough for every map wide enough to be
    kept: the trapezoid's cw map of 95.2-95.9 deg at [0, 0.2] (state 1 may end wedged there;
    a 1 degree grid passes it by) is in the library of 94-98 deg, and so is every map a
    reference sampled at the resolution sees at samples 2 min_margin + 2 resolution apart (the
    library measures it at least 2 min_margin + resolution wide, each end within half the
    resolution, so its margin, half of that less the ends' error, is at least min_margin).
    (The pentagon's ccw map of 84.28-84.97 deg was the example until 2026-12-24: state 9 ended
    wedged 0.55-0.7 deg from flush on either side of it, which is now its rest in 9.)"""
    settings = load_planner_settings(CONFIG, mu_max=0.2)
    assert math.degrees(settings.min_margin) == pytest.approx(0.25)
    part = load_part(PARTS / "trapezoid.yaml")
    limits = dataclasses.replace(settings.limits, phi_min=math.radians(94.0), phi_max=math.radians(98.0),
                                 start=(math.radians(96.0), 0.0))
    tracker = Tracker(ConeMechanics(part, limits.palm_length), settings.friction, settings.fall_lag)
    lib = MotionLibrary(tracker, limits, settings.resolution, min_margin=settings.min_margin)
    assert lib.full_grid_step <= 2.0 * settings.min_margin - settings.resolution
    kept = [motion.transitions for motion in lib.full[CW]]
    reference = [lib.tilt_map(CW, math.radians(94.0 + 0.05 * k)) for k in range(81)]
    runs = [(k, j) for k in range(81) for j in range(k, 81)
            if all(reference[i] == reference[k] for i in range(k, j + 1))
            and (k == 0 or reference[k - 1] != reference[k]) and (j == 80 or reference[j + 1] != reference[k])]
    span = 2.0 * math.degrees(settings.min_margin + settings.resolution)
    wide = [k for k, j in runs if 0.05 * (j - k) >= span - 1e-9]
    assert any(math.isclose(94.0 + 0.05 * k, 95.25, abs_tol=0.06) for k in wide)   # the map of 95.2-95.9
    for k in wide:
        assert reference[k] in kept, 94.0 + 0.05 * k
    # a 1 degree grid samples none of it
    assert all(lib.tilt_map(CW, math.radians(p)) != reference[30] for p in (94.0, 95.0, 96.0, 97.0, 98.0))


def test_brackets_whose_cut_ends_no_interval_wide_enough_for_a_motion_are_not_halved():
    """motions._may_bound_motion, on brackets of changes (degrees; a motion needs 1 deg here).
    Of a cluster of overlapping brackets only those that may hold its first or last cut
    matter, and only on a side where the interval beyond may be 1 deg wide; a cluster itself
    that wide matters whole."""
    kept = lambda width: width >= 1.0
    # two clusters 2.7 deg apart: 5.3-5.35 starts after 5.0-5.2 ends and ends before 5.45-5.7
    # starts, so it holds neither end cut of its cluster; the others face intervals that may
    # be kept
    brackets = [(5.0, 5.2), (5.1, 5.6), (5.3, 5.35), (5.45, 5.7), (8.3, 8.4), (8.35, 8.45)]
    assert motions._may_bound_motion([], brackets, 0.0, 20.0, kept) == [True, True, False, True, True, True]
    # close together (the interval between is under 0.4 deg), only the outer sides matter
    near = [(5.0, 5.2), (5.4, 5.6)]
    assert motions._may_bound_motion([], near, 0.0, 20.0, kept) == [True, True]
    assert motions._may_bound_motion([], near, 4.9, 5.9, kept) == [False, False]
    # a bracket already located counts as a cut: the interval to the open one's left is under
    # 0.9 deg (and to its right, up to 5.9)
    assert motions._may_bound_motion([(4.3, 4.35)], [(5.0, 5.2)], 0.0, 5.9, kept) == [False]
    assert motions._may_bound_motion([(3.2, 3.25)], [(5.0, 5.2)], 0.0, 5.9, kept) == [True]
    # a cluster 1 deg wide may hold a kept interval between its own cuts
    assert motions._may_bound_motion([], [(5.0, 5.7), (5.6, 6.1), (5.65, 5.66)], 5.0, 6.1, kept) == [True, True, True]


def test_a_friction_library_locates_only_the_changes_that_bound_its_motions():
    """A near-round 10-gon at [0, 0.2], openings 40-80 deg: its maps change every few tenths
    of a degree, and most changes bound only intervals too narrow for a motion. Those are not
    bisected down to the resolution, and the motions are those of the library that locates
    every change (a third fewer single-state trackings)."""
    pts = [[40 * math.cos(2 * math.pi * k / 10 + 0.07 * math.sin(3 * k)) * (1 + 0.04 * math.cos(5 * k)),
            40 * math.sin(2 * math.pi * k / 10 + 0.07 * math.sin(3 * k)) * (1 + 0.04 * math.cos(5 * k))]
           for k in range(10)]
    part = make_part(pts, name="near-round", units="mm")
    settings = load_planner_settings(CONFIG, mu_max=0.2)
    limits = dataclasses.replace(settings.limits, phi_min=math.radians(40.0), phi_max=math.radians(80.0),
                                 start=(math.radians(60.0), 0.0))

    def library(locate_all: bool) -> tuple[MotionLibrary, int]:
        decide, answers = motions._may_bound_motion, []

        def recorded(done, open_, *rest):
            needed = [True] * len(open_) if locate_all else decide(done, open_, *rest)
            answers.extend(needed)
            return needed

        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(motions, "_may_bound_motion", recorded)
            tracker = Tracker(ConeMechanics(part, limits.palm_length), settings.friction, settings.fall_lag)
            lib = MotionLibrary(tracker, limits, settings.resolution, min_margin=settings.min_margin)
        return lib, answers.count(False)

    (pruned, skipped), (every, _) = library(False), library(True)
    assert skipped > 100
    for direction in (CW, CCW):
        assert pruned.full[direction]
        assert [(m.phi, m.phi_lo, m.phi_hi, m.transitions) for m in pruned.full[direction]] == \
               [(m.phi, m.phi_lo, m.phi_hi, m.transitions) for m in every.full[direction]]


@pytest.mark.parametrize("name", ["pentagon", "trapezoid"])
def test_transition_graph(name):
    mu_max = 0.0
    planner = planner_for(name, mu_max)
    lib = planner.library
    g = transition_graph(lib)
    m = planner.part.edge_count
    assert isinstance(g, nx.DiGraph)
    assert sorted(g.nodes) == list(range(2 * m))
    for q, data in g.nodes(data=True):
        assert data["edge"] == q % m and data["palm"] == ("left" if q < m else "right")
        assert data["restable_at_start"] == (q in lib.initial_states)
    phi_min, phi_max = (math.degrees(v) for v in (lib.limits.phi_min, lib.limits.phi_max))
    assert g.number_of_edges() > 0
    for q, r, data in g.edges(data=True):
        assert data["cw"] or data["ccw"]
        for direction in (CW, CCW):
            spans = data[direction]
            for lo, hi in spans:
                assert phi_min - 1e-9 <= lo < hi <= phi_max + 1e-9
            assert all(a[1] < b[0] + 1e-9 for a, b in zip(spans, spans[1:])), "sorted, disjoint"
            for lo, hi in spans:
                # the middle of each interval really takes q to r
                mid = math.radians(0.5 * (lo + hi))
                a, b = tilt_start(direction, mid), tilt_end(direction, mid)
                out = planner.tracker.track(q, [a, b])
                assert out.failure is None and r in out.states, (q, r, direction, lo, hi, out)
    # and every transition of every motion is an arc
    for direction in (CW, CCW):
        for motion in lib.full[direction]:
            for q, out in motion.transitions.items():
                for r in ([] if out.failure else out.states):
                    assert g.has_edge(q, r)
                    assert any(lo - 1e-9 <= math.degrees(motion.phi) <= hi + 1e-9 for lo, hi in g.edges[q, r][direction])
    # frictionless, a full tilt ends on the palm that becomes horizontal
    if mu_max == 0.0:
        for q, r, data in g.edges(data=True):
            if data["cw"]:
                assert r >= m
            if data["ccw"]:
                assert r < m


# ---------------------------------------------------------------- plans replayed (these wait for palm-plan)

@pytest.mark.parametrize("mu_max", [0.0, 0.1, 0.2])
def test_pentagon_has_a_plan_for_every_goal(mu_max):
    plans = all_plans("pentagon", mu_max)
    assert len(plans) == 10
    missing = [p.goal for p in plans if p.steps is None]
    assert not missing, f"no plan at mu_max {mu_max} for goals {missing}"


@pytest.mark.parametrize("mu_max", FRICTIONS)
def test_every_pentagon_plan_replays_into_its_beliefs_and_the_goal(mu_max):
    tracker = tracker_for("pentagon", mu_max)
    problems = {}
    for plan in all_plans("pentagon", mu_max):
        if plan.steps is None:
            continue
        found = _replay(tracker, plan, lambda k, step: step.waypoints)
        if found:
            problems[plan.goal] = found
    assert not problems, problems


@pytest.mark.parametrize("mu_max", FRICTIONS)
def test_every_pentagon_step_holds_with_its_opening_off_by_up_to_its_margin(mu_max):
    """The contract's phi_margin_deg: how far phi_deg may be off before the step's outcome can
    change. Each full tilt, redone from the pose before it with its opening off by 0.05 deg
    steps up to its margin (at most min_phi_margin_deg: as far as the device is trusted), the
    change of opening included, takes the step's belief before it inside its belief after,
    with no failure. (At [0, 0.2] one step, closing from 95.9 to 24.585 deg with margin
    0.73 deg, could end 0:right wedged at 24.39 deg before its change of opening counted.)"""
    tracker = tracker_for("pentagon", mu_max)
    trusted = math.degrees(load_planner_settings(CONFIG).min_margin)
    off = []
    for plan in all_plans("pentagon", mu_max):
        for k, step in enumerate(plan.steps or []):
            before = plan.steps[k - 1].belief if k else plan.initial
            deltas = [0.05 * j * sign for j in range(1, int(min(step.phi_margin_deg, trusted) / 0.05 + 1e-9) + 1)
                      for sign in (1, -1)]
            for delta in deltas if k else []:
                phi = math.radians(step.phi_deg + delta)
                path = [_radians(step.waypoints)[0], tilt_start(step.direction, phi), tilt_end(step.direction, phi)]
                for q in before:
                    out = tracker.track(q, path)
                    if out.failure or not out.states <= set(step.belief):
                        off.append((plan.goal, k, step.phi_deg, delta, q, out))
    assert not off, off[:5]


@pytest.mark.parametrize("mu_max", FRICTIONS)
def test_every_pentagon_plan_replays_from_each_single_initial_state(mu_max):
    """From each initial state alone, following the whole plan ends in the goal."""
    tracker = tracker_for("pentagon", mu_max)
    for plan in all_plans("pentagon", mu_max):
        if plan.steps is None:
            continue
        goal = set(plan.goal_class or [plan.goal])
        path = _radians([pt for k, st in enumerate(plan.steps) for pt in (st.waypoints if k == 0 else st.waypoints[1:])])
        for q in plan.initial:
            out = tracker.track(q, path)
            assert out.failure is None and out.states and out.states <= goal, (plan.goal, q, out)


def _broken_with_friction(plan, tracker: Tracker, start) -> str | None:
    """Where a plan fails when the part has the tracker's friction: replayed from the initial
    states that can rest at the start with it, a step that may fail or reach a state outside
    its belief, or an end outside the goal; None when it holds."""
    reached = {q for q in plan.initial if tracker.can_rest(q, start)}
    for k, step in enumerate(plan.steps):
        outs = [tracker.track(q, _radians(step.waypoints)) for q in sorted(reached)]
        if any(out.failure for out in outs):
            return f"step {k}: {[out.failure for out in outs if out.failure]}"
        reached = set().union(*(out.states for out in outs))
        if not reached <= set(step.belief):
            return f"step {k}: reached {sorted(reached)} outside {sorted(step.belief)}"
    return None if reached <= set(plan.goal_class or [plan.goal]) else f"ends in {sorted(reached)}"


@pytest.mark.parametrize("mu_max", SLOW)
def test_every_pentagon_plan_holds_for_each_friction_of_its_range_alone(mu_max):
    """The plans are valid for every friction in their range: replayed with a tracker of one
    friction coefficient, each level of the range in turn, every plan holds. (The frictionless
    plans, replayed so at the range's largest friction, do not all hold: the check can tell.)"""
    range_tracker = tracker_for("pentagon", mu_max)
    start = load_planner_settings(CONFIG).limits.start
    plans = [plan for plan in all_plans("pentagon", mu_max) if plan.steps is not None]
    assert plans
    for mu in range_tracker.levels:
        tracker = Tracker(range_tracker.mech, FrictionRange(mu, mu))
        broken = {plan.goal: _broken_with_friction(plan, tracker, start) for plan in plans}
        assert not any(broken.values()), (mu, broken)
    rough = Tracker(range_tracker.mech, FrictionRange(mu_max, mu_max))
    assert any(_broken_with_friction(plan, rough, start) for plan in all_plans("pentagon", 0.0) if plan.steps)


def test_waypoints_follow_the_motions():
    """Each step starts where the last ended; a full tilt first changes the opening with the
    horizontal palm kept horizontal, then tilts from that palm horizontal to the other."""
    start = tuple(math.degrees(v) for v in load_planner_settings(CONFIG).limits.start)
    for plan in all_plans("pentagon", 0.1):
        pose = start
        for k, step in enumerate(plan.steps):
            wps = step.waypoints
            assert wps[0] == pytest.approx(pose)
            phi = math.radians(step.phi_deg)
            end = tuple(math.degrees(v) for v in tilt_end(step.direction, phi))
            assert wps[-1] == pytest.approx(end, abs=1e-5)
            if k > 0:
                assert tuple(wps[-2]) == pytest.approx(tuple(math.degrees(v) for v in tilt_start(step.direction, phi)),
                                                       abs=1e-5)
                # the previous step left the palm this tilt starts from horizontal
                assert landing_palm(plan.steps[k - 1].direction) == (LEFT if step.direction == CW else RIGHT)
            pose = tuple(wps[-1])


# ---------------------------------------------------------------- zero friction, explicitly

def test_explicit_zero_friction_range_gives_the_same_plans_as_the_default_frictionless_one():
    part = load_part(PARTS / "pentagon.yaml")
    explicit = load_planner_settings(CONFIG, mu_min=0.0, mu_max=0.0)
    base = load_planner_settings(CONFIG)
    default = PlannerSettings(base.limits, FrictionRange(), base.resolution, fall_lag=base.fall_lag,
                              min_margin=base.min_margin, pivot_tie=base.pivot_tie)
    a = Planner(part, explicit)
    b = Planner(part, default)
    docs_a = [plan_document(p) for p in a.plan_goals(a.goal_states)]
    docs_b = [plan_document(p) for p in b.plan_goals(b.goal_states)]
    assert docs_a == docs_b
    # and friction changes the plans themselves: the comparison can fail
    assert [d["steps"] for d in _goals_document(0.1)["plans"]] != [d["steps"] for d in docs_a]


def test_the_fall_lag_is_the_tilt_covered_in_the_fall_time(tmp_path):
    """planner.yaml's fall_time_s at device.yaml's tilt speed limit; none: no lag."""
    assert math.degrees(load_planner_settings(CONFIG).fall_lag) == pytest.approx(12.0)
    (tmp_path / "device.yaml").write_text("tilt_speed_deg_s: 20.0\n")
    (tmp_path / "planner.yaml").write_text("palm_planner:\n  ros__parameters:\n    fall_time_s: 0.5\n")
    assert math.degrees(load_planner_settings(tmp_path).fall_lag) == pytest.approx(10.0)
    (tmp_path / "planner.yaml").write_text("palm_planner:\n  ros__parameters:\n    mu_max: 0.1\n")
    assert load_planner_settings(tmp_path).fall_lag == 0.0


def test_a_goal_without_a_plan_under_the_margin_is_planned_with_every_map():
    """The smallest margin leaves narrow tilts out; where that leaves a goal provably without a
    plan, the complete library (every distinct map, the paper's condition) plans it."""
    from dataclasses import replace

    part = load_part(PARTS / "pentagon.yaml")
    base = load_planner_settings(CONFIG, 0.0, 0.0)
    wide = Planner(part, replace(base, min_margin=math.radians(20.0)))   # leaves every goal without a plan
    complete = Planner(part, replace(base, min_margin=0.0))
    plans = wide.plan_goals(wide.goal_states)
    expected = complete.plan_goals(complete.goal_states)
    assert [plan_document(p) for p in plans] == [plan_document(p) for p in expected]
    assert all(p.steps is not None and p.model["min_phi_margin_deg"] == 0.0 for p in plans)
    # the filtered search alone finds none: the plans above are the fallback's
    assert all(steps is None for steps in dict(wide.search.search(
        wide.initial_belief(None), {g: [g] for g in wide.goal_states}, 60.0).plans).values())


def test_a_search_with_every_map_that_stops_says_what_was_tried_before_it(monkeypatch):
    """Where the search with every distinct map stops before a plan (as rand12-s12000's all-goals
    search at [0, 0.2] did at the time budget's end), the reason says so after what the
    planner tried first, and no plan is taken as impossible."""
    from dataclasses import replace

    from palm_planner.search import MAX_NODES, SearchResult

    part = load_part(PARTS / "pentagon.yaml")
    wide = Planner(part, replace(load_planner_settings(CONFIG, 0.0, 0.0), min_margin=math.radians(20.0)))
    build = wide._complete_build()
    assert build.wait(120.0)
    complete = build.result()
    monkeypatch.setattr(complete.search, "search", lambda initial, classes, budget=math.inf:
                        SearchResult({g: None for g in classes}, MAX_NODES, False))
    monkeypatch.setattr(complete.search, "greedy", lambda initial, classes, budget, **_: {g: None for g in classes})
    plan = wide.plan(4)
    assert plan.steps is None and not plan.unreachable
    assert plan.reason.startswith("no homing sequence under the smallest margin reaches this goal, and with every "
                                  f"distinct map the search stopped at its limit of {MAX_NODES} beliefs before "
                                  "reaching this goal from the initial belief"), plan.reason


def test_a_start_that_no_half_tilt_leaves_has_no_plan_and_no_every_map_fallback():
    """Every plan begins with one of the two half tilts, which the library of every distinct map
    shares: when neither is allowed from the initial belief the planner says so at once instead
    of building that library (a 12-gon spent 17-26 s on it), and that library has no plan either."""
    from dataclasses import replace

    part = make_part(WEDGED_AT_START, units="mm")
    settings = load_planner_settings(CONFIG, 0.0, 0.2)
    assert settings.min_margin > 0.0
    planner = Planner(part, settings)
    plans = planner.plan_goals(planner.goal_states)
    assert all(p.steps is None for p in plans)
    assert all("every plan starts with a half tilt from the start pose, and neither is allowed" in p.reason
               and "cw from " in p.reason and "ccw from " in p.reason and "wedged on two vertices" in p.reason
               and "\n" not in p.reason for p in plans), plans[0].reason
    assert "complete" not in planner._background                       # not built
    complete = Planner(part, replace(settings, min_margin=0.0), defer_blocked=False)
    result = complete.search.search(complete.initial_belief(None), {g: [g] for g in complete.goal_states}, 60.0)
    assert result.exhausted and result.nodes == 1 and all(v is None for v in result.plans.values())
    # a start that one half tilt leaves is searched as before
    assert Planner(part, load_planner_settings(CONFIG, 0.0, 0.0)).plan(0).steps is not None


def test_no_full_tilts_are_built_until_an_initial_belief_a_half_tilt_is_allowed_from_needs_them():
    """Where no plan from the unknown initial state can start, the library has the half tilts
    only; its plans are those of a library with every full tilt, for that belief and for known
    initial states alike (those a half tilt is allowed from are planned by a planner with the
    full tilts, built then)."""

    part = make_part(WEDGED_AT_START, units="mm")
    # no smallest margin (goals it leaves without a plan would be planned again with every map),
    # and openings near the start only: a smaller library, the same half tilts
    settings = load_planner_settings(CONFIG, 0.0, 0.2)
    limits = dataclasses.replace(settings.limits, phi_min=math.radians(80.0), phi_max=math.radians(100.0))
    settings = dataclasses.replace(settings, min_margin=0.0, limits=limits)
    deferred = Planner(part, settings)
    eager = Planner(part, settings, defer_blocked=False)
    assert deferred.library.full_deferred and deferred.library.full == {CW: [], CCW: []}
    assert not eager.library.full_deferred and eager.library.full[CW] and eager.library.full[CCW]
    goals = deferred.goal_states

    def documents(planner, initial):
        return [plan_document(p) for p in planner.plan_goals(goals, initial)]

    for initial in (None, [3, 5]):          # cw may wedge state 3 and ccw state 5: no plan can start
        assert documents(deferred, initial) == documents(eager, initial)
    assert "full" not in deferred._background
    for initial in ([0], [1], [3, 4]):      # a half tilt is allowed from each
        assert documents(deferred, initial) == documents(eager, initial), initial
    assert any(p.steps for p in deferred.plan_goals(goals, [0]))
    with_full = deferred.with_full_tilts()
    assert with_full is deferred._background["full"].result() and not with_full.library.full_deferred
    assert [m.transitions for m in with_full.library.full[CCW]] == [m.transitions for m in eager.library.full[CCW]]
    assert eager.with_full_tilts() is eager


def test_full_tilts_refused_by_the_build_limit_or_late_for_the_budget_say_so():
    import threading
    import time

    from palm_planner.background import BuildLimit

    release = threading.Event()
    builds = BuildLimit(1)
    builds.start(release.wait, "other", "another part")
    planner = Planner(make_part(WEDGED_AT_START, units="mm"), load_planner_settings(CONFIG, 0.0, 0.2), builds)
    plans = planner.plan_goals(planner.goal_states, [0])
    assert all(p.steps is None and p.reason.startswith(
        "not searched: no plan from the unknown initial state can start, so the motion library has no full tilts, "
        "and building them for this initial belief was not started (busy: 1 motion library is being built "
        "(another part)") for p in plans), plans[0].reason
    release.set()
    while builds.running:
        time.sleep(0.01)
    plans = planner.plan_goals(planner.goal_states, [0], time_budget=0.0)
    assert all(p.steps is None and "the time budget ran out while they were built for this initial belief "
               "(ask again: the build goes on)" in p.reason for p in plans), plans[0].reason
    assert any(p.steps for p in planner.plan_goals(planner.goal_states, [0]))     # asked again


def test_the_pivot_tie_band_comes_from_planner_yaml(tmp_path):
    assert math.degrees(load_planner_settings(CONFIG).pivot_tie) == pytest.approx(3.0)   # README "Pivot ties"
    (tmp_path / "planner.yaml").write_text("palm_planner:\n  ros__parameters:\n    pivot_tie_deg: 1.5\n")
    assert math.degrees(load_planner_settings(tmp_path).pivot_tie) == pytest.approx(1.5)
    (tmp_path / "planner.yaml").write_text("palm_planner:\n  ros__parameters:\n    mu_max: 0.1\n")
    assert load_planner_settings(tmp_path).pivot_tie == 0.0          # a file without the key: no band


def test_the_pivot_tie_band_applies_to_frictionless_plans_only():
    """With friction the band's plans met the friction model's gap at closing changes of opening
    (docs/reliability.md): friction planners use none, and their plans say so."""
    part = load_part(PARTS / "pentagon.yaml")
    tie = math.radians(3.0)
    frictionless = Planner(part, dataclasses.replace(load_planner_settings(CONFIG, 0.0, 0.0), pivot_tie=tie))
    friction = Planner(part, dataclasses.replace(load_planner_settings(CONFIG, 0.0, 0.1), pivot_tie=tie))
    assert frictionless.tracker.pivot_tie == pytest.approx(math.radians(3.0))
    assert frictionless.model["pivot_tie_deg"] == pytest.approx(3.0)
    assert friction.tracker.pivot_tie == 0.0 and friction.model["pivot_tie_deg"] == 0.0


def test_the_minimum_margin_comes_from_planner_yaml(tmp_path):
    assert math.degrees(load_planner_settings(CONFIG).min_margin) == pytest.approx(0.25)
    (tmp_path / "planner.yaml").write_text("palm_planner:\n  ros__parameters:\n    mu_max: 0.1\n")
    assert load_planner_settings(tmp_path).min_margin == 0.0


@pytest.mark.parametrize("device, planner, words", [
    ("", "fall_time_s: -0.1", "planner.yaml: fall_time_s must be zero or positive"),
    ("", "fall_time_s: fast", "planner.yaml: fall_time_s must be a finite number"),
    ("", "fall_time_s: .nan", "planner.yaml: fall_time_s must be a finite number"),
    ("tilt_speed_deg_s: 0", "fall_time_s: 0.4", "planner.yaml: tilt_speed_deg_s must be positive"),
    ("tilt_speed_deg_s: [30]", "fall_time_s: 0.4", "device.yaml: tilt_speed_deg_s must be a finite number"),
    ("", "min_phi_margin_deg: -1", "planner.yaml: min_phi_margin_deg must be zero or positive"),
    ("", "pivot_tie_deg: -1", "planner.yaml: pivot_tie_deg must be at least 0 and below 90, got -1"),
    ("", "pivot_tie_deg: 90", "planner.yaml: pivot_tie_deg must be at least 0 and below 90, got 90"),
    ("", "pivot_tie_deg: .inf", "planner.yaml: pivot_tie_deg must be a finite number"),
])
def test_bad_fall_time_settings_are_input_errors(tmp_path, device, planner, words):
    (tmp_path / "device.yaml").write_text(device + "\n")
    (tmp_path / "planner.yaml").write_text(f"palm_planner:\n  ros__parameters:\n    {planner}\n")
    with pytest.raises(PalmInputError) as e:
        load_planner_settings(tmp_path)
    assert words in str(e.value)


# ---------------------------------------------------------------- the greedy fallback

@pytest.mark.parametrize("name", ["pentagon", "trapezoid"])
def test_greedy_plans_replay_and_are_no_shorter_than_the_full_search(name):
    """The fallback for belief spaces too big to search whole: every plan it gives is valid
    under the model (replayed state by state) and never shorter than the shortest plan."""
    planner = planner_for(name, 0.0)
    classes = {g: planner.goal_class(g) for g in planner.goal_states}
    initial = planner.initial_belief(None)
    greedy = planner.search.greedy(initial, classes, time_budget=30.0)
    full = planner.search.search(initial, classes).plans
    assert any(greedy.values())
    for g, steps in greedy.items():
        if steps is None:
            continue
        assert full[g] is not None and len(steps) >= len(full[g])
        plan = Plan(planner.part, planner.model, planner._start_deg(), initial, g, planner._plan_steps(steps))
        replayed = plan_from_document(plan_document(plan))
        assert _replay(planner.tracker, replayed, lambda k, st: st.waypoints) == []


def test_a_friction_search_past_its_deadline_expands_nothing_more():
    """The budget is checked per motion inside a node's expansion, not only between nodes: with
    friction one node's images can take minutes (the l_bracket's did), past any budget."""
    planner = planner_for("rectangle", 0.1)
    classes = {g: planner.goal_class(g) for g in planner.goal_states}
    belief = planner.initial_belief(None)
    stopped = planner.search.search(belief, classes, time_budget=0.0)
    assert not stopped.exhausted and stopped.nodes == 1
    assert all(p is None for p in stopped.plans.values())
    assert list(planner.search._children((sum(1 << q for q in belief), None, None), deadline=0.0)) == []
    with pytest.raises(OutOfTime):   # an opening change not tracked yet stops too
        planner.library.opening_change(belief[0], belief[0] // planner.search.m,
                                       math.radians(30.0), math.radians(150.0), deadline=0.0)
    full = planner.search.search(belief, classes)
    assert full.exhausted and full.nodes > 1


def test_a_friction_search_stops_at_its_limit_of_beliefs_inside_a_layer(monkeypatch):
    """MAX_NODES bounds the beliefs a search keeps to one node's children past it (a layer can
    be far larger than every layer before it), and the goals it reaches before it stops get
    plans as short as the whole search's."""
    planner = planner_for("pentagon", 0.1)
    classes = {g: planner.goal_class(g) for g in planner.goal_states}
    belief = planner.initial_belief(None)
    full = planner.search.search(belief, classes)
    limit = full.nodes * 2 // 3
    monkeypatch.setattr(search_module, "MAX_NODES", limit)
    stopped = planner.search.search(belief, classes)
    widest = max(len(planner.library.full[d]) for d in (CW, CCW))
    assert full.exhausted and not stopped.exhausted
    assert limit <= stopped.nodes < limit + widest
    assert 0 < sum(p is not None for p in stopped.plans.values()) < len(classes)
    for g, steps in stopped.plans.items():
        if steps is not None:
            assert len(steps) == len(full.plans[g])
