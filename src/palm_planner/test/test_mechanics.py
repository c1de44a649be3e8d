"""Frictionless mechanics of the part in the cone (mechanics.py), checked against brute force:
the closed-form stability test against local minima of U(theta) on a fine grid, the
horizontal-palm rule, the frictionless fall, hand-computed cases, and the event-driven
frictionless tracker against a fine fixed-step reference written here."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, event, example, given
from hypothesis import strategies as st

from palm_planner.friction import FrictionRange
from palm_planner.geometry import Part, make_part
from palm_planner.mechanics import (LEFT, RIGHT, ConeMechanics, half_span, in_region, palm_elevations,
                                    palm_normals)
from palm_planner.tracking import Tracker
from part_strategies import any_part, property_settings  # this folder is on sys.path (conftest.py)

PALM = 10.0                      # metres: reach never matters in these tests
GRID_DEG = 0.01                  # brute-force grid of orientations
MATCH_DEG = 0.05                 # a grid minimum and a stable state's orientation must be this close
CLEAR_DEG = 0.1                  # poses this close to a region end are ambiguous on the grid
PROPERTY = property_settings(60)

SQUARE = [[0, 0], [50, 0], [50, 50], [0, 50]]
RECTANGLE = [[0, 0], [80, 0], [80, 30], [0, 30]]


# ---------------------------------------------------------------- random parts and poses


@st.composite
def poses(draw) -> tuple[float, float]:
    """A valid pose (radians): phi 20-160 deg, |beta| <= (180 - phi)/2, ends included."""
    phi = math.radians(draw(st.floats(20.0, 160.0)))
    frac = draw(st.one_of(st.floats(-1.0, 1.0), st.sampled_from([-1.0, 1.0])))
    return phi, frac * half_span(phi)


def _wrap(a):
    return np.mod(np.asarray(a) + math.pi, 2 * math.pi) - math.pi


def _kinks_separated(mech: ConeMechanics, phi: float, min_deg: float) -> bool:
    """Every pair of state orientations (kinks of U) is at least min_deg apart."""
    psi = np.sort(np.mod(mech.configure(phi).psi, 2 * math.pi))
    gaps = np.diff(np.append(psi, psi[0] + 2 * math.pi))
    return bool(np.degrees(gaps.min()) >= min_deg)


def _clear_of_region_ends(mech: ConeMechanics, phi: float, beta: float, clear_deg: float) -> bool:
    cfg = mech.configure(phi)
    ends = np.concatenate([cfg.lo, cfg.hi])
    ends = ends[np.isfinite(ends)]
    return bool(ends.size == 0 or np.degrees(np.min(np.abs(ends - beta))) > clear_deg)


def _u_grid(mech: ConeMechanics, phi: float, beta: float, psi: np.ndarray) -> np.ndarray:
    """U for cone-frame orientations psi, straight from push_into_cone."""
    _, com, _, _ = mech.push_into_cone(psi, phi)
    return math.sin(beta) * com[:, 0] + math.cos(beta) * com[:, 1]


GRID = np.radians(np.arange(0.0, 360.0, GRID_DEG))


def _grid_minima(mech, phi, beta) -> np.ndarray:
    u = _u_grid(mech, phi, beta, GRID)
    is_min = (u < np.roll(u, 1)) & (u <= np.roll(u, -1))
    return GRID[is_min]


LOCAL_DEG = 1e-4     # a kink is a minimum when U rises this little way to both sides


def _kink_minima(mech, phi, beta, psi: np.ndarray, delta_deg: float = LOCAL_DEG) -> np.ndarray:
    """For each orientation: U is lower there than delta_deg to either side (no closed form
    involved: straight from push_into_cone)."""
    d = math.radians(delta_deg)
    u0, ul, ur = (_u_grid(mech, phi, beta, psi + s) for s in (0.0, -d, d))
    return (u0 < ul) & (u0 < ur)


def _grid_sees_basin(mech, phi, beta, psi: np.ndarray) -> np.ndarray:
    """For each orientation: U rises from it over two grid steps to each side. Between kinks
    U is one smooth arc with at most one maximum, so then the lower of the two grid points
    around it is a minimum of the grid; one step is not enough (a basin may end, at a
    maximum, within a step on one side)."""
    d = math.radians(GRID_DEG)
    u0, l1, r1, l2, r2 = (_u_grid(mech, phi, beta, psi + s) for s in (0.0, -d, d, -2 * d, 2 * d))
    return (u0 < l1) & (l1 < l2) & (u0 < r1) & (r1 < r2)


def _circular_gap_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For each angle in a, the distance (degrees) to the nearest angle in b."""
    if len(b) == 0:
        return np.full(len(a), np.inf)
    return np.degrees(np.min(np.abs(_wrap(a[:, None] - b[None, :])), axis=1))


