"""The motion library: the half tilts from the start pose and full cw/ccw tilts at a set of
openings that represents every distinct transition map over the device's opening range (the
paper's completeness condition), with each opening's margin.

A full tilt at opening phi starts with one palm horizontal (cw: the left palm, beta = +h;
ccw: the right, beta = -h, h = (pi - phi)/2) and turns the cone until the other palm is
horizontal. Before it the device changes its opening with the horizontal palm kept
horizontal. Transition maps are piecewise constant in phi; the library samples them on a grid
and bisects the changes down to `resolution` (with friction, each changing state on its own,
and only the changes that may bound an interval wide enough for a motion), then keeps the
middle of each interval and, as its margin, its half-width less the error of its ends (each
cut in the middle of a last bracket: half of that bracket).

Frictionless, the maps of every opening are array operations (tiltmaps), so the library
samples them far more densely instead: at every `resolution` (or `grid_step` if finer) over
the whole range, which finds every map that holds over an interval at least that wide (a 1
degree grid misses maps that come and go between two of its points), each change located to
within half a step. Each motion's map is then computed again at its opening with the
tracker's exact numbers, and an interval whose map there differs from its samples is split.
With the tracker's fall lag the maps are set-valued; a set of several end states has a code of
its own (`end_sets`), so maps still compare as arrays.
"""
from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from palm_planner import tiltmaps
from palm_planner.errors import PalmInputError
from palm_planner.mechanics import LEFT, RIGHT, half_span
from palm_planner.opening_changes import OpeningChanges
from palm_planner.segments import Pose
from palm_planner.tracking import Outcome, Tracker

CW, CCW = "cw", "ccw"


@dataclass(frozen=True)
class DeviceLimits:
    """What the device allows, in radians and metres."""

    phi_min: float
    phi_max: float
    palm_length: float
    start: Pose

    def __post_init__(self) -> None:
        if not (0.0 < self.phi_min <= self.phi_max < math.pi) or not all(
                math.isfinite(v) for v in (self.phi_min, self.phi_max)):
            raise PalmInputError("opening limits must satisfy 0 < phi_min <= phi_max < 180 degrees")
        if not (math.isfinite(self.palm_length) and self.palm_length > 0):
            raise PalmInputError("palm_length must be a positive number of metres")
        phi, beta = self.start
        if not (math.isfinite(phi) and math.isfinite(beta)) or not self.phi_min <= phi <= self.phi_max \
                or abs(beta) > half_span(phi) + 1e-12:
            raise PalmInputError("the start pose must be a valid pose inside the opening limits")


def tilt_start(direction: str, phi: float) -> Pose:
    return (phi, half_span(phi)) if direction == CW else (phi, -half_span(phi))


def tilt_end(direction: str, phi: float) -> Pose:
    return (phi, -half_span(phi)) if direction == CW else (phi, half_span(phi))


def landing_palm(direction: str) -> int:
    """The palm that is horizontal after a tilt in this direction."""
    return RIGHT if direction == CW else LEFT


@dataclass(frozen=True)
class Motion:
    """One tilt of the library: direction, opening (with the interval of openings that give
    the same transition map) and, for every state that can rest at its start, the outcome."""

    kind: str                 # "half" (from the start pose) or "full"
    direction: str
    phi: float
    phi_lo: float
    phi_hi: float
    transitions: dict[int, Outcome]
    # how far the map's true change may lie inside either end of [phi_lo, phi_hi]: a change is
    # cut in the middle of its last bracket, so half that bracket (0: the ends are openings
    # the map was seen at, as the half tilts' are)
    end_error: float = 0.0

    @cached_property
    def margin(self) -> float:
        """How far the opening may be off before the outcome can change (for certain: the ends'
        error taken off); kept, as the search reads it for every belief it reaches."""
        return max(0.0, min(self.phi - self.phi_lo, self.phi_hi - self.phi) - self.end_error)

    def path_from(self, pose: Pose) -> list[Pose]:
        """Waypoints from the device's current pose: for a full tilt, the change of opening
        with the horizontal palm kept horizontal, then the tilt."""
        end = tilt_end(self.direction, self.phi)
        if self.kind == "half":
            return [pose, end]
        start = tilt_start(self.direction, self.phi)
        return [pose, end] if pose == start else [pose, start, end]


