"""Coulomb friction: when a state is *held* (a static equilibrium exists with every contact
force inside its friction cone) and when an edge *rolls* over its hinge-side vertex.

Held states are defined by a linear program over the contact forces (paper section 4.2,
`held_by_lp`). The planner's hot path uses the equivalent closed form `feasible_reactions`:
the zero-torque combinations of the friction-cone edges form a 2-D cone of reaction
directions, and since the reaction that balances gravity is G(beta) = (sin beta, cos beta) in
the cone frame, that cone is directly an interval of tilts beta. Feasibility grows with mu, so
"held for some mu in [mu_min, mu_max]" is feasibility at mu_max and "for every mu" at mu_min.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from palm_planner.errors import PalmInputError
from palm_planner.mechanics import (LEFT, ConeMechanics, Configuration, Configurations, clip_to_half_span,
                                    clip_to_limits, cross_z)


@dataclass(frozen=True)
class FrictionRange:
    """The friction coefficients the plan must be valid for."""

    mu_min: float = 0.0
    mu_max: float = 0.0

    def __post_init__(self) -> None:
        for name in ("mu_min", "mu_max"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise PalmInputError(f"{name} must be a finite number >= 0, got {v!r}")
        if self.mu_min > self.mu_max:
            raise PalmInputError(f"mu_min ({self.mu_min}) is greater than mu_max ({self.mu_max})")
        if self.mu_max >= 1.0:
            raise PalmInputError(f"mu_max ({self.mu_max}) must be below 1 (friction cones wider than 45 degrees)")

    @property
    def frictionless(self) -> bool:
        return self.mu_max == 0.0


def _cone_generators(contacts: np.ndarray, normals: np.ndarray, mu,
                     sense: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two edge forces of every contact's friction cone and their moments about the
    centre of mass (the origin), the generator first: fx, fy, moment (2C, ...) for the C edges
    n + mu t, then the C edges n - mu t. contacts, normals: (..., C, 2); mu: a number, or an
    array that broadcasts against them with two trailing axes of size 1. With `sense` (..., C)
    of +1/-1, a contact's cone is only its half whose friction points along +-tangent (sliding
    friction opposes the slip): its generators are then n and n +- mu t. The generator axis
    first, so each generator's numbers lie together, and the geometry is broadcast against
    the friction levels only where they meet."""
    mu = np.asarray(mu, dtype=float)
    mu = mu.reshape(mu.shape[:-2]) if mu.ndim >= 2 else mu        # against the problems' shape
    shapes = [contacts.shape[:-2], normals.shape[:-2], mu.shape] + ([] if sense is None else [np.shape(sense)[:-1]])
    ndim = len(np.broadcast_shapes(*shapes))

    def first(x: np.ndarray) -> np.ndarray:
        """(..., C) -> (C, ...), aligned against the problems' shape; contiguous, so what is
        computed from it has each generator's numbers together too."""
        x = np.ascontiguousarray(np.moveaxis(x, -1, 0))
        return x.reshape(x.shape[:1] + (1,) * (ndim - x.ndim + 1) + x.shape[1:])

    px, py = first(contacts[..., 0]), first(contacts[..., 1])
    nx, ny = first(normals[..., 0]), first(normals[..., 1])
    tx, ty = -ny, nx
    up = down = mu
    if sense is not None:
        side = first(np.asarray(sense, dtype=float))
        up, down = mu * np.where(side < 0, 0.0, 1.0), mu * np.where(side > 0, 0.0, 1.0)
    fx, fy = (np.concatenate(np.broadcast_arrays(n + up * t, n - down * t)) for n, t in ((nx, tx), (ny, ty)))
    return fx, fy, np.concatenate([px, px]) * fy - np.concatenate([py, py]) * fx