# ---------------------------------------------------------------- (a) stability = minima of U

# a 6-gon whose state at psi 344.44 deg, at 20 deg of opening, has a basin that ends 0.013 deg
# to one side (HYPOTHESIS_PROFILE=explore): U is higher one grid step away, lower two steps away
NARROW_BASIN_HEXAGON = [[-8.48449727, -0.55600747], [-4.09051121, -9.74354307], [8.046875, 0.0],
                        [9.68308038, 4.22929018], [0.58158993, 10.53082739], [-2.91313927, 7.58480353]]


@PROPERTY
@given(any_part, poses())
@example(make_part(NARROW_BASIN_HEXAGON, units="mm"), (math.radians(20.0), 0.0))
def test_closed_form_stability_matches_grid_minima_of_u(part, pose):
    phi, beta = pose
    mech = ConeMechanics(part, PALM)
    assume(_kinks_separated(mech, phi, 0.3))
    assume(_clear_of_region_ends(mech, phi, beta, CLEAR_DEG))
    cfg = mech.configure(phi)
    stable = mech.stable_states(phi, beta)
    assert stable, "a part in the cone always has somewhere to rest"
    assert stable == [q for q in range(mech.n_states) if mech.is_stable(q, phi, beta)]
    # the states whose kink of U is a local minimum are exactly the stable ones
    local = _kink_minima(mech, phi, beta, cfg.psi)
    assert list(np.flatnonzero(local)) == stable, (stable, list(np.flatnonzero(local)))
    # on the 0.01 deg grid: every minimum is a stable state's orientation, and every stable
    # state whose basin the grid can see (_grid_sees_basin) is a minimum
    stable_psi = np.mod(cfg.psi[stable], 2 * math.pi)
    minima = _grid_minima(mech, phi, beta)
    assert np.all(_circular_gap_deg(minima, stable_psi) <= MATCH_DEG), (np.degrees(minima), np.degrees(stable_psi))
    visible = stable_psi[_grid_sees_basin(mech, phi, beta, stable_psi)]
    assert np.all(_circular_gap_deg(visible, minima) <= MATCH_DEG), (np.degrees(minima), np.degrees(visible))
    event("every stable state seen on the grid" if len(visible) == len(stable) else "a basin below the grid step")


PROBE_DEG = 0.12     # just outside the ambiguous band around a region end
# how far to either side the probes look for U to rise: 0.12 deg inside an end the basin can
# still be narrower than LOCAL_DEG on one side, where the margin of that side's vertex barely
# grows with the tilt (HYPOTHESIS_PROFILE=explore drew an octagon at 25.16 deg whose basin
# there is 4e-5 deg wide); first-order changes of U this close still stand far above rounding
PROBE_LOCAL_DEG = 1e-6


# a triangle with an edge 6e-7 mm long, as `make PROPERTY_SCALE=10 property-long` drew it: that
# edge's region at 20 deg is 4e-6 deg wide, too narrow to probe inside
SLIVER_TRIANGLE = [[-9.8999249660044537, 1.4112000805986722], [10.0, 0.0], [9.9999999999999822, 5.9604644775390593e-07]]


