"""Changes of opening with one palm kept horizontal, as the search asks for them: from the end
of one tilt (a library opening) to the start of the next, for any state.

A change is tracked leg by leg between the openings of the tracker's sample grid (where it
samples anyway; the part rests at the end of each leg in the quasi-static model, so this is
the same outcome as one long segment). Along most legs a state just stays (`Tracker.stays`:
held at both ends at the smallest and the largest friction level, contacts on the palms, its
palm not rising to its rolling angle). Those legs are found for the whole grid at once, with
array operations on the very numbers the tracker would use, and jumped over; only the other
legs are tracked. The outcome from every (state, opening passed) on to a target opening is
kept: the search asks for changes to each library opening from many others, which share
those tails.
"""
from __future__ import annotations

import bisect
import math
import time

import numpy as np

from palm_planner.mechanics import LEFT, half_span
from palm_planner.tracking import SAMPLE_STEP, OutOfTime, Outcome, Pose, Tracker


class OpeningChanges:
    """Outcomes of changes of opening for one tracker over openings in [phi_min, phi_max]."""

    def __init__(self, tracker: Tracker, phi_min: float, phi_max: float):
        self.tracker = tracker
        self.k0 = math.ceil(phi_min / SAMPLE_STEP)
        self.k1 = math.floor(phi_max / SAMPLE_STEP)
        self._legs: dict[tuple[int, int, float, float], Outcome] = {}
        self._tails: dict[tuple[int, int, float, float], Outcome] = {}
        self._stay: dict[tuple[int, int, float, float], bool] = {}
        # per (side, opening up?): per state, the sorted lower grid indices of the legs it may
        # leave (built when a side is first needed)
        self._moving: dict[tuple[int, bool], list[list[int]]] = {}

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
            self._moving[(side, up)] = [(np.flatnonzero(~stays[:, q]) + self.k0).tolist()
                                        for q in range(stays.shape[1])]

    # --- changes -------------------------------------------------------------------------
    def change(self, q: int, side: int, phi_from: float, phi_to: float, deadline: float = math.inf) -> Outcome:
        """Outcome of changing the opening from phi_from to phi_to with palm `side` kept
        horizontal, for a part in state q; OutOfTime once time.monotonic() passes `deadline`
        (what is kept is complete)."""
        if phi_from == phi_to:
            return self._leg(q, side, phi_from, phi_to, deadline)
        tails = self._tails
        if (q, side, phi_from, phi_to) in tails:
            return tails[(q, side, phi_from, phi_to)]
        lo, hi = sorted((phi_from, phi_to))
        # the stops: phi_from, the grid openings k * SAMPLE_STEP strictly between (k = ka ..
        # kb - 1, in the order passed), phi_to
        ka, kb = math.floor(lo / SAMPLE_STEP) + 1, math.ceil(hi / SAMPLE_STEP)
        up = phi_to > phi_from
        last = kb - ka + 1

        def stop(j: int) -> float:
            if j == 0:
                return phi_from
            if j == last:
                return phi_to
            return (ka + j - 1 if up else kb - j) * SAMPLE_STEP

        # the grid index (lower end) of the leg from stop j to stop j + 1, 1 <= j <= last - 2
        leg_index = (lambda j: ka + j - 1) if up else (lambda j: kb - j - 1)
        moving = self._moving_legs(side, up)
        in_table = self.k0 <= ka and kb - 1 <= self.k1   # every grid leg's stays are known

        def next_move(s: int, j: int) -> int:
            """The first leg from stop j on that s may leave (`last`: none)."""
            if j == 0:
                if not self._stays(s, side, phi_from, stop(1)):
                    return 0
                j = 1
            if j < last - 1:               # grid legs j .. last - 2
                if not in_table:
                    return j
                legs, k = moving[s], leg_index(j)
                if up:
                    p = bisect.bisect_left(legs, k)
                    jj = legs[p] - ka + 1 if p < len(legs) else last
                else:
                    p = bisect.bisect_right(legs, k) - 1
                    jj = kb - 1 - legs[p] if p >= 0 else last
                if jj < last - 1:
                    return jj
            if j <= last - 1 and not self._stays(s, side, stop(last - 1), phi_to):
                return last - 1
            return last

        if (q, side, phi_from, phi_to) not in tails and time.monotonic() > deadline:
            raise OutOfTime
        stack = [(q, 0)]
        while stack:
            s, j = stack[-1]
            key = (s, side, stop(j), phi_to)
            if key in tails:
                stack.pop()
                continue
            jj = next_move(s, j)
            if jj == last:
                tails[key] = Outcome(frozenset([s]))
                stack.pop()
                continue
            here, there = stop(jj), stop(jj + 1)
            leg = self._leg(s, side, here, there, deadline)
            if leg.failure:
                tails[key] = leg
                stack.pop()
                continue
            pending = [(t, jj + 1) for t in leg.states if (t, side, there, phi_to) not in tails]
            if pending:
                stack.extend(pending)
                continue
            ends: set[int] = set()
            out = None
            for t in leg.states:
                tail = tails[(t, side, there, phi_to)]
                if tail.failure:
                    out = tail
                    break
                ends |= tail.states
            tails[key] = tails[(s, side, here, phi_to)] = out or Outcome(frozenset(ends))
            stack.pop()
        return tails[(q, side, phi_from, phi_to)]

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
