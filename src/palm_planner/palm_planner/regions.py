"""Held regions of every state at one opening, at each friction level of a tracker, with what
falls need there (the ring of orientations, the two-vertex jam rests, the push of a closing
palm): the tables the event loop (tracking) reads number by number."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from palm_planner.friction import feasible_reactions, push_tips
from palm_planner.mechanics import ConeMechanics, Configuration, clip_to_half_span

TWO_PI = 2.0 * math.pi
JAM_FRACTIONS = np.array([0.1, 0.3, 0.5, 0.7, 0.9])   # where two-vertex rests are checked in a stretch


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
    ring: np.ndarray         # states in order of orientation (the kinks of U, ccw)
    ring_pos: np.ndarray     # position of each state in the ring
    ring_psi: np.ndarray     # their orientations, increasing, in [0, 2 pi)
    jam_psi: np.ndarray      # (2m, J) orientations sampled between ring[g] and ring[g+1]
    # "rests" -> the jam rests (Regions.jams): with those of many openings by Tracker.prepare,
    # or when a fall first needs them; (p, direction, gap, level) -> what falls read of them
    # (jams_met)
    jam_tables: dict = field(default_factory=dict, compare=False, repr=False)
    twins: tuple[tuple[int, ...], ...] = ()   # per state: the others with its orientation (flush on both palms)
    pushes: list = field(default_factory=list, compare=False, repr=False)   # `push`, once computed

    @cached_property
    def rows(self) -> "RegionRows":
        """The same numbers as Python lists, for the event loop (a numpy scalar costs ~10x a float)."""
        return RegionRows(self.lo.tolist(), self.hi.tolist(), self.zero[0].tolist(), self.zero[1].tolist(),
                          self.ring.tolist(), self.ring_pos.tolist(), self.ring_psi.tolist(),
                          self.jam_psi.tolist(), self.cfg.reach.tolist())

    def held(self, level: int, q: int, beta: float) -> bool:
        return self.rows.lo[level][q] <= beta <= self.rows.hi[level][q]   # nan: an empty region

    def jams(self, direction: int, gap: int, mech: ConeMechanics) -> tuple[np.ndarray, np.ndarray]:
        """Beta intervals (levels, samples) over which a part falling on two vertices (turning
        in `direction`, +1: psi increasing) comes to rest at the orientations sampled in one
        gap of the ring (`jam_psi[gap]`), with friction of each level; computed by
        Tracker.prepare with other openings' or when a fall first needs one, for every gap
        and both directions at once (a fall crosses about a
        third of the gaps, but one batch of all costs less than three small ones: the cost
        is numpy's per-call overhead). Both contacts slide during such a fall, so each
        friction force lies on the half of its cone that opposes the slip: the part stops
        where those half-cones can balance gravity (a squeeze that needs friction along the
        slip at one contact cannot build up from a slow fall)."""
        tables = self.jam_tables.get("rests")
        if tables is None:
            tables = self.jam_tables["rests"] = self._jam_rests(mech)
        k = 0 if direction > 0 else 1
        return tables[0][k, :, gap], tables[1][k, :, gap]

    def jams_met(self, p: int, direction: int, gap: int, level: int,
                 mech: ConeMechanics) -> list[tuple[float, float, float]]:
        """The jam rests of one gap at one friction level in the order a part falling from the
        ring's p-th orientation in `direction` meets them: (how far past that orientation, in
        `direction`, lo, hi), as floats (a fall reads them number by number, and the same few
        come up again and again), kept."""
        key = (p, direction, gap, level)
        out = self.jam_tables.get(key)
        if out is None:
            lo, hi = self.jams(direction, gap, mech)
            psi = self.rows.ring_psi[p]
            out = [(((x - psi) * direction) % TWO_PI, a, b)
                   for x, a, b in zip(self.rows.jam_psi[gap], lo[level].tolist(), hi[level].tolist())]
            out = self.jam_tables[key] = out if direction > 0 else out[::-1]
        return out

    def _jam_rests(self, mech: ConeMechanics) -> tuple[np.ndarray, np.ndarray]:
        """lo, hi (direction +1 / -1, level, gap, sample) of every jam rest at this opening."""
        contacts, normals, mus, sense = jam_problems([self], mech)
        lo, hi = feasible_reactions(contacts, normals, mus, sense)
        return self.jam_rests_of(lo[0], hi[0])

    def jam_rests_of(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`_jam_rests` from the answers (level with friction, direction, sample) to its problems."""
        shape = (2, len(self.levels)) + self.jam_psi.shape
        none = np.full((2, len(self.levels) - lo.shape[0], lo.shape[-1]), math.nan)
        return (np.concatenate([none, lo.transpose(1, 0, 2)], 1).reshape(shape),
                np.concatenate([none, hi.transpose(1, 0, 2)], 1).reshape(shape))

    @property
    def push(self) -> list[list[int]]:
        """[state][level]: the sense in which the state tips (0: none) while a change of
        opening closes the cone onto it with its palm kept horizontal (`push_tips`; computed
        by Tracker.prepare with other openings', or when first needed)."""
        if not self.pushes:
            on_left = np.arange(len(self.cfg.psi)) < len(self.cfg.psi) // 2     # states 0..m-1: the left palm
            self.pushes.extend(push_tips(self.cfg.contacts, self.cfg.contact_normals, self.cfg.phi, on_left,
                                         self.levels).T.tolist())
        return self.pushes

    def friction_to_hold(self, q: int, beta: float) -> float:
        """The smallest friction level that holds q at beta (mu_max when none does)."""
        lo, hi = self.rows.lo, self.rows.hi           # (`held`, level by level)
        for k, mu in enumerate(self.levels):
            if lo[k][q] <= beta <= hi[k][q]:
                return mu
        return self.levels[-1]