# the octagon of PROBE_LOCAL_DEG (its vertices to 8 digits, as the explore profile printed them)
SHALLOW_END_OCTAGON = [[-9.89992497, 1.41120008], [-9.82653227, -1.85452516], [6.09967576, -9.49930986],
                       [8.61192417, -5.08279077], [11.09375, 0.0], [9.71306821, 6.55632576],
                       [0.71605302, 8.08138441], [-7.73363671, 7.8224589]]


@PROPERTY
@given(any_part, st.floats(20.0, 160.0))
@example(make_part(SLIVER_TRIANGLE, units="mm"), 20.0)
@example(make_part(SHALLOW_END_OCTAGON, units="mm"), 25.15625)
def test_region_ends_are_where_u_stops_having_a_minimum(part, phi_deg):
    """Random poses rarely come near a region end, so probe each end directly: a little inside
    the region the state's orientation is a local minimum of U, a little outside it is not
    (the basin can be far narrower than the grid step there, so this looks very close)."""
    phi = math.radians(phi_deg)
    mech = ConeMechanics(part, PALM)
    assume(_kinks_separated(mech, phi, 0.3))
    cfg = mech.configure(phi)
    h = half_span(phi)
    probes = 0
    for q in range(mech.n_states):
        psi_q = np.array([np.mod(cfg.psi[q], 2 * math.pi)])
        if cfg.hi[q] - cfg.lo[q] <= 2 * math.radians(PROBE_DEG):
            continue             # no room inside for the probes (an edge as short as a vertex)
        for end, inward in ((cfg.lo[q], 1.0), (cfg.hi[q], -1.0)):
            if not math.isfinite(end):
                continue
            for side in (1.0, -1.0):                 # inside the region, then outside
                beta = end + side * inward * math.radians(PROBE_DEG)
                if abs(beta) > h or not _clear_of_region_ends(mech, phi, beta, 0.1):
                    continue
                probes += 1
                expect = side > 0
                assert mech.is_stable(q, phi, beta) is expect, (q, math.degrees(end), side)
                is_min = bool(_kink_minima(mech, phi, beta, psi_q, PROBE_LOCAL_DEG)[0])
                assert is_min is expect, (q, math.degrees(end), side, math.degrees(beta))
    event(f"{min(probes, 10)}+ probes" if probes >= 10 else f"{probes} probes")


@PROPERTY
@given(any_part, poses(), st.floats(0.0, 2 * math.pi))
def test_com_height_is_u_of_the_pushed_part(part, pose, theta):
    phi, beta = pose
    mech = ConeMechanics(part, PALM)
    u = mech.com_height(theta, phi, beta)
    r, com, jl, jr = mech.push_into_cone(np.array([theta - beta]), phi)
    # the part touches both palms and is on their inner side: rotate back to the world frame
    c, s = math.cos(beta), math.sin(beta)
    world = (r[0] + com[0]) @ np.array([[c, s], [-s, c]])     # rotate cone -> world by +beta
    a, b = palm_elevations(phi, beta)
    left_dir = np.array([-math.cos(a), math.sin(a)])
    right_dir = np.array([math.cos(b), math.sin(b)])
    cross_l = left_dir[0] * world[:, 1] - left_dir[1] * world[:, 0]     # >= 0: above the left palm
    cross_r = right_dir[0] * world[:, 1] - right_dir[1] * world[:, 0]   # <= 0: above the right palm
    scale = part.radius_of_gyration * part.metres_per_unit
    assert np.all(cross_l <= 1e-9 * scale) and np.min(np.abs(cross_l)) <= 1e-9 * scale
    assert np.all(cross_r >= -1e-9 * scale) and np.min(np.abs(cross_r)) <= 1e-9 * scale
    com_world = com[0] @ np.array([[c, s], [-s, c]])
    assert u == pytest.approx(com_world[1], abs=1e-12)
    assert u > 0


