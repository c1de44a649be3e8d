"""The planner as one object: part + settings -> motion library -> homing plans as Plan values
(plan_io). Shared by the command line and the ROS node, so both give the same plans."""
from __future__ import annotations

import math
import threading
import time
from dataclasses import replace
from typing import Callable

from palm_planner.background import BackgroundBuild, BuildLimit, BuildsBusy
from palm_planner.config import PlannerSettings
from palm_planner.errors import PalmInputError
from palm_planner.friction import FrictionRange
from palm_planner.friction_cells import CellsStopped, plan_by_cells
from palm_planner.gc_pause import collector_paused
from palm_planner.geometry import Part
from palm_planner.mechanics import ConeMechanics, State
from palm_planner.motions import MotionLibrary, refused_from
from palm_planner.plan_io import Plan, PlanStep
from palm_planner.search import MAX_NODES, HomingSearch, PlannedStep
from palm_planner.tracking import Tracker


NO_PLAN = "no homing sequence reaches this goal"    # the reason's start where the search proved it
NO_PLAN_UNDER_MARGIN = "no homing sequence under the smallest margin reaches this goal"


def build_description(part: Part, settings: PlannerSettings) -> str:
    """What a motion library build is of, for those told to wait for it."""
    f = settings.friction
    every = ", every distinct map" if settings.min_margin == 0 else ""
    return f"{part.name}, {len(part.vertices)} vertices, friction {f.mu_min:g}-{f.mu_max:g}{every}"


