"""Friction cells: homing plans for a friction range where the range's own model finds none.

The tracker of a range [mu_min, mu_max] follows every friction of it at once, so from one step
to the next it forgets which friction took the part where: a state that only a high friction
leads to is moved on by the next step as if any friction of the range could hold it there. The
part's friction is one number for the whole plan, so a plan is valid for the range when it is
valid for each of two cells [mu_min, s] and [s, mu_max] alone, each tracked by its own model.

The search runs on (cell, state) pairs: a belief keeps the cells apart (bit k n + q for state q
in cell k, n states), every motion acts on each cell by that cell's transition map, and a goal
is reached when every cell's states are in its class. A plan's beliefs are the union over the
cells: the states the part may be in for some friction of the range, as the contract has them.
The joint motions are the intervals of openings over which every cell's map stays one.

Splits are tried from the top friction level down (bench/friction_cells.py: past some
friction the parts' maps change, below it a range behaves as one): the upper cell must have a
plan for the goal on its own, or no split can (a wider cell only tracks more), and so must the
lower one. The trapezoid at [0, 0.2] has none with one range and plans for two of its goals
with [0, 0.175] and [0.175, 0.2].
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, cast

from palm_planner.motions import CCW, CW, Motion, MotionLibrary
from palm_planner.search import HomingSearch, PlannedStep
from palm_planner.tracking import Outcome

if TYPE_CHECKING:
    from palm_planner.planning import Planner


def _on_pairs(per_cell: tuple[Motion, ...] | list[Motion], n: int) -> dict[int, Outcome]:
    """The transitions of one motion per cell as one map on (cell, state) pairs: state q of
    cell k is k n + q, and so are the states it may go to."""
    return {k * n + q: Outcome(frozenset(k * n + s for s in out.states), out.failure)
            for k, motion in enumerate(per_cell) for q, out in motion.transitions.items()}


def _joint(direction: str, per_cell: list[list[Motion]], n: int, resolution: float,
           min_margin: float) -> list[Motion]:
    """The full tilts of one direction over the intervals where every cell's map is one motion's:
    the cells' intervals cut at each other's ends, runs of the same motions joined, kept when
    wide enough (as the cells' own motions are), at their middle."""
    ends = sorted({x for motions in per_cell for m in motions for x in (m.phi_lo, m.phi_hi)})
    runs: list[tuple[float, float, tuple[Motion, ...]]] = []
    for a, b in zip(ends[:-1], ends[1:]):
        found = tuple(next((m for m in motions if m.phi_lo <= a and b <= m.phi_hi), None) for motions in per_cell)
        if any(m is None for m in found):
            continue
        covering = cast("tuple[Motion, ...]", found)     # (no None left: checked above)
        if runs and runs[-1][2] == covering and runs[-1][1] == a:
            runs[-1] = (runs[-1][0], b, covering)
        else:
            runs.append((a, b, covering))
    out = []
    for lo, hi, covering in runs:
        error = max(m.end_error for m in covering)       # (each end is one of theirs)
        if hi - lo < resolution or 0.5 * (hi - lo) - error < min_margin:
            continue
        out.append(Motion("full", direction, 0.5 * (lo + hi), lo, hi, _on_pairs(covering, n), error))
    return out


def _joint_half(per_cell: list[Motion], n: int) -> Motion:
    """The half tilts of one direction (all from the start opening) as one motion; its interval
    of openings is where every cell's map is the same."""
    first = per_cell[0]
    return Motion("half", first.direction, first.phi, max(m.phi_lo for m in per_cell),
                  min(m.phi_hi for m in per_cell), _on_pairs(per_cell, n))


class CellLibrary:
    """The motions of several friction cells' libraries (one part, device and settings) as one
    library on (cell, state) pairs, for HomingSearch."""

    def __init__(self, libraries: list[MotionLibrary], invariants: list[tuple[int, int]]):
        self.cells = libraries
        self.n = n = libraries[0].tracker.mech.n_states
        self.n_states = n * len(libraries)
        self.edge_count = libraries[0].tracker.mech.m
        self.limits = libraries[0].limits
        res, margin = libraries[0].resolution, libraries[0].min_margin
        self.half = [_joint_half([next(m for m in lib.half if m.direction == d) for lib in libraries], n)
                     for d in (CW, CCW)]
        self.full = {d: _joint(d, [lib.full[d] for lib in libraries], n, res, margin) for d in (CW, CCW)}
        left, right = (sum(inv[side] << (k * n) for k, inv in enumerate(invariants)) for side in (0, 1))
        self.opening_invariant = (left, right)

    def opening_change_masks(self, q: int, side: int, phi_from: float, targets: list[float],
                             bands: list[tuple[float, float]], deadline: float = math.inf) -> list[int | None]:
        k, s = divmod(q, self.n)
        return [None if mask is None else mask << (k * self.n)
                for mask in self.cells[k].opening_change_masks(s, side, phi_from, targets, bands, deadline)]


@dataclass(frozen=True)
class CellPlan:
    """A plan found with two friction cells: its steps (beliefs the union over the cells) and
    the cells."""

    steps: list[PlannedStep]
    cells: tuple[tuple[float, float], ...]


class CellsStopped(Exception):
    """A cell's planner could not be had in time (its library still being built, or the
    builds allowed at once all taken): the message says which."""


@dataclass(frozen=True)
class CellPlans:
    """The plans found with two friction cells, per goal; `stopped` says why not every split
    was tried for the goals left (None: each was, or none could help), and `retry` whether a
    later try may get further (time ran out, or a cell's library could not be had yet), not
    where a search stopped at its limit of beliefs with time left."""

    plans: dict[int, CellPlan]
    stopped: str | None = None
    retry: bool = True


def plan_by_cells(levels: tuple[float, ...], initial: list[int], goal_classes: dict[int, list[int]],
                  cell_planner: Callable[[float, float, float], Planner], deadline: float) -> CellPlans:
    """Plans for the goals of `goal_classes` by two cells [levels[0], s] and [s, levels[-1]],
    s a friction level from the top down, while time is left before `deadline`
    (time.monotonic()); `cell_planner(lo, hi, deadline)` gives a Planner (with its full tilts)
    for a cell, or raises CellsStopped. A goal the upper cell surely has no plan for is
    dropped: a wider upper cell only tracks more."""
    mu_min, mu_max = levels[0], levels[-1]
    todo = dict(goal_classes)
    found: dict[int, CellPlan] = {}
    unfinished = None
    try:
        for s in reversed(levels[1:-1]):
            if time.monotonic() > deadline:
                return CellPlans(found, "the time budget ran out")
            upper = cell_planner(s, mu_max, deadline)
            plannable, stopped = _plannable(upper, initial, todo, deadline)
            todo = {g: todo[g] for g in plannable}
            if stopped:
                return _search_stopped(found, stopped, deadline)
            if not todo:
                break
            lower = cell_planner(mu_min, s, deadline)
            plannable, stopped = _plannable(lower, initial, todo, deadline)
            if stopped:
                return _search_stopped(found, stopped, deadline)
            both = {g: todo[g] for g in plannable}
            if not both:
                continue
            planners = [lower, upper]
            library = CellLibrary([p.library for p in planners], [p.search.opening_invariant for p in planners])
            n = library.n
            joint_initial = [k * n + q for k, p in enumerate(planners) for q in initial
                             if q in p.library.initial_states]
            classes = {g: [k * n + c for k in range(len(planners)) for c in cls] for g, cls in both.items()}
            result = HomingSearch(library).search(joint_initial, classes, max(0.0, deadline - time.monotonic()))
            for g, steps in result.plans.items():
                if steps is not None:
                    found[g] = CellPlan([PlannedStep(st.motion, frozenset(q % n for q in st.belief)) for st in steps],
                                        ((mu_min, s), (s, mu_max)))
                    del todo[g]
            if not todo:
                break
            if not result.exhausted:     # (another split may still do, so the tries go on)
                unfinished = f"the joint search of cells [{mu_min:g}, {s:g}] and [{s:g}, {mu_max:g}] stopped"
    except CellsStopped as e:
        return CellPlans(found, str(e))
    return _search_stopped(found, unfinished, deadline) if todo and unfinished else CellPlans(found)


def _search_stopped(found: dict[int, CellPlan], why: str, deadline: float) -> CellPlans:
    """The tries ended by a search that stopped: by the deadline, or with time left at its limit
    of beliefs (then asking again would stop there again)."""
    if time.monotonic() > deadline:
        return CellPlans(found, why)
    return CellPlans(found, f"{why} at its limit of beliefs", retry=False)


def _plannable(planner, initial: list[int], goal_classes: dict[int, list[int]],
               deadline: float) -> tuple[set[int], str | None]:
    """The goals a cell's planner may have a plan for from the initial states it can rest in
    (all but those it proved unreachable), and why its search stopped for some (None: it did not)."""
    cell_initial = [q for q in initial if q in planner.library.initial_states]
    if not cell_initial:
        return set(goal_classes), None      # no state of the belief is possible with this friction
    budget = max(0.0, deadline - time.monotonic())
    plans = planner.plan_goals(list(goal_classes), cell_initial, budget)
    f = planner.settings.friction
    stopped = (f"the search of cell [{f.mu_min:g}, {f.mu_max:g}] stopped"
               if any(p.steps is None and not p.unreachable for p in plans) else None)
    return {p.goal for p in plans if not p.unreachable}, stopped
