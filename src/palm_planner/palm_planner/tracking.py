"""Event-driven, set-valued tracking of a part's state along a device path.

A path is a list of poses joined by straight segments in (phi, beta). Along a segment the
part stays in its state while the state is held, leaves where it no longer is (a pose that
depends on the friction coefficient), falls at that pose to the next minimum of U (the motion
is slow compared with the fall), and may be held again on the way. Events are found exactly:
in closed form when the opening is fixed (regions are beta intervals, palm elevations are
linear along a segment), by bisection on sign changes otherwise. With friction the exit pose
ranges over an interval; it is cut where any state's region boundary lies, so every distinct
outcome is visited. With mu_max = 0 every step is deterministic: the frictionless model.

The held regions of an opening are `regions.Regions`; what one state meets along either kind of
segment, `segments`; the event loop over work items and the falls are here.
"""
from __future__ import annotations

import math
import time
import weakref
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from palm_planner.friction import (FrictionRange, Roll, feasible_reactions, held_regions, held_regions_many,
                                   push_tips, roll_of, roll_possibility)
from palm_planner.mechanics import COINCIDENT_TOL, LEFT, ConeMechanics, Configuration, pivot_senses_of
from palm_planner.regions import (JAM_FRACTIONS, TWO_PI, Regions, at_least_frictionless, jam_problems,
                                  level_regions)
from palm_planner.segments import FixedOpening, Pose, VaryingOpening

MAX_EVENTS = 20000
TOO_MANY_EVENTS = "tracking did not settle (too many events)"
TURNS_BACK = "may find no rest onward and turn back"
MAX_KEPT_FALLS = 200000
MAX_KEPT_REGIONS = 65536
PREPARE_PROBLEMS = 20000   # (opening, level, state) triples per vectorised step of Tracker.prepare
MAX_KEPT_SEGMENTS = 256   # a tilt map's states share one, a belief's states a leg; bisection's are one state each
# a two-vertex rest less than this rotation (rad) from the rest of the state just left lies flush
# in that state (1 deg: as the simulator's observer, sim.yaml flush_tol_deg, sees it)
NEAR_FLUSH = math.radians(1.0)


class OutOfTime(Exception):
    """A computation given a deadline passed it."""


@dataclass(frozen=True)
class Outcome:
    """Every state a part may end in after a motion, or why the motion must not be used from
    this start (`failure`: the part may leave the palms or end wedged)."""

    states: frozenset[int]
    failure: str | None = None


FRICTION_LEVEL_STEP = 0.025   # friction levels between mu_min and mu_max are this far apart at most


@dataclass
class Fall:
    """Outcome of falls at one opening over a range of tilts: each possible resting state with
    the tilts at which the part may land there, possible two-vertex jams as (rotation from the
    start, beta interval they hold over), or why the motion is not allowed."""

    landings: dict[int, tuple[float, float]] = field(default_factory=dict)
    failure: str | None = None
    jams: list[tuple[float, float, float]] = field(default_factory=list)


