"""Part geometry: hull numbering of CONTRACT section 1, mass properties, stable edges, critical
friction and symmetry, checked by hand on simple parts and by property tests on random ones."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import assume, example, given
from hypothesis import strategies as st

from palm_planner.errors import PalmInputError
from palm_planner.geometry import MAX_COORDINATE, Part, convex_hull, make_part, signed_area
from part_strategies import property_settings  # this folder is on sys.path (conftest.py)

PENTAGON = [[0, 30], [27, 0], [69, 16], [56, 61], [29, 77]]      # config/parts/pentagon.yaml
L_BRACKET = [[0, 0], [60, 0], [60, 12], [12, 12], [12, 40], [0, 40]]

PROPERTY = property_settings(150)


# ---------------------------------------------------------------- hand-checked examples

def test_rectangle_numbering_starts_at_min_x_then_min_y_and_runs_ccw():
    # given clockwise, starting at the top right corner
    part = make_part([[80, 30], [80, 0], [0, 0], [0, 30]], units="mm")
    assert part.hull.tolist() == [[0, 0], [80, 0], [80, 30], [0, 30]]
    assert signed_area(part.hull) > 0
    assert part.normal_deg.tolist() == [-90.0, 0.0, 90.0, 180.0]


def test_normals_in_radians_are_in_minus_pi_to_pi():
    part = make_part([[0, 0], [80, 0], [80, 30], [0, 30]])
    assert np.all(part.normals > -math.pi) and np.all(part.normals <= math.pi)
    assert part.normals[3] == pytest.approx(math.pi)


def test_tie_on_min_x_goes_to_min_y():
    part = make_part([[0, 40], [0, 0], [70, 0]])
    assert part.hull[0].tolist() == [0, 0]
    assert part.hull.tolist() == [[0, 0], [70, 0], [0, 40]]


def test_either_winding_gives_the_same_hull():
    a = make_part(PENTAGON)
    b = make_part(PENTAGON[::-1])
    assert np.array_equal(a.hull, b.hull)
    assert np.allclose(a.center_of_mass, b.center_of_mass)


def test_collinear_points_are_dropped_from_the_hull():
    outline = [[0, 0], [40, 0], [80, 0], [80, 15], [80, 30], [20, 30], [0, 30], [0, 10]]
    part = make_part(outline)
    assert part.hull.tolist() == [[0, 0], [80, 0], [80, 30], [0, 30]]
    assert len(part.vertices) == len(outline)    # the outline itself keeps them


def test_a_hull_whose_chord_has_a_denormal_length_is_still_judged():
    """Found by the long property run (test_friction's convex_parts, which calls convex_hull with
    an absolute tolerance): the chord from (10, 0) to (10, 5e-323) has a square that underflows
    to 0, and its length by np.linalg.norm was 0, a ZeroDivisionError. The three points are
    collinear to 1e-9: one clear error."""
    with pytest.raises(PalmInputError, match="all points are collinear"):
        convex_hull(np.array([[10.0, 0.0], [10.0, 5e-323], [11.25, 2.503208090835e-312]]), 1e-9)


def test_closed_outline_repeating_first_point_is_accepted():
    part = make_part([[0, 0], [10, 0], [10, 5], [0, 5], [0, 0]])
    assert part.edge_count == 4


@pytest.mark.parametrize("outline", [
    [[0, 0], [1e-13, 0], [60, 0], [60, 12], [12, 12], [12, 40], [0, 40]],
    [[0, 0], [60, 0], [60, 12], [60 + 1e-12, 12 - 1e-12], [12, 12], [12, 40], [0, 40]],
    [[0, 0], [60, 0], [60, 12], [12, 12], [12, 40], [0, 40], [1e-14, 1e-14]],
    [[0, 0], [60, 0], [60, 12], [12, 12], [12, 40], [12, 40 + 5e-8], [0, 40]],
])
def test_a_corner_listed_twice_a_last_bit_apart_is_one_corner(outline):
    """Consecutive points within 1e-9 of the outline's size (the slack of the self-intersection
    test) are one point, as exact repeats are: they were refused as 'edges ... cross'."""
    part = make_part(outline, units="mm")
    assert part.hull.tolist() == make_part(L_BRACKET, units="mm").hull.tolist()
    assert len(part.vertices) == len(L_BRACKET)


def test_points_a_last_bit_apart_but_not_consecutive_still_make_a_self_touching_outline():
    with pytest.raises(PalmInputError, match="self-intersecting"):
        make_part([[0, 0], [60, 0], [30, 1e-13], [60, 40], [0, 40], [30, 0]], units="mm")


def test_l_bracket_centroid_matches_hand_computation():
    # 60 x 12 foot (area 720, centroid (30, 6)) plus 12 x 28 upright (area 336, centroid (6, 26))
    part = make_part(L_BRACKET, units="mm")
    area = 720 + 336
    assert part.center_of_mass == pytest.approx([(720 * 30 + 336 * 6) / area, (720 * 6 + 336 * 26) / area])
    assert part.com_given is False
    assert part.hull.tolist() == [[0, 0], [60, 0], [60, 12], [12, 40], [0, 40]]


def test_given_center_of_mass_is_kept():
    part = make_part(L_BRACKET, center_of_mass=[18.2, 14.1], units="mm")
    assert part.center_of_mass.tolist() == [18.2, 14.1]
    assert part.com_given is True


@pytest.mark.parametrize("w,h", [(80, 30), (50, 50), (0.08, 0.03)])
def test_rectangle_radius_of_gyration(w, h):
    part = make_part([[0, 0], [w, 0], [w, h], [0, h]])
    assert part.radius_of_gyration == pytest.approx(math.sqrt((w * w + h * h) / 12))


def test_symmetry_orders():
    assert make_part([[0, 0], [50, 0], [50, 50], [0, 50]]).symmetry_order == 4
    assert make_part([[0, 0], [80, 0], [80, 30], [0, 30]]).symmetry_order == 2
    assert make_part(PENTAGON).symmetry_order == 1
    rect = make_part([[0, 0], [80, 0], [80, 30], [0, 30]])
    assert rect.symmetric_edges(1) == [1, 3]


def test_off_centre_mass_breaks_symmetry():
    assert make_part([[0, 0], [50, 0], [50, 50], [0, 50]], center_of_mass=[20, 25]).symmetry_order == 1


def test_rectangle_mu_crit():
    part = make_part([[0, 0], [80, 0], [80, 30], [0, 30]], units="mm")
    # lying on the long edge the centre of mass is 15 high and 40 from each corner
    assert part.mu_crit(0) == pytest.approx((40 / 15, 40 / 15))
    assert part.mu_crit(1) == pytest.approx((15 / 40, 15 / 40))
    assert part.stable_edges == [0, 1, 2, 3]


def test_pentagon_has_all_edges_stable_and_one_low_mu_crit():
    part = make_part(PENTAGON, units="mm")
    assert part.stable_edges == [0, 1, 2, 3, 4]
    mus = sorted(m for i in range(5) for m in part.mu_crit(i))
    assert 0.12 <= mus[0] <= 0.18
    assert all(m > 0.3 for m in mus[1:])


def test_l_bracket_unstable_edges_have_a_negative_mu_crit():
    part = make_part(L_BRACKET, center_of_mass=[18.2, 14.1], units="mm")
    assert part.stable_edges == [0, 2, 4]
    for i in (1, 3):
        assert min(part.mu_crit(i)) < 0


def test_units_scale_to_metres():
    part = make_part([[0, 0], [80, 0], [80, 30], [0, 30]], units="mm")
    assert part.hull_m[2].tolist() == pytest.approx([0.08, 0.03])
    assert part.com_m.tolist() == pytest.approx([0.04, 0.015])


@pytest.mark.parametrize("vertices,com,units,words", [
    ([[0, 0], [1, 1]], None, "m", "fewer than 3"),
    ([[0, 0], [0, 0], [1, 1], [1, 1]], None, "m", "fewer than 3"),
    ([[0, 0], [1, 1], [2, 2]], None, "m", "collinear"),
    ([[0, 0], [1, 1], [1, 0], [0, 1]], None, "m", "self-intersecting"),
    ([[0, 0], [2, 0], [1, 0], [1, 1]], None, "m", "self-intersecting"),
    ([[0, 0], [float("nan"), 0], [1, 1]], None, "m", "non-finite"),
    ([[0, 0], [1, 0], [0, 1]], [5, 5], "m", "not strictly inside"),
    ([[0, 0], [1, 0], [0, 1]], [1, 0], "m", "not strictly inside"),
    ([[0, 0], [1, 0], [0, 1]], [0.2, float("inf")], "m", "non-finite"),
    ([[0, 0], [1, 0], [0, 1]], None, "furlong", "unknown units"),
    ([[0, 0], [1, 0], [0, 1]], None, ["mm"], "unknown units"),
    ([[0, 0], [1, 0, 3], [0, 1]], None, "m", "pairs"),
    ([[0, 0], [1, "x"], [0, 1]], None, "m", "pairs"),
    ("abc", None, "m", "pairs"),
    ({"a": 1}, None, "m", "pairs"),
    ([[0, 0], [1, 0], [0, 1]], {"x": 1}, "m", "center_of_mass"),
    ([[0, 0], [1, 0], [0, 1]], [0.2, 0.2, 0.2], "m", "center_of_mass"),
])
def test_bad_outlines_raise_one_line_palm_input_error(vertices, com, units, words):
    with pytest.raises(PalmInputError) as err:
        make_part(vertices, center_of_mass=com, units=units)
    assert words in str(err.value)
    assert "\n" not in str(err.value)


def test_an_outline_is_judged_alike_in_every_unit():
    """The pentagon with a second point 1.4e-6 mm past its vertex [27, 0]: the outline touching
    itself was judged with a tolerance of an area taken as a length, so in mm it was refused
    as self-intersecting (edges 0 and 2 cross) and in m it was a part. Now both are the same
    part: the hull drops [27, 0], within 1e-9 of the part's size of its neighbours' line."""
    mm = [[0, 30], [27, 0], [27.000001, -0.000001], [69, 16], [56, 61], [29, 77]]
    parts = [make_part(np.array(mm) * scale, units=units) for scale, units in ((1.0, "mm"), (1e-3, "m"))]
    assert [p.edge_count for p in parts] == [5, 5]
    assert parts[0].hull_m.ravel().tolist() == pytest.approx(parts[1].hull_m.ravel().tolist(), rel=1e-12, abs=1e-15)


# ---------------------------------------------------------------- random polygons

def _polar(angles: np.ndarray, radii: np.ndarray, centre=(0.0, 0.0)) -> np.ndarray:
    return np.c_[centre[0] + radii * np.cos(angles), centre[1] + radii * np.sin(angles)]


@st.composite
def convex_outlines(draw) -> np.ndarray:
    """Points near a circle (radius noise), in angular order: convex or nearly so."""
    n = draw(st.integers(3, 14))
    radius = draw(st.floats(1.0, 500.0))
    angles = np.sort(np.array(draw(st.lists(st.floats(0.0, 2 * math.pi, exclude_max=True),
                                            min_size=n, max_size=n, unique=True))))
    noise = np.array(draw(st.lists(st.floats(0.8, 1.2), min_size=n, max_size=n)))
    centre = draw(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)))
    return _polar(angles, radius * noise, centre)


@st.composite
def point_cloud_outlines(draw) -> np.ndarray:
    """Random integer points sorted by angle about their mean: a star-shaped outline whose hull
    is the hull of the cloud."""
    n = draw(st.integers(3, 12))
    pts = np.array(draw(st.lists(st.tuples(st.integers(-100, 100), st.integers(-100, 100)),
                                 min_size=n, max_size=n, unique=True)), dtype=float)
    c = pts.mean(axis=0)
    order = np.argsort(np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0]))
    return pts[order]


@st.composite
def star_outlines(draw) -> np.ndarray:
    """Simple, generally non-convex outline: strictly increasing angles (every gap below pi, so
    the polygon is star-shaped about its centre) with random radii."""
    n = draw(st.integers(3, 16))
    gaps = np.array(draw(st.lists(st.floats(1.0, 1.9), min_size=n, max_size=n)))
    start = draw(st.floats(0.0, 2 * math.pi))
    angles = start + np.cumsum(gaps) / gaps.sum() * 2 * math.pi
    radii = np.array(draw(st.lists(st.floats(0.3, 1.0), min_size=n, max_size=n)))
    scale = draw(st.floats(1.0, 500.0))
    centre = draw(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)))
    return _polar(angles, scale * radii, centre)


any_outline = st.one_of(convex_outlines(), point_cloud_outlines(), star_outlines())


def _part_or_reject(outline: np.ndarray, **kw) -> Part:
    try:
        return make_part(outline, **kw)
    except PalmInputError:
        assume(False)   # a degenerate draw (e.g. collinear cloud): not what these tests are about
        raise


def _size(part: Part) -> float:
    return float(np.max(np.ptp(part.vertices, axis=0)))


def _well_conditioned(part: Part) -> bool:
    """No near-ties the contract leaves to rounding: hull turns and centre-of-mass feet clear of
    vertices by a relative 1e-6, hull's first vertex not tied on x within that."""
    s = _size(part)
    h = part.hull
    m = len(h)
    for i in range(m):
        a, b, c = h[i], h[(i + 1) % m], h[(i + 2) % m]
        turn = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        if turn / np.linalg.norm(c - a) <= 1e-6 * s:
            return False
        _, w0, w1 = part.edge_support(i)
        if min(abs(w0), abs(w1)) <= 1e-6 * s:
            return False
    xs = np.sort(part.vertices[:, 0])
    return bool(xs[1] - xs[0] > 1e-6 * s or xs[1] == xs[0])