@PROPERTY
@given(any_part, st.floats(20.0, 160.0), st.floats(0.0, 2 * math.pi))
def test_slip_rates_are_how_fast_the_contact_points_move_along_the_palms(part, phi_deg, psi):
    """Finite differences of the contact points of the pushed part (same contact vertices)."""
    phi, eps = math.radians(phi_deg), 1e-7
    mech = ConeMechanics(part, PALM)
    r, com, jl, jr = mech.push_into_cone(np.array([psi, psi + eps]), phi)
    assume(jl[0] == jl[1] and jr[0] == jr[1])
    n_l, n_r = palm_normals(phi)
    rate = mech.slip_rates(np.array([psi]), phi)[0]
    for k, (j, n) in enumerate(((jl[0], n_l), (jr[0], n_r))):
        moved = (com[1] + r[1, j]) - (com[0] + r[0, j])
        assert moved @ n == pytest.approx(0.0, abs=1e-9 * part.radius_of_gyration)   # stays on the palm
        assert moved @ np.array([-n[1], n[0]]) / eps == pytest.approx(
            rate[k], rel=1e-4, abs=1e-6 * part.radius_of_gyration)


# ---------------------------------------------------------------- (b) a horizontal palm

def _well_supported(part: Part) -> bool:
    """Centre of mass feet clear of every hull vertex (no edge on the verge of static stability)."""
    size = float(np.max(np.ptp(part.hull, axis=0)))
    return all(min(abs(w0), abs(w1)) > 1e-3 * size
               for w0, w1 in (part.edge_support(i)[1:] for i in range(part.edge_count)))


@PROPERTY
@given(any_part, st.floats(20.0, 160.0), st.sampled_from([LEFT, RIGHT]))
def test_on_a_horizontal_palm_only_statically_stable_edges_on_it_rest(part, phi_deg, palm):
    assume(_well_supported(part))
    phi = math.radians(phi_deg)
    beta = half_span(phi) if palm == LEFT else -half_span(phi)
    assert palm_elevations(phi, beta)[palm] == pytest.approx(0.0, abs=1e-12)
    mech = ConeMechanics(part, PALM)
    expected = [palm * part.edge_count + e for e in part.stable_edges]
    got = mech.stable_states(phi, beta)
    # an edge flush on both palms at once (a regular 9-gon at phi = 40 deg) is one rest with
    # two labels, and rounding decides whether the other label counts as well: allow it
    twins = {t for q in expected for t in mech.twins(phi)[q]}
    assert set(expected) <= set(got) and set(got) - set(expected) <= twins, (got, expected)
    # a little short of horizontal the same states are still stable
    inner = beta - math.copysign(math.radians(0.01), beta)
    assert set(expected) <= set(mech.stable_states(phi, inner))


# ---------------------------------------------------------------- (c) the frictionless fall

@PROPERTY
@given(any_part, poses())
def test_frictionless_fall_goes_downhill_to_the_first_minimum(part, pose):
    phi, beta = pose
    mech = ConeMechanics(part, PALM)
    assume(_kinks_separated(mech, phi, 0.3))
    assume(_clear_of_region_ends(mech, phi, beta, CLEAR_DEG))
    cfg = mech.configure(phi)
    unstable = [q for q in range(mech.n_states) if not mech.is_stable(q, phi, beta)]
    assume(unstable)
    step = math.radians(GRID_DEG)
    for q in unstable:
        d = mech.pivot_direction(q, phi, beta)
        t = mech.landing(q, phi, beta, d)
        assert t != q and mech.is_stable(t, phi, beta)
        u_q = mech.com_height(mech.orientation(q, phi, beta), phi, beta)
        u_t = mech.com_height(mech.orientation(t, phi, beta), phi, beta)
        assert u_t < u_q
        assert _kink_minima(mech, phi, beta, cfg.psi[[t]])[0], "the landing state is a minimum of U"
        if not _kink_minima(mech, phi, beta, cfg.psi[[t]], GRID_DEG)[0]:
            continue               # its basin is narrower than the grid step: the walk cannot see it
        # walk the arc from q in direction d on the grid: U falls until the landing orientation
        turn = np.mod((cfg.psi[t] - cfg.psi[q]) * d, 2 * math.pi)
        arc = cfg.psi[q] + d * np.arange(0.0, turn + 0.5 * step, step)
        u = _u_grid(mech, phi, beta, arc)
        assert u[1] < u[0], f"state {q} does not start downhill in direction {d}"
        rises = np.flatnonzero(np.diff(u) > 0)
        first_rise = math.degrees(rises[0] * step) if rises.size else math.degrees(turn)
        assert first_rise == pytest.approx(math.degrees(turn), abs=MATCH_DEG), \
            f"from {q} ({d:+d}) U stops falling at {first_rise:.3f} deg, landing {t} is at {math.degrees(turn):.3f}"


