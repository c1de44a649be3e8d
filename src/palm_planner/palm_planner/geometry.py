"""Planar part geometry: validated outline, convex hull in the contract's numbering, mass
properties, statically stable edges, critical friction and rotational symmetry.

Everything the mechanics needs about a part is computed once here, from the outline, so the
mechanics and the search can treat a part as a hull plus a centre of mass.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from palm_planner.errors import PalmInputError

METRES_PER_UNIT = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "in": 0.0254}
MAX_COORDINATE = 1e12   # in part units; keeps every product the geometry forms finite


def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """z of (a - o) x (b - o): positive where o, a, b turn left (counter-clockwise)."""
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def signed_area(poly: np.ndarray) -> float:
    """Shoelace area, positive for a counter-clockwise polygon."""
    poly = poly - poly.mean(axis=0)   # about the mean: no cancellation for parts far from the origin
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def area_centroid(poly: np.ndarray) -> np.ndarray:
    """Centroid of a simple polygon (uniform density), either winding."""
    ref = poly.mean(axis=0)           # about the mean: no cancellation for parts far from the origin
    poly = poly - ref
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    a = 0.5 * c.sum()
    return ref + np.array([((x + xn) * c).sum(), ((y + yn) * c).sum()]) / (6.0 * a)


def polar_moment_about(poly: np.ndarray, point: np.ndarray) -> float:
    """Second moment of area of a simple polygon about an axis through `point` (per unit
    density); always positive."""
    p = poly - point
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    j = ((x * x + x * xn + xn * xn + y * y + y * yn + yn * yn) * c).sum() / 12.0
    return abs(float(j))


def convex_hull(points: np.ndarray, tol: float) -> np.ndarray:
    """Counter-clockwise hull with collinear points dropped, starting at the vertex with the
    smallest x (ties: smallest y): the contract's edge numbering (edge i joins vertex i to i+1).
    Collinear to `tol`: a vertex within tol of the chord of its neighbours is dropped, so long
    as every point then lies within tol outside the hull (`_drop_flat_vertices`)."""
    pts = sorted({(float(p[0]), float(p[1])) for p in points})
    if len(pts) < 3:
        raise PalmInputError("outline has fewer than 3 distinct points")
    arr = [np.array(p) for p in pts]

    def chain(seq: list[np.ndarray]) -> list[np.ndarray]:
        """Andrew's monotone chain, strict: every point not a left turn is dropped."""
        out: list[np.ndarray] = []
        for p in seq:
            while len(out) >= 2 and cross(out[-2], out[-1], p) <= 0.0:
                out.pop()
            out.append(p)
        return out

    lower, upper = chain(arr), chain(arr[::-1])
    hull = _drop_flat_vertices(np.array(lower[:-1] + upper[:-1]), np.array(pts), tol)
    if len(hull) < 3:
        raise PalmInputError("outline is degenerate: all points are collinear")
    return hull  # the chain starts at the smallest (x, y), which stays


def _drop_flat_vertices(vertices: np.ndarray, points: np.ndarray, tol: float) -> np.ndarray:
    """The hull less its vertices all but collinear with their neighbours, flattest first: a
    vertex within tol of the chord between its neighbours goes where every point lies within tol
    outside that chord. (Judged against the chord that replaces it, not against one of its two
    edges alone, as a tolerant monotone chain does: at a corner of two points a few tolerances
    apart that left the one dropped up to 2.5 tolerances outside the hull.) The first vertex,
    the smallest (x, y), where the numbering starts, always stays, as in any monotone chain."""
    hull = list(vertices)

    def depth(k: int) -> float:
        """How far vertex k lies outside the chord of its neighbours."""
        prev, nxt = hull[k - 1], hull[(k + 1) % len(hull)]
        # (hypot: a chord of denormal length has a square that underflows to 0)
        return -cross(prev, nxt, hull[k]) / math.hypot(*(nxt - prev))

    def chord_holds_all(k: int) -> bool:
        """Whether every point lies within tol outside the chord that would replace vertex k."""
        prev, nxt = hull[k - 1], hull[(k + 1) % len(hull)]
        chord = nxt - prev
        outside = chord[0] * (points[:, 1] - prev[1]) - chord[1] * (points[:, 0] - prev[0])
        return bool(np.all(outside >= -tol * math.hypot(*chord)))

    while len(hull) > 2:
        flat = sorted((depth(k), k) for k in range(1, len(hull)))
        k = next((k for d, k in flat if d <= tol and chord_holds_all(k)), None)
        if k is None:
            break
        del hull[k]
    return np.array(hull)


