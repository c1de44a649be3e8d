"""Changes of opening with one palm kept horizontal, as the search asks for them: from the end
of one tilt (a library opening) to the start of the next, for any state.

A change is tracked leg by leg between the openings of the tracker's sample grid (where it
samples anyway; the part rests at the end of each leg in the quasi-static model, so this is
nearly the outcome of one long segment: the legs may end wedged where one segment does not,
as they take falls at their ends and one segment a hair past each grid opening, a case in
test_opening_changes). Along most legs a state just stays (`Tracker.stays`: held at both
ends at the smallest and the largest friction level, contacts on the palms, its palm not
rising to its rolling angle, not tipped by a closing palm's push). Those legs are
found for the whole grid at once, with array operations on the very numbers the tracker
would use; only the other legs are tracked.
The search asks for the changes from one opening to every library opening of a side at once:
one sweep each way passes the grid legs in order, jumps from one leg a state it holds may move
over to the next, and hands each target the states it holds at the last grid opening before
it. Every grid leg tracked is kept, for every change that passes it, and so is each step of a
sweep (the states it holds, the next leg they may move over, where that leg takes them).
"""
from __future__ import annotations

import bisect
import math
import time
from typing import Callable, cast

import numpy as np

from palm_planner.bitsets import bits, mask_of
from palm_planner.mechanics import LEFT, half_span
from palm_planner.segments import SAMPLE_STEP, Pose
from palm_planner.tracking import OutOfTime, Outcome, Tracker