# ---------------------------------------------------------------- (d) cases checked by hand

def _mech(vertices, palm=PALM) -> ConeMechanics:
    return ConeMechanics(make_part(vertices, units="mm"), palm)


def _flush_pairs(mech: ConeMechanics, phi: float) -> list[tuple[int, int]]:
    """Pairs (left state, right state) with the same orientation: flush on both palms."""
    psi = mech.configure(phi).psi
    m = mech.m
    return [(i, m + j) for i in range(m) for j in range(m)
            if abs(_wrap(psi[i] - psi[m + j])) < 1e-9]


def test_square_in_a_right_angle_v_is_flush_on_both_palms_and_stable_on_every_state():
    mech = _mech(SQUARE)
    phi = math.pi / 2
    pairs = _flush_pairs(mech, phi)
    # edge i on the left palm has edge i + 1 flush on the right palm (ccw numbering)
    assert sorted(pairs) == [(i, 4 + (i + 1) % 4) for i in range(4)]
    assert mech.stable_states(phi, 0.0) == list(range(8))


@pytest.mark.parametrize("vertices", [SQUARE, RECTANGLE], ids=["square", "rectangle"])
@pytest.mark.parametrize("beta_deg", [-44.0, -30.0, -10.0, 0.0, 10.0, 30.0, 44.0])
def test_box_flush_in_a_right_angle_v_rests_at_every_tilt(vertices, beta_deg):
    """Both contacts are whole edges, so the box can always balance gravity: each flush
    orientation is stable under (at least) one of its two labels, at every tilt."""
    mech = _mech(vertices)
    phi, beta = math.pi / 2, math.radians(beta_deg)
    stable = set(mech.stable_states(phi, beta))
    pairs = _flush_pairs(mech, phi)
    assert len(pairs) == 4
    for left, right in pairs:
        assert left in stable or right in stable, (left, right, sorted(stable))
    # and nothing else: the four flush orientations are the only minima of U
    psi = np.mod(mech.configure(phi).psi, 2 * math.pi)
    assert len({round(float(psi[q]), 6) % round(2 * math.pi, 6) for q in stable}) == 4


def test_square_com_height_by_hand():
    mech = _mech(SQUARE)
    phi = math.pi / 2
    # corner in the hinge, diagonal vertical: com at half the diagonal
    theta = mech.orientation(0, phi, 0.0)
    assert mech.com_height(theta, phi, 0.0) == pytest.approx(0.025 * math.sqrt(2), rel=1e-12)
    # left palm horizontal: the square lies on it, com 25 mm above it
    beta = math.pi / 4
    assert mech.com_height(mech.orientation(0, phi, beta), phi, beta) == pytest.approx(0.025, rel=1e-12)
    # balanced on a corner on the horizontal palm (rotated 45 deg): a maximum, half diagonal high
    assert mech.com_height(mech.orientation(0, phi, beta) + math.pi / 4, phi, beta) == \
        pytest.approx(0.025 * math.sqrt(2), rel=1e-9)