def _segments_intersect(p1, p2, q1, q2, tol: float, slack: float) -> bool:
    """Whether two segments cross or touch, to `tol` on cross products (an area) and `slack`
    on coordinates (a length), so the answer does not depend on the units of the outline."""
    d1, d2 = cross(q1, q2, p1), cross(q1, q2, p2)
    d3, d4 = cross(p1, p2, q1), cross(p1, p2, q2)
    if ((d1 > tol and d2 < -tol) or (d1 < -tol and d2 > tol)) and (
        (d3 > tol and d4 < -tol) or (d3 < -tol and d4 > tol)
    ):
        return True

    def on_segment(a, b, p) -> bool:
        return (abs(cross(a, b, p)) <= tol
                and min(a[0], b[0]) - slack <= p[0] <= max(a[0], b[0]) + slack
                and min(a[1], b[1]) - slack <= p[1] <= max(a[1], b[1]) + slack)

    return (on_segment(q1, q2, p1) or on_segment(q1, q2, p2)
            or on_segment(p1, p2, q1) or on_segment(p1, p2, q2))


def validate_outline(vertices: np.ndarray) -> np.ndarray:
    """The outline as a float array with repeated consecutive points removed (to the outline's
    tolerance); raises PalmInputError for non-finite, too few, degenerate or self-intersecting
    outlines."""
    try:
        v = np.asarray(vertices, dtype=float)
    except (TypeError, ValueError):
        raise PalmInputError("vertices must be a list of [x, y] pairs of numbers") from None
    if v.ndim != 2 or v.shape[1] != 2:
        raise PalmInputError("vertices must be a list of [x, y] pairs")
    if not np.all(np.isfinite(v)):
        raise PalmInputError("vertices contain a non-finite number (NaN or infinity)")
    scale = float(np.max(np.abs(v))) if v.size else 0.0
    if scale > MAX_COORDINATE:   # beyond this, squares and moments of area overflow
        raise PalmInputError(f"vertices contain a coordinate too large for a part ({scale:g}; at most {MAX_COORDINATE:g})")
    # consecutive points within 1e-9 of the outline's size (the slack of the checks below) are
    # one point repeated: an outline from CAD that lists a corner twice, a last bit apart, was
    # refused as "edges cross" where the two copies met the neighbouring edges
    near = 1e-9 * (float(np.max(np.ptp(v, axis=0))) if v.size else 0.0)
    keep: list[np.ndarray] = []
    for p in v:
        if not keep or np.max(np.abs(p - keep[-1])) > near:
            keep.append(p)
    if len(keep) > 1 and np.max(np.abs(keep[0] - keep[-1])) <= near:
        keep.pop()
    v = np.array(keep)
    if len({(float(x), float(y)) for x, y in v}) < 3:
        raise PalmInputError("outline has fewer than 3 distinct points")
    size = float(np.max(np.ptp(v, axis=0)))
    if size < 1e-12 or size < 1e-9 * scale:   # moments would underflow / no digits left for the shape
        raise PalmInputError(f"outline is degenerate: its size {size:g} is too small for its coordinates")
    tol = 1e-9 * size * size
    centred = v - v.mean(axis=0)
    if np.linalg.svd(centred, compute_uv=False)[1] <= 1e-9 * size:
        raise PalmInputError("outline is degenerate: all points are collinear")
    n = len(v)
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                # adjacent edges share a vertex; they must not fold back onto each other
                a, b, c = (v[i], v[j], v[(j + 1) % n]) if j == i + 1 else (v[j], v[0], v[1])
                if abs(cross(a, b, c)) <= tol and np.dot(b - a, c - b) < 0:
                    raise PalmInputError(f"outline is self-intersecting: edge {i} folds back onto its neighbour")
                continue
            if _segments_intersect(v[i], v[(i + 1) % n], v[j], v[(j + 1) % n], tol, 1e-9 * size):
                raise PalmInputError(f"outline is self-intersecting: edges {i} and {j} cross")
    if abs(signed_area(v)) <= 1e-9 * size * size:
        raise PalmInputError("outline is degenerate: it encloses no area")
    return v


def _point_strictly_inside_convex(hull: np.ndarray, p: np.ndarray, tol: float) -> bool:
    n = len(hull)
    return all(cross(hull[i], hull[(i + 1) % n], p) > tol * np.linalg.norm(hull[(i + 1) % n] - hull[i])
               for i in range(n))