def refused_from(motion: Motion, belief) -> list[int]:
    """The states of a belief a motion must not be made from (it may be made from the belief
    when there are none): those with no outcome, or a failure."""
    return [q for q in belief if motion.transitions.get(q) is None or motion.transitions[q].failure]


FINE_DIVISIONS = 4   # frictionless: changes are bisected down to the sample step / this
# frictionless: up to this many changing brackets are halved through every level in one batch
# (one batch of tilt codes less per level, which is most of a small part's cost); past it, the
# points that bisection would skip (parts whose two ends agree) cost more than a batch does (a
# random 48-gon: 5436 points in one batch took 756 ms, 1812 + 2474 in two 673 ms)
ALL_LEVELS_BRACKETS = 256
MAX_ROUNDS = 4       # times the cuts are redone after a middle's map differed from its samples


def _may_bound_motion(done: list[tuple[float, float]], open_: list[tuple[float, float]], lo: float, hi: float,
                      kept: Callable[[float], bool]) -> list[bool]:
    """For each bracket of `open_`: whether its cut (somewhere inside it) may end an interval
    between cuts that is `kept` (wide enough for a motion), the cuts being one in each
    bracket of `done` and `open_`, and lo and hi. Brackets that overlap form a cluster; the
    cuts inside a cluster narrower than a kept interval bound only narrower ones, and an
    interval between two clusters is narrower than the first bracket end of the one on its
    right less the last bracket start of the one on its left. So a bracket matters when its
    cluster is that wide, or when it may hold the cluster's first cut (it starts before
    every bracket of the cluster ends) and the interval on the left may be kept, or its last
    cut and the interval on the right may. (Halving brackets only narrows these bounds, so
    a bracket that does not matter never comes to.)"""
    brackets = sorted([(a, b, -1) for a, b in done] + [(a, b, i) for i, (a, b) in enumerate(open_)])
    clusters: list[list[tuple[float, float, int]]] = []
    ends: list[float] = []                   # per cluster, the end of its last bracket
    for a, b, i in brackets:
        if clusters and a < ends[-1]:
            clusters[-1].append((a, b, i))
            ends[-1] = max(ends[-1], b)
        else:
            clusters.append([(a, b, i)])
            ends.append(b)
    needed = [False] * len(open_)
    first_end = [min(b for _, b, _ in c) for c in clusters]
    last_start = [max(a for a, _, _ in c) for c in clusters]
    slack = 1e-9       # (so that rounding never takes an interval for narrower than it may be)
    for k, cluster in enumerate(clusters):
        left = kept(first_end[k] - (last_start[k - 1] if k else lo) + slack)
        right = kept((first_end[k + 1] if k + 1 < len(clusters) else hi) - last_start[k] + slack)
        inner = kept(ends[k] - cluster[0][0] + slack)
        for a, b, i in cluster:
            if i >= 0 and (inner or (left and a < first_end[k]) or (right and b > last_start[k])):
                needed[i] = True
    return needed


def _neighbours(seen: Mapping[float, object]) -> list[tuple[float, float]]:
    """Consecutive pairs of the openings a state's outcome is known at."""
    ps = sorted(seen)
    return list(zip(ps[:-1], ps[1:]))


def _merge_samples(phis: np.ndarray, codes: np.ndarray, new_phis: np.ndarray, new_codes: np.ndarray):
    """Samples (openings, map codes) with more of them, in order of opening."""
    phis = np.concatenate([phis, new_phis])
    codes = np.concatenate([codes, new_codes])
    order = np.argsort(phis, kind="stable")
    return phis[order], codes[order]


def _halvings(a: np.ndarray, b: np.ndarray, fine: float) -> np.ndarray:
    """The midpoints bisection would put into each bracket (a, b) until its parts are no wider
    than `fine`, every level at once: the same numbers (each the mean of its two neighbours)."""
    out = []
    ends = np.stack([a, b], axis=1)          # per bracket: its points so far, in order
    while True:
        ends = ends[ends[:, 1] - ends[:, 0] > fine * (1.0 + 1e-9)]     # its parts are still wide
        if not len(ends):
            break
        mid = 0.5 * (ends[:, :-1] + ends[:, 1:])
        out.append(mid.ravel())
        both = np.empty((len(ends), 2 * ends.shape[1] - 1))
        both[:, 0::2], both[:, 1::2] = ends, mid
        ends = both
    return np.concatenate(out) if out else a[:0]