def _cross(o, a, b) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


@PROPERTY
@given(any_outline, st.integers(-20, 20))
def test_scaling_by_a_power_of_two_changes_no_verdict(outline, k):
    """Every tolerance scales with the part (a power of two scales every product exactly):
    the outline scaled is refused with the same message, or is the same part scaled. (The
    bounds on coordinates, which keep products finite, are absolute: the draws stay inside.
    Exactly only while no product of up to three coordinates leaves the normal numbers: the
    explore profile drew a coordinate of 4.9e-324, which halving makes 0, and so a distinct
    point a repeated one.)"""
    assume(np.abs(outline).max() * 2.0 ** k < MAX_COORDINATE)
    tiny = np.abs(outline[outline != 0.0])
    assume(tiny.size == 0 or tiny.min() * min(1.0, 2.0 ** k) > 1e-100)
    verdicts = []
    for factor in (1.0, 2.0 ** k):
        try:
            part = make_part(outline * factor, units="mm")
        except PalmInputError as err:
            verdicts.append(re.sub(r"-?\d[\d.e+-]*", "#", str(err)))     # its words, not its numbers
        else:
            verdicts.append(((part.hull / factor).tolist(), part.symmetry_order, part.stable_edges))
    assert verdicts[0] == verdicts[1]


# two points 1.06e-8 apart on a nearly straight run of the hull, the corner one later in the
# upper chain's order: the chain dropped the corner (5e-9 outside the hull left, more than the
# tolerance) and kept the point between (explore profile, once outlines were judged alike in
# every unit)
CORNER_BEHIND = np.array([[2.0, 0.0], [2.0, 1.05946261e-08], [1.54030231, 0.841470985],
                          [0.583853163, 0.909297427], [2.02018093, -0.296878967]])
