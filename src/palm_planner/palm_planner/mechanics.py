"""Frictionless quasi-static mechanics of a convex part pushed into the two-palm cone.

Conventions (CONTRACT section 1): hinge at the origin, gravity -y, pose (phi, beta) in radians
here. The *cone frame* is the world rotated by -beta: in it the bisector is vertical and only
the opening matters, so during a pure tilt the part's configuration in the cone frame is
rigid and only gravity turns. A state (edge i, palm P) fixes the part's orientation in the
cone frame; its contacts, and the set of gravity directions it can balance, follow in closed
form. In the cone frame the reaction needed to hold the part is G(beta) = (sin beta, cos beta),
so an angular interval of feasible reaction directions *is* an interval of beta.

States are indexed `palm * m + edge` (m hull edges; palm 0 = left, 1 = right).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from palm_planner.geometry import Part

LEFT, RIGHT = 0, 1
PALM_NAMES = ("left", "right")
BOUNDARY_TOL = 1e-9   # radians: a region endpoint this close to a valid-pose limit is that limit
COINCIDENT_TOL = 1e-9  # radians: states this close in orientation are one rest, flush on both palms
PIVOT_TIE_ROUNDING = 1e-9  # radians: a pivot gap this small is a tie to rounding (a symmetric pose)


@dataclass(frozen=True, order=True)
class State:
    """An edge of the hull lying flush on a palm."""

    edge: int
    palm: int

    def index(self, edge_count: int) -> int:
        return self.palm * edge_count + self.edge

    @staticmethod
    def from_index(q: int, edge_count: int) -> "State":
        return State(q % edge_count, q // edge_count)

    def __str__(self) -> str:
        return f"{self.edge}:{PALM_NAMES[self.palm]}"


def half_span(phi: float) -> float:
    """(pi - phi)/2: the tilt that makes one palm horizontal."""
    return 0.5 * (math.pi - phi)


def palm_elevation(phi: float, beta: float, palm: int) -> float:
    """Elevation above horizontal of one palm (CONTRACT section 1)."""
    h = half_span(phi)
    return h - beta if palm == LEFT else h + beta


def palm_elevations(phi: float, beta: float) -> tuple[float, float]:
    """Elevations above horizontal of the left and right palm."""
    return palm_elevation(phi, beta, LEFT), palm_elevation(phi, beta, RIGHT)


def is_valid_pose(phi: float, beta: float, tol: float = 1e-9) -> bool:
    return 0.0 < phi < math.pi and abs(beta) <= half_span(phi) + tol


def _rot(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def cross_z(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z of a x b for arrays of 2-vectors (last axis x, y)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def palm_normals(phi: float) -> tuple[np.ndarray, np.ndarray]:
    """Inward unit normals of the left and right palm in the cone frame."""
    h = half_span(phi)
    return np.array([math.sin(h), math.cos(h)]), np.array([-math.sin(h), math.cos(h)])


@dataclass(frozen=True)
class Configuration:
    """Every state of a part at one opening, in the cone frame (arrays indexed by state).

    contacts: (2m, 3, 2) contact points relative to the centre of mass: the resting edge's
    start and end vertex on palm P, and the support vertex on the other palm Q.
    contact_normals: (2m, 3, 2) the palms' inward normals at those contacts.
    """

    phi: float
    psi: np.ndarray            # (2m,) part orientation in the cone frame
    contacts: np.ndarray
    contact_normals: np.ndarray
    reach: np.ndarray          # (2m,) farthest contact's distance from the hinge, metres
    margin_coef: np.ndarray    # (2m, 2, 2): margins m0, m1 = A sin(beta) + B cos(beta)
    lo: np.ndarray             # (2m,) frictionless region in beta (-inf: to the limit)
    hi: np.ndarray


def clip_to_limits(lo: np.ndarray, hi: np.ndarray, phi: float) -> tuple[np.ndarray, np.ndarray]:
    """Intersect beta intervals with the valid range; an end at (or past) a limit becomes
    infinite, because no valid motion can leave through it."""
    h = half_span(phi)
    lo = np.where(lo <= -h + BOUNDARY_TOL, -np.inf, lo)
    hi = np.where(hi >= h - BOUNDARY_TOL, np.inf, hi)
    empty = (lo >= hi) | (lo >= h) | (hi <= -h)
    return np.where(empty, np.nan, lo), np.where(empty, np.nan, hi)


def clip_interval(lo: float, hi: float, phi: float) -> tuple[float, float]:
    """clip_to_limits of one interval, in plain floats (the event loop's scalar case)."""
    h = half_span(phi)
    lo = -math.inf if lo <= -h + BOUNDARY_TOL else lo
    hi = math.inf if hi >= h - BOUNDARY_TOL else hi
    if lo >= hi or lo >= h or hi <= -h:
        return math.nan, math.nan
    return lo, hi


def clip_to_half_span(lo: np.ndarray, hi: np.ndarray, h) -> tuple[np.ndarray, np.ndarray]:
    """clip_to_limits with the half span given (an array of them, one per opening)."""
    lo = np.where(lo <= -h + BOUNDARY_TOL, -np.inf, lo)
    hi = np.where(hi >= h - BOUNDARY_TOL, np.inf, hi)
    empty = (lo >= hi) | (lo >= h) | (hi <= -h)
    return np.where(empty, np.nan, lo), np.where(empty, np.nan, hi)


def keep_other_palm_end_inside(lo: np.ndarray, hi: np.ndarray, h, on_left) -> tuple[np.ndarray, np.ndarray]:
    """A state's region end where the other palm is horizontal (beta = -h on the left palm,
    +h on the right) is no rest (see `ConeMechanics._region_from_margins`): keep it just inside
    the valid range, so the limit clip does not make it an end no motion can pass. h may be
    an array of half spans (one per opening) and on_left broadcast against lo."""
    inside = h - 2.0 * BOUNDARY_TOL
    lo = np.where(on_left, np.maximum(lo, -inside), lo)
    hi = np.where(on_left, hi, np.minimum(hi, inside))
    return lo, hi


@dataclass(frozen=True)
class Configurations:
    """`Configuration`s at K openings, stacked: arrays (K, 2m, ...) indexed [opening, state]."""

    phi: np.ndarray            # (K,)
    psi: np.ndarray            # (K, 2m)
    contacts: np.ndarray | None   # (K, 2m, 3, 2); None (and no normals) from tiltmaps.fast_configurations
    reach: np.ndarray          # (K, 2m)
    margin_coef: np.ndarray    # (K, 2m, 2, 2)
    lo: np.ndarray             # (K, 2m)
    hi: np.ndarray
    contact_normals: np.ndarray | None = None   # (K, 2m, 3, 2)

    def contact_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(contacts, contact_normals) of configurations from `ConeMechanics.configure_many`."""
        # (cast: configure_many sets both; only tiltmaps.fast_configurations leaves them None)
        return cast(np.ndarray, self.contacts), cast(np.ndarray, self.contact_normals)


def _on_both_palms(n_l: np.ndarray, n_r: np.ndarray, d_l: np.ndarray, d_r: np.ndarray) -> np.ndarray:
    """The point x with n_l . x = d_l and n_r . x = d_r (the com of a part touching both palm
    lines), elementwise by Cramer's rule: the same numbers whatever the arrays' shapes, so a
    few states' configurations are bit for bit those of all (a LAPACK solve's last bits depend
    on how many right-hand sides it is given)."""
    n_l, n_r = np.asarray(n_l), np.asarray(n_r)
    det = n_l[..., 0] * n_r[..., 1] - n_l[..., 1] * n_r[..., 0]
    x = (d_l * n_r[..., 1] - n_l[..., 1] * d_r) / det
    y = (n_l[..., 0] * d_r - n_r[..., 0] * d_l) / det
    return np.stack([x, y], -1)


class ConeMechanics:
    """Frictionless statics of one part in the cone; configurations are cached per opening."""

    def __init__(self, part: Part, palm_length: float):
        self.part = part
        self.m = part.edge_count
        self.n_states = 2 * self.m
        self.vertices = part.hull_m - part.com_m            # metres, relative to the com
        self.palm_length = palm_length
        self.edges = np.arange(self.m)
        self.palms = np.repeat([LEFT, RIGHT], self.m)
        self._cache: dict[float, Configuration] = {}
        # edge a flush on the left palm and edge b on the right have one orientation where
        # pi - phi = nu_b - nu_a (mod 2 pi): those openings, in order, with the pairs of states
        a, b = np.meshgrid(np.arange(self.m), np.arange(self.m), indexing="ij")
        at = np.mod(math.pi - (part.normals[b] - part.normals[a]), 2.0 * math.pi).ravel()
        order = np.argsort(at, kind="stable")
        self._twin_openings = at[order]
        self._twin_pairs = np.stack([a.ravel(), b.ravel() + self.m], -1)[order]

    # --- placing the part ------------------------------------------------------------
    def psi(self, phi: float) -> np.ndarray:
        """Orientation (part frame -> cone frame) of every state at opening phi."""
        h = half_span(phi)
        nu = np.tile(self.part.normals, 2)
        return np.where(self.palms == LEFT, -0.5 * math.pi - h - nu, -0.5 * math.pi + h - nu)

    def push_into_cone(self, psi: np.ndarray, phi: float):
        """Rotated hull, com position and support vertices for orientations psi (cone frame):
        the part translated until it touches both palms."""
        n_l, n_r = palm_normals(phi)
        r = np.einsum("kij,vj->kvi", _rot(np.asarray(psi)), self.vertices)   # (k, m, 2)
        dl, dr = r @ n_l, r @ n_r
        jl, jr = np.argmin(dl, axis=1), np.argmin(dr, axis=1)
        com = _on_both_palms(n_l, n_r, -dl[np.arange(len(r)), jl], -dr[np.arange(len(r)), jr])   # (k, 2)
        return r, com, jl, jr

    def slip_rates(self, psi: np.ndarray, phi: float) -> np.ndarray:
        """(k, 2): how fast the left and right contact points slide along their palms, in the
        palm tangent t = (-n_y, n_x), per unit increase of psi, for the part pushed into the
        cone (both contacts kept). Sliding friction acts against it."""
        return self.two_contacts_many(np.asarray(psi, dtype=float)[None, :], np.array([phi]))[2][0]

    def two_contacts_many(self, psi: np.ndarray, phis: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For the part pushed into the cone at orientations psi (K, J), K openings phis: the
        left and right contact points relative to the com (K, J, 2, 2), the palm normals
        (K, 2, 2) and the contacts' slip rates (K, J, 2, as `slip_rates`), in one vectorised
        step (what the jam rests of many openings need; the vertices as configure_many finds
        them, `_pushed_many`)."""
        k_n, j_n = psi.shape
        n_l, n_r, r, _, _, jl, jr = self._pushed_many(psi, 0.5 * (math.pi - phis))
        kk, jj = np.arange(k_n)[:, None], np.arange(j_n)[None, :]
        rl, rr = r[kk, jj, jl], r[kk, jj, jr]                        # (K, J, 2)
        # d/dpsi of a vertex R(psi) v is the perpendicular J r; the com moves so that both
        # contact vertices stay on their palm lines: n . (dcom + J r_j) = 0
        jrl = np.stack([-rl[..., 1], rl[..., 0]], -1)
        jrr = np.stack([-rr[..., 1], rr[..., 0]], -1)
        nl, nr = n_l[:, None, :], n_r[:, None, :]
        dcom = _on_both_palms(nl, nr, -(jrl[..., 0] * nl[..., 0] + jrl[..., 1] * nl[..., 1]),
                              -(jrr[..., 0] * nr[..., 0] + jrr[..., 1] * nr[..., 1]))
        vl, vr = dcom + jrl, dcom + jrr
        rates = np.stack([vl[..., 0] * -nl[..., 1] + vl[..., 1] * nl[..., 0],
                          vr[..., 0] * -nr[..., 1] + vr[..., 1] * nr[..., 0]], -1)
        return np.stack([rl, rr], 2), np.stack([n_l, n_r], 1), rates

    def com_height(self, theta: float, phi: float, beta: float) -> float:
        """U(theta): height of the centre of mass of the part pushed into the cone at world
        orientation theta (metres)."""
        _, com, _, _ = self.push_into_cone(np.array([theta - beta]), phi)
        c = com[0]
        return float(math.sin(beta) * c[0] + math.cos(beta) * c[1])

    # --- per-opening configuration ----------------------------------------------------
    def configure(self, phi: float) -> Configuration:
        cfg = self._cache.get(phi)
        return cfg if cfg is not None else self._keep(self._configure(phi))

    def _keep(self, cfg: Configuration) -> Configuration:
        if len(self._cache) > 20000:
            self._cache.clear()
        self._cache[cfg.phi] = cfg
        return cfg

    def _configure(self, phi: float) -> Configuration:
        m = self.m
        psi = self.psi(phi)
        r, com, jl, jr = self.push_into_cone(psi, phi)
        n_l, n_r = palm_normals(phi)
        on_left = self.palms == LEFT
        n_p = np.where(on_left[:, None], n_l, n_r)
        n_q = np.where(on_left[:, None], n_r, n_l)
        k = np.arange(self.n_states)
        i0, i1 = self.edges[k % m], (self.edges[k % m] + 1) % m
        j = np.where(on_left, jr, jl)
        r0, r1, rj = r[k, i0], r[k, i1], r[k, j]
        contacts = np.stack([r0, r1, rj], 1)
        normals = np.stack([n_p, n_p, n_q], 1)
        reach = np.linalg.norm(contacts + com[:, None, :], axis=2).max(axis=1)
        k0, k1, kj = cross_z(r0, n_p), cross_z(r1, n_p), cross_z(rj, n_q)
        d = cross_z(n_p, n_q)
        # f_P = (nQy sin b - nQx cos b)/d ; f_Q = (-nPy sin b + nPx cos b)/d
        fp = np.stack([n_q[:, 1], -n_q[:, 0]], -1) / d[:, None]
        fq = np.stack([-n_p[:, 1], n_p[:, 0]], -1) / d[:, None]
        m0 = -(fp * k0[:, None] + fq * kj[:, None])
        m1 = fp * k1[:, None] + fq * kj[:, None]
        coef = np.stack([m0, m1], 1)
        lo, hi = self._region_from_margins(coef, phi, on_left)
        lo, hi = self.close_twin_gaps(np.array([phi]), psi[None], lo[None], hi[None])
        lo, hi = lo[0], hi[0]
        return Configuration(phi=phi, psi=psi, contacts=contacts, contact_normals=normals,
                             reach=reach, margin_coef=coef, lo=lo, hi=hi)

    def configure_many(self, phis, chunk_elements: int = 1 << 17, states=None) -> "Configurations":
        """`configure` at many openings in one vectorised step: the same numbers as
        `configure(phi)` at each opening, bit for bit (the same operations in the same order;
        test_mechanics checks it), so maps computed from these agree with the tracker's.
        Openings go in chunks of about `chunk_elements` (opening, state, vertex) triples, so
        the arrays stay in cache. `states` (indices): only those states' rows, in that order
        (the same numbers: every step is elementwise over states), for a question about one
        state at many poses."""
        phis = np.asarray(phis, dtype=float).reshape(-1)
        states = np.arange(self.n_states) if states is None else np.asarray(states, dtype=np.intp).reshape(-1)
        per = max(1, chunk_elements // (max(1, len(states)) * self.m))
        if len(phis) > per:
            parts = [self._configure_many(phis[i:i + per], states) for i in range(0, len(phis), per)]
            return Configurations(phis, *(np.concatenate([getattr(p, f) for p in parts])
                                          for f in ("psi", "contacts", "reach", "margin_coef", "lo", "hi",
                                                    "contact_normals")))
        return self._configure_many(phis, states)

    def configure_each(self, many: "Configurations") -> list[Configuration]:
        """The `Configuration` of each opening of `many` (configure's numbers), kept as
        `configure` keeps them."""
        contacts, normals = many.contact_arrays()
        out = []
        for k, phi in enumerate(many.phi.tolist()):
            cfg = self._cache.get(phi)
            out.append(cfg if cfg is not None else self._keep(Configuration(
                phi=phi, psi=many.psi[k], contacts=contacts[k], contact_normals=normals[k],
                reach=many.reach[k], margin_coef=many.margin_coef[k], lo=many.lo[k], hi=many.hi[k])))
        return out

    def _pushed_many(self, psi: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, ...]:
        """push_into_cone at K openings (half spans h, (K,)), each with its own orientations
        psi (K, X), written out: palm normals n_l, n_r (K, 2), rotated vertices r (K, X, m, 2),
        their distances along each palm's normal dl, dr (K, X, m) and the support vertices jl,
        jr (K, X)."""
        k_n = len(h)
        sh = np.fromiter(map(math.sin, h.tolist()), float, k_n)     # palm_normals uses math.sin
        ch = np.fromiter(map(math.cos, h.tolist()), float, k_n)
        n_l = np.stack([sh, ch], -1)                                 # (K, 2)
        n_r = np.stack([-sh, ch], -1)
        c, s = np.cos(psi)[:, :, None], np.sin(psi)[:, :, None]       # _rot, then the einsum
        vx, vy = self.vertices[:, 0], self.vertices[:, 1]            # of push_into_cone written out
        r = np.stack([c * vx + (-s) * vy, s * vx + c * vy], -1)      # (K, X, m, 2)
        dl = np.matmul(r, n_l[:, None, :, None])[..., 0]             # (K, X, m)
        dr = np.matmul(r, n_r[:, None, :, None])[..., 0]
        return n_l, n_r, r, dl, dr, np.argmin(dl, axis=2), np.argmin(dr, axis=2)

    def _configure_many(self, phis: np.ndarray, states: np.ndarray) -> "Configurations":
        k_n, m, s_n = len(phis), self.m, len(states)
        h = 0.5 * (math.pi - phis)                                  # half_span, elementwise
        nu = np.tile(self.part.normals, 2)[states]
        left = self.palms[states] == LEFT
        psi = np.where(left, (-0.5 * math.pi - h[:, None]) - nu, (-0.5 * math.pi + h[:, None]) - nu)
        n_l, n_r, r, dl, dr, jl, jr = self._pushed_many(psi, h)
        kk, ss = np.arange(k_n)[:, None], np.arange(s_n)[None, :]
        com = _on_both_palms(n_l[:, None, :], n_r[:, None, :], -dl[kk, ss, jl], -dr[kk, ss, jr])   # (K, S, 2)
        # _configure
        n_p = np.where(left[None, :, None], n_l[:, None, :], n_r[:, None, :])  # (K, S, 2)
        n_q = np.where(left[None, :, None], n_r[:, None, :], n_l[:, None, :])
        i0 = self.edges[states % m]
        i1 = (i0 + 1) % m
        j = np.where(left, jr, jl)
        r0, r1, rj = r[kk, ss, i0[None, :]], r[kk, ss, i1[None, :]], r[kk, ss, j]
        contacts = np.stack([r0, r1, rj], 2)                         # (K, S, 3, 2)
        normals = np.stack([n_p, n_p, n_q], 2)
        reach = np.linalg.norm(contacts + com[:, :, None, :], axis=3).max(axis=2)
        k0, k1, kj = cross_z(r0, n_p), cross_z(r1, n_p), cross_z(rj, n_q)
        d = cross_z(n_p, n_q)
        fp = np.stack([n_q[..., 1], -n_q[..., 0]], -1) / d[..., None]
        fq = np.stack([-n_p[..., 1], n_p[..., 0]], -1) / d[..., None]
        m0 = -(fp * k0[..., None] + fq * kj[..., None])
        m1 = fp * k1[..., None] + fq * kj[..., None]
        coef = np.stack([m0, m1], 2)                                 # (K, S, 2, 2)
        c = np.arctan2(coef[..., 0], coef[..., 1])
        lo = np.max(c - 0.5 * math.pi, axis=2)
        hi = np.min(c + 0.5 * math.pi, axis=2)
        lo, hi = keep_other_palm_end_inside(lo, hi, h[:, None], left[None, :])
        lo, hi = clip_to_half_span(lo, hi, h[:, None])
        lo, hi = self.close_twin_gaps(phis, psi, lo, hi, states)
        return Configurations(phis, psi, contacts, reach, coef, lo, hi, normals)

    @staticmethod
    def _region_from_margins(coef: np.ndarray, phi: float, on_left: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The beta interval where both margins are positive: each margin is R cos(beta - c),
        positive on (c - pi/2, c + pi/2); the valid range is shorter than pi.

        Where the other palm is horizontal (beta = -h for a state on the left palm, +h on the
        right) a state can only be balanced if its own palm pushes nothing: the part then
        stands on one vertex with the centre of mass exactly above it, an unstable equilibrium
        (mechanics-facts 1), not a rest. A region end there is kept just inside the valid range,
        so that the limit clip does not turn it into an end no motion can pass (at such
        openings, e.g. a square at 45 degrees, the model used to keep the part balanced there)."""
        c = np.arctan2(coef[..., 0], coef[..., 1])          # (2m, 2)
        lo = np.max(c - 0.5 * math.pi, axis=1)
        hi = np.min(c + 0.5 * math.pi, axis=1)
        lo, hi = keep_other_palm_end_inside(lo, hi, half_span(phi), on_left)
        return clip_to_limits(lo, hi, phi)

    def close_twin_gaps(self, phis: np.ndarray, psi: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                        states: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Regions (K, S) at openings phis (K,) made to meet where two labels are one rest
        flush on both palms (`twins`): their ends where one hands the part to the other come
        from different numbers and can miss each other by rounding (a square at 90 degrees:
        (-inf, 0] and [2.2e-16, inf)), which left tilts in between with no label at rest. A gap
        of up to COINCIDENT_TOL is closed by each label reaching the other's end. `states`: the
        states of the columns (None: all, in order); with a twin outside them, those openings'
        regions are taken from all states (the same numbers: each step is elementwise)."""
        k_idx, pairs = self._twins_near(phis)
        if not len(k_idx):
            return lo, hi
        everyone = np.arange(self.n_states)
        if states is not None and not np.array_equal(np.sort(states), everyone):
            ks = np.unique(k_idx)
            full = self._configure_many(phis[ks], everyone)
            lo, hi = lo.copy(), hi.copy()
            lo[ks], hi[ks] = full.lo[:, states], full.hi[:, states]
            return lo, hi
        col = np.empty(self.n_states, dtype=np.intp)
        col[everyone if states is None else states] = np.arange(self.n_states)
        ca, cb = col[pairs[:, 0]], col[pairs[:, 1]]
        twin = one_rest(psi[k_idx, ca], psi[k_idx, cb])
        k_idx, ca, cb = k_idx[twin], ca[twin], cb[twin]
        lo, hi = lo.copy(), hi.copy()
        for x, y in ((ca, cb), (cb, ca)):             # x's region ends below y's begins
            gap = lo[k_idx, y] - hi[k_idx, x]
            near = (gap > 0.0) & (gap <= COINCIDENT_TOL)
            k, x, y = k_idx[near], x[near], y[near]
            top, bottom = hi[k, x], lo[k, y]
            hi[k, x], lo[k, y] = bottom, top
        return lo, hi

    def _twins_near(self, phis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(opening index, (left state, right state)) of every pair of states that may be
        twins at these openings (within twice COINCIDENT_TOL of their common opening)."""
        at = self._twin_openings
        a = np.searchsorted(at, phis - 2.0 * COINCIDENT_TOL, side="left")
        b = np.searchsorted(at, phis + 2.0 * COINCIDENT_TOL, side="right")
        hit = np.flatnonzero(b > a)
        if not len(hit):
            return hit, np.empty((0, 2), dtype=np.intp)
        counts = (b - a)[hit]
        k_idx = np.repeat(hit, counts)
        first = np.repeat(a[hit] - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
        return k_idx, self._twin_pairs[first + np.arange(len(k_idx))]

    # --- queries -----------------------------------------------------------------------
    def orientation(self, q: int, phi: float, beta: float) -> float:
        """World orientation of the part in state q."""
        return float(self.configure(phi).psi[q] + beta)

    def is_stable(self, q: int, phi: float, beta: float) -> bool:
        """Closed-form test: the resting palm's reaction falls strictly inside the edge and
        both reactions are compressive (both palms at or above horizontal)."""
        if not is_valid_pose(phi, beta):
            return False
        cfg = self.configure(phi)
        return bool(in_region(cfg.lo[q], cfg.hi[q], beta))

    def stable_states(self, phi: float, beta: float) -> list[int]:
        cfg = self.configure(phi)
        return [q for q in range(self.n_states) if in_region(cfg.lo[q], cfg.hi[q], beta)]

    def pivot_direction(self, q: int, phi: float, beta: float) -> int:
        """Sense (+1 ccw, -1 cw) in which the part turns when state q is lost at this pose:
        about the edge's start vertex when that margin is the smaller one, else its end."""
        return pivot_sign(self.configure(phi).margin_coef[q].ravel().tolist(), beta)

    def pivot_coefficients(self, q: int, phi: float, tie: float) -> tuple[list[float], bool]:
        """What the senses a part leaving q at this opening may turn in depend on, whatever
        the tilt (`pivot_senses_of`): the margins' coefficients (a0, b0, a1, b1) and whether
        the two pivots are within `tie` (rad) of a tie (`pivot_gap`) or tie exactly
        (`PIVOT_TIE_ROUNDING`: then which margin fails first is the last bit's call, and
        another computation of the same numbers may round the other way)."""
        coef = self.configure(phi).margin_coef[q]
        return coef.ravel().tolist(), bool(pivot_gap(coef) < max(tie, PIVOT_TIE_ROUNDING))

    def kinks(self, q: int, phi: float, direction: int) -> list[tuple[int, float]]:
        """The other states in the order a part leaving q in `direction` meets them, with the
        rotation needed to reach each (U(theta) has a kink at every state). States with q's own
        orientation (an edge flush on each palm: the same rest under another label) come
        first, with no rotation."""
        psi = self.configure(phi).psi
        delta = np.mod((psi - psi[q]) * direction, 2.0 * math.pi)
        delta = np.where((delta <= COINCIDENT_TOL) | (delta >= 2.0 * math.pi - COINCIDENT_TOL), 0.0, delta)
        order = np.argsort(delta, kind="stable")
        return [(int(t), float(delta[t])) for t in order if t != q]

    def twins(self, phi: float) -> tuple[tuple[int, ...], ...]:
        """For every state, the others with its orientation at this opening: its edge flush on
        its palm and another edge flush on the other palm, one rest under two labels."""
        return self.twins_many(self.configure(phi).psi[None, :])[0]

    def twins_many(self, psi: np.ndarray) -> list[tuple[tuple[int, ...], ...]]:
        """`twins` at K openings from the states' orientations there, psi (K, 2m)."""
        close = one_rest(psi[:, :, None], psi[:, None, :]) & ~np.eye(psi.shape[1], dtype=bool)
        none = ((),) * psi.shape[1]
        return [tuple(tuple(int(t) for t in np.flatnonzero(row)) for row in rows) if some else none
                for rows, some in zip(close, close.any(axis=(1, 2)).tolist())]

    def landing(self, q: int, phi: float, beta: float, direction: int) -> int:
        """Frictionless fall from q at a fixed pose: the part turns downhill in `direction`
        until the first kink that is a local minimum of U (low kinetic energy); a state with the
        same orientation (flush on both palms) that holds takes over without any rotation."""
        cfg = self.configure(phi)
        for t, _ in self.kinks(q, phi, direction):
            if in_region(cfg.lo[t], cfg.hi[t], beta):
                return t
        raise RuntimeError("no stable state at a valid pose: the part model is inconsistent")


def one_rest(psi_a: np.ndarray, psi_b: np.ndarray) -> np.ndarray:
    """Whether states of orientations psi_a and psi_b (elementwise) are one rest under two labels
    (flush on both palms): the one test of twins for `ConeMechanics.twins`, its regions'
    gaps and the array maps (tiltmaps), which must agree on it."""
    return np.abs(np.mod(psi_a - psi_b + math.pi, 2.0 * math.pi) - math.pi) <= COINCIDENT_TOL


def pivot_sign(coef: list[float], beta: float) -> int:
    """+1 where the margin about the edge's start vertex is the smaller one at tilt beta, else
    -1; coef: a state's margin_coef flattened (a0, b0, a1, b1), each margin a sin + b cos. Two
    products and a sum per margin, as the array maps compute it (tiltmaps._pivot_sense)."""
    s, c = math.sin(beta), math.cos(beta)
    return 1 if coef[0] * s + coef[1] * c < coef[2] * s + coef[3] * c else -1


def pivot_senses_of(coef: list[float], tied: bool, beta: float) -> tuple[int, ...]:
    """The senses the part may turn in when a state is lost at tilt beta, from the state's
    `pivot_coefficients` at that opening: the pivot's, and the other one too where they tie."""
    d = pivot_sign(coef, beta)
    return (d, -d) if tied else (d,)


def pivot_gap(margin_coef: np.ndarray) -> np.ndarray:
    """(...,) rad: the tilt between the zeros of a state's two margins (`margin_coef` (..., 2, 2),
    each margin R cos(beta - c)), the same at either end of its region: where the part leaves
    the state about one vertex, the other vertex's margin fails too after this much more tilt.
    Near zero U is nearly flat on both sides of the kink the part leaves (a pivot tie, as where
    a state's exit comes at the end of a full tilt), so the sense of its fall is set by what
    the quasi-static model leaves out: the simulated part went either way at a gap of 1.2 deg."""
    c = np.arctan2(margin_coef[..., 0], margin_coef[..., 1])
    d = np.abs(c[..., 0] - c[..., 1])
    return np.minimum(d, 2.0 * math.pi - d)


def in_region(lo: float, hi: float, beta: float) -> bool:
    """Membership of a closed-form region (nan = empty); ends at the limits are infinite."""
    return bool(lo <= beta <= hi) if not math.isnan(lo) else False