class Tracker:
    """Tracks states of one part in one device and friction range."""

    def __init__(self, mech: ConeMechanics, friction: FrictionRange, fall_lag: float = 0.0,
                 pivot_tie: float = 0.0):
        self.mech = mech
        self.friction = friction
        # a state left where its two pivots are within this (rad) of a tie may fall either way
        # (mechanics.pivot_gap)
        self.pivot_tie = pivot_tie
        # tilt (rad) the palms may cover between a state's loss and the landing during a pure
        # tilt: the part leaves its balance from rest and takes time to fall while the palms
        # turn on (docs/agreement.md: the simulator's falls at 30 deg/s, 90 % within 13 deg)
        self.fall_lag = fall_lag
        self.rolls = [roll_of(mech, q) for q in range(mech.n_states)]
        self.roll_kind = [roll_possibility(r, friction) for r in self.rolls]
        self._regions_at: dict[float, Regions] = {}
        # falls are pure functions of their arguments, and the same fall comes up again and
        # again (another start state of the same tilt, a leg's end met from either side):
        # about 40 % of the library's and 70 % of the search's are repeats
        self._falls: dict[tuple, Fall] = {}
        self._level_index: dict[float, int] = {}
        self._segments: dict[tuple[Pose, Pose, bool], FixedOpening | VaryingOpening] = {}
        self._pivots: dict[tuple[int, float], tuple[list[float], bool]] = {}

        lo, hi = self.friction.mu_min, self.friction.mu_max
        n = max(1, math.ceil((hi - lo) / FRICTION_LEVEL_STEP - 1e-9))
        self.levels = tuple(lo + (hi - lo) * k / n for k in range(n + 1)) if hi > lo else (lo,)
        self._with_friction = np.array([mu for mu in self.levels if mu > 0.0])

    def forget(self) -> None:
        """Drop what is kept for the work at hand (regions per opening, falls, pivots, segments):
        pure functions of their arguments, met again and again within one library build or one
        search, far less by the next (Planner.forget)."""
        self._regions_at.clear()
        self._falls.clear()
        self._pivots.clear()
        self._segments.clear()

    def regions(self, phi: float) -> Regions:
        """Held regions and what falls need at one opening, kept."""
        reg = self._regions_at.get(phi)
        if reg is None:
            reg = self._regions(phi)
        return reg

    def prepare(self, phis) -> None:
        """Compute and keep the regions of many openings in one vectorised step (the numbers
        `regions(phi)` gives one by one, bit for bit): where the library tracks at a batch of
        new openings, the held regions are array operations instead of one small step each."""
        todo = sorted({float(p) for p in phis} - self._regions_at.keys())
        # in chunks of about PREPARE_PROBLEMS friction problems, so the temporaries stay small
        per = max(1, PREPARE_PROBLEMS // (max(1, self._with_friction.size) * self.mech.n_states))
        for i in range(0, len(todo), per):
            many = self.mech.configure_many(todo[i:i + per])
            held = held_regions_many(many, self._with_friction) if self._with_friction.size else None
            kept = self._keep(self.mech.configure_each(many), held)
            # the push tips too (elementwise: the numbers Regions.push gives one opening at a time)
            tips = push_tips(*many.contact_arrays(), many.phi, self.mech.palms == LEFT, self.levels)
            for k, reg in enumerate(kept):
                reg.pushes.extend(tips[:, k].T.tolist())
            if self._with_friction.size:
                self._prepare_jams(kept)

    def _prepare_jams(self, regions: list[Regions]) -> None:
        """The jam rests of many openings in few vectorised steps, bit for bit the numbers
        `Regions.jams` computes one opening at a time: nearly every opening the library and
        the changes of opening track at has a fall that needs them (about 1170 of 1250 for
        the pentagon at [0, 0.2]), and one small friction step per opening cost more in
        numpy's per-call overhead than in arithmetic."""
        per = max(1, PREPARE_PROBLEMS // (2 * self._with_friction.size * regions[0].jam_psi.size))
        for i in range(0, len(regions), per):
            chunk = regions[i:i + per]
            lo, hi = feasible_reactions(*jam_problems(chunk, self.mech))
            for k, reg in enumerate(chunk):
                reg.jam_tables["rests"] = reg.jam_rests_of(lo[k], hi[k])

    def _regions(self, phi: float) -> Regions:
        cfg = self.mech.configure(phi)
        # every level with friction in one step
        held = held_regions(cfg, self._with_friction) if self._with_friction.size else None
        return self._keep([cfg], None if held is None else (held[0][:, None], held[1][:, None]))[0]

    def _keep(self, cfgs: list[Configuration], held: tuple[np.ndarray, np.ndarray] | None) -> list[Regions]:
        """The Regions of openings from their configurations and the held regions of the
        levels with friction (levels, openings, states); a level without is the frictionless
        region itself. Every step is elementwise or row by row, so an opening's numbers are the
        same in a batch of many as alone."""
        cfg_lo, cfg_hi = np.stack([cfg.lo for cfg in cfgs]), np.stack([cfg.hi for cfg in cfgs])
        frictionless = np.array(self.levels) == 0.0
        lo, hi = np.empty((len(self.levels),) + cfg_lo.shape), np.empty((len(self.levels),) + cfg_lo.shape)
        lo[frictionless], hi[frictionless] = cfg_lo, cfg_hi
        if held is not None:
            lo[~frictionless], hi[~frictionless] = at_least_frictionless(*held, cfg_lo, cfg_hi)
        orientations = np.stack([cfg.psi for cfg in cfgs])
        psi = np.mod(orientations, 2.0 * math.pi)
        ring = np.argsort(psi, axis=1, kind="stable")
        ring_psi = np.take_along_axis(psi, ring, axis=1)
        width = np.diff(np.concatenate([ring_psi, ring_psi[:, :1] + 2.0 * math.pi], axis=1), axis=1)
        jam_psi = ring_psi[:, :, None] + width[:, :, None] * JAM_FRACTIONS[None, None, :]
        ring_pos = np.empty_like(ring)
        np.put_along_axis(ring_pos, ring, np.arange(ring.shape[1])[None, :], axis=1)
        out = []
        for k, (cfg, twins) in enumerate(zip(cfgs, self.mech.twins_many(orientations))):
            reg = Regions(cfg, (cfg.lo, cfg.hi), self.levels, lo[:, k], hi[:, k], ring[k], ring_pos[k], ring_psi[k],
                          jam_psi[k], twins=twins)
            if len(self._regions_at) >= MAX_KEPT_REGIONS:
                self._regions_at.clear()
            self._regions_at[cfg.phi] = reg
            out.append(reg)
        return out

    def extreme_regions(self, phis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Held regions at the smallest and the largest friction level, and the reach, at many
        openings in one vectorised step: lo, hi (K, 2, 2m) and reach (K, 2m), the same numbers
        as `regions(phi)`'s levels 0 and -1 and reach, bit for bit."""
        cfg = self.mech.configure_many(phis)
        h = 0.5 * (math.pi - cfg.phi)[:, None]
        bounds = [level_regions(*cfg.contact_arrays(), mu, h, cfg.lo, cfg.hi)
                  for mu in (self.levels[0], self.levels[-1])]
        return (np.stack([b[0] for b in bounds], 1), np.stack([b[1] for b in bounds], 1), cfg.reach)

    def push_tips_at(self, phis) -> np.ndarray:
        """(K, 2m) bool: whether some friction level tips each state at each opening while the
        cone closes onto it (`Regions.push`, the same numbers bit for bit)."""
        cfg = self.mech.configure_many(phis)
        on_left = self.mech.palms == LEFT
        return np.any(push_tips(*cfg.contact_arrays(), cfg.phi, on_left, self.levels) != 0, axis=0)

    def held_at(self, level: int, q: int, phis: np.ndarray, betas: np.ndarray) -> np.ndarray:
        """`regions(phi).held(level, q, beta)` at many poses in one vectorised step, on the
        same numbers bit for bit (configure_many, and q's row of held_regions at that level)."""
        cfg = self.mech.configure_many(phis, states=[q])
        contacts, normals = cfg.contact_arrays()
        lo, hi = level_regions(contacts[:, 0], normals[:, 0], self.levels[level],
                               0.5 * (math.pi - cfg.phi), cfg.lo[:, 0], cfg.hi[:, 0])
        return (lo <= betas) & (betas <= hi)

    def reach_at(self, q: int, phis: np.ndarray) -> np.ndarray:
        """`regions(phi).cfg.reach[q]` at many openings in one vectorised step."""
        return self.mech.configure_many(phis, states=[q]).reach[:, 0]

    def stays(self, q: int, a: Pose, b: Pose) -> bool:
        """Whether tracking q along a segment whose opening changes surely ends in q alone:
        held at every sample at the smallest and the largest friction level, contacts on the
        palms there, no roll and no push of a closing palm that tips it on the way. The
        general event loop then finds nothing, so this is its shortcut (and what
        `opening_changes` checks for whole grids at once)."""
        seg = cast(VaryingOpening, self._segment(a, b, varying=True))   # (varying: a VaryingOpening)
        limit = self.mech.palm_length
        for u in seg.samples:
            phi, beta = seg.pose(u)
            reg = self.regions(phi)
            if not (reg.held(0, q, beta) and reg.held(-1, q, beta)) or (u > 0.0 and reg.cfg.reach[q] > limit):
                return False
        return (self.roll_kind[q] == "none" or seg.roll(q, 0.0) == math.inf) and not seg.push_tips(q, 0.0, 1.0)

    # --- what can rest where -----------------------------------------------------------
    def restable(self, pose: Pose) -> list[int]:
        """States the part can rest in at a pose for some friction in the range."""
        return [q for q in range(self.mech.n_states) if self.can_rest(q, pose)]

    def can_rest(self, q: int, pose: Pose) -> bool:
        reg = self.regions(pose[0])
        return reg.held(-1, q, pose[1]) and bool(reg.cfg.reach[q] <= self.mech.palm_length)

    # --- the fall ------------------------------------------------------------------------
    def _level_of(self, mu: float) -> int:
        """The first friction level at or above mu (the last one if none is)."""
        level = self._level_index.get(mu)
        if level is None:
            level = self._level_index[mu] = next((k for k, v in enumerate(self.levels) if v >= mu - 1e-12),
                                                 len(self.levels) - 1)
        return level

    def fall(self, q: int, phi: float, betas: tuple[float, float], direction: int, mu: float,
             start: float = 0.0, ahead: float = 0.0) -> Fall:
        """`_fall`, kept: the answer is shared, so callers only read it."""
        key = (q, phi, betas, direction, mu, start, ahead)
        out = self._falls.get(key)
        if out is None:
            if len(self._falls) >= MAX_KEPT_FALLS:
                self._falls.clear()
            out = self._falls[key] = self._fall(q, phi, betas, direction, mu, start, ahead)
        return out

    def _fall(self, q: int, phi: float, betas: tuple[float, float], direction: int, mu: float,
              start: float = 0.0, ahead: float = 0.0) -> Fall:
        """Where a part leaving q at opening phi and a tilt in [betas] (turned `start` past q
        already) may come to rest, turning in `direction`, for friction up to mu: for certain
        at a local minimum of U (or where the smallest friction in the range holds it);
        possibly where mu holds it; possibly jammed on two vertices on the way (the first
        such orientation of each stretch between kinks). A state with q's orientation (flush
        on both palms) whose region goes on in the sense `ahead` the tilt moves in (0: either)
        takes over first, without any rotation."""
        reg = self.regions(phi)
        rows = reg.rows
        cap = self._level_of(mu)
        lo_cap, hi_cap = rows.lo[cap], rows.hi[cap]
        # held for certain: a frictionless minimum, or held by the smallest friction
        lo_sure, hi_sure = (rows.lo[0], rows.hi[0]) if self.friction.mu_min > 0 else (rows.zero_lo, rows.zero_hi)
        ring, ring_psi, reach, limit = rows.ring, rows.ring_psi, rows.reach, self.mech.palm_length
        n = len(ring)
        p = rows.ring_pos[q]
        psi_q = ring_psi[p]
        result = Fall()
        falling = [betas]             # tilts at which the part is still falling
        twins = reg.twins[q] if reg.twins else ()
        if start <= 0.0:
            taken, falling = _twin_takeovers(falling, twins, (lo_cap, hi_cap), (lo_sure, hi_sure), ahead)
            result.landings.update(taken)
            if not falling:
                return result
        for k in range(1, n + 1):
            t = ring[(p + direction * k) % n]
            gap = (p + k - 1) % n if direction > 0 else (p - k) % n
            width = (ring_psi[(gap + 1) % n] - ring_psi[gap]) % TWO_PI
            if COINCIDENT_TOL < width < TWO_PI - COINCIDENT_TOL and mu > 0:
                # (a gap of no width lies between two labels of one rest flush on both palms:
                # the two-vertex rest there is that flush rest itself, not a jam)
                for jam in reg.jams_met(p, direction, gap, cap, self.mech):
                    if jam[0] > start and _meets(falling, jam[1], jam[2]):
                        result.jams.append(jam)
                        break
            if t in twins or ((ring_psi[(p + direction * k) % n] - psi_q) * direction) % TWO_PI <= start:
                continue
            if reach[t] > limit:
                result.failure = "a contact would leave the palm"
                return result
            landed = _intersect(falling, lo_cap[t], hi_cap[t])
            if landed:
                result.landings[t] = (landed[0][0], landed[-1][1])
            falling = _subtract(falling, lo_sure[t], hi_sure[t])
            if not falling:
                return result
        # U is periodic: at a tilt with no minimum over a whole turn onward, the part does not
        # fall onward but turns back, which the model does not follow: past rests it fell
        # through after a jam let it go (a rectangle with its com 0.5 mm from an edge), or back
        # onto q after rolling over its vertex (a pentagon with its com 1.5 mm from an edge),
        # at tilts the fall lag lets it still be falling at ([0, 0.2])
        result.failure = TURNS_BACK
        return result

    def frictionless_tilt(self, q: int, phi: float, beta_a: float, beta_b: float) -> Outcome:
        """The frictionless chain of a pure tilt: leave at the region's end, fall to a minimum
        of U, repeat (the general tracker with mu_max = 0 gives the same; this is its fast
        path). Without a fall lag it is deterministic: the first minimum at the exit pose. With
        one, the part may land on any kink that holds somewhere within fall_lag of tilt after
        the exit (the fall takes that long), the twin of a rest flush on both palms included;
        every such landing is followed."""
        reg = self.regions(phi)
        lo, hi = reg.zero
        up = beta_b > beta_a
        n = len(reg.ring)
        ends: set[int] = set()
        seen: set[tuple[int, float]] = set()
        work = [(q, beta_a)]
        while work:
            q, beta = work.pop()
            if (q, beta) in seen:
                continue
            seen.add((q, beta))
            if len(seen) > 4 * n * n:
                raise RuntimeError("frictionless tracking did not settle")
            if reg.cfg.reach[q] > self.mech.palm_length:
                return Outcome(frozenset(), "a contact would leave the palm")
            inside = lo[q] <= beta <= hi[q]
            exit_beta = (hi[q] if up else lo[q]) if inside else beta
            if (exit_beta >= beta_b) if up else (exit_beta <= beta_b):
                ends.add(q)
                continue
            late = min(exit_beta + self.fall_lag, beta_b) if up else max(exit_beta - self.fall_lag, beta_b)
            # flush on both palms: where the other label holds within the lag, nothing moves
            taken, window = _twin_takeovers([(min(exit_beta, late), max(exit_beta, late))], reg.twins[q],
                                            (lo, hi), (lo, hi), 1.0 if up else -1.0)
            work += [(t, first if up else last) for t, (first, last) in taken.items()]
            if not window:
                continue
            p = int(reg.ring_pos[q])
            for d in self.pivots(q, phi, exit_beta):
                falling = list(window)
                for k in range(1, n + 1):
                    t = int(reg.ring[(p + d * k) % n])
                    if t in reg.twins[q]:
                        continue
                    if reg.cfg.reach[t] > self.mech.palm_length:
                        return Outcome(frozenset(), "a contact would leave the palm")
                    for a, b in _intersect(falling, lo[t], hi[t]):
                        work.append((t, a if up else b))     # its first pose along the tilt
                    falling = _subtract(falling, lo[t], hi[t])
                    if not falling:
                        break
                else:
                    raise RuntimeError("frictionless tracking found no rest at a valid pose")
        return Outcome(frozenset(ends))

    # --- tracking ------------------------------------------------------------------------
    def track(self, q: int, path: list[Pose], deadline: float = math.inf) -> Outcome:
        """Every state the part may end in when it starts in q at path[0] and the device
        follows the path; OutOfTime once time.monotonic() passes `deadline` between events."""
        current = {q}
        for a, b in zip(path[:-1], path[1:]):
            ends: set[int] = set()
            for s in current:
                out = self._track_segment(s, a, b, deadline)
                if out.failure:
                    return out
                ends |= out.states
            current = ends
        return Outcome(frozenset(current))

    def _track_segment(self, q: int, a: Pose, b: Pose, deadline: float = math.inf) -> Outcome:
        if self.friction.frictionless and a[0] == b[0]:
            return self.frictionless_tilt(q, a[0], a[1], b[1])
        if a[0] != b[0] and self.stays(q, a, b):
            return Outcome(frozenset([q]))
        return self._events(q, a, b, deadline)

    def _segment(self, a: Pose, b: Pose, varying: bool) -> "FixedOpening | VaryingOpening":
        """The segment from a to b (`varying`: as one whose opening changes, sampled), kept: a
        tilt map tracks every state along the same one, a change of opening every state of a
        belief along the same legs (after `stays` asked for each), and the segment keeps
        what they share (intervals, exit spans, samples)."""
        key = (a, b, varying)
        seg = self._segments.get(key)
        if seg is None:
            if len(self._segments) >= MAX_KEPT_SEGMENTS:
                self._segments.clear()
            # (the segment sees this tracker through a weak proxy: a reference back from what
            # it keeps made every tracker a cycle, freed only by a full collection, which the
            # collector's pause (gc_pause) all but never brought: a planner node or a loop of
            # plannings grew by 150-200 MB per part planned with friction)
            seg = self._segments[key] = (VaryingOpening if varying else FixedOpening)(
                cast(Tracker, weakref.proxy(self)), a, b)
        return seg

    def pivots(self, q: int, phi: float, beta: float) -> tuple[int, ...]:
        """The senses a part leaving q at this pose may turn in (`pivot_senses_of`), with this
        tracker's tie; what does not depend on beta (`pivot_coefficients`) kept per state and
        opening, as exits at many tilts of one opening come up for every start state of a tilt."""
        key = (q, phi)
        rows = self._pivots.get(key)
        if rows is None:
            if len(self._pivots) >= MAX_KEPT_FALLS:
                self._pivots.clear()
            rows = self._pivots[key] = self.mech.pivot_coefficients(q, phi, self.pivot_tie)
        return pivot_senses_of(*rows, beta)

    def _events(self, q: int, a: Pose, b: Pose, deadline: float = math.inf) -> Outcome:
        """The general event loop of `_track_segment`: exits, falls, rolls, jams. What one work
        item leads to depends on the segment and the item alone (`_item_step`), so the segment
        keeps it: the states of a tilt map meet the same items again where their falls join
        (a random 24-gon at [0, 0.2]: 85 % of the items its tilt maps process)."""
        seg = self._segment(a, b, varying=a[0] != b[0])
        ends: set[int] = set()
        seen: set[tuple[int, float, float, float]] = set()
        # per work item: the entries it leads to, and those that end the tracking (for _settled)
        leads: dict[tuple[int, float, float, float], dict[int, tuple[float, float, float]]] = {}
        ending: set[tuple[int, float, float, float]] = set()
        # an item met again, or one that neither ends nor leads on: only then may some item
        # lead to no end (else the items form a tree whose every leaf ends)
        met_again = False
        # a work item: a state, the range of the tilt over which it is entered, and the last
        # entry from which it may roll as it lands (-1: none; it may still roll from ua on)
        work = [(q, 0.0, 0.0, -1.0)]
        while work:
            item = work.pop()
            step = seg.steps.get(item)
            key = step.key if step is not None else _item_key(*item)
            if key in seen:
                met_again = True
                continue
            seen.add(key)
            if time.monotonic() > deadline:
                raise OutOfTime
            if len(seen) > MAX_EVENTS:
                return Outcome(frozenset(), TOO_MANY_EVENTS)
            # (kept steps are those the event limit did not cut short; one that could meet the
            # limit here is taken again)
            if step is None or len(seen) + step.pending > MAX_EVENTS:
                step = self._item_step(seg, *item, key, len(seen), deadline)
                if step.failure != TOO_MANY_EVENTS:
                    seg.steps[item] = step
            if step.failure:
                return Outcome(frozenset(), step.failure)
            if step.ends:
                ends.add(item[0])
                ending.add(key)
            work.extend(step.next_items)
            leads[key] = step.entries
            met_again |= not step.entries and not step.ends
        if met_again and not _settled(leads, ending):
            return Outcome(frozenset(), "tracking did not settle (falls lead back and forth at one pose)")
        return Outcome(frozenset(ends))

    def _item_step(self, seg: "FixedOpening | VaryingOpening", t: int, ua: float, ub: float, ur: float,
                   key: tuple[int, float, float, float], seen: int, deadline: float) -> "_ItemStep":
        """One work item of `_events` (`seen` items met so far, for the event limit): whether
        the part may end in t, the entries its falls lead to, or why the motion is not used."""
        failure = seg.off_palm(t, ua)
        if failure:
            return _ItemStep(key, failure)
        held_high = seg.held_over(-1, t, ub, ub)
        x_hi = seg.exit(-1, t, ub) if held_high else ub
        # a pure tilt's regions are closed: one that ends right at the tilt's end holds the
        # part there (as frictionless_tilt has it), so its end is no exit
        held_to_end = held_high and x_hi == 1.0 and seg.closed_end
        x_lo = seg.exit_from(t, ua, ub, x_hi)
        spans: list[tuple[float, float, float, int]] = []   # u range, friction, sense
        kind = self.roll_kind[t]
        u_roll = seg.roll(t, ua) if kind != "none" else math.inf
        if u_roll <= min(x_hi, 1.0):
            # entered by a fall whose friction may roll it, after the palm got steep
            # enough, the part rolls as it lands
            roll = cast(Roll, self.rolls[t])      # (u_roll is finite: kind is not "none", so t has a Roll)
            spans.append((u_roll, min(max(ur, u_roll), x_hi, 1.0), self.friction.mu_max, roll.direction))
            if kind == "certain":
                x_hi = u_roll
        tipped = math.inf    # where a closing palm's push surely tips it: no exit from there
        for u, sense, certain in seg.push_tips(t, ua, min(x_hi, 1.0)):
            # the closing palm pushes the part along its horizontal palm and tips it
            # (in every sense some friction level gives, where it surely tips too)
            if u > x_hi:
                break
            spans.append((u, u, self.friction.mu_max, sense))
            if certain:
                x_hi = tipped = u
        held_to_end &= x_hi == 1.0          # (not where a certain roll or push ends it first)
        ends = x_hi > 1.0 or held_to_end
        if x_lo <= 1.0 and not (kind == "certain" and x_lo >= u_roll):
            spans += [(u0, u1, mu, 0) for u0, u1, mu in seg.exit_spans(t, ua, x_lo, x_hi)
                      if u0 < tipped and not (held_to_end and u0 >= 1.0)]
        falls = [(u0, u1, mu, sense, 0.0) for u0, u1, mu, sense in spans]
        pending = 0
        entries: dict[int, tuple[float, float, float]] = {}
        jammed: set[tuple[float, float]] = set()
        while falls:
            if time.monotonic() > deadline:
                raise OutOfTime
            pending = max(pending, len(falls))
            if seen + len(falls) > MAX_EVENTS:
                return _ItemStep(key, TOO_MANY_EVENTS)
            u0, u1, mu, sense, start = falls.pop()
            phi, b0 = seg.pose(u0)
            b1 = seg.pose(u1)[1]
            if not sense:      # an exit: its pivot's sense, and near a pivot tie the other one too
                sense, *others = self.pivots(t, phi, 0.5 * (b0 + b1))
                falls.extend((u0, u1, mu, other, start) for other in others)
            d = sense
            u_late = seg.late(u1)          # the landing may come up to fall_lag later
            b_late = seg.pose(u_late)[1]
            result = self.fall(t, phi, (min(b0, b1, b_late), max(b0, b1, b_late)), d, mu, start, seg.ahead)
            if result.failure:
                return _ItemStep(key, result.failure)
            for s, (lo, hi) in result.landings.items():
                # one entry per landing state, spanning every exit that leads there:
                # following it from the whole span covers each of them
                e0, e1 = seg.u_range(lo, hi, u0, u_late)
                roll_s = self.rolls[s]      # (not None where the roll kind is not "none")
                e_roll = e1 if self.roll_kind[s] != "none" and roll_s is not None and mu > roll_s.mu_crit else -1.0
                old = entries.get(s, (e0, e1, e_roll))
                entries[s] = (min(old[0], e0), max(old[1], e1), max(old[2], e_roll))
            for offset, lo, hi in result.jams:
                u_release = seg.release(lo, hi, u1)
                if u_release > 1.0:
                    if not (seg.rests_jammed and offset < NEAR_FLUSH):
                        return _ItemStep(key, f"may end wedged on two vertices after leaving state {t}")
                    # jammed to the end of the tilt this close to t's rest: the part lies
                    # flush in t to that tolerance, so it ends there (the next motion, started
                    # in t, meets the same jam again where its friction lets t go)
                    ends = True
                    continue
                if (round(offset, 12), round(u_release, 12)) not in jammed:
                    jammed.add((round(offset, 12), round(u_release, 12)))
                    falls.append((u_release, u_release, mu, d, offset))
        return _ItemStep(key, None, ends, entries, pending, [(s, *entry) for s, entry in entries.items()])


@dataclass(frozen=True)
class _ItemStep:
    """What one work item of the event loop leads to (Tracker._item_step): the motion's
    failure, or whether the part may end in the item's state and the entries its falls lead
    to (and as the work items they are); `pending`, the most falls it had waiting at once
    (the event limit counts them); `key`, the item's `_item_key`."""

    key: tuple[int, float, float, float]
    failure: str | None
    ends: bool = False
    entries: dict[int, tuple[float, float, float]] = field(default_factory=dict)
    pending: int = 0
    next_items: list[tuple[int, float, float, float]] = field(default_factory=list)


def _item_key(t: int, ua: float, ub: float, ur: float) -> tuple[int, float, float, float]:
    """A work item of the event loop as it is told apart (the seen set, and `_settled`'s
    graph): state, entry range and last rolling entry rounded to 1e-12, so items that differ
    only in their last bits are one."""
    return t, round(ua, 12), round(ub, 12), round(ur, 12)


def _settled(leads: dict, ending: set) -> bool:
    """Whether every work item of a tracking leads to one that ends it. Items that only lead
    to each other (falls from two states whose regions end at one tilt, each landing in the
    other there) would drop the part's branch without an end state: the model does not say
    where the part goes then, so the motion is not used from that start."""
    back: dict = {}
    for item, entries in leads.items():
        for s, entry in entries.items():
            back.setdefault(_item_key(s, *entry), []).append(item)
    reach, stack = set(ending), list(ending)
    while stack:
        for prev in back.get(stack.pop(), ()):
            if prev not in reach:
                reach.add(prev)
                stack.append(prev)
    return len(reach) == len(leads)


def _twin_takeovers(falling: list[tuple[float, float]], twins, cap, sure,
                    ahead: float) -> tuple[dict[int, tuple[float, float]], list[tuple[float, float]]]:
    """Where the other labels of a rest flush on both palms take over from a part falling over
    the tilts `falling` (`_twin_part`): per twin the first and the last tilt it may hold it at
    in its region `cap` (lo, hi per state; clamped into it, so tracking the twin goes on from
    inside), and the tilts still falling, less those the twin surely holds (`sure`)."""
    taken = {}
    for t in twins:
        lo, hi = cap[0][t], cap[1][t]
        landed = _twin_part(falling, lo, hi, ahead)
        if landed:
            taken[t] = (min(max(landed[0][0], lo), hi), min(max(landed[-1][1], lo), hi))
        for a, b in _twin_part(falling, sure[0][t], sure[1][t], ahead):
            falling = _subtract(falling, a, b)
    return taken, falling


def _twin_part(intervals: list[tuple[float, float]], lo: float, hi: float, ahead: float) -> list[tuple[float, float]]:
    """Tilts of `intervals` at which a state with region [lo, hi] takes over from its twin
    (the same rest under another label): inside the region up to rounding (the twins'
    regions meet end to end), and with the region going on in the sense `ahead` (+1: beta
    rising, -1: falling, 0: either), so the part does not pass straight back."""
    if not lo <= hi:
        return []
    top = hi - COINCIDENT_TOL if ahead > 0 else hi + COINCIDENT_TOL
    bottom = lo + COINCIDENT_TOL if ahead < 0 else lo - COINCIDENT_TOL
    out = []
    for a, b in intervals:
        a2, b2 = max(a, bottom), min(b, top)
        if a2 <= b2:
            out.append((a2, b2))
    return out


def _intersect(intervals: list[tuple[float, float]], lo: float, hi: float) -> list[tuple[float, float]]:
    """Parts of a union of closed intervals inside [lo, hi] (nan bounds: empty)."""
    if not lo <= hi:
        return []
    return [(max(a, lo), min(b, hi)) for a, b in intervals if max(a, lo) <= min(b, hi)]


def _meets(intervals: list[tuple[float, float]], lo: float, hi: float) -> bool:
    """Whether `_intersect(intervals, lo, hi)` is not empty."""
    if not lo <= hi:
        return False
    for a, b in intervals:
        if max(a, lo) <= min(b, hi):
            return True
    return False


def _subtract(intervals: list[tuple[float, float]], lo: float, hi: float) -> list[tuple[float, float]]:
    """A union of closed intervals less [lo, hi] (kept closed: the cut ends stay, which only
    adds outcomes); nan bounds remove nothing."""
    if not lo <= hi:
        return intervals
    out = []
    for a, b in intervals:
        if a < lo:
            out.append((a, min(b, lo)))
        if b > hi:
            out.append((max(a, hi), b))
    return out
