"""Event-driven, set-valued tracking of a part's state along a device path.

A path is a list of poses joined by straight segments in (phi, beta). Along a segment the
part stays in its state while the state is held, leaves where it no longer is (a pose that
depends on the friction coefficient), falls at that pose to the next minimum of U (the motion
is slow compared with the fall), and may be held again on the way. Events are found exactly:
in closed form when the opening is fixed (regions are beta intervals, palm elevations are
linear along a segment), by bisection on sign changes otherwise. With friction the exit pose
ranges over an interval; it is cut where any state's region boundary lies, so every distinct
outcome is visited. With mu_max = 0 every step is deterministic: the frictionless model.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from palm_planner.friction import FrictionRange, feasible_reactions, held_regions, roll_of, roll_possibility
from palm_planner.mechanics import ConeMechanics, Configuration, clip_to_limits, half_span, palm_normals

Pose = tuple[float, float]   # (phi, beta), radians
SAMPLE_STEP = math.radians(0.25)   # sign-change search step along segments whose opening varies
MAX_EVENTS = 20000


@dataclass(frozen=True)
class Outcome:
    """Every state a part may end in after a motion, or why the motion must not be used from
    this start (`failure`: the part may leave the palms or end wedged)."""

    states: frozenset[int]
    failure: str | None = None


FRICTION_LEVEL_STEP = 0.05   # friction levels between mu_min and mu_max are this far apart at most


@dataclass(frozen=True)
class Regions:
    """Held regions (beta intervals) of every state at one opening: frictionless (`zero`) and
    at friction levels spanning the range (`levels[0]` = mu_min ... `levels[-1]` = mu_max).
    Friction at which a state is left is rounded up to the next level: conservative."""

    cfg: Configuration
    zero: tuple[np.ndarray, np.ndarray]
    levels: tuple[float, ...]
    lo: np.ndarray     # (levels, 2m)
    hi: np.ndarray

    def held(self, level: int, q: int, beta: float) -> bool:
        return bool(self.lo[level, q] <= beta <= self.hi[level, q])   # nan: an empty region

    def held_frictionless(self, q: int, beta: float) -> bool:
        return bool(self.zero[0][q] <= beta <= self.zero[1][q])

    def friction_to_hold(self, q: int, beta: float) -> float:
        """The smallest friction level that holds q at beta (mu_max when none does)."""
        for k, mu in enumerate(self.levels):
            if self.held(k, q, beta):
                return mu
        return self.levels[-1]


@dataclass
class Fall:
    """Outcome of one fall at a fixed pose: possible resting states, possible two-vertex jams
    as (rotation from the start, beta interval they hold over), or why it is not allowed."""

    landings: list[int]
    failure: str | None = None
    jams: list[tuple[float, float, float]] = field(default_factory=list)


class Tracker:
    """Tracks states of one part in one device and friction range."""

    def __init__(self, mech: ConeMechanics, friction: FrictionRange):
        self.mech = mech
        self.friction = friction
        self.rolls = [roll_of(mech, q) for q in range(mech.n_states)]
        self.roll_kind = [roll_possibility(r, friction) for r in self.rolls]
        self.regions = lru_cache(maxsize=65536)(self._regions)

        lo, hi = self.friction.mu_min, self.friction.mu_max
        n = max(1, math.ceil((hi - lo) / FRICTION_LEVEL_STEP - 1e-9))
        self.levels = tuple(lo + (hi - lo) * k / n for k in range(n + 1)) if hi > lo else (lo,)

    def _regions(self, phi: float) -> Regions:
        cfg = self.mech.configure(phi)
        bounds = [(cfg.lo, cfg.hi) if mu == 0 else held_regions(cfg, mu) for mu in self.levels]
        return Regions(cfg, (cfg.lo, cfg.hi), self.levels,
                       np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds]))

    # --- what can rest where -----------------------------------------------------------
    def restable(self, pose: Pose) -> list[int]:
        """States the part can rest in at a pose for some friction in the range."""
        reg = self.regions(pose[0])
        return [q for q in range(self.mech.n_states)
                if reg.held(-1, q, pose[1]) and reg.cfg.reach[q] <= self.mech.palm_length]

    # --- the fall ------------------------------------------------------------------------
    def fall(self, q: int, pose: Pose, direction: int, mu: float, start: float = 0.0) -> Fall:
        """Where a part leaving q at this pose (turned `start` past it already) may come to
        rest, turning in `direction`, for friction up to mu: for certain at a local minimum of
        U (or where the smallest friction in the range holds it); possibly where mu holds it;
        possibly jammed on two vertices on the way."""
        phi, beta = pose
        reg = self.regions(phi)
        strict = self.friction.mu_min > 0
        cap = next((k for k, v in enumerate(reg.levels) if v >= mu - 1e-12), len(reg.levels) - 1)
        result = Fall([])
        previous = start
        for t, delta in self.mech.kinks(q, phi, direction):
            if delta <= start:
                continue
            if mu > 0:
                jam = self._jam(q, pose, direction, previous, delta, mu)
                if jam:
                    result.jams.append(jam)
            previous = delta
            if reg.cfg.reach[t] > self.mech.palm_length:
                result.failure = "a contact would leave the palm"
                return result
            if reg.held_frictionless(t, beta) or (strict and reg.held(0, t, beta)):
                result.landings.append(t)
                return result
            if reg.held(cap, t, beta):
                result.landings.append(t)
        raise RuntimeError("the part found no rest at a valid pose")

    def _jam(self, q: int, pose: Pose, direction: int, start: float, end: float,
             mu: float) -> tuple[float, float, float] | None:
        """First orientation between two kinks of a fall where friction mu can hold the part
        on two vertices (one on each palm), checked at interior points of that stretch, with
        the beta interval over which that jam holds."""
        phi, beta = pose
        offsets = start + np.array([0.1, 0.3, 0.5, 0.7, 0.9]) * (end - start)
        psi = self.mech.configure(phi).psi[q] + direction * offsets
        r, _, jl, jr = self.mech.push_into_cone(psi, phi)
        idx = np.arange(len(psi))
        contacts = np.stack([r[idx, jl], r[idx, jr]], 1)
        n_l, n_r = palm_normals(phi)
        normals = np.broadcast_to(np.array([n_l, n_r]), contacts.shape)
        lo, hi = feasible_reactions(contacts, normals, mu)
        hit = np.nonzero((lo <= beta) & (beta <= hi))[0]
        if not len(hit):
            return None
        k = int(hit[0])
        return float(offsets[k]), float(lo[k]), float(hi[k])

    # --- tracking ------------------------------------------------------------------------
    def track(self, q: int, path: list[Pose]) -> Outcome:
        """Every state the part may end in when it starts in q at path[0] and the device
        follows the path."""
        current = {q}
        for a, b in zip(path[:-1], path[1:]):
            ends: set[int] = set()
            for s in current:
                out = self._track_segment(s, a, b)
                if out.failure:
                    return out
                ends |= out.states
            current = ends
        return Outcome(frozenset(current))

    def _track_segment(self, q: int, a: Pose, b: Pose) -> Outcome:
        seg = _FixedOpening(self, a, b) if a[0] == b[0] else _VaryingOpening(self, a, b)
        ends: set[int] = set()
        seen: set[tuple[int, float, float]] = set()
        work = [(q, 0.0, 0.0)]
        while work:
            t, ua, ub = work.pop()
            key = (t, round(ua, 12), round(ub, 12))
            if key in seen:
                continue
            seen.add(key)
            if len(seen) > MAX_EVENTS:
                return Outcome(frozenset(), "tracking did not settle (too many events)")
            failure = seg.off_palm(t, ua)
            if failure:
                return Outcome(frozenset(), failure)
            held_low = seg.held_over(0, t, ua, ub)
            x_hi = seg.exit(-1, t, ub) if seg.held_over(-1, t, ub, ub) else ub
            x_lo = min(max(ua, seg.exit(0, t, ua)) if held_low else ua, x_hi)
            exits: list[tuple[float, float, float, int, float]] = []   # u, entry lo/hi, sense, mu
            kind = self.roll_kind[t]
            u_roll = seg.roll(t, ua) if kind != "none" else math.inf
            if u_roll <= min(x_hi, 1.0):
                exits.append((u_roll, u_roll, u_roll, self.rolls[t].direction, self.friction.mu_max))
                if kind == "certain":
                    x_hi = u_roll
            if x_hi > 1.0:
                ends.add(t)
            if x_lo <= 1.0 and not (kind == "certain" and x_lo >= u_roll):
                top = min(x_hi, 1.0)
                points = sorted({x_lo, *seg.breakpoints(t, x_lo, top), *([top] if x_hi <= 1.0 else [])})
                # the part leaves at u for the friction that just holds it there
                mus = [seg.friction_to_hold(t, u) for u in points]
                exits += [(u, u, u, 0, mu) for u, mu in zip(points, mus)]
                exits += [(0.5 * (u0 + u1), u0, u1, 0, mu1)
                          for u0, u1, mu1 in zip(points[:-1], points[1:], mus[1:])]
            falls = []
            for u, e0, e1, sense, mu in exits:
                pose = seg.pose(u)
                d = sense or self.mech.pivot_direction(t, pose[0], pose[1])
                falls.append((u, e0, e1, d, mu, 0.0))
            while falls:
                if len(seen) + len(falls) > MAX_EVENTS:
                    return Outcome(frozenset(), "tracking did not settle (too many events)")
                u, e0, e1, d, mu, start = falls.pop()
                result = self.fall(t, seg.pose(u), d, mu, start)
                if result.failure:
                    return Outcome(frozenset(), result.failure)
                for s in result.landings:
                    work.append((s, e0, e1))
                for offset, lo, hi in result.jams:
                    u_release = seg.release(lo, hi, u)
                    if u_release > 1.0:
                        return Outcome(frozenset(), f"may end wedged on two vertices after leaving state {t}")
                    falls.append((u_release, u_release, u_release, d, mu, offset))
        return Outcome(frozenset(ends))


class _FixedOpening:
    """A pure tilt: regions are fixed beta intervals, so every event is in closed form."""

    def __init__(self, tracker: Tracker, a: Pose, b: Pose):
        self.tracker = tracker
        self.phi = a[0]
        self.beta_a, self.beta_b = a[1], b[1]
        self.span = b[1] - a[1]
        self.reg = tracker.regions(self.phi)

    def pose(self, u: float) -> Pose:
        return self.phi, self.beta_a + u * self.span

    def _u(self, beta: float) -> float:
        if self.span == 0.0:
            return math.inf if beta >= self.beta_a else -math.inf
        return (beta - self.beta_a) / self.span

    def interval(self, level: int, q: int) -> tuple[float, float]:
        lo, hi = self.reg.lo[level, q], self.reg.hi[level, q]
        if math.isnan(lo):
            return math.nan, math.nan
        ua, ub = self._u(lo), self._u(hi)
        return (ua, ub) if ua <= ub else (ub, ua)

    def held_over(self, level: int, q: int, ua: float, ub: float) -> bool:
        lo, hi = self.interval(level, q)
        return lo <= ua + 1e-12 and ub <= hi + 1e-12

    def exit(self, level: int, q: int, u: float) -> float:
        return self.interval(level, q)[1]

    def friction_to_hold(self, q: int, u: float) -> float:
        return self.reg.friction_to_hold(q, self.pose(u)[1])

    def release(self, lo: float, hi: float, u: float) -> float:
        """Where a jam that holds over beta in [lo, hi] lets go as the tilt goes on (the
        jammed part is rigid in the cone frame); beyond 1 if it holds to the end."""
        lo, hi = clip_to_limits(np.array([lo]), np.array([hi]), self.phi)
        ua, ub = sorted((self._u(float(lo[0])), self._u(float(hi[0]))))
        return max(u, ub) + 1e-9

    def off_palm(self, q: int, u: float) -> str | None:
        if self.reg.cfg.reach[q] > self.tracker.mech.palm_length:
            return "a contact would leave the palm"
        return None

    def roll(self, q: int, u_from: float) -> float:
        return _roll_u(self.tracker, q, (self.phi, self.beta_a), (self.phi, self.beta_b), u_from)

    def breakpoints(self, q: int, u0: float, u1: float) -> list[float]:
        """Every pose inside (u0, u1) where any region ends or the pivot of q changes."""
        pts = []
        for v in np.concatenate([self.reg.lo.ravel(), self.reg.hi.ravel()]):
            if math.isfinite(v):
                u = self._u(float(v))
                if u0 < u < u1:
                    pts.append(u)
        coef = self.reg.cfg.margin_coef[q]
        diff = coef[0] - coef[1]
        c = math.atan2(diff[0], diff[1])     # m0 - m1 = R cos(beta - c): zero at c +- pi/2
        for beta in (c - 0.5 * math.pi, c + 0.5 * math.pi):
            u = self._u(beta)
            if u0 < u < u1:
                pts.append(u)
        return pts


class _VaryingOpening:
    """A segment along which the opening changes: events by sign change and bisection."""

    def __init__(self, tracker: Tracker, a: Pose, b: Pose):
        self.tracker = tracker
        self.a, self.b = a, b
        # sample on a global grid of openings so the per-opening cache is shared
        lo, hi = sorted((a[0], b[0]))
        grid = np.arange(math.ceil(lo / SAMPLE_STEP), math.floor(hi / SAMPLE_STEP) + 1) * SAMPLE_STEP
        us = (grid - a[0]) / (b[0] - a[0])
        self.samples = sorted({0.0, 1.0, *[float(u) for u in us if 0.0 < u < 1.0]})

    def pose(self, u: float) -> Pose:
        return (self.a[0] + u * (self.b[0] - self.a[0]), self.a[1] + u * (self.b[1] - self.a[1]))

    def _held(self, level: int, q: int, u: float) -> bool:
        phi, beta = self.pose(u)
        return self.tracker.regions(phi).held(level, q, beta)

    def held_over(self, level: int, q: int, ua: float, ub: float) -> bool:
        return self._held(level, q, ua) and self._held(level, q, ub)

    def exit(self, level: int, q: int, u: float) -> float:
        return self._first_false(lambda v: self._held(level, q, v), u)

    def friction_to_hold(self, q: int, u: float) -> float:
        phi, beta = self.pose(u)
        return self.tracker.regions(phi).friction_to_hold(q, beta)

    def _first_false(self, pred, u: float) -> float:
        prev = u
        for s in self.samples:
            if s <= u:
                continue
            if not pred(s):
                lo, hi = prev, s
                for _ in range(42):
                    mid = 0.5 * (lo + hi)
                    lo, hi = (mid, hi) if pred(mid) else (lo, mid)
                return hi
            prev = s
        return math.inf

    def off_palm(self, q: int, u: float) -> str | None:
        limit = self.tracker.mech.palm_length
        u_out = self._first_false(lambda v: self.tracker.regions(self.pose(v)[0]).cfg.reach[q] <= limit, u)
        stay = self.exit(-1, q, u)
        if u_out <= min(stay, 1.0):
            return "a contact would leave the palm"
        return None

    def roll(self, q: int, u_from: float) -> float:
        return _roll_u(self.tracker, q, self.a, self.b, u_from)

    def breakpoints(self, q: int, u0: float, u1: float) -> list[float]:
        return [s for s in self.samples if u0 < s < u1]

    def release(self, lo: float, hi: float, u: float) -> float:
        """A jam while the opening changes is not followed: taken as holding to the end."""
        return math.inf


def _elevation(pose: Pose, palm: int) -> float:
    h = half_span(pose[0])
    return h - pose[1] if palm == 0 else h + pose[1]


def _roll_u(tracker: Tracker, q: int, a: Pose, b: Pose, u_from: float) -> float:
    """First u >= u_from where q's palm, rising under the part, is steep enough for q to roll
    (elevations are linear along a segment); a palm that is not rising rolls nothing."""
    palm = q // tracker.mech.m
    target = tracker.rolls[q].elevation
    ea, eb = _elevation(a, palm), _elevation(b, palm)
    if eb <= ea:
        return math.inf
    e_from = ea + u_from * (eb - ea)
    if e_from >= target:
        return u_from
    u = (target - ea) / (eb - ea)
    return u if u <= 1.0 else math.inf