class Planner:
    """Builds the motion library of one part once; plans any goal from it.

    With a smallest margin (settings.min_margin) the library leaves out the tilts whose map
    holds over a narrow interval of openings only; a goal that then provably has no plan is
    planned again with every distinct map (the paper's complete library, built once when first
    needed), so the margin never costs a goal its plan: that plan's model says margin 0. With
    `builds` that build counts against its limit, and while the limit is reached such a goal
    is answered "busy" instead (asked again, it is started then). Before that, a goal that the
    friction range as one has no plan for is planned with two friction cells of the range,
    each alone (friction_cells.py; the cells' planners are built in the same way, kept while
    a plan uses them).

    When no plan from the unknown initial state can start (neither half tilt is allowed from
    it), the library has no full tilts (`MotionLibrary.full_deferred`), and an initial belief
    a half tilt is allowed from is planned by a planner with them, built in the same way when
    first needed (`defer_blocked=False` builds them at once)."""

    def __init__(self, part: Part, settings: PlannerSettings, builds: BuildLimit | None = None,
                 defer_blocked: bool = True, fallbacks: bool = True, asked_again: bool = True):
        self.part = part
        self.settings = settings
        self._builds = builds
        # whether the caller may ask this planner again: a build that outlasts a call then goes
        # on for the next one (the node's cache); palm-plan asks once and exits, so its reasons
        # name the time budget instead
        self._asked_again = asked_again
        # for goals the search leaves without a plan: two friction cells (friction_cells), and
        # the library of every distinct map; off for the planners of the cells themselves
        self._fallbacks = fallbacks
        # built when first needed: every distinct map, for goals the margin leaves without a
        # plan ("complete"), the full tilts, when the library defers them ("full"), and the
        # planners of friction cells (the cell, (mu_min, mu_max))
        self._background: dict[str | tuple[float, float], BackgroundBuild[Planner]] = {}
        self._background_lock = threading.Lock()
        self.mechanics = ConeMechanics(part, settings.limits.palm_length)
        # the pivot tie band only where the model has no friction: with friction its plans met the
        # friction model's gap at changes of opening that close the cone (docs/reliability.md)
        tie = settings.pivot_tie if settings.friction.frictionless else 0.0
        self.tracker = Tracker(self.mechanics, settings.friction, settings.fall_lag, tie)
        with collector_paused():
            self.library = MotionLibrary(self.tracker, settings.limits, settings.resolution,
                                         min_margin=settings.min_margin, defer_blocked=defer_blocked)
            self.search = HomingSearch(self.library)
        m = part.edge_count
        self.goal_states = [p * m + e for p in (0, 1) for e in part.stable_edges]

    @property
    def model(self) -> dict:
        s = self.settings
        return {"mu_min": s.friction.mu_min, "mu_max": s.friction.mu_max,
                "phi_min_deg": round(math.degrees(s.limits.phi_min), 9),
                "phi_max_deg": round(math.degrees(s.limits.phi_max), 9),
                "palm_length": s.limits.palm_length,
                "phi_resolution_deg": round(math.degrees(s.resolution), 9),
                "fall_lag_deg": round(math.degrees(s.fall_lag), 9),
                "min_phi_margin_deg": round(math.degrees(s.min_margin), 9),
                "pivot_tie_deg": round(math.degrees(self.tracker.pivot_tie), 9)}

    def goal_class(self, goal: int) -> list[int]:
        """States that look the same as the goal (rotational symmetry of hull and com)."""
        m = self.part.edge_count
        palm = goal // m
        return [palm * m + e for e in self.part.symmetric_edges(goal % m)]

    def check_state(self, q: int, what: str) -> None:
        if not 0 <= q < self.mechanics.n_states:
            raise PalmInputError(f"{what} {State.from_index(q, self.part.edge_count)} is not a state of this part")

    def initial_belief(self, initial: list[int] | None) -> list[int]:
        """Every state that can rest at the start pose, or the given ones (checked). An empty
        belief would be "homed" by any motion, so a part with no resting state is refused."""
        if not self.library.initial_states:
            phi, beta = self._start_deg()
            raise PalmInputError(f"part {self.part.name!r} cannot rest at the start pose ({phi:g}, {beta:g}) deg "
                                 f"in any state (palms {self.settings.limits.palm_length:g} m long)")
        if initial is None:
            return list(self.library.initial_states)
        for q in initial:
            self.check_state(q, "initial state")
            if q not in self.library.initial_states:
                raise PalmInputError(f"initial state {State.from_index(q, self.part.edge_count)} "
                                     "cannot rest at the start pose")
        return sorted(set(initial))

    def plan_goals(self, goals: list[int], initial: list[int] | None = None,
                   time_budget: float | None = None) -> list[Plan]:
        """One search from the initial belief answers every goal, within `time_budget` seconds
        (default: the settings'); a goal left unplanned then says why."""
        with collector_paused():
            return self._plan_goals(goals, initial, time_budget)

    def forget(self) -> None:
        """Drop what tracking kept for the build and the searches so far, here and in the fallback
        planners kept (Tracker.forget): for a planner kept for later requests (the node's
        cache), which held them all (the trapezoid's at [0, 0.2]: 120 of its 136 MB), while the
        next search meets few of them again; the library and the changes of opening found stay.
        Not done by every search: freeing them takes a friction search's time (the pentagon's
        at [0, 0.2]: 75-120 ms), which a planner about to be dropped spends anyway."""
        with self._background_lock:
            kept = [b.result() for b in self._background.values() if b.done and not b.failed]
        self.tracker.forget()
        for planner in kept:
            planner.forget()

    def _plan_goals(self, goals: list[int], initial: list[int] | None, time_budget: float | None) -> list[Plan]:
        budget = self.settings.search_time_budget if time_budget is None else time_budget
        for g in goals:
            self.check_state(g, "goal")
        belief = self.initial_belief(initial)
        classes = {g: self.goal_class(g) for g in goals}
        if self.library.full_deferred and self._blocked_at_start(belief) is None:
            return self._plan_with_full_tilts(goals, initial, belief, budget)
        started = time.monotonic()
        # the exhaustive search gets half the budget; a greedy search the rest if it runs out
        result = self.search.search(belief, classes, 0.5 * budget)
        found = dict(result.plans)
        missing = {g: classes[g] for g in goals if found[g] is None}

        def left() -> float:
            return budget - (time.monotonic() - started)

        if missing and not result.exhausted and not result.fallback and left() > 0:
            found.update({g: p for g, p in self.search.greedy(belief, missing, left()).items() if p})
        complete: dict[int, Plan] = {}
        every_map_pending = False
        busy = None
        blocked = self._blocked_at_start(belief) if missing and result.exhausted else None
        # goals the friction range as one has no plan for: two friction cells, each alone
        by_cells = {}
        cells_tried = bool(missing and result.exhausted and blocked is None and self._fallbacks
                           and len(self.tracker.levels) >= 3 and left() > 0)
        cells_stopped = None
        cells_retry = True
        if cells_tried:
            cells = plan_by_cells(self.tracker.levels, belief, missing, self._cell_planner, time.monotonic() + left())
            by_cells, cells_stopped, cells_retry = cells.plans, cells.stopped, cells.retry
            missing = {g: cls for g, cls in missing.items() if g not in by_cells}
            # kept for the next request where it may get further with them; not where a cell's
            # search stopped at its limit of beliefs (it would stop there again)
            if cells_stopped is None or not cells_retry:
                self._drop_cell_planners({cell for plan in by_cells.values() for cell in plan.cells})
        if missing and result.exhausted and self.settings.min_margin > 0 and blocked is None and self._fallbacks:
            try:
                build = self._complete_build()
            except BuildsBusy as e:
                busy = str(e)
            else:
                if build.wait(left()):
                    complete = {p.goal: p for p in build.result().plan_goals(list(missing), initial, max(left(), 0.0))}
                else:
                    every_map_pending = True
        build_goes_on = self._when_late("ask again: the build goes on")
        # (no advice where a cell's search stopped at its limit of beliefs: asked again, it would too)
        cells_kept = "; " + self._when_late("ask again: the cells' libraries are kept") if cells_retry else ""
        cells_text = (f", and trying two friction cells of the range stopped ({cells_stopped}{cells_kept})" if cells_stopped
                      else ", nor one for two friction cells of the range" if cells_tried else "")
        plans = []
        for g in goals:
            steps = found[g]
            if g in complete and complete[g].steps is None and not complete[g].unreachable:
                # the search with every distinct map stopped: its reason, after what was tried before
                plans.append(replace(complete[g], reason=f"{NO_PLAN_UNDER_MARGIN}{cells_text}, and with every "
                                                         f"distinct map the {complete[g].reason}"))
            # (a goal the library of every distinct map surely has no plan for either: that
            # reason, with the friction cells tried before it)
            elif g in complete and (complete[g].steps is not None or not cells_tried):
                plans.append(complete[g])
            elif g in by_cells:
                ranges = [[round(lo, 12), round(hi, 12)] for lo, hi in by_cells[g].cells]
                plans.append(self._plan(belief, g, self._plan_steps(by_cells[g].steps), model={"friction_cells": ranges}))
            elif steps is None:
                why = (f"{NO_PLAN_UNDER_MARGIN}, and the time budget ran out while the library of every "
                       f"distinct map was built ({build_goes_on})"
                       if every_map_pending
                       else (f"{NO_PLAN_UNDER_MARGIN}, and the library of every distinct map was not started "
                             f"({busy}; ask again when one is done)")
                       if busy
                       else NO_PLAN + (", with every distinct map either" if g in complete else "") + cells_text
                       if result.exhausted
                       else f"search stopped: {result.note}" if result.note
                       else f"search stopped at its limit of {MAX_NODES} beliefs before reaching this goal"
                       if result.nodes >= MAX_NODES
                       else f"search stopped at its time limit ({round(budget, 2):g} s) before reaching this goal")
                friction = self._friction_text()
                reason = (f"{NO_PLAN}: every plan starts with a half tilt from the "
                          f"start pose, and neither is allowed from every initial state ({blocked}; {friction})"
                          if blocked else
                          f"{why} from the initial belief with tilts at openings "
                          f"{self.model['phi_min_deg']:g}-{self.model['phi_max_deg']:g} deg "
                          f"({friction}, {result.nodes} beliefs searched)")
                plans.append(self._plan(belief, g, None, reason, unreachable=bool(blocked) or (result.exhausted
                                        and not (every_map_pending or busy or cells_stopped))))
            else:
                plans.append(self._plan(belief, g, self._plan_steps(steps)))
        return plans

    def _plan(self, belief: list[int], goal: int, steps: list[PlanStep] | None, reason: str | None = None,
              model: dict | None = None, unreachable: bool = False) -> Plan:
        """A Plan of this planner's part and model (and what `model` adds to it) from the start
        pose (with the goal's class for a symmetric part)."""
        cls = self.goal_class(goal) if self.part.symmetry_order > 1 else None
        return Plan(self.part, {**self.model, **(model or {})}, self._start_deg(), belief, goal, steps, cls, reason,
                    unreachable)

    def _cell_planner(self, mu_min: float, mu_max: float, deadline: float) -> Planner:
        """The planner of one friction cell (its full tilts at once, no fallbacks of its own),
        built as the library of every distinct map is (through the build limit, and on when a
        request's time runs out), kept; CellsStopped when it cannot be had by `deadline`."""
        settings = replace(self.settings, friction=FrictionRange(mu_min, mu_max))
        try:
            build = self._background_build((mu_min, mu_max),
                                           lambda: Planner(self.part, settings, defer_blocked=False, fallbacks=False),
                                           "cell-library", build_description(self.part, settings))
        except BuildsBusy as e:
            raise CellsStopped(f"the library of cell [{mu_min:g}, {mu_max:g}] was not started: {e}") from None
        if not build.wait(deadline - time.monotonic()):
            raise CellsStopped(f"the time budget ran out while the library of cell [{mu_min:g}, {mu_max:g}] was built")
        return build.result()

    def _drop_cell_planners(self, used: set[tuple[float, float]]) -> None:
        """Forget the cells' planners built and not used by a plan (a library each; other
        splits rarely come back) once the tries are done; those still being built are kept."""
        with self._background_lock:
            self._background = {k: b for k, b in self._background.items()
                                if isinstance(k, str) or k in used or not b.done}

    def _when_late(self, again: str) -> str:
        """What a caller can do about a build that its time budget ran out for."""
        return again if self._asked_again else "a larger search_time_budget_s in planner.yaml gives it the time"

    def _friction_text(self) -> str:
        return f"friction {self.settings.friction.mu_min:g}-{self.settings.friction.mu_max:g}"

    def _complete_build(self) -> BackgroundBuild[Planner]:
        """The planner with the library of every distinct map, being built."""
        settings = replace(self.settings, min_margin=0.0)
        # (only asked for where a half tilt is allowed: so with the full tilts at once)
        return self._background_build("complete", lambda: Planner(self.part, settings, defer_blocked=False,
                                                                  fallbacks=False),
                                      "complete-library", build_description(self.part, settings))

    def _full_tilts_build(self) -> BackgroundBuild[Planner]:
        """The planner whose library has the full tilts this one's defers, being built."""
        return self._background_build("full", lambda: Planner(self.part, self.settings, self._builds,
                                                              defer_blocked=False, asked_again=self._asked_again),
                                      "full-tilts", build_description(self.part, self.settings) + ", full tilts")

    def _background_build(self, slot: str | tuple[float, float], make: Callable[[], Planner], name: str,
                          what: str) -> BackgroundBuild[Planner]:
        """A planner built on a thread: started when first needed (or again after it failed),
        through the build limit if there is one (BuildsBusy when it is full)."""
        with self._background_lock:
            build = self._background.get(slot)
            if build is None or build.failed:
                build = self._background[slot] = (self._builds.start(make, name, what) if self._builds
                                                  else BackgroundBuild(make, name=name))
            return build

    def with_full_tilts(self) -> Planner:
        """This planner, or when its library defers the full tilts, the one with them (waiting
        for its build): for pictures of every tilt."""
        if not self.library.full_deferred:
            return self
        build = self._full_tilts_build()
        build.wait()
        return build.result()

    def _plan_with_full_tilts(self, goals: list[int], initial: list[int] | None, belief: list[int],
                              budget: float) -> list[Plan]:
        """plan_goals by the planner with full tilts, within the budget (its build included)."""
        started = time.monotonic()
        try:
            build = self._full_tilts_build()
        except BuildsBusy as e:
            why = f"building them for this initial belief was not started ({e}; ask again when one is done)"
        else:
            if build.wait(budget):
                return build.result().plan_goals(goals, initial, max(budget - (time.monotonic() - started), 0.0))
            why = ("the time budget ran out while they were built for this initial belief ("
                   + self._when_late("ask again: the build goes on") + ")")
        reason = (f"not searched: no plan from the unknown initial state can start, so the motion library has no "
                  f"full tilts, and {why} ({self._friction_text()})")
        return [self._plan(belief, g, None, reason) for g in goals]

    def plan(self, goal: int, initial: list[int] | None = None, time_budget: float | None = None) -> Plan:
        return self.plan_goals([goal], initial, time_budget)[0]

    def _blocked_at_start(self, belief: list[int]) -> str | None:
        """Why no plan can start, when neither half tilt is allowed from the initial belief
        (every plan begins with one, and the library of every distinct map has the same two, so
        building it would not help); None when one is allowed. A motion is not allowed from a
        belief when some state of it has no outcome or a failure (as in the search)."""
        why = []
        for m in self.library.half:
            failing = refused_from(m, belief)
            if not failing:
                return None
            q, more = failing[0], len(failing) - 1
            out = m.transitions.get(q)
            others = f" (and {more} more initial state{'s' if more > 1 else ''})" if more else ""
            why.append(f"{m.direction} from {State.from_index(q, self.part.edge_count)}: "
                       f"{out.failure if out else 'it cannot start this tilt'}{others}")
        return "; ".join(why)

    def _start_deg(self) -> tuple[float, float]:
        phi, beta = self.settings.limits.start
        return round(math.degrees(phi), 9), round(math.degrees(beta), 9)

    def _plan_steps(self, steps: list[PlannedStep]) -> list[PlanStep]:
        pose = self.settings.limits.start
        out = []
        for st in steps:
            path = st.motion.path_from(pose)
            pose = path[-1]
            out.append(PlanStep(
                direction=st.motion.direction,
                phi_deg=math.degrees(st.motion.phi),
                waypoints=[(math.degrees(p), math.degrees(b)) for p, b in path],
                belief=sorted(st.belief),
                phi_margin_deg=math.degrees(st.motion.margin)))
        return out