def test_square_on_a_horizontal_palm_falls_onto_the_next_edge():
    """Right palm horizontal (phi 90, beta -45): the square rests on it; a state on the vertical
    left palm is unstable and the part turns onto the right palm."""
    mech = _mech(SQUARE)
    phi, beta = math.pi / 2, -math.pi / 4
    assert mech.stable_states(phi, beta) == [4, 5, 6, 7]
    for q in range(4):
        assert not mech.is_stable(q, phi, beta)


def test_equilateral_triangle_in_a_60_degree_v():
    """An equilateral triangle fits a 60-degree V exactly (two edges flush, like the square at
    90); with the cone level the com sits at 2/3 of the height of the V-shaped triangle."""
    side = 60.0
    tri = [[0, 0], [side, 0], [side / 2, side * math.sqrt(3) / 2]]
    mech = _mech(tri)
    phi = math.pi / 3
    pairs = _flush_pairs(mech, phi)
    assert len(pairs) == 3
    height = side * math.sqrt(3) / 2 * 1e-3
    for left, _ in pairs:
        theta = mech.orientation(left, phi, 0.0)
        assert mech.com_height(theta, phi, 0.0) == pytest.approx(2 * height / 3, rel=1e-12)
    stable = set(mech.stable_states(phi, 0.0))
    assert all(l in stable or r in stable for l, r in pairs)


def test_landing_keeps_a_box_that_is_flush_on_both_palms():
    """The rectangle's long edge on the left palm, short edge flush on the right (phi 90).
    Tilting towards the right palm it never moves: when the label (0, left) no longer holds, the
    same resting orientation is the state (1, right), which holds; no rotation happens."""
    mech = _mech(RECTANGLE)
    phi = math.pi / 2
    assert (0, 5) in _flush_pairs(mech, phi)
    for beta_deg in (-30.0, -40.0, -45.0):
        beta = math.radians(beta_deg)
        assert not mech.is_stable(0, phi, beta)
        assert mech.is_stable(5, phi, beta)
        assert mech.landing(0, phi, beta, mech.pivot_direction(0, phi, beta)) == 5


@pytest.mark.parametrize("phi_deg", [45.0, 135.0])
def test_balancing_on_a_corner_where_the_other_palm_is_horizontal_is_no_rest(phi_deg):
    """Square at phi 45 (or 135) with the right palm horizontal: an edge flush on the left palm
    puts the diagonal vertical, the square balanced on its corner on the right palm, an unstable
    equilibrium. It is no rest (nor the mirror case), so a cw tilt from an edge on the left palm
    ends on the right palm; the model used to keep every state there and call it held. Found by
    the simulator agreement study (bench/agreement.py): the simulated square always fell.
    Balanced exactly (its two pivots tie), it may fall to either side: two states."""
    mech = _mech(SQUARE)
    phi = math.radians(phi_deg)
    h = half_span(phi)
    assert mech.stable_states(phi, -h) == [4, 5, 6, 7]
    assert mech.stable_states(phi, h) == [0, 1, 2, 3]
    tracker = Tracker(mech, FrictionRange())
    for q in range(4):
        out = tracker.track(q, [(phi, h), (phi, -h)])
        assert out.failure is None and len(out.states) == 2 and min(out.states) >= 4, out
    # just off the singular opening the regions end just short of the limit, as before
    cfg = mech.configure(math.radians(phi_deg - 0.1))
    assert np.all(np.isfinite(cfg.lo[:4])) and np.all(cfg.lo[:4] > -half_span(math.radians(phi_deg - 0.1)))


def test_invalid_poses_are_never_stable():
    mech = _mech(SQUARE)
    phi = math.radians(100.0)
    h = half_span(phi)
    assert mech.stable_states(phi, h)
    for q in range(mech.n_states):
        assert not mech.is_stable(q, phi, h + 1e-6)
        assert not mech.is_stable(q, phi, -h - 1e-6)


def test_in_region_handles_empty_and_unbounded_regions():
    assert in_region(-math.inf, 0.2, -5.0)
    assert not in_region(-math.inf, 0.2, 0.3)
    assert in_region(0.1, math.inf, 0.1)
    assert not in_region(math.nan, math.nan, 0.0)


