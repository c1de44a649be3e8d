"""Segments of a device path as the tracker's event loop meets them: a pure tilt (the opening
fixed), where regions are beta intervals and every event is in closed form, and a change of
opening, where events are found by sign changes on a grid of openings and bisection. Both
answer the same questions of one state (where it is held, left, rolled or pushed), so the
event loop (tracking) is the same for either."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, cast

import numpy as np

from palm_planner.mechanics import COINCIDENT_TOL, LEFT, RIGHT, clip_interval, palm_elevation

if TYPE_CHECKING:
    from palm_planner.friction import Roll
    from palm_planner.tracking import Tracker, _ItemStep

Pose = tuple[float, float]   # (phi, beta), radians
SAMPLE_STEP = math.radians(0.25)   # sign-change search step along segments whose opening varies
# rad: a palm this close to horizontal is kept horizontal by a change of opening (the push of
# a closing palm). A plan file's poses are rounded to 1e-6 deg, the tilt towards zero, which
# leaves such a palm up to 2e-8 rad above horizontal: read back, its changes are the planner's
HORIZONTAL_TOL = 1e-7


class FixedOpening:
    """A pure tilt: regions are fixed beta intervals, so every event is in closed form."""

    closed_end = True     # `exit` is the last tilt its region holds the state at
    rests_jammed = True   # a jam that holds to the end leaves the part resting there

    def __init__(self, tracker: Tracker, a: Pose, b: Pose):
        self.tracker = tracker
        self.phi = a[0]
        self.beta_a, self.beta_b = a[1], b[1]
        self.span = b[1] - a[1]
        self.ahead = float(np.sign(self.span))    # the sense beta moves in, for the fall's twin rule
        self.steps: dict[tuple[int, float, float, float], _ItemStep] = {}   # work item -> what it leads to
        self.reg = tracker.regions(self.phi)
        self._intervals: dict[tuple[int, int], tuple[float, float]] = {}
        self._spans: dict[tuple[int, float, float], list[tuple[float, float, float]]] = {}
        self._cuts: dict[int, list[float]] = {}

    def pose(self, u: float) -> Pose:
        return self.phi, self.beta_a + u * self.span

    def _u(self, beta: float) -> float:
        if self.span == 0.0:
            return math.inf if beta >= self.beta_a else -math.inf
        return (beta - self.beta_a) / self.span

    def interval(self, level: int, q: int) -> tuple[float, float]:
        out = self._intervals.get((level, q))
        if out is None:
            lo, hi = self.reg.rows.lo[level][q], self.reg.rows.hi[level][q]
            if math.isnan(lo):
                out = math.nan, math.nan
            elif self.span == 0.0:
                # a segment of no length: the closed region holds the part there or not at all
                # (by `_u` alone a region starting right at the pose would not hold it)
                out = (-math.inf, math.inf) if lo <= self.beta_a <= hi else (math.inf, math.inf)
            else:
                ua, ub = self._end_u(lo), self._end_u(hi)
                out = (ua, ub) if ua <= ub else (ub, ua)
            self._intervals[(level, q)] = out
        return out

    def _end_u(self, beta: float) -> float:
        """`_u` of a region end, on the side of the tilt's ends that beta is on: a tilt a hair
        past a region's end (a square at 90 deg tilted from -45 deg to 5.9e-59 past the end at
        0) would otherwise round it onto u = 1, and the part be held at the end pose where its
        region (and is_stable) does not hold it."""
        u = self._u(beta)
        into = (beta - self.beta_a) * self.span           # > 0: past the start, into the tilt
        left = (self.beta_b - beta) * self.span           # > 0: before the end
        if into > 0.0 and u <= 0.0:
            u = math.nextafter(0.0, 1.0)
        elif into < 0.0 and u >= 0.0:
            u = -math.nextafter(0.0, 1.0)
        if left > 0.0 and u >= 1.0:
            u = math.nextafter(1.0, 0.0)
        elif left < 0.0 and u <= 1.0:
            u = math.nextafter(1.0, 2.0)
        return u

    def held_over(self, level: int, q: int, ua: float, ub: float) -> bool:
        lo, hi = self.interval(level, q)
        return lo <= ua + 1e-12 and ub <= hi + 1e-12

    def exit(self, level: int, q: int, u: float) -> float:
        return self.interval(level, q)[1]

    def exit_from(self, q: int, ua: float, ub: float, x_hi: float) -> float:
        """Where q, entered over [ua, ub], may first be left as the tilt goes on (x_hi: where
        the largest friction lets it go). The part is in q only where the friction at hand
        holds it (it rests there, or it landed there, which only a friction that holds it there
        lets it do), and that friction keeps it to the end of its region, which lies between
        the ends of the levels' regions around it (regions grow with friction). So q is left
        past the end of the region of the level below the lowest one that holds it somewhere
        in the entry. Where that region lies beyond the entry (it holds q again further on, as
        on a palm turning towards horizontal), the tilt between is no exit: falls from there
        would add states that no friction of the range gives. (Level 0 holding q: its own
        region's end, as where it holds q over the whole entry.)"""
        first = next((k for k in range(len(self.reg.levels)) if self._meets(k, q, ua, ub)), 0)
        below = self.interval(max(first - 1, 0), q)[1]
        return min(ua if math.isnan(below) else max(ua, below), x_hi)    # (nan: an empty region)

    def _meets(self, level: int, q: int, ua: float, ub: float) -> bool:
        """Whether the level's held region holds q somewhere in [ua, ub] (as held_over, to 1e-12)."""
        lo, hi = self.interval(level, q)
        return lo <= ub + 1e-12 and ua <= hi + 1e-12

    def friction_to_hold(self, q: int, u: float) -> float:
        return self.reg.friction_to_hold(q, self.pose(u)[1])

    def release(self, lo: float, hi: float, u: float) -> float:
        """Where a jam that holds over beta in [lo, hi] lets go as the tilt goes on (the
        jammed part is rigid in the cone frame); beyond 1 if it holds to the end. A jam
        that holds at one tilt alone (lo = hi, which clip_interval calls empty) lets go just
        past it: taken as empty, nan would drop the part's fall there and every state after."""
        clipped = clip_interval(lo, hi, self.phi)
        if clipped[0] == clipped[0]:
            lo, hi = clipped
        return max(self._u(lo), self._u(hi)) + 1e-9

    def off_palm(self, q: int, u: float) -> str | None:
        if self.reg.cfg.reach[q] > self.tracker.mech.palm_length:
            return "a contact would leave the palm"
        return None

    def roll(self, q: int, u_from: float) -> float:
        return _roll_u(self.tracker, q, (self.phi, self.beta_a), (self.phi, self.beta_b), u_from)

    def push_tips(self, q: int, u_from: float, u_to: float) -> list[tuple[float, int, bool]]:
        """The opening does not change: no palm pushes the part."""
        return []

    def exit_spans(self, q: int, entry: float, x_lo: float, x_hi: float) -> list[tuple[float, float, float]]:
        """Stretches of the tilt over which q may be left, each with the friction up to which
        q may be left by its far end (`_leaving_friction`): cut where q's held region ends at
        each friction level and where its pivot changes (exact events: nothing is stepped
        past, so `entry` plays no part)."""
        key = (q, x_lo, x_hi)
        if key not in self._spans:
            self._spans[key] = self._exit_spans(q, x_lo, x_hi)
        return self._spans[key]

    def _exit_spans(self, q: int, x_lo: float, x_hi: float) -> list[tuple[float, float, float]]:
        top = min(x_hi, 1.0)
        cuts = {x_lo, top}
        for u in self._cut_candidates(q):
            if x_lo < u < top:
                cuts.add(u)
        pts = sorted(cuts)
        if len(pts) == 1:
            return [(pts[0], pts[0], self._leaving_friction(q, pts[0]))]
        return [(u0, u1, self._leaving_friction(q, u1)) for u0, u1 in zip(pts[:-1], pts[1:])]

    def _leaving_friction(self, q: int, u: float) -> float:
        """The friction up to which q may be left by the time the tilt reaches u: the largest
        level whose held region ends right there, where some do (the regions of several levels
        end together where what ends them does not depend on friction, and every one of those
        levels leaves q there), else the smallest level that still holds q at u (the frictions
        below it have let q go before)."""
        mu = self.friction_to_hold(q, u)
        for level_mu, end in zip(self.reg.levels, self._cut_candidates(q)):
            if end == u and level_mu > mu:
                mu = level_mu
        return mu

    def _cut_candidates(self, q: int) -> list[float]:
        """Where along the tilt q's held region ends at each friction level, and where its
        pivot changes (the two zeros of m0 - m1 = R cos(beta - c), at c +- pi/2), kept."""
        out = self._cuts.get(q)
        if out is None:
            out = [self.interval(level, q)[1] for level in range(len(self.reg.levels))]
            diff = self.reg.cfg.margin_coef[q][0] - self.reg.cfg.margin_coef[q][1]
            c = math.atan2(diff[0], diff[1])
            out += [self._u(beta) for beta in (c - 0.5 * math.pi, c + 0.5 * math.pi)]
            self._cuts[q] = out
        return out

    def u_range(self, lo: float, hi: float, u0: float, u1: float) -> tuple[float, float]:
        a, b = self._u(lo), self._u(hi)
        if b < a:
            a, b = b, a
        return max(a, u0), min(b, u1)

    def late(self, u: float) -> float:
        """Where the tilt is fall_lag after u (at most its end)."""
        return u if self.span == 0.0 else min(1.0, u + self.tracker.fall_lag / abs(self.span))


class VaryingOpening:
    """A segment along which the opening changes: events by sign change and bisection."""

    closed_end = False    # `exit` is where the state is first not held (bisected)
    rests_jammed = False  # a jam while the cone closes is pressed on, which the model does not follow

    def __init__(self, tracker: Tracker, a: Pose, b: Pose):
        self.tracker = tracker
        self.a, self.b = a, b
        # the fall is taken just past the exit, so the state left no longer holds: the twin
        # rule takes either sense
        self.ahead = 0.0
        self.steps: dict[tuple[int, float, float, float], _ItemStep] = {}   # work item -> what it leads to
        # sample on a global grid of openings so the per-opening cache is shared
        lo, hi = sorted((a[0], b[0]))
        us = [(k * SAMPLE_STEP - a[0]) / (b[0] - a[0])
              for k in range(math.ceil(lo / SAMPLE_STEP), math.floor(hi / SAMPLE_STEP) + 1)]
        self.samples = sorted({0.0, 1.0, *[u for u in us if 0.0 < u < 1.0]})
        self._exits: dict[tuple[int, int, float], float] = {}
        # the palm kept horizontal while the cone closes, whose states the other palm pushes
        self.pushed = next((p for p in (LEFT, RIGHT) if b[0] < a[0]
                            and all(abs(palm_elevation(*x, p)) <= HORIZONTAL_TOL for x in (a, b))), None)

    def pose(self, u: float) -> Pose:
        return (self.a[0] + u * (self.b[0] - self.a[0]), self.a[1] + u * (self.b[1] - self.a[1]))

    def _held(self, level: int, q: int, u: float) -> bool:
        phi, beta = self.pose(u)
        return self.tracker.regions(phi).held(level, q, beta)

    def _held_many(self, level: int, q: int, us: np.ndarray) -> np.ndarray:
        return self.tracker.held_at(level, q, self.a[0] + us * (self.b[0] - self.a[0]),
                                    self.a[1] + us * (self.b[1] - self.a[1]))

    def held_over(self, level: int, q: int, ua: float, ub: float) -> bool:
        return self._held(level, q, ua) and self._held(level, q, ub)

    def exit_from(self, q: int, ua: float, ub: float, x_hi: float) -> float:
        """Where q, entered over [ua, ub], may first be left along the segment: at the smallest
        friction's exit if it holds q over the whole entry, else from the entry on (exits are
        sampled, and a sample where the smallest friction holds q is none: `exit_spans`)."""
        if self.held_over(0, q, ua, ub):
            return min(max(ua, self.exit(0, q, ua)), x_hi)
        return min(ua, x_hi)

    def exit(self, level: int, q: int, u: float) -> float:
        key = (level, q, u)
        if key not in self._exits:
            self._exits[key] = self._first_false(lambda v: self._held(level, q, v), u,
                                                 lambda us: self._held_many(level, q, us))
        return self._exits[key]

    def friction_to_hold(self, q: int, u: float) -> float:
        phi, beta = self.pose(u)
        return self.tracker.regions(phi).friction_to_hold(q, beta)

    def _first_false(self, pred, u: float, pred_many) -> float:
        """The first u' > u where `pred` fails: the first failing sample, then EXIT_HALVINGS
        halvings of the bracket before it. The halvings go BISECTION_DEPTH at a time:
        `pred_many` is asked at every midpoint those halvings could visit (the same floats),
        then the path is followed, so the answer is the one-by-one bisection's, from a few
        vectorised steps."""
        prev = u
        for s in self.samples:
            if s <= u:
                continue
            if not pred(s):
                lo, hi = prev, s
                for depth in _bisection_rounds(EXIT_HALVINGS):
                    points: list[float] = []
                    _midpoints(lo, hi, depth, points)
                    value = dict(zip(points, pred_many(np.array(points)).tolist()))
                    for _ in range(depth):
                        mid = 0.5 * (lo + hi)
                        lo, hi = (mid, hi) if value[mid] else (lo, mid)
                return hi
            prev = s
        return math.inf

    def off_palm(self, q: int, u: float) -> str | None:
        limit = self.tracker.mech.palm_length
        u_out = self._first_false(
            lambda v: self.tracker.regions(self.pose(v)[0]).cfg.reach[q] <= limit, u,
            lambda us: self.tracker.reach_at(q, self.a[0] + us * (self.b[0] - self.a[0])) <= limit)
        # (where no contact ever leaves the palm, no need to find where q is left)
        if u_out <= 1.0 and u_out <= self.exit(-1, q, u):
            return "a contact would leave the palm"
        return None

    def roll(self, q: int, u_from: float) -> float:
        return _roll_u(self.tracker, q, self.a, self.b, u_from)

    def push_tips(self, q: int, u_from: float, u_to: float) -> list[tuple[float, int, bool]]:
        """Where closing the cone onto q, its palm kept horizontal, may tip it (`Regions.push`),
        at the segment's sample points in [u_from, u_to], in order: (u, sense, whether every
        friction level of the range tips it there)."""
        if self.pushed is None or q // self.tracker.mech.m != self.pushed:
            return []
        out = []
        for u in self.samples:
            if u_from <= u <= u_to:
                levels = self.tracker.regions(self.pose(u)[0]).push[q]
                out += [(u, sense, all(levels)) for sense in sorted(set(levels) - {0})]
        return out

    def exit_spans(self, q: int, entry: float, x_lo: float, x_hi: float) -> list[tuple[float, float, float]]:
        """Exits sampled at the segment's sample points (and the ends of the exit range). The
        fall is taken a hair (1e-10 rad of opening) past each exit: an exit is often where the
        contact on the other palm switches vertex, i.e. where another state's orientation
        crosses q's, and there that state's region jumps; just past it is what the part meets.
        Where q was entered (`entry`, already past the exit that led into it) it is left at
        that very pose: falls that lead back to a state at one pose (friction makes both
        directions possible) then meet it at the pose it was visited at, once, instead of a
        hair further each time, creeping along the segment. A sample where the smallest friction
        of the range holds q again (its region can come back as the opening changes) is no exit:
        every friction holds it there."""
        top = min(x_hi, 1.0)
        pts = sorted({x_lo, top, *[u for u in self.samples if x_lo < u < top]})
        nudge = COINCIDENT_TOL / 10.0 / max(abs(self.b[0] - self.a[0]), 1e-300)
        spans = []
        for u in pts:
            # (the exit at x_hi is one at every friction: the regions of all levels may end
            # there together, and the smallest's a rounding later)
            if u >= x_hi or not self._held(0, q, u):
                v = u if u == entry else min(u + nudge, 1.0)
                spans.append((v, v, self.friction_to_hold(q, u)))
        return spans

    def u_range(self, lo: float, hi: float, u0: float, u1: float) -> tuple[float, float]:
        return u0, u1

    def late(self, u: float) -> float:
        """Falls while the opening changes are taken at their exit (no fall lag)."""
        return u

    def release(self, lo: float, hi: float, u: float) -> float:
        """Where a jam found at u lets go. While the cone opens, the turning palm moves away
        from the part, so the jam lets go at once and the fall goes on from that very pose
        (at u itself: at a pose a hair further every jam sample lies a hair elsewhere, so the
        fall there may meet the jam it left again, and again, creeping along the segment);
        while it closes, the palm presses on the jammed part, which this model does not
        follow: taken as holding to the end (the motion is then not used from this state)."""
        if self.b[0] > self.a[0]:
            return u
        return math.inf


BISECTION_DEPTH = 6   # halvings per vectorised step of VaryingOpening._first_false (63 poses)
# halvings of a bracket of at most one sample step (0.25 deg): to within 4e-12 rad of opening,
# well inside the 1e-10 rad past an exit that its fall is taken at (`exit_spans`), in five
# vectorised steps (42 halvings, to the last bits, took seven)
EXIT_HALVINGS = 30


def _bisection_rounds(steps: int) -> list[int]:
    return [BISECTION_DEPTH] * (steps // BISECTION_DEPTH) + ([steps % BISECTION_DEPTH] if steps % BISECTION_DEPTH else [])


def _midpoints(lo: float, hi: float, depth: int, out: list[float]) -> None:
    """Every midpoint `depth` halvings of [lo, hi] may visit, computed as bisection does."""
    if depth:
        mid = 0.5 * (lo + hi)
        out.append(mid)
        _midpoints(lo, mid, depth - 1, out)
        _midpoints(mid, hi, depth - 1, out)


def _roll_u(tracker: Tracker, q: int, a: Pose, b: Pose, u_from: float) -> float:
    """First u >= u_from where q's palm, rising under the part, is steep enough for q to roll
    (elevations are linear along a segment); a palm that is not rising rolls nothing."""
    palm = q // tracker.mech.m
    target = cast("Roll", tracker.rolls[q]).elevation     # (asked only where q's roll kind is not "none")
    ea, eb = palm_elevation(*a, palm), palm_elevation(*b, palm)
    if eb <= ea:
        return math.inf
    e_from = ea + u_from * (eb - ea)
    if e_from >= target:
        return u_from
    u = (target - ea) / (eb - ea)
    return u if u <= 1.0 else math.inf
