"""Homing-sequence search: breadth-first over beliefs (sets of states, as bitsets) from the
initial belief, shortest plans first, ties broken by the largest smallest opening margin;
one search answers every goal. Also the single-state transition graph (the paper's Fig. 2).

A search node is (belief, horizontal palm, opening): the device's pose matters because the
next tilt's direction is fixed by which palm is horizontal, and because the change of opening
before a tilt can move friction-held states. Beliefs whose states all ignore that change (a
statically stable edge on the horizontal palm, always on the palm) drop the opening from the
node, so they are searched once.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from palm_planner import frictionless_search as fs
from palm_planner.bitsets import bits, bitset_words, mask_of, unpack_masks
from palm_planner.mechanics import LEFT, PALM_NAMES
from palm_planner.motions import CCW, CW, Motion, MotionLibrary, landing_palm
from palm_planner.tiltmaps import fast_configurations
from palm_planner.segments import SAMPLE_STEP
from palm_planner.tracking import OutOfTime

if TYPE_CHECKING:
    import networkx as nx

MAX_NODES = 500_000


@dataclass(frozen=True)
class PlannedStep:
    motion: Motion
    belief: frozenset[int]


@dataclass(frozen=True)
class SearchResult:
    """Per goal (a state index): the steps of the best homing plan, or None."""

    plans: dict[int, list[PlannedStep] | None]
    nodes: int
    exhausted: bool      # the whole reachable belief space was searched
    shortest: frozenset[int] | None = None   # goals whose plan is a shortest one (None: every plan)
    fallback: bool = False                   # the search already tried its own method for goals left
    note: str | None = None                  # how the search stopped, when it did not exhaust


class JointLibrary(Protocol):
    """A library whose states are not one tracker's (friction_cells.CellLibrary: several
    friction cells' states side by side), as the search reads it: the motions, the number of
    states (a belief's bits) and of edges, and the states no change of opening moves."""

    half: list[Motion]
    full: dict[str, list[Motion]]
    n_states: int
    edge_count: int
    opening_invariant: tuple[int, int]

    def opening_change_masks(self, q: int, side: int, phi_from: float, targets: list[float],
                             bands: list[tuple[float, float]], deadline: float = math.inf) -> list[int | None]: ...


class HomingSearch:
    """Breadth-first search over beliefs with one motion library."""

    def __init__(self, library: MotionLibrary | JointLibrary):
        """A joint library is searched with its own invariant and without the frictionless
        fast path."""
        self.library = library
        if isinstance(library, MotionLibrary):
            mech = library.tracker.mech
            self.m, self.n_states = mech.m, mech.n_states
            self.opening_invariant = self._opening_invariant(library)
            # frictionless, every tilt a function on the states the search meets: the fast search
            self.automaton = fs.Automaton.build(library, self.opening_invariant)
        else:
            self.m, self.n_states = library.edge_count, library.n_states
            self.opening_invariant = library.opening_invariant
            self.automaton = None
        self._arrays: dict[int | None, tuple[np.ndarray, np.ndarray]] = {}     # _move_tables
        self._change_of: dict[tuple[int, int, float], tuple[np.ndarray, np.ndarray]] = {}   # _change_images
        self._landing_rows: dict[int | None, list[tuple[Motion, int, int]]] = {}     # _landings

    @staticmethod
    def _opening_invariant(lib: MotionLibrary) -> tuple[int, int]:
        """Per horizontal palm (left, right): the states on it that no change of opening can
        move, statically stable edges on that palm whose contacts stay on the palms at every
        opening of the range and that a closing palm's push tips at none of the openings a
        change passes (the tracker's sample grid and the motions' openings; with friction
        only). (A state on the other palm leans on a palm that turns.)"""
        tracker = lib.tracker
        phis = [m.phi for d in (CW, CCW) for m in lib.full[d]]
        phis += [m.phi_lo for d in (CW, CCW) for m in lib.full[d]] + [lib.limits.phi_max, lib.limits.start[0]]
        # reach at every one of them in one step (configure_many: configure's numbers); a
        # frictionless library has them at its motions' openings already, and elsewhere (the
        # ends of the intervals, only samples of "every opening" here) the fast numbers do
        known = getattr(lib, "motion_reach", None)
        if known is None:
            reach = tracker.mech.configure_many(sorted(set(phis))).reach
        else:
            rest = sorted(set(phis) - set(known))
            reach = np.concatenate([np.array(list(known.values())).reshape(-1, tracker.mech.n_states),
                                    fast_configurations(tracker.mech, rest).reach if rest else
                                    np.zeros((0, tracker.mech.n_states))])
        unmoved = np.logical_and.reduce(reach <= tracker.mech.palm_length, axis=0)   # (per state)
        if not tracker.friction.frictionless:
            changes = lib.opening_changes                      # its grid of legs, as _build has it
            grid = np.arange(changes.k0, changes.k1 + 1) * SAMPLE_STEP
            unmoved &= ~tracker.push_tips_at(sorted(set(phis) | set(grid.tolist()))).any(axis=0)
        masks = [0, 0]
        part = tracker.mech.part
        edges = tracker.mech.m
        for q in range(tracker.mech.n_states):
            if part.is_statically_stable(q % edges) and unmoved[q]:
                masks[q // edges] |= 1 << q
        return masks[0], masks[1]

    def _moves(self, side: int | None) -> list[Motion]:
        if side is None:
            return self.library.half
        return self.library.full[CW if side == LEFT else CCW]

    def _move_tables(self, side: int | None) -> tuple[np.ndarray, np.ndarray]:
        """The motions from palm `side` horizontal (None: the half tilts) as arrays, state by
        state, kept: (S, M, W) uint64, where each motion may take each state, as bitsets
        (`bitset_words`: a belief's image is their union over its states, word by word), and
        (S, M) bool, whether each motion must not be used from each state (no outcome, or a
        failure)."""
        tables = self._arrays.get(side)
        if tables is None:
            n = self.n_states
            moves = self._moves(side)
            to = np.zeros((n, len(moves), n), dtype=bool)
            banned = np.ones((n, len(moves)), dtype=bool)
            for i, motion in enumerate(moves):
                for q, out in motion.transitions.items():
                    if not out.failure:
                        banned[q, i] = False
                        to[q, i, list(out.states)] = True
            tables = self._arrays[side] = (bitset_words(to), banned)
        return tables

    def _change_images(self, q: int, side: int, phi: float, deadline: float) -> tuple[np.ndarray, np.ndarray]:
        """What state q contributes to a belief's images when the opening changes from phi
        before each full tilt from palm `side` horizontal (`_change_rows`), kept: (M, W), the
        union of where each tilt takes the states the change may leave q in, and (M,) bool,
        whether the change or the tilt from one of them must not be made."""
        key = (q, side, phi)
        out = self._change_of.get(key)
        if out is None:
            to, banned = self._move_tables(side)
            rows, no = self._change_rows(q, side, phi, deadline)
            moved = rows.T                                  # (S, M), as the tables
            out = self._change_of[key] = (np.bitwise_or.reduce(np.where(moved[:, :, None], to, np.uint64(0)), axis=0),
                                          no | (moved & banned).any(axis=0))
        return out

    def _change_rows(self, q: int, side: int, phi: float, deadline: float) -> tuple[np.ndarray, np.ndarray]:
        """Where state q goes when the opening changes from phi to each full tilt's from palm
        `side` horizontal: (M, S) bool, and (M,) bool where that change must not be made (the
        library keeps the changes; `_change_images` what the search needs of them). A state in
        `opening_invariant` stays; so does any other where the opening is the tilt's already,
        but for the grid openings within the tilt's margin."""
        moves = self._moves(side)
        moved = np.zeros((len(moves), self.n_states), dtype=bool)
        banned = np.zeros(len(moves), dtype=bool)
        if (self.opening_invariant[side] >> q) & 1:
            moved[:, q] = True
        else:
            # each also to the grid openings within the tilt's margin: the step's outcome
            # for an opening off by up to its margin (the contract's phi_margin_deg)
            band = {motion.phi: (motion.phi - motion.margin, motion.phi + motion.margin) for motion in moves}
            targets = sorted(band)
            masks = self.library.opening_change_masks(q, side, phi, targets, [band[t] for t in targets], deadline)
            after = dict(zip(targets, masks))
            rows_of = [after[motion.phi] for motion in moves]
            banned[:] = [r is None for r in rows_of]
            moved[:] = unpack_masks([r or 0 for r in rows_of], self.n_states)
        return moved, banned

    def _images(self, belief: int, side: int | None, phi: float | None, deadline: float) -> list[int | None]:
        """The belief after each motion from palm `side` horizontal (None: the half tilts from
        the start pose) at once, numpy over the motions, in the order of `_moves(side)`; None
        for a motion not allowed from some state of the belief. Before a full tilt the opening
        changes from phi to the tilt's, which may move the states of the belief outside
        `opening_invariant` (phi None: there are none); OutOfTime past `deadline`."""
        fixed, moved = belief, []
        if side is not None and phi is not None:
            fixed = belief & self.opening_invariant[side]
            moved = [self._change_images(q, side, phi, deadline) for q in bits(belief & ~fixed)]
        to, banned = self._move_tables(side)
        states = list(bits(fixed))
        # (the union over the fixed states, then each moved state's, in place)
        img = np.bitwise_or.reduce(to[states], axis=0)
        refused = np.logical_or.reduce(banned[states], axis=0)
        for img_q, refused_q in moved:
            img |= img_q
            refused |= refused_q
        # (one word: its Python ints at once; more: each row's words read as one number)
        masks = img[:, 0].tolist() if img.shape[1] == 1 else [int.from_bytes(row.tobytes(), "little") for row in img]
        return [None if no else mask for no, mask in zip(refused.tolist(), masks)]

    def _children(self, node: tuple, deadline: float = math.inf):
        """(child node, motion) for every motion allowed from a node; none more once past the
        deadline (with friction one node's images, opening changes and all, can take minutes)."""
        belief, side, phi = node
        try:
            if time.monotonic() > deadline:
                raise OutOfTime
            images = self._images(belief, side, phi, deadline)
        except OutOfTime:
            return
        for (motion, palm, invariant), img in zip(self._landings(side), images):
            if img:
                key_phi = None if not img & ~invariant else motion.phi
                yield (img, palm, key_phi), motion

    def _landings(self, side: int | None) -> list[tuple[Motion, int, int]]:
        """Per motion from palm `side` horizontal: the motion, the palm horizontal after it and
        the states on that palm no change of opening moves (`opening_invariant`), kept."""
        rows = self._landing_rows.get(side)
        if rows is None:
            rows = self._landing_rows[side] = [
                (motion, landing_palm(motion.direction), self.opening_invariant[landing_palm(motion.direction)])
                for motion in self._moves(side)]
        return rows

    def _shortest(self, start: tuple, accept, max_nodes: int, deadline: float) -> list[tuple] | None:
        """Shortest path (as (motion, node) pairs) from `start` to a node whose belief
        `accept`s, by breadth-first search over at most max_nodes nodes."""
        parent: dict[tuple, tuple | None] = {start: None}
        frontier = [start]
        while frontier and len(parent) < max_nodes and time.monotonic() < deadline:
            nxt = []
            for node in frontier:
                if len(parent) >= max_nodes:     # (inside the layer: one can be far larger than the rest)
                    break
                for child, motion in self._children(node, deadline):
                    if child in parent:
                        continue
                    parent[child] = (node, motion)
                    if accept(child[0]):
                        path = []
                        while (link := parent[child]) is not None:
                            prev, mv = link
                            path.append((mv, child))
                            child = prev
                        return path[::-1]
                    nxt.append(child)
            frontier = nxt
        return None

    def greedy(self, initial: list[int], goal_classes: dict[int, list[int]],
               time_budget: float, max_nodes: int = 20000) -> dict[int, list[PlannedStep] | None]:
        """Homing plans when the full search is too big: shrink the belief one state at a
        time, each by the shortest sequence found by a bounded search, then go from the
        single state to each goal. Every step is still the model's; plans are valid but not
        always shortest."""
        deadline = time.monotonic() + time_budget
        node: tuple = (mask_of(initial), None, None)
        path: list[tuple] = []
        while node[0].bit_count() > 1:
            size = node[0].bit_count()
            more = self._shortest(node, lambda b: b.bit_count() < size, max_nodes, deadline)
            if more is None:
                break
            path += more
            node = path[-1][1]
        plans: dict[int, list[PlannedStep] | None] = {}
        for g, cls in goal_classes.items():
            cm = mask_of(cls)
            rest = [] if not node[0] & ~cm else self._shortest(node, lambda b: not b & ~cm, max_nodes, deadline)
            plans[g] = None if rest is None or not path + rest else [
                PlannedStep(mv, frozenset(bits(n[0]))) for mv, n in path + rest]
        return plans

    def search(self, initial: list[int], goal_classes: dict[int, list[int]],
               time_budget: float = math.inf) -> SearchResult:
        """Shortest homing plans from `initial` to every goal (each with its symmetry class);
        stops (not exhausted) once MAX_NODES beliefs are met or past `time_budget` seconds,
        inside a layer too (a goal met in the part of the layer searched gets a shortest plan,
        whose margin may not be the best among the shortest)."""
        if self.automaton is not None and all(len({q // self.m for q in c}) == 1 for c in goal_classes.values()):
            return self._search_frictionless(self.automaton, initial, goal_classes, time_budget)
        deadline = time.monotonic() + time_budget
        class_masks = {g: mask_of(c) for g, c in goal_classes.items()}
        largest = max((cm.bit_count() for cm in class_masks.values()), default=0)
        start = (mask_of(initial), None, None)
        # node -> (bottleneck margin, parent node, motion)
        seen: dict[tuple, tuple[float, tuple | None, Motion | None]] = {start: (math.inf, None, None)}
        best: dict[int, tuple] = {}
        for g, cm in class_masks.items():
            if start[0] and not start[0] & ~cm:
                best[g] = start
        frontier = [start]
        out_of_budget = at_limit = False
        while frontier and len(best) < len(class_masks) and not (out_of_budget or at_limit):
            layer: dict[tuple, tuple[float, tuple, Motion]] = {}
            for node in frontier:
                if time.monotonic() > deadline:
                    out_of_budget = True
                    break
                if len(seen) + len(layer) >= MAX_NODES:
                    at_limit = True
                    break
                margin = seen[node][0]
                for child, motion in self._children(node, deadline):
                    if child in seen:
                        continue
                    value = min(margin, motion.margin)
                    if child not in layer or value > layer[child][0]:
                        layer[child] = (value, node, motion)
                if time.monotonic() > deadline:   # the node's children may be incomplete
                    out_of_budget = True
                    break
            seen.update(layer)
            # (a belief in a goal's class has at most as many states as the largest class)
            small = [n for n in layer if n[0].bit_count() <= largest]
            for g, cm in class_masks.items():
                if g in best:
                    continue
                hits = [n for n in small if not n[0] & ~cm]
                if hits:
                    best[g] = max(hits, key=lambda n: layer[n][0])
            frontier = list(layer)
        exhausted = not (out_of_budget or at_limit) and (not frontier or len(best) == len(class_masks))
        plans = {g: (self._steps(best[g], seen) if g in best else None) for g in class_masks}
        return SearchResult(plans, len(seen), exhausted)

    def _search_frictionless(self, auto: fs.Automaton, initial: list[int], goal_classes: dict[int, list[int]],
                             time_budget: float) -> SearchResult:
        """search() when every tilt is a function on states (frictionless_search): the same
        shortest plans where the breadth-first search runs to the end (its size decides),
        greedy pair merging for goals it leaves."""
        deadline = time.monotonic() + time_budget
        m = self.m
        engine = fs.FrictionlessSearch(auto)
        plans: dict[int, list[PlannedStep] | None] = {g: None for g in goal_classes}
        init = mask_of(initial)
        todo: dict[int, tuple[int, int]] = {}
        for g, cls in goal_classes.items():
            if init and not init & ~mask_of(cls):
                plans[g] = []
            else:
                todo[g] = (cls[0] // m, sum(1 << (q % m) for q in cls))
        start, layer1 = engine.first_layers(initial)
        exact = auto.belief_bound() <= fs.EXACT_BELIEFS
        if exact:
            res = engine.bfs(layer1, todo, MAX_NODES, deadline, layers=[start])
        else:
            res = engine.bfs(layer1, todo, fs.PREFIX_BELIEFS, deadline, layers=[start], max_candidates=fs.PREFIX_IMAGES)
        for g, (depth, idx) in res.found.items():
            plans[g] = self._checked(initial, g, goal_classes[g], [
                PlannedStep(mo, frozenset(p * m + e for e in bits(mask))) for mo, p, mask in engine.path(res.layers, depth, idx)])
        shortest = frozenset(g for g, p in plans.items() if p is not None)
        if res.exhausted:
            return SearchResult(plans, res.nodes, True, shortest)
        left = {g: todo[g] for g in todo if plans[g] is None}
        merged = self._merge_plans(engine, initial, left, goal_classes, deadline)
        for g, steps in merged.items():
            plans[g] = self._checked(initial, g, goal_classes[g], steps)
        why = "out of time" if time.monotonic() > deadline else "no merging sequence found"
        note = (f"the breadth-first search stopped at {res.nodes} beliefs and greedy pair merging did "
                f"not reach this goal ({why}); a plan may still exist")
        return SearchResult(plans, res.nodes, False, shortest, fallback=True, note=note)

    def _merge_plans(self, engine: fs.FrictionlessSearch, initial: list[int], left: dict[int, tuple[int, int]],
                     goal_classes: dict[int, list[int]], deadline: float) -> dict[int, list[PlannedStep]]:
        """Greedy pair merging after each half tilt, then a breadth-first search from the
        small belief left to the goals; per goal the shorter plan (then the larger margin)."""
        auto, m = engine.auto, self.m
        classes = np.arange(m) % auto.edge_shift
        best: dict[int, list[PlannedStep]] = {}
        for mo in auto.half:
            edges = engine._half_image(mo, initial)
            if edges is None or not left:
                continue
            palm0 = landing_palm(mo.direction)
            edges0 = np.array(edges, dtype=np.int64)
            # Eppstein's greedy (always ends), then beam searches for a shorter sequence, each
            # stopped where it could no longer beat the best so far (wider beams for smaller
            # parts, where they are cheap)
            found = [engine.merge(palm0, edges0, classes, deadline)]
            for width in fs.BEAM_WIDTHS_SMALL if m <= fs.SMALL_PART else fs.BEAM_WIDTHS:
                best_len = min((len(f[0]) for f in found if f is not None), default=None)
                if best_len is None or best_len <= 1:
                    break
                found.append(engine.beam_merge(palm0, edges0, classes, deadline, width=width, max_depth=best_len - 1))
            for merged in found:
                if merged is None:
                    continue
                word, palm, merged_edges = merged
                mask = sum(1 << int(e) for e in merged_edges)
                head = [PlannedStep(mo, frozenset(palm0 * m + int(e) for e in edges0))]
                head += [PlannedStep(w, frozenset(p * m + int(e) for e in es)) for w, p, es in word]
                first = fs._Layer(np.array([palm], dtype=np.int8), np.array([mask], dtype=np.uint64),
                                  np.array([math.inf]), np.array([-1]), np.array([-1]))
                res = engine.bfs(first, left, fs.PREFIX_BELIEFS, deadline, max_candidates=fs.PREFIX_IMAGES)
                for g, (depth, idx) in res.found.items():
                    steps = head + [PlannedStep(w, frozenset(p * m + e for e in bits(k)))
                                    for w, p, k in engine.path(res.layers, depth, idx)]
                    if g not in best or (len(steps), -_bottleneck(steps)) < (len(best[g]), -_bottleneck(best[g])):
                        best[g] = steps
        return best

    def _checked(self, initial: list[int], goal: int, cls: list[int], steps: list[PlannedStep]) -> list[PlannedStep]:
        """The plan's beliefs recomputed from the motions' maps (every state of a belief
        before a full tilt unmoved by the change of opening): a guard on the fast search."""
        belief, side = set(initial), None
        for st in steps:
            if side is not None and mask_of(belief) & ~self.opening_invariant[side]:
                raise RuntimeError(f"frictionless search: plan for goal {goal} moves a state by an opening change")
            img: set[int] = set()
            for q in belief:
                out = st.motion.transitions.get(q)
                if out is None or out.failure:
                    raise RuntimeError(f"frictionless search: plan for goal {goal} uses a tilt not allowed from {q}")
                img |= out.states
            if img != st.belief:
                raise RuntimeError(f"frictionless search: inconsistent plan for goal {goal}")
            belief, side = img, landing_palm(st.motion.direction)
        if not belief <= set(cls):
            raise RuntimeError(f"frictionless search: plan for goal {goal} does not end in its class")
        return steps

    @staticmethod
    def _steps(node: tuple, seen: dict) -> list[PlannedStep]:
        steps: list[PlannedStep] = []
        while True:
            _, parent, motion = seen[node]
            if parent is None:
                return steps[::-1]
            steps.append(PlannedStep(motion, frozenset(bits(node[0]))))
            node = parent


def _bottleneck(steps: list[PlannedStep]) -> float:
    return min((st.motion.margin for st in steps), default=math.inf)


def transition_graph(library: MotionLibrary) -> nx.DiGraph:
    """The single-state transition graph: an arc q -> r for every full tilt that may take a
    part from q to r, with the opening intervals (degrees) per direction as arc attributes
    `cw` and `ccw`."""
    import networkx as nx     # here: only graphs need it, and importing it costs every command 0.4 s

    mech = library.tracker.mech
    g = nx.DiGraph()
    for q in range(mech.n_states):
        g.add_node(q, edge=q % mech.m, palm=PALM_NAMES[q // mech.m],
                   restable_at_start=q in library.initial_states)
    for direction in (CW, CCW):
        for motion in library.full[direction]:
            lo, hi = math.degrees(motion.phi_lo), math.degrees(motion.phi_hi)
            for q, out in motion.transitions.items():
                if out.failure:
                    continue
                for r in out.states:
                    if not g.has_edge(q, r):
                        g.add_edge(q, r, cw=[], ccw=[])
                    spans = g.edges[q, r][direction]
                    if spans and abs(spans[-1][1] - lo) < 1e-9:
                        spans[-1][1] = hi
                    else:
                        spans.append([lo, hi])
    return g