# ---------------------------------------------------------------- (e) tracking vs fine steps

def _reference(mech: ConeMechanics, q: int, path: list[tuple[float, float]], step_deg: float,
               falls: list | None = None) -> int:
    """Fixed-step frictionless tracking: move the pose in small increments; whenever the state
    is no longer stable, let it fall at that pose (recorded in `falls`)."""
    step = math.radians(step_deg)
    for (pa, ba), (pb, bb) in zip(path[:-1], path[1:]):
        n = max(1, math.ceil(max(abs(pb - pa), abs(bb - ba)) / step))
        for k in range(1, n + 1):
            u = k / n
            phi, beta = pa + u * (pb - pa), ba + u * (bb - ba)
            if not mech.is_stable(q, phi, beta):
                q = mech.landing(q, phi, beta, mech.pivot_direction(q, phi, beta))
                if falls is not None:
                    falls.append(q)
    return q


@st.composite
def paths(draw, mech: ConeMechanics):
    """Start pose and state, then 2-4 straight segments; some keep the opening (pure tilts),
    some change it (by at most 30 deg, to keep the reference fast)."""
    phi0, beta0 = draw(poses())
    stable = mech.stable_states(phi0, beta0)
    q = draw(st.sampled_from(stable))
    path = [(phi0, beta0)]
    for _ in range(draw(st.integers(2, 4))):
        phi = path[-1][0]
        if draw(st.booleans()):
            phi = min(max(phi + math.radians(draw(st.floats(-30.0, 30.0))), math.radians(20.0)), math.radians(160.0))
        frac = draw(st.one_of(st.floats(-1.0, 1.0), st.sampled_from([-1.0, 1.0]), st.just(None)))
        if frac is None:          # a full sweep to the other limit
            frac = -1.0 if path[-1][1] > 0 else 1.0
        path.append((phi, frac * half_span(phi)))
    return q, path


@property_settings(30)
@given(st.data(), any_part)
def test_event_driven_frictionless_tracking_matches_fine_steps(data, part):
    mech = ConeMechanics(part, PALM)
    q, path = data.draw(paths(mech))
    falls: list[int] = []
    fine = _reference(mech, q, path, 0.05, falls)
    finer = _reference(mech, q, path, 0.025)
    # the references disagree only when the path passes right at an event: no honest answer
    assume(fine == finer)
    event("no fall" if not falls else "1-2 falls" if len(falls) <= 2 else "3+ falls")
    out = Tracker(mech, FrictionRange(0.0, 0.0)).track(q, path)
    assert out.failure is None
    assert out.states == frozenset([fine]), (q, path, part.hull.tolist())


def test_opening_change_through_a_flush_crossing_matches_fine_steps():
    """Found by the property above: while the opening closes from 113.3 to 84.0 deg (tilt 0),
    state 6 is left at about 86.23 deg, just where state 5 (the edge flush on the other palm)
    has the same orientation; the part stays put and is then state 5. The tracker used to
    take the fall exactly at that crossing, where state 5's region jumps, and sent the part
    round to state 8."""
    vertices = [[1.3835023718528203, 10.79269283200297], [-9.737781481687326, 6.736736915817044],
                [-6.29028739363667, -1.077545428674562], [-0.57981062050003, -6.885267418161782],
                [5.544382014021303, -6.706034560645134], [6.151635075211984, 6.150675243111643e-12]]
    mech = ConeMechanics(make_part(vertices, units="mm"), PALM)
    path = [(1.9781019089844025, 4.8564459984836345e-42), (1.4659951634805601, -8.377987450546165e-13)]
    falls: list[int] = []
    assert _reference(mech, 7, path, 0.05, falls) == _reference(mech, 7, path, 0.01) == 5
    assert falls == [6, 5]
    assert Tracker(mech, FrictionRange(0.0, 0.0)).track(7, path).states == frozenset([5])