def feasible_reactions(contacts: np.ndarray, normals: np.ndarray, mu,
                       sense: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Interval [lo, hi] of the angle (from +y towards +x) of the net reaction that the contacts
    can exert with zero moment about the centre of mass; nan when none, +-inf when every
    direction can be balanced. contacts/normals: (..., C, 2), relative to the centre of mass;
    `sense` restricts contacts to half-cones (see _cone_generators)."""
    fx, fy, moment = _cone_generators(contacts, normals, mu, sense)
    tau = moment / (np.max(np.abs(moment), axis=0) + 1e-300)       # (max is exact)
    size = np.abs(tau)
    sign = (tau > 1e-12).view(np.int8) - (tau < -1e-12).view(np.int8)
    # the zero-moment edge rays: for each pair a < b of generators with moments of opposite
    # signs, |tau_a| f_b + |tau_b| f_a (each pair once: half the work of every ordered pair;
    # with each a, all its b at once)
    g = len(fx)
    directions = np.empty((g * (g - 1) // 2 + g,) + size.shape[1:])
    k = 0
    for a in range(g - 1):
        b = slice(a + 1, g)
        rays = directions[k:k + g - 1 - a]
        np.arctan2(size[a] * fx[b] + size[b] * fx[a], size[a] * fy[b] + size[b] * fy[a], out=rays)
        rays[sign[a] * sign[b] >= 0] = np.nan
        k += g - 1 - a
    # and a generator of no moment is such a ray itself
    alone = directions[k:]
    np.arctan2(fx, fy, out=alone)
    alone[size > 1e-12] = np.nan
    return _angular_hull(directions)


# directions spread over less than this lie in one open half-plane: the widest gap between
# them is the one that wraps around, so their hull is simply [smallest, largest]
_NARROW = math.pi - 1e-6


def _angular_hull(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smallest arc holding every (non-nan) direction of each problem, angles (N, ...) with
    its N directions first, as [lo, hi] centred nearest 0: the positive hull of the
    directions; nan if none, +-inf if they span more than half a turn. Most problems span less
    than half a turn: their arc comes from the smallest and the largest direction, with the
    very numbers `_angular_hull_sorted` gives (whose widest gap is then the wrapping one), and
    a problem without any is nan either way; the others go through that general method."""
    # fmin/fmax skip nan, so nan only where every direction is
    first, last = np.fmin.reduce(angles, axis=0), np.fmax.reduce(angles, axis=0)
    # problems without any direction come out nan here, as in the general method
    narrow = (last - first < _NARROW) | np.isnan(first)
    wrap = first + 2.0 * math.pi - last
    width = 2.0 * math.pi - wrap
    centre = np.mod(first + 0.5 * width + math.pi, 2.0 * math.pi) - math.pi
    lo, hi = centre - 0.5 * width, centre + 0.5 * width
    if not narrow.all():
        if narrow.ndim == 0:
            return _angular_hull_sorted(angles)
        rest = ~narrow
        lo[rest], hi[rest] = _angular_hull_sorted(np.moveaxis(angles[:, rest], 0, -1))
    return lo, hi


def _angular_hull_sorted(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`_angular_hull` of problems of any spread, their N directions last (..., N): the arc
    left by the widest gap between the sorted directions (the one wrapping around included)."""
    srt = np.sort(angles, axis=-1)                       # nan sort last
    finite = np.isfinite(srt)
    none = ~finite[..., 0]
    first = srt[..., 0]
    last = np.max(np.where(finite, srt, -np.inf), axis=-1)
    gaps = np.diff(srt, axis=-1)                         # nan where either side is missing
    gaps = np.where(np.isfinite(gaps), gaps, -np.inf)
    wrap = first + 2.0 * math.pi - last
    count = srt.shape[-1]
    if count > 1:
        inner_best = np.argmax(gaps, axis=-1)
        inner_gap = np.max(gaps, axis=-1)
        # the direction after the widest inner gap (flat indexing: take_along_axis costs more)
        rows = np.arange(inner_best.size).reshape(inner_best.shape) * count
        after = srt.reshape(-1)[rows + np.minimum(inner_best + 1, count - 1)]
    else:
        inner_gap, after = np.full(first.shape, -np.inf), first
    use_wrap = wrap >= inner_gap
    gap = np.where(use_wrap, wrap, inner_gap)
    start = np.where(use_wrap, first, after)
    width = 2.0 * math.pi - gap
    centre = np.mod(start + 0.5 * width + math.pi, 2.0 * math.pi) - math.pi
    lo, hi = centre - 0.5 * width, centre + 0.5 * width
    whole = (~none) & (width > math.pi + 1e-9)
    # two opposite directions and none between: their positive hull is a line, not the half
    # turn on either side of it (which one the widest gap picks is down to rounding), so no
    # direction but those two is balanced: empty, as for a tilt they are met at only in passing
    ends = np.abs(np.mod(srt - start[..., None] + 1e-12, math.pi) - 1e-12) <= 1e-12
    line = (~none) & (np.abs(width - math.pi) <= 1e-12) & np.all(ends | ~finite, axis=-1)
    none = none | line
    lo = np.where(none, np.nan, np.where(whole, -np.inf, lo))
    hi = np.where(none, np.nan, np.where(whole, np.inf, hi))
    return lo, hi


def held_regions(cfg: Configuration, mu) -> tuple[np.ndarray, np.ndarray]:
    """For every state at this opening: the beta interval where it is held with friction mu
    (the part touching the other palm or not), clipped to valid poses. mu = 0 gives the
    frictionless equivalence regions. mu may be an array of L levels: (L, 2m) intervals from
    one vectorised step, each row the same numbers as that level alone."""
    mu = np.asarray(mu, dtype=float)
    lo, hi = feasible_reactions(cfg.contacts, cfg.contact_normals, mu.reshape(mu.shape + (1, 1, 1)))
    return clip_to_limits(lo, hi, cfg.phi)


def held_regions_many(cfgs: Configurations, mu) -> tuple[np.ndarray, np.ndarray]:
    """`held_regions` at K openings at once: (L, K, 2m) intervals for the L levels of mu,
    each [:, k] the same numbers as held_regions at opening k."""
    mu = np.asarray(mu, dtype=float).reshape(-1)
    lo, hi = feasible_reactions(*cfgs.contact_arrays(), mu.reshape(mu.shape + (1, 1, 1, 1)))
    return clip_to_half_span(lo, hi, 0.5 * (math.pi - cfgs.phi)[None, :, None])


def push_tips(contacts: np.ndarray, normals: np.ndarray, phi, on_left: np.ndarray, mu) -> np.ndarray:
    """Whether and how each state tips while a change of opening closes the cone onto it, its
    palm P kept horizontal: (L, ..., S) int, +1 where it turns about its edge's start vertex,
    -1 about its end, 0 where it stays, for friction mu (L,) (bench/push_bench.py compares it
    with the simulator).

    The closing palm Q pushes the part's support vertex, so the part slides outward along P
    and, relative to Q, outward where the opening is at most a right angle (inward beyond):
    every friction force is mu times its normal force against the slip, and the three
    normal forces (the edge's two ends and the support vertex) are fixed by the part's
    equilibrium. Where one end of the edge would have to pull, the part turns about the other.
    Where no push can slide the part (the normal force on Q would have to pull, or the
    palms' friction lines cross the other way: a wedge, at openings near 2 atan(mu)), or
    the push moves nothing (the support vertex at the hinge), it is not taken as tipping.
    contacts, normals: (..., S, 3, 2) as Configuration has them, phi (...) broadcasting
    against them; on_left (S,): the state's palm. Elementwise arithmetic only, so any batch
    of openings gives the same bits as one opening alone."""
    mu = np.asarray(mu, dtype=float).reshape((-1,) + (1,) * (contacts.ndim - 2))
    n_p, n_q = normals[..., 0, :], normals[..., 2, :]
    sign_p = np.where(on_left, 1.0, -1.0)[:, None]            # outward along P is +-(tangent of n_p)
    out_p = sign_p * np.stack([-n_p[..., 1], n_p[..., 0]], -1)
    out_q = -sign_p * np.stack([-n_q[..., 1], n_q[..., 0]], -1)
    slip_q = np.where(np.asarray(phi, dtype=float) <= 0.5 * math.pi, 1.0, -1.0)[..., None, None]
    f_p = n_p - mu[..., None] * out_p                         # (L, ..., S, 2)
    f_q = n_q - mu[..., None] * slip_q * out_q
    den = cross_z(f_p, f_q)
    total = cross_z(n_p, f_q) / den                            # N0 + N1 (gravity's reaction is n_p)
    push = cross_z(f_p, n_p) / den                             # NQ
    r0, r1, rq = contacts[..., 0, :], contacts[..., 1, :], contacts[..., 2, :]
    k0, k1 = cross_z(r0, f_p), cross_z(r1, f_p)
    n1 = (-push * cross_z(rq, f_q) - total * k0) / (k1 - k0)
    n0 = total - n1
    # the support vertex's height above P: at the hinge (height 0) the push moves nothing
    height = (rq - r0)[..., 0] * n_p[..., 0] + (rq - r0)[..., 1] * n_p[..., 1]
    size = np.abs(r0[..., 0]) + np.abs(r0[..., 1]) + np.abs(r1[..., 0]) + np.abs(r1[..., 1])
    pushing = ((den * cross_z(n_p, n_q) > 0.0) & (push >= 0.0) & (total > 0.0) & (mu > 0.0)
               & (height > 1e-9 * size))
    tol = 1e-12 * total
    return np.where(pushing & (n1 < -tol), 1, np.where(pushing & (n0 < -tol), -1, 0))


def held_by_lp(contacts: np.ndarray, normals: np.ndarray, reaction: np.ndarray, mu: float,
               sense: np.ndarray | None = None) -> bool:
    """Reference definition: is there a set of contact forces, each inside its friction cone
    (or the half-cone given by `sense`), whose sum is `reaction` and whose moment about the
    centre of mass (the origin) is zero? The moment row is divided by the contacts' distance
    from the origin, so the solver's absolute tolerance means the same at any size (with lever
    arms of 0.1 mm it would otherwise let moments of a tenth of the forces pass as zero), and
    the tolerances are 1e-9, not HiGHS's 1e-7: a contact 1.4 um from the centre of mass beside
    others 0.1-0.6 mm away moved the answer 4e-5 rad at 1e-7."""
    from scipy.optimize import linprog   # the reference only: importing scipy costs every command ~1 s
    contacts = np.asarray(contacts, float)
    fx, fy, torques = _cone_generators(contacts, np.asarray(normals, float), mu, sense)
    scale = float(np.max(np.linalg.norm(contacts, axis=-1)))
    a_eq = np.vstack([fx, fy, torques / scale if scale > 0.0 else torques])
    b_eq = np.array([reaction[0], reaction[1], 0.0])
    res = linprog(np.zeros(len(torques)), A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs",
                  options={"primal_feasibility_tolerance": 1e-9, "dual_feasibility_tolerance": 1e-9})
    return bool(res.status == 0)


def gravity_reaction(beta: float) -> np.ndarray:
    """The reaction that holds the part against gravity, in the cone frame at tilt beta."""
    return np.array([math.sin(beta), math.cos(beta)])


@dataclass(frozen=True)
class Roll:
    """Rolling of a state over the vertex nearer the hinge (paper section 4.3)."""

    mu_crit: float
    direction: int     # sense of rotation about that vertex (+1 ccw)
    elevation: float   # palm elevation at which it rolls: atan(mu_crit)


def roll_of(mech: ConeMechanics, q: int) -> Roll | None:
    """Rolling data of state q, or None when its edge cannot rest on a palm alone."""
    edge, palm = q % mech.m, q // mech.m
    if not mech.part.is_statically_stable(edge):
        return None
    w0, w1 = mech.part.mu_crit(edge)
    # the hinge is towards the edge's end vertex on the left palm, its start on the right
    mu_c, direction = (w1, -1) if palm == LEFT else (w0, 1)
    return Roll(mu_crit=mu_c, direction=direction, elevation=math.atan(mu_c))


def roll_possibility(roll: Roll | None, friction: FrictionRange) -> str:
    """'certain', 'possible' or 'none' (paper section 4.3, over the friction range)."""
    if roll is None or friction.mu_max <= roll.mu_crit:
        return "none"
    return "certain" if friction.mu_min > roll.mu_crit else "possible"