@dataclass(frozen=True)
class Part:
    """A rigid planar part: outline and hull in part units, with everything derived from them.

    Coordinates are in the part frame and in `units`; `*_m` properties give metres.
    """

    name: str
    units: str
    vertices: np.ndarray          # outline as given (repeats removed), part units
    center_of_mass: np.ndarray    # part units
    com_given: bool
    hull: np.ndarray              # (m, 2), contract numbering
    radius_of_gyration: float     # part units, about the centre of mass
    normals: np.ndarray = field(repr=False)        # (m,) outward edge normals, radians in (-pi, pi]
    symmetry_order: int = 1       # rotations of (hull, com) onto itself, including identity

    @property
    def edge_count(self) -> int:
        return len(self.hull)

    @property
    def metres_per_unit(self) -> float:
        return METRES_PER_UNIT[self.units]

    @property
    def hull_m(self) -> np.ndarray:
        return self.hull * self.metres_per_unit

    @property
    def com_m(self) -> np.ndarray:
        return self.center_of_mass * self.metres_per_unit

    @property
    def normal_deg(self) -> np.ndarray:
        """Outward normals in degrees, in (-180, 180] as the contract writes them."""
        d = np.degrees(self.normals)
        return np.where(d <= -180.0, d + 360.0, d) + 0.0

    def edge(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        return self.hull[i], self.hull[(i + 1) % self.edge_count]

    def edge_support(self, i: int) -> tuple[float, float, float]:
        """(h, w0, w1): height of the centre of mass above edge i's line and the tangential
        distances from its foot to the edge's start and end vertex (positive when the foot lies
        inside the edge on that side)."""
        a, b = self.edge(i)
        t = (b - a) / np.linalg.norm(b - a)
        n = np.array([t[1], -t[0]])
        rel = self.center_of_mass - a
        h = -float(np.dot(rel, n))
        s = float(np.dot(rel, t))
        return h, s, float(np.linalg.norm(b - a)) - s

    def is_statically_stable(self, i: int) -> bool:
        """Edge i can rest on a horizontal palm: the centre of mass projects strictly inside it."""
        h, w0, w1 = self.edge_support(i)
        eps = 1e-9 * self.radius_of_gyration
        return w0 > eps and w1 > eps

    @property
    def stable_edges(self) -> list[int]:
        return [i for i in range(self.edge_count) if self.is_statically_stable(i)]

    def mu_crit(self, i: int) -> tuple[float, float]:
        """Paper section 4.3: w/h for edge i's start and end vertex; the part may roll over that
        vertex when the system friction exceeds it."""
        h, w0, w1 = self.edge_support(i)
        return w0 / h, w1 / h

    @property
    def edge_shift(self) -> int:
        """Edges map to edges shifted by this under the smallest symmetry rotation."""
        return self.edge_count // self.symmetry_order

    def symmetric_edges(self, i: int) -> list[int]:
        """Edges that look the same as edge i (its symmetry class), i first."""
        return [(i + k * self.edge_shift) % self.edge_count for k in range(self.symmetry_order)]


def _symmetry_order(hull: np.ndarray, com: np.ndarray, tol: float) -> int:
    m = len(hull)
    rel = hull - com
    for k in range(m, 1, -1):
        if m % k:
            continue
        ang = 2.0 * math.pi / k
        rot = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
        if np.all(np.linalg.norm(rel @ rot.T - np.roll(rel, -m // k, axis=0), axis=1) <= tol):
            return k
    return 1


def make_part(vertices, center_of_mass=None, name: str = "part", units: str = "m") -> Part:
    """Build and validate a part; raises PalmInputError with one clear line for bad input."""
    if not isinstance(units, str) or units not in METRES_PER_UNIT:
        raise PalmInputError(f"unknown units {units!r}: use one of {', '.join(METRES_PER_UNIT)}")
    outline = validate_outline(vertices)
    size = float(np.max(np.ptp(outline, axis=0)))
    tol = 1e-9 * size
    hull = convex_hull(outline, tol)
    com_given = center_of_mass is not None
    if com_given:
        try:
            com = np.asarray(center_of_mass, dtype=float)
        except (TypeError, ValueError):
            raise PalmInputError("center_of_mass must be a pair [x, y] of numbers") from None
        if com.shape != (2,):
            raise PalmInputError("center_of_mass must be a pair [x, y]")
        if not np.all(np.isfinite(com)):
            raise PalmInputError("center_of_mass contains a non-finite number")
        if np.max(np.abs(com)) > MAX_COORDINATE:   # far outside any outline (which is bounded by it)
            raise PalmInputError(f"center of mass {com.tolist()} is not strictly inside the convex hull")
    else:
        com = area_centroid(outline)
    if not _point_strictly_inside_convex(hull, com, 1e-9 * size):
        raise PalmInputError(f"center of mass {com.tolist()} is not strictly inside the convex hull")
    area = abs(signed_area(outline))
    r_gyr = math.sqrt(polar_moment_about(outline, com) / area)
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.arctan2(-edges[:, 0], edges[:, 1])
    normals = np.where(normals <= -math.pi, normals + 2.0 * math.pi, normals)  # (-pi, pi]: atan2(-0.0, x<0) is -pi
    return Part(name=name, units=units, vertices=outline, center_of_mass=com, com_given=com_given,
                hull=hull, radius_of_gyration=r_gyr, normals=normals,
                symmetry_order=_symmetry_order(hull, com, 1e-6 * size))
