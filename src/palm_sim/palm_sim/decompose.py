"""Convex decomposition of a simple polygon, because pymunk collides convex shapes only.

Ear-clipping triangulation followed by Hertel-Mehlhorn merging (drop every diagonal whose
removal leaves both sides convex). The pieces cover the outline exactly, so a non-convex part
touches the palms with its real outline; a convex outline comes back as one piece.
"""
from __future__ import annotations

import numpy as np

from palm_planner.errors import PalmInputError
from palm_planner.geometry import cross


def _ccw_without_collinear(outline: np.ndarray, tol: float) -> np.ndarray:
    """Counter-clockwise copy with collinear vertices removed (they would never be ear tips)."""
    pts = np.asarray(outline, dtype=float)
    x, y = pts[:, 0], pts[:, 1]
    if np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) < 0:
        pts = pts[::-1]
    keep = list(pts)
    changed = True
    while changed and len(keep) > 3:
        changed = False
        for k in range(len(keep)):
            a, b, c = keep[k - 1], keep[k], keep[(k + 1) % len(keep)]
            if abs(cross(a, b, c)) <= tol * np.linalg.norm(c - a):
                keep.pop(k)
                changed = True
                break
    return np.array(keep)


def _inside_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray, tol: float) -> bool:
    return cross(a, b, p) >= -tol and cross(b, c, p) >= -tol and cross(c, a, p) >= -tol


def triangulate(poly: np.ndarray, tol: float) -> list[tuple[int, int, int]]:
    """Ear clipping of a counter-clockwise simple polygon without collinear vertices."""
    idx = list(range(len(poly)))
    tris: list[tuple[int, int, int]] = []
    while len(idx) > 3:
        for k in range(len(idx)):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = poly[i0], poly[i1], poly[i2]
            if cross(a, b, c) <= tol:
                continue  # reflex vertex
            others = (poly[j] for j in idx if j not in (i0, i1, i2))
            if any(_inside_triangle(p, a, b, c, tol) for p in others):
                continue
            tris.append((i0, i1, i2))
            idx.pop(k)
            break
        else:
            raise PalmInputError("outline could not be triangulated: it is not a simple polygon")
    tris.append((idx[0], idx[1], idx[2]))
    return tris


def _is_convex(poly: np.ndarray, ring: list[int], tol: float) -> bool:
    n = len(ring)
    return all(cross(poly[ring[k - 1]], poly[ring[k]], poly[ring[(k + 1) % n]]) >= -tol
               for k in range(n))


def _merge(r1: list[int], r2: list[int]) -> list[int] | None:
    """Union of two counter-clockwise rings sharing an edge (a, b) in r1 and (b, a) in r2."""
    for k in range(len(r1)):
        a, b = r1[k], r1[(k + 1) % len(r1)]
        for m in range(len(r2)):
            if r2[m] == b and r2[(m + 1) % len(r2)] == a:
                # walk r1 from b round to a, then r2 from a round to b (exclusive ends)
                part1 = [r1[(k + 1 + t) % len(r1)] for t in range(len(r1))]
                part2 = [r2[(m + 2 + t) % len(r2)] for t in range(len(r2) - 2)]
                return part1 + part2
    return None


def convex_pieces(outline: np.ndarray) -> list[np.ndarray]:
    """Convex polygons (counter-clockwise vertex arrays) whose union is the outline."""
    size = float(np.max(np.ptp(outline, axis=0)))
    tol = 1e-9 * size * size
    poly = _ccw_without_collinear(outline, 1e-9 * size)
    rings: list[list[int]] = [list(t) for t in triangulate(poly, tol)]
    merged = True
    while merged:
        merged = False
        for i in range(len(rings)):
            for j in range(i + 1, len(rings)):
                union = _merge(rings[i], rings[j])
                if union is not None and _is_convex(poly, union, tol):
                    rings[i] = union
                    rings.pop(j)
                    merged = True
                    break
            if merged:
                break
    return [poly[r] for r in rings]