# a corner of two points 3e-9 of the size apart: a tolerant chain judged the one it dropped
# against one of the corner's edges, and left it 2.5e-9 of the size outside the other
CORNER_PAIR = np.array([[0.002879376404075892, 0.004498935122194263], [-0.0069171635009991, 0.005778241035658637],
                        [-0.0069171634051709745, 0.005778241007075943], [-0.008080951336612588, -0.002125573528013508],
                        [-0.008080951332168271, -0.0021255735576824826]])


@PROPERTY
@given(any_outline)
@example(CORNER_BEHIND)
@example(CORNER_PAIR)
def test_hull_is_ccw_convex_contains_outline_and_starts_at_min_x(outline):
    part = _part_or_reject(outline)
    h, m, s = part.hull, part.edge_count, _size(part)
    assert m >= 3
    assert signed_area(h) > 0
    for i in range(m):
        a, b, c = h[i], h[(i + 1) % m], h[(i + 2) % m]
        assert _cross(a, b, c) > 0, "hull has a right turn or a collinear vertex"
        for p in part.vertices:
            assert _cross(a, b, p) >= -1e-9 * s * np.linalg.norm(b - a), "outline point outside hull"
    lexmin = min(map(tuple, part.vertices))
    assert tuple(h[0]) == lexmin
    # every hull vertex is an outline vertex
    verts = {tuple(p) for p in part.vertices}
    assert all(tuple(p) in verts for p in h)