class MotionLibrary:
    """Every motion the search may use, for one part, device and friction range."""

    def __init__(self, tracker: Tracker, limits: DeviceLimits, resolution: float = math.radians(0.05),
                 grid_step: float = math.radians(1.0), min_margin: float = 0.0, defer_blocked: bool = False):
        self.tracker = tracker
        self.limits = limits
        self.resolution = resolution
        self.grid_step = grid_step
        # with friction, full tilts are sampled on a grid and every change seen is bisected, so
        # a map is found wherever its interval is at least one grid step wide. A motion is kept
        # when its margin, each end of its interval located to half the resolution and that
        # taken off, is at least min_margin: its map holds over at least 2 min_margin, so a
        # grid of 2 min_margin - resolution samples every map the library may keep
        self.full_grid_step = (max(resolution, min(grid_step, 2.0 * min_margin - resolution)) if min_margin > 0.0
                               else grid_step)
        # full tilts whose opening is closer than this to a map change are left out: next to a
        # critical opening the simulated part disagreed with the model (the rectangle's ccw
        # 20.625, margin 0.047 deg, failed 48 trials); the half tilts start where the device is
        self.min_margin = min_margin
        # per direction, the intervals of openings left out for that (too narrow)
        self.narrow: dict[str, list[tuple[float, float]]] = {CW: [], CCW: []}
        self.opening_changes = OpeningChanges(tracker, limits.phi_min, limits.phi_max)
        start = limits.start
        self.initial_states = tracker.restable(start)
        self._outcomes: dict[int, Outcome] = {}     # shared Outcome values of frictionless maps
        # with a fall lag, the end sets of several states that frictionless map codes stand for
        # (code n_states + index; tiltmaps.chain_sets)
        self.end_sets: list[frozenset[int]] = []
        # per direction, the intervals of openings between two map changes closer than the
        # resolution: not resolved, so no motion there (the full motions and these tile the range)
        self.unresolved: dict[str, list[tuple[float, float]]] = {CW: [], CCW: []}
        if tracker.friction.frictionless:
            # frictionless: also the maps as arrays (tiltmaps codes, one row per motion, in the
            # order of `half` and `full[d]`) and the reach of every state at the motions' openings
            self.motion_reach: dict[float, np.ndarray] = {}
            self.codes: dict = {}
            self.half = self._frictionless_half_motions()
        else:
            self.half = [self._half_motion(d) for d in (CW, CCW)]
        # with defer_blocked, no full tilts when no plan from the unknown initial state can
        # start (every plan begins with a half tilt): the planner builds them only for an
        # initial belief a half tilt is allowed from (random 12- to 48-gons at [0, 0.2] spent
        # 5-116 s on a library no plan could use before jams near flush counted as rests)
        self.full_deferred = defer_blocked and all(refused_from(m, self.initial_states) for m in self.half)
        if self.full_deferred:
            self.full: dict[str, list[Motion]] = {CW: [], CCW: []}
        elif tracker.friction.frictionless:
            self.full = self._frictionless_full_motions()
        else:
            self.full = {d: self._critical_motions(d) for d in (CW, CCW)}

    def half_map(self, direction: str, phi: float) -> dict[int, Outcome]:
        """Outcome of the half tilt from the start tilt at opening phi (the start opening, or
        one a miscalibrated device might have instead)."""
        a = (phi, self.limits.start[1])
        return {q: self.tracker.track(q, [a, tilt_end(direction, phi)]) for q in self.tracker.restable(a)}

    def _half_motion(self, direction: str) -> Motion:
        phi = self.limits.start[0]
        here = self.half_map(direction, phi)
        lo = self._extent(lambda p: self.half_map(direction, p), phi, here, self.limits.phi_min)
        hi = self._extent(lambda p: self.half_map(direction, p), phi, here, self.limits.phi_max)
        return Motion("half", direction, phi, lo, hi, here)

    def _extent(self, transition_map, phi: float, here: dict, limit: float) -> float:
        """How far from phi towards `limit` the map stays `here` (to the resolution)."""
        step = math.copysign(self.grid_step, limit - phi)
        inside = phi
        while inside != limit:
            probe = limit if abs(limit - inside) <= abs(step) else inside + step
            if abs(self.limits.start[1]) > half_span(probe):
                return inside
            if transition_map(probe) != here:
                outside = probe
                while abs(outside - inside) > self.resolution:
                    mid = 0.5 * (inside + outside)
                    inside, outside = (mid, outside) if transition_map(mid) == here else (inside, mid)
                return inside
            inside = probe
        return inside

    def tilt_map(self, direction: str, phi: float) -> dict[int, Outcome]:
        """Outcome of a full tilt at opening phi from every state that can rest at its start."""
        a, b = tilt_start(direction, phi), tilt_end(direction, phi)
        return {q: self.tracker.track(q, [a, b]) for q in self.tracker.restable(a)}

    def _critical_motions(self, direction: str) -> list[Motion]:
        """Motions for the intervals of openings between map changes (the general tracker).

        Full maps are sampled on the grid. Where a state's outcome differs at two neighbouring
        openings it is known at, it is bisected on its own (the other states need not be
        tracked at the midpoints), down to the resolution where the change may bound a motion
        (`_state_changes`), and the change is cut in the middle of its last bracket. Each
        interval's map is the full map at its middle; where a state's outcome there differs
        from its outcome at an opening it is known at inside the interval, the middle is a
        sample like the others and the cuts are redone."""
        lo, hi = self.limits.phi_min, self.limits.phi_max
        if hi - lo <= self.resolution:
            mid = 0.5 * (lo + hi)
            return [Motion("full", direction, mid, lo, hi, self.tilt_map(direction, mid))]
        n = max(1, math.ceil((hi - lo) / self.full_grid_step))
        grid = [lo + (hi - lo) * k / n for k in range(n + 1)]
        # per state: opening -> its outcome there (None: it cannot rest at the tilt's start)
        known: list[dict[float, Outcome | None]] = [{} for _ in range(self.tracker.mech.n_states)]
        maps: dict[float, dict[int, Outcome]] = {}

        def full_map(phi: float) -> dict[int, Outcome]:
            if phi not in maps:
                maps[phi] = self.tilt_map(direction, phi)
                for q, seen in enumerate(known):
                    seen[phi] = maps[phi].get(q)
            return maps[phi]

        error = 0.5 * self.resolution        # each cut: the middle of a bracket no wider than this
        self.tracker.prepare(grid)
        for p in grid:
            full_map(p)
        for _ in range(MAX_ROUNDS):
            changing = [(q, p0, p1) for q, seen in enumerate(known) for p0, p1 in _neighbours(seen)
                        if seen[p0] != seen[p1]]
            cuts = {lo, hi} | {0.5 * (a + b) for a, b in self._state_changes(direction, changing, known, error)}
            ends = sorted(cuts)
            intervals = list(zip(ends[:-1], ends[1:]))
            kept = [(a, b) for a, b in intervals if self._kept(b - a, error)]
            self.tracker.prepare([0.5 * (a + b) for a, b in kept])
            consistent = True
            # each state's known openings in order, to find those inside an interval by bisection
            # (a scan of all of them per interval was quadratic in the grid)
            order = [sorted(seen) for seen in known]
            for a, b in kept:
                here = full_map(0.5 * (a + b))
                consistent &= all(seen[p] == here.get(q) for q, (seen, ps) in enumerate(zip(known, order))
                                  for p in ps[bisect.bisect_right(ps, a):bisect.bisect_left(ps, b)])
            if consistent:
                break
        # changes closer together than the resolution (each cut is only known to half of it):
        # the map between is not resolved and may not exist, e.g. at an opening where the part
        # balances on a vertex (a square at 45 degrees), and a device cannot aim at it; the
        # simulator disagreed with half of such motions. (Cuts that bound no motion are not
        # located to the resolution, `_state_changes`: around them the intervals count as
        # unresolved or narrow by where those cuts lie.)
        self.unresolved[direction] = [(a, b) for a, b in intervals if b - a < self.resolution]
        self.narrow[direction] = [(a, b) for a, b in intervals if (a, b) not in kept and b - a >= self.resolution]
        return [Motion("full", direction, 0.5 * (a + b), a, b, maps[0.5 * (a + b)], error) for a, b in kept]

    def _kept(self, width: float, error: float) -> bool:
        """Whether an interval of openings this wide, its ends each known to `error`, gives a
        motion: resolved, and a margin of at least min_margin."""
        return width >= self.resolution and 0.5 * width - error >= self.min_margin

    def _state_changes(self, direction: str, changing: list[tuple[int, float, float]],
                       known: list[dict[float, Outcome | None]], error: float) -> list[tuple[float, float]]:
        """The last brackets of the openings in (p0, p1) where state q's outcome changes, for
        every (q, p0, p1) of `changing`, found by bisection; every outcome found goes in
        `known[q]`. All brackets are halved together, so each round's new openings get their
        regions in one step (Tracker.prepare). A bracket is halved down to the resolution
        where its cut may end an interval that could give a motion (`_may_bound_motion`);
        elsewhere it stops as it is (a random 24-gon at [0, 0.2] has 12 states changing
        between neighbouring grid openings on average, and of its 2536 intervals 13 give
        motions), and its cut bounds intervals that give none either way."""
        last: list[tuple[float, float]] = []
        while changing:
            wide = []
            for q, p0, p1 in changing:
                if p1 - p0 <= self.resolution:
                    last.append((p0, p1))
                else:
                    wide.append((q, p0, p1))
            needed = _may_bound_motion(last, [(p0, p1) for q, p0, p1 in wide], self.limits.phi_min,
                                       self.limits.phi_max, lambda width: self._kept(width, error))
            last += [(p0, p1) for (q, p0, p1), need in zip(wide, needed) if not need]
            wide = [change for change, need in zip(wide, needed) if need]
            self.tracker.prepare([0.5 * (p0 + p1) for q, p0, p1 in wide if 0.5 * (p0 + p1) not in known[q]])
            changing = []
            # bracket by bracket: the states of one bracket are tracked along one tilt (its
            # middle), whose segment keeps the work items their falls share (Tracker._events)
            wide.sort(key=lambda change: (change[1], change[2], change[0]))
            for q, p0, p1 in wide:
                seen, mid = known[q], 0.5 * (p0 + p1)
                if mid not in seen:
                    seen[mid] = self._state_outcome(direction, q, mid)
                changing += [(q, a, b) for a, b in ((p0, mid), (mid, p1)) if seen[a] != seen[b]]
        return last

    def _state_outcome(self, direction: str, q: int, phi: float) -> Outcome | None:
        """One state's entry of tilt_map(direction, phi) (None: it cannot rest at the start)."""
        a = tilt_start(direction, phi)
        if not self.tracker.can_rest(q, a):
            return None
        return self.tracker.track(q, [a, tilt_end(direction, phi)])

    # --- frictionless: maps as arrays over many openings (tiltmaps) ---------------------
    def _sample_step(self) -> float:
        return min(self.grid_step, self.resolution)

    def _codes(self, direction: str, phis: np.ndarray, beta_start: np.ndarray | None = None,
               exact: bool = False) -> np.ndarray:
        """(K, states) frictionless map codes (tiltmaps) of tilts in `direction` at openings
        phis, from beta_start (default: the tilt's start, one palm horizontal) to the end.
        Exact ones (configure's numbers) also keep each opening's reach (`motion_reach`)."""
        mech = self.tracker.mech
        cfg = mech.configure_many(phis) if exact else tiltmaps.fast_configurations(mech, phis)
        if exact:
            self.motion_reach.update(zip(cfg.phi.tolist(), cfg.reach))
        up = direction == CCW
        if beta_start is None:
            h = 0.5 * (math.pi - np.asarray(phis, dtype=float))
            beta_start = -h if up else h
        return tiltmaps.tilt_codes(mech, cfg, up, beta_start, lag=self.tracker.fall_lag, sets=self.end_sets,
                                   tie=self.tracker.pivot_tie)

    def _transitions(self, codes: np.ndarray) -> dict[int, Outcome]:
        out: dict[int, Outcome] = {}
        for q, c in enumerate(codes.tolist()):
            if c == tiltmaps.ABSENT:
                continue
            out[q] = self._outcomes.get(c) or self._outcomes.setdefault(c, self._outcome(c))
        return out

    def _outcome(self, code: int) -> Outcome:
        """The outcome a frictionless map code stands for."""
        n = self.tracker.mech.n_states
        if code == tiltmaps.FAIL:
            return Outcome(frozenset(), tiltmaps.FAIL_REASON)
        return Outcome(frozenset([code]) if code < n else self.end_sets[code - n])

    def _both_codes(self, phis: np.ndarray, exact: bool = False) -> dict[str, np.ndarray]:
        """Map codes of full tilts both ways at openings phis (one batch; `_codes` for both)."""
        mech = self.tracker.mech
        cfg = mech.configure_many(phis) if exact else tiltmaps.fast_configurations(mech, phis)
        if exact:
            self.motion_reach.update(zip(cfg.phi.tolist(), cfg.reach))
        return dict(zip((CW, CCW), tiltmaps.both_tilt_codes(mech, cfg, lag=self.tracker.fall_lag, sets=self.end_sets,
                                                            tie=self.tracker.pivot_tie)))

    def _frictionless_full_motions(self) -> dict[str, list[Motion]]:
        """Motions for the maximal runs of equal sampled maps, both directions at once. Between
        two neighbouring samples whose maps differ, the bracket is halved down to a quarter of the
        sample step, every bracket at once, and every level in one batch too while the brackets
        are few (`_halvings`: each part is sampled, also where a half's two ends agree; else
        level by level), so maps holding over part of a bracket are found too (as the
        grid-and-bisection library found them); a change is cut in the middle of its last
        bracket. Each motion's map is the exact one at its interval's middle; where that differs
        from the run's samples the middle becomes a sample too and the cuts are redone."""
        lo, hi = self.limits.phi_min, self.limits.phi_max
        if hi - lo <= self.resolution:
            mid = 0.5 * (lo + hi)
            self.codes.update(self._both_codes(np.array([mid]), exact=True))
            return {d: [Motion("full", d, mid, lo, hi, self._transitions(self.codes[d][0]))] for d in (CW, CCW)}
        n = max(1, math.ceil((hi - lo) / self._sample_step() - 1e-9))
        grid = lo + (hi - lo) * np.arange(n + 1) / n
        first = self._both_codes(grid)
        samples = {d: (grid, first[d]) for d in (CW, CCW)}
        fine = self._sample_step() / FINE_DIVISIONS
        for r in range(MAX_ROUNDS):
            for _ in range(64):
                brackets = {}
                for d, (phis, codes) in samples.items():
                    change = np.flatnonzero((codes[1:] != codes[:-1]).any(axis=1))
                    wide = change[phis[change + 1] - phis[change] > fine * (1.0 + 1e-9)]
                    brackets[d] = (phis[wide], phis[wide + 1])
                every_level = sum(len(a) for a, _ in brackets.values()) <= ALL_LEVELS_BRACKETS
                mids = {d: _halvings(a, b, fine) if every_level else 0.5 * (a + b) for d, (a, b) in brackets.items()}
                if not any(len(v) for v in mids.values()):
                    break
                self._sample_more(samples, mids, exact=False)
            intervals, middles = {}, {}
            for d, (phis, codes) in samples.items():
                change = np.flatnonzero((codes[1:] != codes[:-1]).any(axis=1))
                cuts = np.concatenate([[lo], 0.5 * (phis[change] + phis[change + 1]), [hi]])
                intervals[d] = (cuts[:-1], cuts[1:], np.concatenate([[0], change + 1]))
                middles[d] = 0.5 * (cuts[:-1] + cuts[1:])
            exact = self._codes_at(middles, exact=True)
            wrong = {d: np.flatnonzero((exact[d] != samples[d][1][intervals[d][2]]).any(axis=1)) for d in samples}
            if not any(len(w) for w in wrong.values()) or r == MAX_ROUNDS - 1:
                break
            for d in samples:
                samples[d] = _merge_samples(*samples[d], middles[d][wrong[d]], exact[d][wrong[d]])
        out = {}
        for d in (CW, CCW):
            a, b, _ = intervals[d]
            # as in `_critical_motions`: no motion between two changes closer than the resolution
            keep = b - a >= self.resolution
            self.unresolved[d] = [(float(x), float(y)) for x, y in zip(a[~keep], b[~keep])]
            mid = middles[d]
            wide = np.minimum(mid - a, b - mid) - 0.5 * fine >= self.min_margin
            self.narrow[d] = [(float(x), float(y)) for x, y in zip(a[keep & ~wide], b[keep & ~wide])]
            keep &= wide
            self.codes[d] = exact[d][keep]
            out[d] = [Motion("full", d, float(m_), float(x), float(y), self._transitions(c), 0.5 * fine)
                      for m_, x, y, c in zip(middles[d][keep], a[keep], b[keep], exact[d][keep])]
        return out

    def _codes_at(self, phis: dict[str, np.ndarray], exact: bool) -> dict[str, np.ndarray]:
        """Map codes of each direction at its own openings, from one batch of all of them."""
        union = np.unique(np.concatenate(list(phis.values())))
        both = self._both_codes(union, exact=exact)
        return {d: both[d][np.searchsorted(union, p)] for d, p in phis.items()}

    def _sample_more(self, samples: dict[str, tuple[np.ndarray, np.ndarray]], phis: dict[str, np.ndarray],
                     exact: bool) -> None:
        codes = self._codes_at(phis, exact)
        for d in samples:
            if len(phis[d]):
                samples[d] = _merge_samples(*samples[d], phis[d], codes[d])

    def _frictionless_half_motions(self) -> list[Motion]:
        """The two half tilts, each with `_extent`'s interval found on sampled maps: towards
        each limit, the last probe (every sample step) whose map is the start opening's before
        the first one whose map is not, or where the start tilt is no longer a valid pose.
        Probes go in growing windows, both sides and both directions in one batch."""
        phi, beta = self.limits.start
        mech = self.tracker.mech
        cfg = mech.configure_many([phi])
        self.motion_reach[float(phi)] = cfg.reach[0]
        lag, sets, tie = self.tracker.fall_lag, self.end_sets, self.tracker.pivot_tie
        here = dict(zip((CW, CCW), (c[0] for c in tiltmaps.both_tilt_codes(mech, cfg, [beta], [beta], lag, sets, tie))))
        self.codes["half"] = np.array([here[CW], here[CCW]])
        sides = {s_: math.copysign(self._sample_step(), lim - phi)
                 for s_, lim in (("lo", self.limits.phi_min), ("hi", self.limits.phi_max))}
        limit = {"lo": self.limits.phi_min, "hi": self.limits.phi_max}
        last = {"lo": phi, "hi": phi}                       # last probe generated per side
        inside = {(d, s_): phi for d in (CW, CCW) for s_ in sides}
        open_ = {k: last[k[1]] != limit[k[1]] for k in inside}
        window = 64
        while any(open_.values()):
            probes = []
            owner: list[tuple[str, int | None]] = []     # (side, its probe's index; None: no valid start there)
            for s_, step in sides.items():
                if not any(open_[(d, s_)] for d in (CW, CCW)):
                    continue
                p = last[s_]
                for _ in range(window):
                    if p == limit[s_]:
                        break
                    p = limit[s_] if abs(limit[s_] - p) <= abs(step) else p + step
                    if abs(beta) > half_span(p):          # no longer a valid start pose: stop here
                        owner.append((s_, None))
                        break
                    probes.append(p)
                    owner.append((s_, len(probes) - 1))
                last[s_] = p
            codes = {}
            if probes:
                starts = np.full(len(probes), beta)
                codes = dict(zip((CW, CCW), tiltmaps.both_tilt_codes(
                    mech, tiltmaps.fast_configurations(mech, probes), starts, starts, lag, sets, tie)))
            for d in (CW, CCW):
                for s_, k in owner:
                    if not open_[(d, s_)]:
                        continue
                    if k is None or not np.array_equal(codes[d][k], here[d]):
                        open_[(d, s_)] = False
                    else:
                        inside[(d, s_)] = probes[k]
            for key in open_:
                if last[key[1]] == limit[key[1]] and open_[key]:
                    open_[key] = False
            window *= 4
        return [Motion("half", d, phi, inside[(d, "lo")], inside[(d, "hi")], self._transitions(here[d]))
                for d in (CW, CCW)]

    def opening_change(self, q: int, side: int, phi_from: float, phi_to: float,
                       deadline: float = math.inf) -> Outcome:
        """Outcome of changing the opening with palm `side` kept horizontal (opening_changes);
        OutOfTime once time.monotonic() passes `deadline`."""
        return self.opening_changes.change(q, side, phi_from, phi_to, deadline)

    def opening_change_masks(self, q: int, side: int, phi_from: float, targets: list[float],
                             bands: list[tuple[float, float]], deadline: float = math.inf) -> list[int | None]:
        """`opening_change` from phi_from to each of `targets` (phi_from itself: none) at once, as
        bitmasks of the states the part may end in (None: the change must not be made), each
        also for a change to the grid openings of its band (OpeningChanges.changes_from)."""
        return [None if isinstance(out, Outcome) else out
                for out in self.opening_changes.changes_from(q, side, phi_from, targets, deadline, bands)]