def jam_problems(regions: list[Regions], mech: ConeMechanics) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The friction problems of every jam rest at the openings of `regions` (one tracker's,
    so the same friction levels), for feasible_reactions, in arrays that broadcast to
    (opening, level with friction, direction +1 / -1, sample): contacts and normals (...,
    contact, xy), friction (level, 1, 1, 1, 1) and the slip senses (..., contact); the
    geometry is the same at every level and the contacts in both directions, so it is not
    repeated. The geometry of every opening in one vectorised step
    (ConeMechanics.two_contacts_many), so an opening's problems are the same numbers in a
    batch of many as alone."""
    psi = np.stack([reg.jam_psi.ravel() for reg in regions])
    contacts, normals, rate = mech.two_contacts_many(psi, np.array([reg.cfg.phi for reg in regions]))
    mus = [mu for mu in regions[0].levels if mu > 0.0]     # a fall without friction is never jammed
    r = rate[:, None] * np.array([1.0, -1.0])[None, :, None, None]     # directions +1, -1
    sense = np.where(np.abs(r) > 1e-12, -np.sign(r), 0.0)[:, None]
    return contacts[:, None, None], normals[:, None, None, None], np.array(mus)[:, None, None, None, None], sense


def at_least_frictionless(lo: np.ndarray, hi: np.ndarray, zero_lo: np.ndarray,
                          zero_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Held regions with friction that hold at least the frictionless region (nan: empty): an
    equilibrium without friction is one with any, but the two are computed apart, and where a
    region's end lies exactly on a pose (a square in a right-angled cone: every state flush on
    both palms, regions ending at beta = 0) the friction one rounded a hair short of it."""
    return np.fmin(lo, zero_lo), np.fmax(hi, zero_hi)


def level_regions(contacts: np.ndarray, normals: np.ndarray, mu: float, h: np.ndarray, zero_lo: np.ndarray,
                  zero_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Held regions at one friction level at many openings, the numbers of `Tracker.regions`:
    without friction the frictionless regions themselves, else the LP's intervals clipped to
    valid poses (half span h) and holding at least the frictionless region."""
    if mu == 0.0:
        return zero_lo, zero_hi
    lo, hi = feasible_reactions(contacts, normals, mu)
    return at_least_frictionless(*clip_to_half_span(lo, hi, h), zero_lo, zero_hi)


@dataclass(frozen=True)
class RegionRows:
    """A Regions' arrays as lists: lo/hi [level][state], zero_lo/zero_hi [state], the ring,
    jam orientations [gap][sample] and reach [state]."""

    lo: list
    hi: list
    zero_lo: list
    zero_hi: list
    ring: list
    ring_pos: list
    ring_psi: list
    jam_psi: list
    reach: list