@PROPERTY
@given(any_outline)
def test_centroid_is_strictly_inside_hull_and_normals_are_outward(outline):
    part = _part_or_reject(outline)
    h, m = part.hull, part.edge_count
    for i in range(m):
        assert _cross(h[i], h[(i + 1) % m], part.center_of_mass) > 0
        n = np.array([math.cos(part.normals[i]), math.sin(part.normals[i])])
        e = h[(i + 1) % m] - h[i]
        assert abs(np.dot(n, e)) <= 1e-9 * np.linalg.norm(e)
        assert np.dot(n, part.center_of_mass - h[i]) < 0
    assert np.all(part.normals > -math.pi) and np.all(part.normals <= math.pi)
    assert np.all(part.normal_deg > -180) and np.all(part.normal_deg <= 180)
    assert part.radius_of_gyration > 0


@PROPERTY
@given(any_outline, st.floats(0.0, 2 * math.pi), st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)))
def test_rigid_motion_keeps_stable_edges_and_mu_crit(outline, angle, shift):
    part = _part_or_reject(outline)
    assume(_well_conditioned(part))
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    moved = _part_or_reject(outline @ rot.T + np.array(shift))
    assert moved.edge_count == part.edge_count
    assert len(moved.stable_edges) == len(part.stable_edges)
    mus = lambda p: np.sort([m for i in range(p.edge_count) for m in p.mu_crit(i)])  # noqa: E731
    assert np.allclose(mus(moved), mus(part), rtol=1e-6, atol=1e-6)
    assert moved.radius_of_gyration == pytest.approx(part.radius_of_gyration, rel=1e-6)
    assert moved.symmetry_order == part.symmetry_order


