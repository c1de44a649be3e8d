"""Frictionless transition maps of pure tilts at many openings at once (numpy).

A frictionless pure tilt at opening phi is the chain of `Tracker.frictionless_tilt`: the part
leaves its state at the end of the state's region (beta falls during a cw tilt, so it leaves
at `lo`; during a ccw tilt at `hi`), a state with the same orientation (flush on both palms)
takes over without moving when its region goes on, otherwise the part falls in its pivot's
sense to the first state of the ring whose region holds that tilt, and so on until a region
reaches the end of the tilt. Every region a chain passes through is entered at a point inside
it, so where a state is left does not depend on where it was entered: the step from a state
is a function of the state alone (`step_table`), and a tilt's map is that function iterated.

With a fall lag (`Tracker.fall_lag`) a falling part may land on every state whose region
meets the tilts from the exit to the lag further, so a step from a state is a set of states
(`lag_step_table`, still a function of the state alone: every landing is inside its region)
and a tilt's map sends a state to the set of states its chains may end in (`chain_sets`).
So does a pivot tie (`Tracker.pivot_tie`, and exact ties always: `PIVOT_TIE_ROUNDING`): the
part left there may fall in either sense.

The tables use the numbers of `ConeMechanics.configure_many` (bit for bit those of
`configure`) and the same comparisons as `frictionless_tilt`, in the same order, so the maps
are the tracker's (test_tiltmaps checks it on random parts, with and without a lag).
"""
from __future__ import annotations

import math

import numpy as np
import numpy.ma  # noqa: F401  (np.unique imports it on its first call, 15-25 ms; here that is import time)

from palm_planner.mechanics import (COINCIDENT_TOL, PIVOT_TIE_ROUNDING, ConeMechanics, Configurations,
                                    clip_to_half_span, keep_other_palm_end_inside, one_rest, pivot_gap)

FAIL = -1      # the tilt must not be used from this state: a contact would leave the palm
ABSENT = -2    # the state cannot rest at the tilt's start (not in the transition map)
_END = -3      # step table: the chain ends in this state
FAIL_REASON = "a contact would leave the palm"


