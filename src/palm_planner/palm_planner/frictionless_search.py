"""Homing search when every tilt maps states to states on the other palm: frictionless, with
every state the search can meet unmoved by the change of opening before a tilt (a statically
stable edge on the horizontal palm whose contacts stay on the palms). Then a search node is a
belief on one palm, a bitset over that palm's edges, and a tilt maps it through a table per
byte of the bitset; the device alternates palms (a cw tilt starts on the left palm and ends
on the right). Without a fall lag or pivot tie each image is one state (a function); with one
it may be several, which the tables handle alike; pair merging below follows functions, so it
leaves out a tilt from the states it may take to several.

Two methods, decided by size:

* breadth-first search over beliefs, vectorised over a whole layer (numpy), with exactly the
  rules of `HomingSearch.search`: shortest plans, ties broken by the largest smallest margin,
  then by the order the general search meets them in (so both give the same plans). It runs to
  the end when the belief space is small enough (at most `EXACT_BELIEFS` beliefs), and
  otherwise searches `PREFIX_BELIEFS` beliefs first: goals found there have shortest plans.
* for the goals left, greedy pair merging (Eppstein's algorithm for synchronizing automata),
  polynomial in the number of states: a backward breadth-first search over *pairs* of states
  gives, for every pair, a shortest sequence of tilts that brings both into one state (for a
  symmetric part: into one symmetry class); the belief is shrunk by merging its closest pair
  again and again, then a breadth-first search from the small belief that is left reaches the
  goals. Its plans are valid (each step's belief is computed from the tilts' maps) but not
  always shortest. It is tried after each of the two half tilts from the start, and the
  shorter plan kept. If it fails for a goal the search says it stopped, never that no plan
  exists: deciding that for a subset of states is PSPACE-complete in general, and only the
  exhaustive breadth-first search proves it here.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from palm_planner.mechanics import LEFT, RIGHT
from palm_planner.motions import CCW, CW, Motion, landing_palm

EXACT_BELIEFS = 1 << 17       # belief-space bound up to which the breadth-first search runs to the end
PREFIX_BELIEFS = 1 << 13      # beyond it, the breadth-first search searches this many beliefs first
PREFIX_IMAGES = 1 << 20       # ... and expands no layer with more images than this
BEAM_WIDTHS = (8,)            # beam searches after Eppstein's greedy (widths, in turn) ...
BEAM_WIDTHS_SMALL = (8, 16)   # ... and for parts with at most SMALL_PART edges
SMALL_PART = 32
MAX_BITS = 63                 # edges per palm a uint64 bitset holds (bit 63 marks a failed image)
_FAIL = np.uint64(1 << 63)
_CHUNK = 1 << 21              # images computed at once (beliefs x tilts)
_BYTE_HAS = [np.flatnonzero((np.arange(256) >> b) & 1) for b in range(8)]   # bytes with bit b set


@dataclass
class Automaton:
    """The tilts as maps from edges to sets of edges: for each palm P (0 left, 1 right), the
    full tilts that start with P horizontal (cw from the left), and `bits[P][j, e]`, the
    edges (a bitset, on the other palm) that tilt j may take edge e on P to, or the FAIL bit
    if the tilt must not be used from it. Without a fall lag or pivot tie every image is one
    edge; with one, an image may hold several. `f[P][j, e]` is the image edge where it is one
    (-1: not allowed, or several): the breadth-first searches use the bitsets, greedy pair
    merging the functions."""

    m: int
    moves: list[list[Motion]]
    bits: list[np.ndarray]
    f: list[np.ndarray]
    margins: list[np.ndarray]
    half: list[Motion]
    alive: list[np.ndarray]          # per palm: edges a belief on it can hold
    edge_shift: int                  # the part's symmetry: edges e and e + edge_shift look the same
    tables: list[np.ndarray] = field(default_factory=list)   # per palm: (M, chunks, 256) uint64

    @staticmethod
    def build(library, invariant: tuple[int, int]) -> "Automaton | None":
        """The automaton of a frictionless library, or None when some tilt may end on the
        palm it started on, or in a state that changes of opening move."""
        mech = library.tracker.mech
        m = mech.m
        if not library.tracker.friction.frictionless or m > MAX_BITS:
            return None
        moves, bits, margins = [], [], []
        alive = [np.zeros(m, dtype=bool), np.zeros(m, dtype=bool)]

        def target(out, palm) -> int | None:
            """The outcome as a bitset of edges on `palm` (_FAIL: not allowed), or None."""
            if out.failure:
                return int(_FAIL)
            mask = 0
            for r in out.states:
                if r // m != palm or not (invariant[palm] >> r) & 1:
                    return None
                mask |= 1 << (r % m)
            return mask

        codes = getattr(library, "codes", {})
        for palm in (LEFT, RIGHT):
            direction = CW if palm == LEFT else CCW
            motions = library.full[direction]
            c = codes.get(direction)
            if c is not None and len(c) == len(motions):
                # the library's maps as arrays (tiltmaps codes): the same test, vectorised
                # (states on the other palm never are in a belief before this tilt: ignored)
                n = mech.n_states
                mine = c[:, palm * m:(palm + 1) * m]
                inv = np.array([(invariant[1 - palm] >> r) & 1 for r in range(n)], dtype=bool)
                single = (mine >= 0) & (mine < n)
                ends = mine[single]
                if ((ends // m) != 1 - palm).any() or not inv[ends].all():
                    return None
                b = np.where(single, np.left_shift(np.uint64(1), (np.maximum(mine, 0) % m).astype(np.uint64)), _FAIL)
                for code in np.unique(mine[mine >= n]).tolist():     # sets of several end states
                    mask = target(library._outcome(code), 1 - palm)
                    if mask is None:
                        return None
                    b[mine == code] = np.uint64(mask)
            else:
                b = np.full((len(motions), m), _FAIL, dtype=np.uint64)
                for j, mo in enumerate(motions):
                    for q, out in mo.transitions.items():
                        if q // m != palm:
                            continue
                        mask = target(out, 1 - palm)
                        if mask is None:
                            return None
                        b[j, q % m] = np.uint64(mask)
            moves.append(motions)
            bits.append(b)
            margins.append(np.array([mo.margin for mo in motions], dtype=float))
            good = np.bitwise_or.reduce(b[(b & _FAIL) == 0]) if ((b & _FAIL) == 0).any() else 0
            alive[1 - palm][_bits_of(int(good))] = True
        for mo in library.half:
            for out in mo.transitions.values():
                mask = target(out, landing_palm(mo.direction))
                if mask is None:
                    return None
                if not mask & int(_FAIL):
                    alive[landing_palm(mo.direction)][_bits_of(mask)] = True
        return Automaton(m, moves, bits, _functions(bits), margins, list(library.half), alive, mech.part.edge_shift)

    def belief_bound(self) -> int:
        """Beliefs the search could meet: every non-empty set of edges one palm may hold."""
        return sum((1 << int(a.sum())) - 1 for a in self.alive) + 1

    def _tables(self) -> list[np.ndarray]:
        """Per palm, (tilts, byte chunks, 256): the image bitset of every subset of the edges
        8c .. 8c+7 (the FAIL bit for a subset with a state the tilt must not be used from)."""
        if not self.tables:
            chunks = (self.m + 7) // 8
            for palm in (LEFT, RIGHT):
                img = self.bits[palm]
                t = np.zeros((len(img), chunks, 256), dtype=np.uint64)
                for e in range(self.m):
                    c, b = divmod(e, 8)
                    t[:, c, _BYTE_HAS[b]] |= img[:, e:e + 1]
                self.tables.append(t)
        return self.tables

    def images(self, palm: int, masks: np.ndarray) -> np.ndarray:
        """(tilts, n) image bitsets of beliefs `masks` on `palm` (FAIL bit: not allowed): by
        the byte tables, or for a few beliefs (before the tables exist) state by state."""
        if not self.tables and len(masks) <= 256:
            bit = self.bits[palm]
            out = np.zeros((len(bit), len(masks)), dtype=np.uint64)
            for i, mask in enumerate(masks.tolist()):
                out[:, i] = np.bitwise_or.reduce(bit[:, _bits_of(mask)], axis=1)
            return out
        t = self._tables()[palm]
        out = np.zeros((t.shape[0], len(masks)), dtype=np.uint64)
        for c in range(t.shape[1]):
            out |= t[:, c, ((masks >> np.uint64(8 * c)) & np.uint64(255)).astype(np.intp)]
        return out

    def apply(self, palm: int, j: int, states: np.ndarray) -> np.ndarray | None:
        """Edges after tilt j from `palm` of the belief `states` (edges), or None."""
        img = np.bitwise_or.reduce(self.bits[palm][j, states])
        return None if img & _FAIL else np.array(_bits_of(int(img)), dtype=np.int64)


@dataclass
class _Layer:
    palm: np.ndarray      # int8
    mask: np.ndarray      # uint64
    value: np.ndarray     # bottleneck margin of the best shortest path here
    parent: np.ndarray    # index in the previous layer
    move: np.ndarray      # index of the tilt in moves[parent palm] (layer 1: in `half`)


@dataclass
class BfsResult:
    found: dict[int, tuple[int, int]]     # goal -> (layer, index)
    layers: list[_Layer]
    nodes: int
    exhausted: bool


def _bits_of(mask: int) -> list[int]:
    return [k for k in range(mask.bit_length()) if (mask >> k) & 1]


def _functions(bits: list[np.ndarray]) -> list[np.ndarray]:
    """The image edge of each (tilt, edge), -1 where the tilt is not allowed or may end in
    several edges (fall lag, pivot tie): greedy pair merging follows functions, so it uses
    only the tilts that take each state of its pair to one state (its plans stay valid; the
    breadth-first searches use every tilt's whole image)."""
    out = []
    for b in bits:
        ok = ((b & _FAIL) == 0) & ((b & (b - np.uint64(1))) == 0)
        out.append(np.where(ok, np.log2(np.where(ok, b, 1).astype(float)).astype(np.int64), -1))
    return out


class FrictionlessSearch:
    """Shortest plans by vectorised breadth-first search, the rest by greedy pair merging."""

    def __init__(self, auto: Automaton):
        self.auto = auto
        self._pairs: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    # --- breadth-first search ------------------------------------------------------------
    def bfs(self, first: _Layer, class_masks: dict[int, tuple[int, int]], max_nodes: int,
            deadline: float, found: dict | None = None, layers: list | None = None,
            max_candidates: int | None = None) -> BfsResult:
        """Breadth-first search on from layer `first` (after `layers`, if any) until every
        goal (palm, edge bitset of its class) is found, the space is exhausted, `max_nodes`
        beliefs are met (checked once per layer, each one vectorised step), the deadline
        passes, or the next layer would mean more than `max_candidates` images (a bound on
        the work of a search that is only a first try)."""
        layers = list(layers or []) + [first]
        found = dict(found or {})
        seen = [np.sort(first.mask[first.palm == p]) for p in (0, 1)]
        nodes = sum(len(layer.mask) for layer in layers)
        self._goals(first, len(layers) - 1, class_masks, found)
        exhausted = False
        while len(found) < len(class_masks):
            cur = layers[-1]
            if not len(cur.mask):
                exhausted = True
                break
            if nodes >= max_nodes or time.monotonic() > deadline:
                break
            if max_candidates is not None and sum(
                    int((cur.palm == p).sum()) * len(self.auto.moves[p]) for p in (0, 1)) > max_candidates:
                break
            nxt = self._expand(cur, seen)
            if nxt is None:
                break
            layers.append(nxt)
            nodes += len(nxt.mask)
            for p in (0, 1):
                new = nxt.mask[nxt.palm == p]
                if len(new):
                    seen[p] = np.union1d(seen[p], new)
            self._goals(nxt, len(layers) - 1, class_masks, found)
        return BfsResult(found, layers, nodes, exhausted or len(found) == len(class_masks))

    @staticmethod
    def _goals(layer: _Layer, depth: int, class_masks: dict, found: dict) -> None:
        for g, (gp, cm) in class_masks.items():
            if g in found:
                continue
            hit = np.flatnonzero((layer.palm == gp) & ((layer.mask & ~np.uint64(cm)) == 0))
            if len(hit):
                found[g] = (depth, int(hit[np.argmax(layer.value[hit])]))

    def _expand(self, cur: _Layer, seen: list[np.ndarray]) -> _Layer | None:
        auto = self.auto
        width = max(len(auto.moves[0]), len(auto.moves[1]), 1)
        parts = []
        step = max(1, _CHUNK // width)
        for i0 in range(0, len(cur.mask), step):
            for p in (0, 1):
                sel = i0 + np.flatnonzero(cur.palm[i0:i0 + step] == p)
                if not len(sel) or not len(auto.moves[p]):
                    continue
                img = auto.images(p, cur.mask[sel])                       # (M, n)
                value = np.minimum(cur.value[sel][None, :], auto.margins[p][:, None])
                ok = (img & _FAIL) == 0
                s = seen[1 - p]
                if len(s):
                    pos = np.minimum(np.searchsorted(s, img), len(s) - 1)
                    ok &= s[pos] != img
                jj, ii = np.nonzero(ok)                                  # tilt, belief
                parent = sel[ii]
                parts.append((np.full(len(jj), 1 - p, dtype=np.int8), img[jj, ii], value[jj, ii],
                              parent, jj, parent * width + jj))
        empty = _Layer(*(np.zeros(0, dtype=t) for t in (np.int8, np.uint64, float, np.int64, np.int64)))
        if not parts:
            return empty
        palm, mask, value, parent, move, rank = (np.concatenate(x) for x in zip(*parts))
        if not len(mask):
            return empty
        # per child: the largest value, the first in the general search's order among ties;
        # children in the order the general search first meets them
        order = np.lexsort((rank, -value, mask, palm))
        palm, mask, value, parent, move, rank = (a[order] for a in (palm, mask, value, parent, move, rank))
        start = np.flatnonzero(np.concatenate([[True], (palm[1:] != palm[:-1]) | (mask[1:] != mask[:-1])]))
        first_seen = np.minimum.reduceat(rank, start)
        keep = start[np.argsort(first_seen, kind="stable")]
        return _Layer(palm[keep], mask[keep], value[keep], parent[keep], move[keep])

    def path(self, layers: list[_Layer], depth: int, idx: int) -> list[tuple[Motion, int, int]]:
        """(motion, palm, edge bitset) of each step to layer `depth`, node `idx`."""
        out = []
        while depth > 0:
            layer = layers[depth]
            parent = int(layer.parent[idx])
            prev = layers[depth - 1]
            j = int(layer.move[idx])
            mo = self.auto.half[j] if depth == 1 and prev.palm[parent] < 0 else self.auto.moves[int(prev.palm[parent])][j]
            out.append((mo, int(layer.palm[idx]), int(layer.mask[idx])))
            idx, depth = parent, depth - 1
        return out[::-1]

    # --- the start -------------------------------------------------------------------------
    def first_layers(self, initial: list[int]) -> tuple[_Layer, _Layer]:
        """Layer 0 (the initial belief, palm -1: both) and layer 1 (after each half tilt)."""
        start = _Layer(np.array([-1], dtype=np.int8), np.array([0], dtype=np.uint64),
                       np.array([math.inf]), np.array([-1]), np.array([-1]))
        rows = []
        for j, mo in enumerate(self.auto.half):
            edges = self._half_image(mo, initial)
            if edges is None:
                continue
            mask = 0
            for e in edges:
                mask |= 1 << e
            rows.append((landing_palm(mo.direction), mask, min(math.inf, mo.margin), j))
        rows = [r for k, r in enumerate(rows) if all((r[0], r[1]) != (s[0], s[1]) for s in rows[:k])]
        layer1 = _Layer(np.array([r[0] for r in rows], dtype=np.int8), np.array([r[1] for r in rows], dtype=np.uint64),
                        np.array([r[2] for r in rows], dtype=float), np.zeros(len(rows), dtype=np.int64),
                        np.array([r[3] for r in rows], dtype=np.int64))
        return start, layer1

    def _half_image(self, mo: Motion, initial: list[int]) -> list[int] | None:
        m = self.auto.m
        out = set()
        for q in initial:
            o = mo.transitions.get(q)
            if o is None or o.failure:
                return None
            out |= {r % m for r in o.states}
        return sorted(out)

    # --- greedy pair merging -----------------------------------------------------------------
    def pair_distances(self, classes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Backward breadth-first search over pairs of edges on one palm (id palm*m*m + a*m +
        b, a <= b): for each, the number of tilts that bring both into one class (`classes`:
        class of each edge, the same on both palms), -1 if none does; and the first tilt of a
        shortest such sequence (the one with the largest margin) with the pair it leads to.
        Layer by layer: a pair not reached yet is reached when some tilt takes it into the
        last layer."""
        key = tuple(classes.tolist())
        if key in self._pairs:
            return self._pairs[key]
        auto, m = self.auto, self.auto.m
        n_ids = 2 * m * m
        ids = np.arange(n_ids)
        ea, eb = (ids % (m * m)) // m, ids % m
        dist = np.full(n_ids, -1, dtype=np.int64)
        nxt_move = np.full(n_ids, -1, dtype=np.int64)
        nxt_pair = np.full(n_ids, -1, dtype=np.int64)
        dist[(ea <= eb) & (classes[ea] == classes[eb])] = 0
        src, img = [], []                      # per palm: pair ids, (tilts, pairs) image pair ids
        for p in (0, 1):
            edges = np.flatnonzero(auto.alive[p])
            a, b = np.triu_indices(len(edges), 1)
            a, b = edges[a], edges[b]
            fa, fb = auto.f[p][:, a], auto.f[p][:, b]
            im = ((1 - p) * m * m + np.minimum(fa, fb) * m + np.maximum(fa, fb)).astype(np.int32)
            im[(fa < 0) | (fb < 0)] = n_ids                               # no image: never reached
            src.append(p * m * m + a * m + b)
            img.append(im)
        reached = np.zeros(n_ids + 1, dtype=bool)
        reached[:n_ids] = dist == 0
        d = 0
        while True:
            d += 1
            new_any = False
            updates = []
            for p in (0, 1):
                todo = np.flatnonzero(dist[src[p]] < 0)
                if not len(todo):
                    continue
                hit = reached[img[p][:, todo]]                              # (tilts, pairs)
                got = np.flatnonzero(hit.any(axis=0))
                if not len(got):
                    continue
                score = np.where(hit[:, got], auto.margins[p][:, None], -np.inf)
                j = np.argmax(score, axis=0)
                cols = todo[got]
                updates.append((src[p][cols], j, img[p][j, cols]))
            if not updates:
                break
            reached[:] = False
            for s_, j, t in updates:
                dist[s_] = d
                nxt_move[s_] = j
                nxt_pair[s_] = t
                reached[s_] = True
                new_any = True
            if not new_any:
                break
        self._pairs[key] = (dist, nxt_move, nxt_pair)
        return self._pairs[key]

    def merge(self, palm: int, edges: np.ndarray, classes: np.ndarray, deadline: float,
              tries: int = 64) -> tuple[list[tuple[Motion, int, np.ndarray]], int, np.ndarray] | None:
        """Eppstein's greedy: shrink a belief (edges on `palm`) until it lies in one class by
        applying, again and again, the shortest merging sequence of one of its pairs: of the
        `tries` closest pairs whose sequence every state of the belief allows, the one that
        removes the most states per tilt. Every round merges a pair, so it ends. Steps (motion,
        palm, edges after it), or None."""
        auto, m = self.auto, self.auto.m
        dist, nxt_move, nxt_pair = self.pair_distances(classes)
        member = np.zeros(m, dtype=bool)
        member[edges] = True
        steps: list[tuple[Motion, int, np.ndarray]] = []
        for _ in range(4 * m + 8):
            cur = np.flatnonzero(member)
            if len(np.unique(classes[cur])) <= 1:
                return steps, palm, cur
            if time.monotonic() > deadline:
                return None
            a, b = np.triu_indices(len(cur), 1)
            a, b = cur[a], cur[b]
            cross = classes[a] != classes[b]
            ids = palm * m * m + np.minimum(a, b)[cross] * m + np.maximum(a, b)[cross]
            dd = dist[ids]
            cand = np.flatnonzero(dd > 0)
            if not len(cand):
                return None
            cand = cand[np.argsort(dd[cand], kind="stable")][:tries]
            # every candidate's merging sequence applied to the whole belief, all at once
            pid = ids[cand]
            length = dist[pid]
            mem = np.repeat(member[None, :], len(cand), axis=0)
            alive = np.ones(len(cand), dtype=bool)
            words = np.full((len(cand), int(length.max())), -1)
            p = palm
            for t in range(int(length.max())):
                act = np.flatnonzero(alive & (length > t))
                j = nxt_move[pid[act]]
                words[act, t] = j
                rows, cols = np.nonzero(mem[act])
                tgt = auto.f[p][j[rows], cols]
                bad = np.zeros(len(act), dtype=bool)
                bad[rows[tgt < 0]] = True
                new = np.zeros((len(act), m), dtype=bool)
                new[rows[tgt >= 0], tgt[tgt >= 0]] = True
                mem[act] = new
                alive[act[bad]] = False
                pid[act] = nxt_pair[pid[act]]
                p = 1 - p
            ok = np.flatnonzero(alive)
            if not len(ok):
                return None
            gain = (len(cur) - mem[ok].sum(axis=1)) / length[ok]
            c = ok[np.lexsort((length[ok], -gain))[0]]
            p = palm
            for t in range(int(length[c])):
                j = int(words[c, t])
                # (c is alive: no tilt of its word fails for a state of the belief)
                nxt = cast(np.ndarray, self.auto.apply(p, j, np.flatnonzero(member)))
                member = np.zeros(m, dtype=bool)
                member[nxt] = True
                steps.append((self.auto.moves[p][j], 1 - p, nxt))
                p = 1 - p
            palm = p
        return None

    def beam_merge(self, palm: int, edges: np.ndarray, classes: np.ndarray, deadline: float,
                   width: int = 8, max_depth: int | None = None
                   ) -> tuple[list[tuple[Motion, int, np.ndarray]], int, np.ndarray] | None:
        """Beam search for a shorter merging sequence: layer by layer, every tilt from the
        `width` best beliefs, scored by the sum over their pairs of the pair distances (then
        size, then margin), never going back to a belief met before; until a belief lies in
        one class, or `max_depth` tilts. Often shorter than `merge`, sometimes much longer:
        None when it gives up."""
        auto, m = self.auto, self.auto.m
        dist, _, _ = self.pair_distances(classes)
        # (matrix products by einsum: numpy's own loops; `@` on floats goes to a threaded BLAS,
        # which on a busy machine costs milliseconds per call)
        big = 4 * m * m
        dmat = []
        for p in (0, 1):
            a, b = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
            d = dist[p * m * m + np.minimum(a, b) * m + np.maximum(a, b)]
            dmat.append(np.where(d < 0, big, d).astype(float))
        onehot = (classes[:, None] == np.unique(classes)[None, :]).astype(float)
        order_of_symmetry = int(np.bincount(classes).max())
        weights = np.left_shift(np.uint64(1), np.arange(m, dtype=np.uint64))
        bitf = auto.bits
        beam = [sum(1 << int(e) for e in edges)]       # beliefs as bitsets
        visited: list[set[int]] = [set(), set()]
        visited[palm].add(beam[0])
        history = []                                   # per depth: (parent row, tilt) of each beam row
        p = palm
        for _ in range(4 * m + 8 if max_depth is None else max_depth):
            if time.monotonic() > deadline:
                return None
            keys, parents, moves = [], [], []
            for w, mask in enumerate(beam):
                k = np.bitwise_or.reduce(bitf[p][:, _bits_of(mask)], axis=1)      # (tilts,)
                ok = np.flatnonzero((k & _FAIL) == 0)
                keys.append(k[ok])
                parents.append(np.full(len(ok), w))
                moves.append(ok)
            key, parent, move = np.concatenate(keys), np.concatenate(parents), np.concatenate(moves)
            q = 1 - p
            # one row per distinct image not met before (the tilt with the largest margin giving it)
            o = np.lexsort((-auto.margins[p][move], key))
            key, parent, move = key[o], parent[o], move[o]
            first = np.concatenate([[True], key[1:] != key[:-1]]) if len(key) else np.zeros(0, dtype=bool)
            if visited[q]:
                first &= ~np.isin(key, np.fromiter(visited[q], dtype=np.uint64, count=len(visited[q])))
            key, parent, move = key[first], parent[first], move[first]
            if not len(key):
                return None
            img = (key[:, None] & weights[None, :]) != 0
            x = img.astype(float)
            score = (np.einsum("ij,jk->ik", x, dmat[q]) * x).sum(axis=1)
            size = img.sum(axis=1)
            one = size <= 1
            small = np.flatnonzero(size <= order_of_symmetry)
            if len(small) and order_of_symmetry > 1:
                one[small] = (np.einsum("ij,jk->ik", x[small], onehot) > 0).sum(axis=1) <= 1
            order = np.lexsort((-auto.margins[p][move], size, score, ~one))
            done = bool(one[order[0]])
            chosen = order[:1] if done else order[:width]
            visited[q].update(int(k) for k in key[chosen])
            history.append((parent[chosen], move[chosen], p))
            beam, p = [int(k) for k in key[chosen]], q
            if done:
                # walk back from the row in one class
                word, row = [], 0
                for depth in range(len(history) - 1, -1, -1):
                    par, mv, pp = history[depth]
                    word.append((pp, int(mv[row])))
                    row = int(par[row])
                cur, out = edges, []
                for pp, j in reversed(word):
                    cur = cast(np.ndarray, auto.apply(pp, j, cur))   # (the beam's images: none fails)
                    out.append((auto.moves[pp][j], 1 - pp, cur))
                return out, 1 - word[0][0], cur
        return None