@PROPERTY
@given(any_outline, st.tuples(st.integers(-1000, 1000), st.integers(-1000, 1000)))
def test_translation_leaves_normals_and_numbering_unchanged(outline, shift):
    part = _part_or_reject(outline)
    assume(_well_conditioned(part))
    moved = _part_or_reject(outline + np.array(shift, dtype=float))
    assert moved.edge_count == part.edge_count
    diff = np.angle(np.exp(1j * (moved.normals - part.normals)))
    assert np.all(np.abs(diff) <= 1e-9)
    assert np.allclose(moved.hull - np.array(shift), part.hull, atol=1e-9 * (_size(part) + 1000))
    assert moved.stable_edges == part.stable_edges


@PROPERTY
@given(st.integers(3, 12), st.floats(1.0, 1000.0), st.floats(0.0, 2 * math.pi),
       st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)))
def test_regular_polygon_symmetry_order(k, radius, rotation, centre):
    angles = rotation + 2 * math.pi * np.arange(k) / k
    part = make_part(_polar(angles, np.full(k, radius), centre))
    assert part.edge_count == k
    assert part.symmetry_order == k
    assert part.stable_edges == list(range(k))
    assert len(part.symmetric_edges(0)) == k
    mus = [m for i in range(k) for m in part.mu_crit(i)]
    assert np.allclose(mus, math.tan(math.pi / k))