def fast_configurations(mech: ConeMechanics, phis) -> Configurations:
    """What the maps need of `configure_many` (psi, reach, margins, regions; no contacts) in
    O(openings x states) instead of O(openings x states x vertices): the vertex on the other
    palm is found from the edge normals (the support vertex of a convex hull in a direction)
    instead of a minimum over every vertex, and the centre of mass from the 2x2 system in
    closed form. Equal to `configure_many` up to rounding; at an opening where an edge is flush
    on the other palm (a tie between two support vertices) it may pick the other one. The
    library samples maps with these and takes every motion's map from `configure_many`."""
    phis = np.asarray(phis, dtype=float).reshape(-1)
    m = mech.m
    h = 0.5 * (math.pi - phis)[:, None]                              # (K, 1)
    left = (mech.palms == 0)[None, :]                                # (1, S)
    nu = np.tile(mech.part.normals, 2)[None, :]
    edge = np.tile(np.arange(m), 2)
    sign = np.where(left, -1.0, 1.0)                                 # psi = base + sign * h
    base = -0.5 * math.pi - nu
    psi = base + sign * h
    sh, ch = np.sin(h), np.cos(h)
    # support vertex on the other palm: the vertex whose normal cone holds theta
    normals = mech.part.normals
    unwrapped = normals[0] + np.concatenate([[0.0], np.cumsum(np.mod(np.diff(normals), 2.0 * math.pi))])
    theta = (nu - normals[0]) - sign * (2.0 * h)
    theta -= (2.0 * math.pi) * np.floor(theta / (2.0 * math.pi))
    j = np.searchsorted(unwrapped - normals[0], theta, side="left")
    j[j == m] = 0
    cb, sb = np.cos(base), np.sin(base)                               # cos, sin of psi by angle addition
    ssh = sign * sh
    c, s = cb * ch - sb * ssh, sb * ch + cb * ssh
    vx, vy = mech.vertices[:, 0], mech.vertices[:, 1]
    ax, ay = vx[edge][None, :], vy[edge][None, :]                  # the edge's vertices
    bx, by = vx[(edge + 1) % m][None, :], vy[(edge + 1) % m][None, :]
    jx, jy = vx[j], vy[j]
    x0, y0 = c * ax - s * ay, s * ax + c * ay
    x1, y1 = c * bx - s * by, s * bx + c * by
    xj, yj = c * jx - s * jy, s * jx + c * jy
    # palm normals: left (sin h, cos h), right (-sin h, cos h); P the resting palm, Q the other
    npx = np.where(left, sh, -sh)                                    # (K, S); n_q.x = -n_p.x
    d_p = x0 * npx + y0 * ch               # edge vertex on its palm
    d_q = yj * ch - xj * npx               # support vertex on the other palm
    dl, dr = np.where(left, d_p, d_q), np.where(left, d_q, d_p)
    cx = (dr - dl) / (2.0 * sh)            # solve [n_l; n_r] com = [-dl, -dr]
    cy = -(dl + dr) / (2.0 * ch)
    reach = np.sqrt(np.maximum(np.maximum((x0 + cx) ** 2 + (y0 + cy) ** 2, (x1 + cx) ** 2 + (y1 + cy) ** 2),
                               (xj + cx) ** 2 + (yj + cy) ** 2))
    k0 = x0 * ch - y0 * npx                # r x n_p
    k1 = x1 * ch - y1 * npx
    kj = xj * ch + yj * npx                # r x n_q
    d = 2.0 * npx * ch                     # n_p x n_q
    fpx, fpy = ch / d, npx / d             # (n_q.y, -n_q.x) / d
    fqx, fqy = -ch / d, npx / d            # (-n_p.y, n_p.x) / d
    a0, b0 = -(fpx * k0 + fqx * kj), -(fpy * k0 + fqy * kj)
    a1, b1 = fpx * k1 + fqx * kj, fpy * k1 + fqy * kj
    c0, c1 = np.arctan2(a0, b0), np.arctan2(a1, b1)
    lo = np.maximum(c0, c1) - 0.5 * math.pi
    hi = np.minimum(c0, c1) + 0.5 * math.pi
    lo, hi = keep_other_palm_end_inside(lo, hi, h, left)
    lo, hi = clip_to_half_span(lo, hi, h)
    lo, hi = mech.close_twin_gaps(phis, psi, lo, hi)
    coef = np.stack([a0, b0, a1, b1], -1).reshape(lo.shape + (2, 2))
    return Configurations(phis, psi, None, reach, coef, lo, hi)