class OpeningChanges:
    """Outcomes of changes of opening for one tracker over openings in [phi_min, phi_max]."""

    def __init__(self, tracker: Tracker, phi_min: float, phi_max: float):
        self.tracker = tracker
        self.k0 = math.ceil(phi_min / SAMPLE_STEP)
        self.k1 = math.floor(phi_max / SAMPLE_STEP)
        self._legs: dict[tuple[int, int, float, float], Outcome] = {}
        self._changes: dict[tuple[int, int, float, float], Outcome] = {}
        # per (state, side, opening up?, leg): the states after one grid leg
        self._grid_legs: dict[tuple[int, int, bool, int], int | Outcome] = {}
        self._stay: dict[tuple[int, int, float, float], bool] = {}
        # per (side, opening up?): per state, the lower grid indices of the legs it may leave,
        # in order (built when a side is first needed)
        self._moving: dict[tuple[int, bool], list[list[int]]] = {}
        # a sweep's steps (_next_moving_leg, _grid_image, _last_leg_image)
        self._next_moving: dict[tuple[int, int, bool, int], int] = {}
        self._grid_images: dict[tuple[int, int, bool, int], int | Outcome] = {}
        self._last_images: dict[tuple[int, int, int, float], int | Outcome] = {}

    # --- legs over which states stay, for the whole grid ---------------------------------
    def _moving_legs(self, side: int, up: bool) -> list[list[int]]:
        key = (side, up)
        if key not in self._moving:
            if self.k1 - self.k0 < 1:
                self._moving[key] = [[] for _ in range(self.tracker.mech.n_states)]
            else:
                self._build(side)
        return self._moving[key]

    def _build(self, side: int) -> None:
        """`Tracker.stays` for every grid leg, both ways, every state, as array operations:
        the same poses (the segment's pose at u = 0 and u = 1, computed as the tracker does),
        the same regions and the same rolling test."""
        tr = self.tracker
        sign = 1.0 if side == LEFT else -1.0
        grid = np.arange(self.k0, self.k1 + 1) * SAMPLE_STEP
        h = 0.5 * (math.pi - grid)
        beta = sign * h
        ends = {}
        for up in (True, False):
            a_phi, b_phi = (grid[:-1], grid[1:]) if up else (grid[1:], grid[:-1])
            a_beta, b_beta = (beta[:-1], beta[1:]) if up else (beta[1:], beta[:-1])
            ends[up] = (a_phi, a_beta, a_phi + 1.0 * (b_phi - a_phi), a_beta + 1.0 * (b_beta - a_beta))
        phis = np.unique(np.concatenate([grid] + [e[2] for e in ends.values()]))
        lo, hi, reach = tr.extreme_regions(phis)
        # while the cone closes, the turning palm pushes the states on the horizontal one
        pushed_over = tr.push_tips_at(phis) & (tr.mech.palms == side)[None, :]
        limit = tr.mech.palm_length
        palms = tr.mech.palms
        target = np.array([r.elevation if r is not None else math.inf for r in tr.rolls])
        can_roll = np.array([k != "none" for k in tr.roll_kind])
        for up, (a_phi, a_beta, e_phi, e_beta) in ends.items():
            ia, ie = np.searchsorted(phis, a_phi), np.searchsorted(phis, e_phi)
            held_a = ((lo[ia] <= a_beta[:, None, None]) & (a_beta[:, None, None] <= hi[ia])).all(axis=1)
            held_e = ((lo[ie] <= e_beta[:, None, None]) & (e_beta[:, None, None] <= hi[ie])).all(axis=1)
            # _roll_u from the leg's end poses, elevation of each state's own palm
            b_phi = grid[1:] if up else grid[:-1]
            b_beta = beta[1:] if up else beta[:-1]
            ha, hb = 0.5 * (math.pi - a_phi), 0.5 * (math.pi - b_phi)
            ea = np.where(palms[None, :] == 0, (ha - a_beta)[:, None], (ha + a_beta)[:, None])
            eb = np.where(palms[None, :] == 0, (hb - b_beta)[:, None], (hb + b_beta)[:, None])
            with np.errstate(divide="ignore", invalid="ignore"):
                u = (target - ea) / (eb - ea)
            rolls = (eb > ea) & ((ea >= target) | (u <= 1.0))
            stays = held_a & held_e & (reach[ie] <= limit) & ~(can_roll[None, :] & rolls)
            if not up:
                stays &= ~(pushed_over[ia] | pushed_over[ie])
            self._moving[(side, up)] = [(np.flatnonzero(~stays[:, q]) + self.k0).tolist()
                                        for q in range(stays.shape[1])]
        # the legs that may be tracked start and end at these openings: their regions in one step
        moving = set().union(*(legs for up in (True, False) for legs in self._moving[(side, up)]))
        tr.prepare([k * SAMPLE_STEP for k in moving] + [(k + 1) * SAMPLE_STEP for k in moving])

    # --- changes -------------------------------------------------------------------------
    def change(self, q: int, side: int, phi_from: float, phi_to: float, deadline: float = math.inf) -> Outcome:
        """Outcome of changing the opening from phi_from to phi_to with palm `side` kept
        horizontal, for a part in state q; OutOfTime once time.monotonic() passes `deadline`
        (what is kept is complete)."""
        if phi_from == phi_to:
            return self._leg(q, side, phi_from, phi_to, deadline)
        key = (q, side, phi_from, phi_to)
        out = self._changes.get(key)
        if out is None:
            if time.monotonic() > deadline:
                raise OutOfTime
            mask = self.changes_from(q, side, phi_from, [phi_to], deadline)[0]
            out = self._changes[key] = mask if isinstance(mask, Outcome) else Outcome(frozenset(bits(mask)))
        return out

    def changes_from(self, q: int, side: int, phi_from: float, targets: list[float],
                     deadline: float = math.inf,
                     bands: list[tuple[float, float]] | None = None) -> list[int | Outcome]:
        """`change` from phi_from to each of `targets` (phi_from itself: none, q), as bitmasks
        of states or the failure, in one sweep each way: a change passes the grid legs in
        order, and between the legs where a state of it may move (`_moving_legs`) it stays,
        so the sweep jumps from one such leg to the next, and each target takes the states
        the sweep holds at the last grid opening before it through its last leg.

        With `bands` (per target, openings lo <= target <= hi), a target's answer also holds
        for a change to any grid opening of its band (the change to such an opening is the
        sweep's states there; to phi_from itself, q): the union of those states, or the first
        failure among them. A step whose opening may be off by its margin then says every
        state the part may end in (a change ends where the opening stops, and a state can
        depend on that within a tilt's interval of openings)."""
        if time.monotonic() > deadline:
            raise OutOfTime
        out: list[int | Outcome] = [1 << q if t == phi_from else 0 for t in targets]    # (no change at all)
        # per target, its band's grid openings as a range of grid indices
        ranges = [(math.ceil(lo / SAMPLE_STEP), math.floor(hi / SAMPLE_STEP)) for lo, hi in bands or ()]
        # the first grid opening each sweep passes (up, down)
        above, below = math.floor(phi_from / SAMPLE_STEP) + 1, math.ceil(phi_from / SAMPLE_STEP) - 1
        for up in (True, False):
            first = above if up else below
            # the stops of the sweep: (the last grid opening it passes before it, target, index):
            # each target, and the farthest grid opening of a band (so the sweep passes them all)
            todo: list[tuple[int, float | None, int]] = [
                (math.ceil(t / SAMPLE_STEP) - 1 if up else math.floor(t / SAMPLE_STEP) + 1, t, i)
                for i, t in enumerate(targets) if t != phi_from and (t > phi_from) == up]
            ends = [b if up else a for a, b in ranges if (b >= first if up else a <= first) and a <= b]
            if ends:
                todo.append((max(ends) if up else min(ends), None, -1))
            todo.sort(key=lambda stop: stop[0] if up else -stop[0])
            mask: int | Outcome | None = None
            g = first
            # the sweep's states from grid opening k on (in its sense) until the next entry
            history: list[tuple[int, int | Outcome]] = []
            for last, t, i in todo:
                if (last < first) if up else (last > first):          # no grid opening between
                    # (a target: a band's stop, t None, lies at or beyond the first grid opening)
                    out[i] = self._leg_mask(q, side, phi_from, cast(float, t), deadline)
                    continue
                if mask is None:
                    mask = self._leg_mask(q, side, phi_from, first * SAMPLE_STEP, deadline)
                    history.append((first, mask))
                while not isinstance(mask, Outcome):
                    k = self._next_moving_leg(mask, side, up, g)     # the next leg to track
                    if (k >= last) if up else (k < last):
                        break
                    mask = self._grid_image(mask, side, up, k, deadline)
                    g = k + 1 if up else k
                    history.append((g, mask))
                if t is None:
                    continue
                if isinstance(mask, Outcome):
                    out[i] = mask
                else:
                    out[i] = self._last_leg_image(mask, side, last, t, deadline)
            # (grid indices from the sweep's start on, increasing: negated for a sweep down)
            starts = [k if up else -k for k, _ in history]
            for i, (a, b) in enumerate(ranges):
                lo, hi = (max(a, first), b) if up else (-min(b, first), -a)
                if lo <= hi and not isinstance(mask_i := out[i], Outcome):
                    out[i] = _union_over(history, starts, lo, hi, mask_i)
        # a grid opening neither sweep passes is phi_from itself: no change
        for i, (a, b) in enumerate(ranges):
            if max(a, below + 1) <= min(b, above - 1) and not isinstance(mask_i := out[i], Outcome):
                out[i] = mask_i | 1 << q
        return out

    # --- a sweep's steps, kept: sweeps from other openings and for other beliefs meet the same
    # states at the same grid opening again (the pentagon at [0, 0.2]: 72 % of the grid legs'
    # images and 88 % of the last legs' are repeats)
    def _next_moving_leg(self, mask: int, side: int, up: bool, g: int) -> int:
        """The first grid leg from grid opening g on (in the sweep's sense) that a state of
        `mask` may leave (`_next_leg` of each), kept."""
        key = (mask, side, up, g)
        k = self._next_moving.get(key)
        if k is None:
            moving = self._moving_legs(side, up)
            legs = [self._next_leg(moving[s], up, g) for s in bits(mask)]
            k = self._next_moving[key] = min(legs) if up else max(legs)
        return k

    def _grid_image(self, mask: int, side: int, up: bool, k: int, deadline: float) -> int | Outcome:
        """The states of `mask` after grid leg k (`_grid_leg` of each), or the first failure, kept."""
        key = (mask, side, up, k)
        out = self._grid_images.get(key)
        if out is None:
            out = self._grid_images[key] = _image(mask, lambda s: self._grid_leg(s, side, up, k, deadline))
        return out

    def _last_leg_image(self, mask: int, side: int, last: int, target: float, deadline: float) -> int | Outcome:
        """The states of `mask` after the leg from grid opening `last` to `target`, or the first
        failure, kept."""
        key = (mask, side, last, target)
        out = self._last_images.get(key)
        if out is None:
            out = self._last_images[key] = _image(
                mask, lambda s: self._leg_mask(s, side, last * SAMPLE_STEP, target, deadline))
        return out

    def _next_leg(self, legs: list[int], up: bool, g: int) -> int:
        """The first grid leg from grid opening g on (up: leg k from k to k + 1, k >= g; down:
        leg k from k + 1 to k, k < g, the largest) that a state may leave: one it may move
        over (`legs`, its row of `_moving_legs`), or one beyond the table (Tracker.stays
        itself is asked there)."""
        if up:
            if g < self.k0 or g >= self.k1:
                return g
            i = bisect.bisect_left(legs, g)
            return min(legs[i], self.k1) if i < len(legs) else self.k1
        if g - 1 >= self.k1 or g - 1 < self.k0:
            return g - 1
        i = bisect.bisect_left(legs, g) - 1
        return max(legs[i], self.k0 - 1) if i >= 0 else self.k0 - 1

    def _grid_leg(self, s: int, side: int, up: bool, k: int, deadline: float) -> int | Outcome:
        """States (a bitmask), or the failure, after grid leg k (up: from k to k + 1; down:
        from k + 1 to k) for a part in state s, kept."""
        key = (s, side, up, k)
        out = self._grid_legs.get(key)
        if out is None:
            a, b = (k, k + 1) if up else (k + 1, k)
            phi_a, phi_b = a * SAMPLE_STEP, b * SAMPLE_STEP
            if not self.k0 <= k < self.k1:        # beyond the table: Tracker.stays itself
                out = self._leg_mask(s, side, phi_a, phi_b, deadline)
            else:
                out = self._leg_mask(s, side, phi_a, phi_b, deadline, stays=not self._moves(s, side, up, k))
            self._grid_legs[key] = out
        return out

    def _moves(self, s: int, side: int, up: bool, k: int) -> bool:
        legs = self._moving_legs(side, up)[s]
        i = bisect.bisect_left(legs, k)
        return i < len(legs) and legs[i] == k

    def _leg_mask(self, q: int, side: int, phi_from: float, phi_to: float, deadline: float,
                  stays: bool | None = None) -> int | Outcome:
        """One leg's end states as a bitmask, or its failure; `stays`: Tracker.stays for this
        leg when the grid table has it already (None: ask it)."""
        if stays is None:
            stays = self._stays(q, side, phi_from, phi_to)
        if stays:
            return 1 << q
        out = self._leg(q, side, phi_from, phi_to, deadline)
        return out if out.failure else mask_of(out.states)

    def _poses(self, side: int, phi_from: float, phi_to: float) -> tuple[Pose, Pose]:
        h0, h1 = half_span(phi_from), half_span(phi_to)
        return ((phi_from, h0 if side == LEFT else -h0), (phi_to, h1 if side == LEFT else -h1))

    def _stays(self, q: int, side: int, phi_from: float, phi_to: float) -> bool:
        """Tracker.stays over one leg off the grid (from or to a library opening), kept."""
        key = (q, side, phi_from, phi_to)
        out = self._stay.get(key)
        if out is None:
            out = self._stay[key] = self.tracker.stays(q, *self._poses(side, phi_from, phi_to))
        return out

    def _leg(self, q: int, side: int, phi_from: float, phi_to: float, deadline: float = math.inf) -> Outcome:
        key = (q, side, phi_from, phi_to)
        out = self._legs.get(key)
        if out is None:
            out = self._legs[key] = self.tracker.track(q, list(self._poses(side, phi_from, phi_to)), deadline)
        return out


def _union_over(history: list[tuple[int, int | Outcome]], starts: list[int], lo: int, hi: int,
                mask: int) -> int | Outcome:
    """`mask` with every state a sweep holds at grid openings lo..hi, or the first failure:
    its `history` holds these states (or this failure) from grid opening starts[j] on, in
    the order the sweep passes them (`starts` increasing, and lo, hi in the same terms)."""
    for _, held in history[max(bisect.bisect_right(starts, lo) - 1, 0):bisect.bisect_right(starts, hi)]:
        if isinstance(held, Outcome):
            return held
        mask |= held
    return mask


def _image(mask: int, move: Callable[[int], int | Outcome]) -> int | Outcome:
    """The union of `move(s)` over the states of `mask`, or the first failure among them."""
    out = 0
    for s in bits(mask):
        m = move(s)
        if isinstance(m, Outcome):
            return m
        out |= m
    return out