class _Ring:
    """What both tilt directions share at a set of openings: the states in order of
    orientation (`Regions.ring`) and, at the few openings where two orientations coincide, the
    twins (`one_rest`, the test `ConeMechanics.twins` makes)."""

    def __init__(self, psi: np.ndarray):
        k_n, s_n = psi.shape
        mod = np.mod(psi, 2.0 * math.pi)
        self.ring = np.argsort(mod, axis=1, kind="stable")
        self.pos = np.empty_like(self.ring)
        self.pos[np.arange(k_n)[:, None], self.ring] = np.arange(s_n)[None, :]
        srt = np.take_along_axis(mod, self.ring, axis=1)
        gaps = np.diff(np.concatenate([srt, srt[:, :1] + 2.0 * math.pi], axis=1), axis=1)
        near = np.flatnonzero(gaps.min(axis=1) <= 1e3 * COINCIDENT_TOL)
        self.near = np.full(k_n, -1)
        self.near[near] = np.arange(len(near))
        p = psi[near]
        self.close = one_rest(p[:, :, None], p[:, None, :]) & ~np.eye(s_n, dtype=bool)  # (openings near, S, S)

    def twin(self, k: np.ndarray, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Is t a twin of q at opening k (arrays)?"""
        out = np.zeros(len(k), dtype=bool)
        sel = np.flatnonzero(self.near[k] >= 0)
        if len(sel):
            out[sel] = self.close[self.near[k[sel]], q[sel], t[sel]]
        return out


def _twins_holding(cfg: Configurations, ring: _Ring, kk: np.ndarray, qq: np.ndarray, a: np.ndarray,
                   b: np.ndarray, up: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where state qq[i] at opening kk[i] leaves its region with the part falling over the tilts
    [a[i], b[i]] (the exit and the fall lag) and a twin (flush on both palms) whose region goes
    on holds some of them (the tracker's `_twin_part`): those indices i, the twin (the first in
    state order, as `reg.twins[q]` lists them) and the tilts [lo, hi] it holds."""
    sel = np.flatnonzero(ring.near[kk] >= 0)
    if not len(sel):
        return sel, sel, a[sel], b[sel]
    rows = ring.close[ring.near[kk[sel]], qq[sel]]                  # (n, S)
    lt, ht = cfg.lo[kk[sel]], cfg.hi[kk[sel]]
    tol = COINCIDENT_TOL
    top = ht - tol if up else ht + tol
    bottom = lt - tol if up else lt + tol
    with np.errstate(invalid="ignore"):
        lo_held, hi_held = np.maximum(a[sel][:, None], bottom), np.minimum(b[sel][:, None], top)
        ok = rows & (lt <= ht) & (lo_held <= hi_held)
    has = np.flatnonzero(ok.any(axis=1))
    twin = np.argmax(ok[has], axis=1)
    return sel[has], twin, lo_held[has, twin], hi_held[has, twin]


def _pivot_sense(cfg: Configurations, flat: np.ndarray, e: np.ndarray) -> np.ndarray:
    """The sense the part turns in when it leaves state at flat index k*S + q at tilt e
    (pivot_direction: about the start vertex, +1, when m0 < m1; else -1)."""
    coef = cfg.margin_coef.reshape(-1, 4)[flat]
    sw, cw = np.sin(e), np.cos(e)
    with np.errstate(invalid="ignore"):
        return np.where(coef[:, 0] * sw + coef[:, 1] * cw < coef[:, 2] * sw + coef[:, 3] * cw, 1, -1)


def step_table(mech: ConeMechanics, cfg: Configurations, up: bool, ring: _Ring | None = None) -> np.ndarray:
    """(K, S) int: what one pass of `frictionless_tilt`'s loop does from each state during a
    tilt whose beta rises (`up`, ccw) or falls (cw) to the end of the valid range: FAIL, _END
    (the state holds to the end) or the next state."""
    k_n, s_n = cfg.lo.shape
    ring = ring or _Ring(cfg.psi)
    lo, hi = cfg.lo.ravel(), cfg.hi.ravel()
    h = 0.5 * (math.pi - cfg.phi)
    beta_b = (h if up else -h)[:, None]
    exit_2d = cfg.hi if up else cfg.lo                 # every chain state is inside its region
    with np.errstate(invalid="ignore"):
        term = exit_2d >= beta_b if up else exit_2d <= beta_b
    bad2d = cfg.reach > mech.palm_length
    out = np.where(bad2d, FAIL, np.where(term, _END, -9)).ravel()
    todo = np.flatnonzero(out == -9)                   # flat index k*S + q
    if not len(todo):
        return out.reshape(k_n, s_n)
    bad = bad2d.ravel()
    kk, qq = np.divmod(todo, s_n)
    e = exit_2d.ravel()[todo]
    nxt = np.full(len(todo), -1)
    at, twin, _, _ = _twins_holding(cfg, ring, kk, qq, e, e, up)
    nxt[at] = twin
    walk = np.flatnonzero(nxt < 0)
    # pivot sense at the exit, then the first state of the ring whose region holds the exit;
    # a contact off the palm on the way fails
    sense = _pivot_sense(cfg, todo[walk], e[walk])
    ring_flat = ring.ring.ravel()
    base = kk[walk] * s_n
    pos = ring.pos.ravel()[todo[walk]]
    for k in range(1, s_n + 1):
        if not len(walk):
            break
        t = ring_flat[base + (pos + sense * k) % s_n]
        ft = base + t
        ew = e[walk]
        skip = ring.twin(kk[walk], qq[walk], t)
        bt = bad[ft]
        done = ~skip & (bt | ((lo[ft] <= ew) & (ew <= hi[ft])))
        if k == s_n:                                   # loop ran out: `t` is the state itself
            done[:] = True
        nxt[walk[done]] = np.where(bt[done] & ~skip[done], FAIL, t[done])
        keep = ~done
        walk, pos, sense, base = walk[keep], pos[keep], sense[keep], base[keep]
    out[todo] = nxt
    return out.reshape(k_n, s_n)


def chain_maps(steps: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """(K, S) int: end state of the chain from every state (FAIL where it fails), or ABSENT
    where `starts` (K, S bool: may rest at the tilt's start) is False."""
    k_n, s_n = steps.shape
    res = np.full((k_n, s_n), ABSENT)
    kk, q0 = np.nonzero(starts)
    cur = q0.copy()
    idx = np.arange(len(kk))
    for _ in range(4 * s_n):
        if not len(idx):
            break
        a = steps[kk[idx], cur[idx]]
        end, fail = a == _END, a == FAIL
        res[kk[idx[end]], q0[idx[end]]] = cur[idx[end]]
        res[kk[idx[fail]], q0[idx[fail]]] = FAIL
        move = ~(end | fail)
        cur[idx[move]] = a[move]
        idx = idx[move]
    if len(idx):
        raise RuntimeError("frictionless tracking did not settle")
    return res


def lag_step_table(mech: ConeMechanics, cfg: Configurations, up: bool, lag: float,
                   ring: _Ring | None = None, tie: float = 0.0) -> np.ndarray:
    """(K, S, D) int: `step_table` with a fall lag (`Tracker.frictionless_tilt`'s loop with
    `fall_lag` > 0): [..., 0] is FAIL or _END or a next state, and [..., 1:] more next
    states (-1: none). A twin (the same rest, flush on both palms) holds the part first where
    its region meets the tilts from the exit to `lag` further (up to the end of the tilt);
    over the rest of them the part may land on every state of the ring there, in ring order, each
    taking the tilts it holds out of the falling set (a union of closed intervals, kept as
    pieces per walker, with the tracker's `_intersect` and `_subtract` rules). A landing is
    inside the state's region, so the step is still a function of the state alone. A state
    left within `tie` (rad) of a pivot tie (`pivot_gap`), or at an exact one, falls both
    ways: a second walker goes round the ring in the other sense."""
    k_n, s_n = cfg.lo.shape
    ring = ring or _Ring(cfg.psi)
    lo, hi = cfg.lo.ravel(), cfg.hi.ravel()
    h = 0.5 * (math.pi - cfg.phi)
    beta_b = (h if up else -h)[:, None]
    exit_2d = cfg.hi if up else cfg.lo
    with np.errstate(invalid="ignore"):
        term = exit_2d >= beta_b if up else exit_2d <= beta_b
    bad2d = cfg.reach > mech.palm_length
    first = np.where(bad2d, FAIL, np.where(term, _END, -9)).ravel()
    todo = np.flatnonzero(first == -9)
    landed = np.zeros((len(todo), s_n), dtype=bool)      # next states of each todo entry
    if len(todo):
        bad = bad2d.ravel()
        kk, qq = np.divmod(todo, s_n)
        e = exit_2d.ravel()[todo]
        late = np.minimum(e + lag, beta_b[kk, 0]) if up else np.maximum(e - lag, beta_b[kk, 0])
        wa, wb = np.minimum(e, late)[:, None], np.maximum(e, late)[:, None]      # falling pieces
        at, twin, ha, hb = _twins_holding(cfg, ring, kk, qq, wa[:, 0], wb[:, 0], up)
        landed[at, twin] = True
        if len(at):                    # the twin holds some of the window: the rest falls
            a0, b0 = wa[at, 0], wb[at, 0]
            left, right = a0 < ha, b0 > hb
            wa, wb = (np.pad(w, ((0, 0), (0, 1)), constant_values=np.nan) for w in (wa, wb))
            wa[at] = np.stack([np.where(left, a0, np.nan), np.where(right, np.maximum(a0, hb), np.nan)], axis=1)
            wb[at] = np.stack([np.where(left, np.minimum(b0, ha), np.nan), np.where(right, b0, np.nan)], axis=1)
        walk = np.flatnonzero(~np.isnan(wa).all(axis=1))
        sense = _pivot_sense(cfg, todo[walk], e[walk])
        tied = pivot_gap(cfg.margin_coef.reshape(-1, 2, 2)[todo[walk]]) < max(tie, PIVOT_TIE_ROUNDING)
        walk, sense = np.concatenate([walk, walk[tied]]), np.concatenate([sense, -sense[tied]])
        a_, b_ = wa[walk], wb[walk]
        ring_flat = ring.ring.ravel()
        base = kk[walk] * s_n
        pos = ring.pos.ravel()[todo[walk]]
        for k in range(1, s_n + 1):
            if not len(walk):
                break
            t = ring_flat[base + (pos + sense * k) % s_n]
            ft = base + t
            skip = ring.twin(kk[walk], qq[walk], t)
            bt = bad[ft] & ~skip
            lt, ht = lo[ft][:, None], hi[ft][:, None]
            with np.errstate(invalid="ignore"):
                region = ~skip[:, None] & (lt <= ht)
                meets = (region & (np.maximum(a_, lt) <= np.minimum(b_, ht))).any(axis=1)
                left, right = region & (a_ < lt), region & (b_ > ht)
            landed[walk[meets & ~bt], t[meets & ~bt]] = True
            stay = ~region & ~np.isnan(a_)
            pa = np.concatenate([np.where(stay, a_, np.nan), np.where(left, a_, np.nan),
                                 np.where(right, np.maximum(a_, ht), np.nan)], axis=1)
            pb = np.concatenate([np.where(stay, b_, np.nan), np.where(left, np.minimum(b_, lt), np.nan),
                                 np.where(right, b_, np.nan)], axis=1)
            valid = ~np.isnan(pa)
            count = valid.sum(axis=1)
            done = bt | (count == 0)
            if k == s_n and not done.all():
                raise RuntimeError("frictionless tracking found no rest at a valid pose")
            first[todo[walk[bt]]] = FAIL
            keep = ~done
            order = np.argsort(~valid[keep], axis=1, kind="stable")[:, :max(1, int(count[keep].max(initial=0)))]
            a_ = np.take_along_axis(pa[keep], order, axis=1)
            b_ = np.take_along_axis(pb[keep], order, axis=1)
            walk, pos, sense, base = walk[keep], pos[keep], sense[keep], base[keep]
    live = first[todo] != FAIL
    rows, cols = np.nonzero(landed[live])
    extra = int(np.bincount(rows).max(initial=1))
    out = np.full((k_n * s_n, extra), -1)
    out[:, 0] = first
    rank = np.arange(len(rows)) - np.searchsorted(rows, rows)    # cols come sorted per row
    out[todo[live][rows], rank] = cols
    return out.reshape(k_n, s_n, extra)


def _once_each(chain: np.ndarray, state: np.ndarray, s_n: int) -> tuple[np.ndarray, np.ndarray]:
    """The distinct (chain, state) pairs, `chain` sorted (non-decreasing) in and out: each
    chain's states marked in one row per chain present (no sort, and memory for the chains
    present only)."""
    if not len(chain):
        return chain, state
    starts = np.empty(len(chain), dtype=bool)
    starts[0] = True
    np.not_equal(chain[1:], chain[:-1], out=starts[1:])
    row = np.cumsum(starts) - 1
    hit = np.zeros((int(row[-1]) + 1, s_n), dtype=bool)
    hit[row, state] = True
    rows, states = np.nonzero(hit)
    return chain[starts][rows], states


def chain_sets(steps: np.ndarray, starts: np.ndarray, sets: list[frozenset[int]]) -> np.ndarray:
    """(K, S) int: `chain_maps` of a set-valued step table (`lag_step_table`): the states
    every chain may end in, FAIL where some chain fails, ABSENT off `starts`. One end state is
    its own code; a set of several is S + its index in `sets` (appended when first met, so
    the codes of one library compare equal exactly when the outcomes do)."""
    k_n, s_n, _ = steps.shape
    res = np.full((k_n, s_n), ABSENT)
    kk, q0 = np.nonzero(starts)
    n = len(kk)
    reach = np.zeros((n, s_n), dtype=bool)
    reach[np.arange(n), q0] = True
    ends = np.zeros((n, s_n), dtype=bool)
    fail = np.zeros(n, dtype=bool)
    front_n, front_s = np.arange(n), q0
    while len(front_n):
        nxt = steps[kk[front_n], front_s]                      # (F, D)
        ends[front_n[nxt[:, 0] == _END], front_s[nxt[:, 0] == _END]] = True
        fail[front_n[nxt[:, 0] == FAIL]] = True
        r, c = np.nonzero(nxt >= 0)
        cand_n, cand_s = front_n[r], nxt[r, c]
        new = ~reach[cand_n, cand_s]
        cand_n, cand_s = cand_n[new], cand_s[new]
        reach[cand_n, cand_s] = True
        front_n, front_s = _once_each(cand_n, cand_s, s_n)
    index = {v: i for i, v in enumerate(sets)}
    codes = np.full(n, FAIL)
    count = ends.sum(axis=1)
    one = ~fail & (count == 1)
    codes[one] = np.argmax(ends[one], axis=1)
    multi = np.flatnonzero(~fail & (count > 1))
    if len(multi):
        # the distinct sets once each (rows packed to bytes), in the order they are first met
        _, first, inverse = np.unique(np.packbits(ends[multi], axis=1), axis=0, return_index=True,
                                      return_inverse=True)
        code = np.empty(len(first), dtype=np.int64)
        for u in np.argsort(first, kind="stable").tolist():
            v = frozenset(np.flatnonzero(ends[multi[first[u]]]).tolist())
            if v not in index:
                index[v] = len(sets)
                sets.append(v)
            code[u] = s_n + index[v]
        codes[multi] = code[inverse.reshape(-1)]
    res[kk, q0] = codes
    return res


def _exact_pivot_tie(cfg: Configurations) -> bool:
    """Whether a state with a region ties its two pivots exactly at some opening (a symmetric
    pose): the part may fall either way there, so the lag-free map is set-valued too."""
    with np.errstate(invalid="ignore"):
        return bool(np.any((pivot_gap(cfg.margin_coef) < PIVOT_TIE_ROUNDING) & (cfg.lo <= cfg.hi)))


def tilt_codes(mech: ConeMechanics, cfg: Configurations, up: bool, beta_start: np.ndarray,
               ring: _Ring | None = None, lag: float = 0.0, sets: list[frozenset[int]] | None = None,
               tie: float = 0.0) -> np.ndarray:
    """(K, S) int: frictionless map of the tilt at each opening from beta_start (K,) to the
    end of the valid range (up: +h, ccw; else -h, cw): the end state of every state that can
    rest at the start (`Tracker.restable`), FAIL or ABSENT. With a fall `lag` or a pivot `tie`
    (rad), or an exact pivot tie, a set of several end states is coded as in `chain_sets`
    (into `sets`)."""
    b = np.asarray(beta_start, dtype=float)[:, None]
    with np.errstate(invalid="ignore"):
        starts = (cfg.lo <= b) & (b <= cfg.hi) & (cfg.reach <= mech.palm_length)
    if lag > 0 or tie > 0 or _exact_pivot_tie(cfg):
        return chain_sets(lag_step_table(mech, cfg, up, lag, ring, tie), starts, [] if sets is None else sets)
    return chain_maps(step_table(mech, cfg, up, ring), starts)


def both_tilt_codes(mech: ConeMechanics, cfg: Configurations, beta_cw=None, beta_ccw=None,
                    lag: float = 0.0, sets: list[frozenset[int]] | None = None, tie: float = 0.0):
    """`tilt_codes` of cw and ccw tilts at the same openings (default starts: one palm
    horizontal), sharing the ring (and the code list of end sets)."""
    ring = _Ring(cfg.psi)
    h = 0.5 * (math.pi - cfg.phi)
    sets = [] if sets is None else sets
    return (tilt_codes(mech, cfg, False, h if beta_cw is None else beta_cw, ring, lag, sets, tie),
            tilt_codes(mech, cfg, True, -h if beta_ccw is None else beta_ccw, ring, lag, sets, tie))
