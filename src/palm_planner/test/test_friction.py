"""Coulomb statics (friction.py): the closed form `feasible_reactions` and the linear program
`held_by_lp` against answers known by hand (a block on an incline, a leaning ladder), against
each other on random contact sets, monotone in mu, equal to the frictionless regions at mu = 0;
the paper's rolling rule; the friction range's checks."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, event, example, given
from hypothesis import strategies as st

from palm_planner.errors import PalmInputError
from palm_planner.friction import (FrictionRange, Roll, _angular_hull, _angular_hull_sorted, feasible_reactions,
                                   gravity_reaction, held_by_lp, held_regions, push_tips, roll_of, roll_possibility)
from palm_planner.geometry import make_part
from palm_planner.mechanics import LEFT, RIGHT, ConeMechanics, half_span
from part_strategies import convex_parts, property_settings

PROPERTY = property_settings(80)
PENTAGON = [[0, 30], [27, 0], [69, 16], [56, 61], [29, 77]]
L_BRACKET = [[0, 0], [60, 0], [60, 12], [12, 12], [12, 40], [0, 40]]


def _angle(v) -> float:
    """Angle of a direction from +y towards +x (the convention of feasible_reactions)."""
    return math.atan2(v[0], v[1])


def _inside(lo: float, hi: float, angle: float) -> bool:
    """angle (mod 2 pi) in [lo, hi]; nan: empty, infinite ends: every direction."""
    if math.isnan(lo):
        return False
    if math.isinf(lo) or math.isinf(hi):
        return True
    return any(lo <= angle + k * 2 * math.pi <= hi for k in (-1, 0, 1))


def _closed_form_holds(contacts, normals, reaction, mu) -> bool:
    lo, hi = feasible_reactions(np.asarray(contacts, float), np.asarray(normals, float), mu)
    return _inside(float(lo), float(hi), _angle(reaction))


# ---------------------------------------------------------------- a block on an incline

def _block_on_incline(alpha: float, half_width: float, height: float):
    """Contacts (relative to the com) and inward normals of a block's bottom corners on a plane
    inclined by alpha (rising to the right); gravity's reaction is vertical."""
    t = np.array([math.cos(alpha), math.sin(alpha)])
    n = np.array([-math.sin(alpha), math.cos(alpha)])
    contacts = np.array([-half_width * t - height * n, half_width * t - height * n])
    return contacts, np.array([n, n])


@pytest.mark.parametrize("mu", [0.1, 0.2, 0.35, 0.5])
def test_wide_block_on_an_incline_is_held_below_atan_mu_and_slides_above(mu):
    critical = math.atan(mu)
    up = np.array([0.0, 1.0])
    for alpha, held in ((critical - math.radians(0.5), True), (0.5 * critical, True), (0.0, True),
                        (critical + math.radians(0.5), False), (critical + math.radians(5), False)):
        contacts, normals = _block_on_incline(alpha, half_width=0.05, height=0.01)   # far from tipping
        assert held_by_lp(contacts, normals, up, mu) is held, (mu, math.degrees(alpha))
        assert _closed_form_holds(contacts, normals, up, mu) is held, (mu, math.degrees(alpha))


@pytest.mark.parametrize("alpha_deg", [0.0, 10.0, 25.0])
@pytest.mark.parametrize("mu", [0.0, 0.2, 0.5])
def test_block_reaction_cone_is_the_friction_cone_about_the_normal(alpha_deg, mu):
    """A wide block: the balanced reactions are the normal plus or minus atan(mu)."""
    alpha = math.radians(alpha_deg)
    contacts, normals = _block_on_incline(alpha, 0.05, 0.01)
    lo, hi = feasible_reactions(contacts, normals, mu)
    assert float(lo) == pytest.approx(-alpha - math.atan(mu), abs=1e-9)
    assert float(hi) == pytest.approx(-alpha + math.atan(mu), abs=1e-9)


@pytest.mark.parametrize("mu", [0.2, 0.6])
def test_tall_block_tips_at_atan_half_width_over_height(mu):
    """A 20 x 60 mm block (com 30 mm above its base): the reaction must pass through the base,
    so it may lean at most atan(10/30) from the normal. With mu = 0.2 the friction cone is the
    tighter limit (it slides first), with mu = 0.6 the base is (it tips at 18.4 deg)."""
    half_width, height = 0.01, 0.03
    contacts, normals = _block_on_incline(0.0, half_width, height)
    lo, hi = feasible_reactions(contacts, normals, mu)
    limit = min(math.atan(mu), math.atan(half_width / height))
    assert float(hi) == pytest.approx(limit, abs=1e-9)
    assert float(lo) == pytest.approx(-limit, abs=1e-9)
    tip = math.atan(half_width / height)
    for alpha, held in ((tip - math.radians(0.5), True), (tip + math.radians(0.5), False)):
        c, n = _block_on_incline(alpha, half_width, height)
        expect = held and alpha <= math.atan(mu)
        assert held_by_lp(c, n, np.array([0.0, 1.0]), mu) is expect
        assert _closed_form_holds(c, n, np.array([0.0, 1.0]), mu) is expect


# ---------------------------------------------------------------- a leaning ladder

def _ladder(theta: float, length: float = 0.1):
    """A rectangle standing on a corner on a horizontal floor with the opposite corner against a
    vertical wall on its right: a ladder along the diagonal, com at its middle."""
    d = 0.5 * length * np.array([math.cos(theta), math.sin(theta)])
    contacts = np.array([-d, d])                      # floor corner, wall corner
    normals = np.array([[0.0, 1.0], [-1.0, 0.0]])    # floor pushes up, wall pushes left
    return contacts, normals


@pytest.mark.parametrize("theta_deg", [40.0, 55.0, 70.0])
def test_leaning_ladder_is_held_above_its_critical_friction_and_not_below(theta_deg):
    """Same mu on floor and wall: held iff tan(theta) >= (1 - mu^2) / (2 mu), i.e. iff
    mu >= sec(theta) - tan(theta)."""
    theta = math.radians(theta_deg)
    critical = 1.0 / math.cos(theta) - math.tan(theta)
    contacts, normals = _ladder(theta)
    up = np.array([0.0, 1.0])
    for mu, held in ((critical * 0.97, False), (critical * 0.5, False), (0.0, False),
                     (critical * 1.03, True), (min(0.99, critical * 1.5), True)):
        assert held_by_lp(contacts, normals, up, mu) is held, (theta_deg, mu, critical)
        assert _closed_form_holds(contacts, normals, up, mu) is held, (theta_deg, mu, critical)


# ---------------------------------------------------------------- pushed by a closing palm

def _pushed_block():
    """A quadrilateral on the right palm, horizontal at phi 90 deg, its edge (10, 0)-(40, 0)
    flush, its vertex (0, 50) against the vertical left palm, com (25, 20): state 1:right."""
    part = make_part([[10, 0], [40, 0], [40, 30], [0, 50]], center_of_mass=[25, 20], units="mm")
    return ConeMechanics(part, 0.3), 4 + 1


def test_a_block_pushed_along_a_horizontal_palm_tips_at_the_friction_the_moments_give():
    """Closing the cone from 90 deg: the part slides outward on its palm (friction mu S back
    towards the hinge) and up the pushing palm (friction mu N down), so N = mu S and
    S = W / (1 - mu^2); about the outer vertex (b, 0) the inner one lifts when
    x_g mu^2 - y_c mu + (b - x_g) < 0 (b = 40, com x_g = 25, push height y_c = 50 mm): from
    mu* = 0.3675 on, turning about the outer vertex, the edge's end (-1)."""
    mech, q = _pushed_block()
    phi = math.pi / 2
    cfg = mech.configure(phi)
    assert cfg.lo[q] <= -half_span(phi) <= cfg.hi[q]
    xg, yc, b = 25.0, 50.0, 40.0
    critical = (yc - math.sqrt(yc * yc - 4 * xg * (b - xg))) / (2 * xg)
    assert critical == pytest.approx(0.3675, abs=1e-4)
    mus = np.array([0.0, 0.5 * critical, critical - 1e-6, critical + 1e-6, 0.6])
    tips = push_tips(cfg.contacts, cfg.contact_normals, phi, mech.palms == LEFT, mus)
    assert tips[:, q].tolist() == [0, 0, 0, -1, -1]


def _pushed_forces(mech: ConeMechanics, q: int, phi: float, mu: float):
    """Reference for `push_tips`, from first principles: the slips from the part's position at
    two openings in the frame of its (fixed) palm, the friction forces against them, and the
    three normal forces from a linear solve. (N0, N1, NQ), the determinant, and the slips."""
    palm = q // mech.m
    h = half_span(phi)

    def frame(p):                                   # outward along the palm, inward normal
        hp = half_span(p)
        return ((np.array([-math.cos(hp), math.sin(hp)]), np.array([math.sin(hp), math.cos(hp)])) if palm == LEFT
                else (np.array([math.cos(hp), math.sin(hp)]), np.array([-math.sin(hp), math.cos(hp)])))

    def com(p):
        _, c, _, _ = mech.push_into_cone(mech.configure(p).psi[[q]], p)
        ex, ey = frame(p)
        return np.array([c[0] @ ex, c[0] @ ey])

    out_p, n_p = frame(phi)
    out_q = np.array([math.cos(h), math.sin(h)]) if palm == LEFT else np.array([-math.cos(h), math.sin(h)])
    n_q = np.array([-math.sin(h), math.cos(h)]) if palm == LEFT else np.array([math.sin(h), math.cos(h)])
    move = com(phi - 1e-7) - com(phi)                 # the part's translation along its palm
    slip_p = move[0]
    slip_q = move @ np.array([out_q @ out_p, out_q @ n_p])   # the pushing palm's points move along its normal
    f_p = n_p - mu * np.sign(slip_p) * out_p
    f_q = n_q - mu * np.sign(slip_q) * out_q
    r0, r1, rq = mech.configure(phi).contacts[q]
    cross = lambda a, b: a[0] * b[1] - a[1] * b[0]
    a = np.array([[f_p[0], f_p[0], f_q[0]], [f_p[1], f_p[1], f_q[1]],
                  [cross(r0, f_p), cross(r1, f_p), cross(rq, f_q)]])
    return np.linalg.solve(a, np.append(n_p, 0.0)), cross(f_p, f_q) * cross(n_p, n_q), slip_p, slip_q


# a 10 mm part with a 1e-5 mm edge (make property-long drew it): at 91 deg its state 11 stands
# with the support vertex 5.8 nm above the hinge, which push_tips pushes (and tips, as the forces
# say) and a fixed slip threshold of 1e-15 m took as at the hinge
NANO_HINGE_OUTLINE = [[-9.89992497, 1.41120008], [-6.53643621, -7.56802495], [10.0, 0.0], [10.0, 1e-05],
                      [4.72764518, 7.36287112], [0.707372017, 9.97494987], [-1.78246056, 9.83985947],
                      [-4.16146837, 9.09297427]]


@PROPERTY
@given(convex_parts(), st.floats(25.0, 155.0), st.floats(0.01, 0.6), st.sampled_from([LEFT, RIGHT]))
@example(make_part(NANO_HINGE_OUTLINE, units="mm"), 91.0, 0.5, RIGHT)
def test_push_tips_are_the_forces_of_a_sliding_part_pushed_by_a_closing_palm(part, phi_deg, mu, palm):
    assume(abs(phi_deg - 90.0) > 0.5)                 # at a right angle the pushing palm does not slide
    mech = ConeMechanics(part, 10.0)
    phi = math.radians(phi_deg)
    beta = half_span(phi) if palm == LEFT else -half_span(phi)
    cfg = mech.configure(phi)
    tips = push_tips(cfg.contacts, cfg.contact_normals, phi, mech.palms == LEFT, [mu])[0]
    for q in range(palm * mech.m, (palm + 1) * mech.m):
        if not cfg.lo[q] <= beta <= cfg.hi[q]:
            continue
        (n0, n1, nq), regular, slip_p, slip_q = _pushed_forces(mech, q, phi, mu)
        # push_tips takes a support vertex within 1e-9 of the contacts' size above P as at the
        # hinge; the reference's slip over its 1e-7 rad step is about that height times the step
        # (times a factor of the opening's geometry: no assertion within 10x either way)
        hinge = 1e-9 * float(np.abs(cfg.contacts[q][:2]).sum()) * 1e-7
        # and the reference's slip is a difference of two positions of the centre of mass, each
        # rounded (the explore profile drew a triangle at 25 deg, its support vertex at the hinge,
        # whose slip came out -1.1e-17 m: more than ten times `hinge`)
        rounding = 16.0 * np.finfo(float).eps * float(np.abs(mech.push_into_cone(cfg.psi[[q]], phi)[1][0]).sum())
        if abs(slip_p) <= 10.0 * hinge + rounding:
            if abs(slip_p) <= 0.1 * hinge:
                assert tips[q] == 0                   # the support vertex at the hinge: nothing slides
            continue
        assert slip_p > 0.0                           # closing pushes the part outward
        total = n0 + n1
        if regular <= 0.0 or nq < 0.0 or total <= 0.0:
            assert tips[q] == 0                       # a wedge, not a tip
            continue
        if min(abs(n0), abs(n1)) < 1e-6 * total:
            continue                                  # at the threshold: rounding decides
        assert tips[q] == (1 if n1 < 0 else -1 if n0 < 0 else 0), (q, n0, n1, nq)
        event("tips" if tips[q] else "stays")


# ---------------------------------------------------------------- closed form = LP, at random

@st.composite
def contact_sets(draw):
    """2 or 3 contacts within 5 cm of the com (on a micrometre grid: lever arms of 1e-154 m
    are no contact geometry), each with a random inward normal."""
    k = draw(st.sampled_from([2, 3]))
    coordinate = st.integers(-50_000, 50_000).map(lambda i: i * 1e-6)
    pts = np.array([[draw(coordinate), draw(coordinate)] for _ in range(k)])
    angles = np.array([draw(st.floats(-math.pi, math.pi)) for _ in range(k)])
    normals = np.c_[np.sin(angles), np.cos(angles)]
    return pts, normals


@st.composite
def cone_contact_sets(draw):
    """The three contacts of a state of a random part in the cone at a random opening."""
    part = draw(convex_parts())
    phi = math.radians(draw(st.floats(20.0, 160.0)))
    cfg = ConeMechanics(part, 10.0).configure(phi)
    q = draw(st.integers(0, 2 * part.edge_count - 1))
    return cfg.contacts[q], cfg.contact_normals[q]


# three contacts within 0.2 mm of the com, one 1 um off the line through it and another, as
# HYPOTHESIS_PROFILE=explore drew them: the LP's moment row must be scaled to tell 88.4 deg apart
TINY_LEVERS = (np.array([[2.01e-4, 0.0], [1.01e-4, 1e-6], [1e-6, 0.0]]),
               np.array([[0.0, 1.0], [0.0, 1.0], [math.sin(2.0), math.cos(2.0)]]))
# and one contact 1.4 um from the com beside two 0.1 and 0.6 mm away: HiGHS's default
# tolerance (1e-7) held a reaction 4e-5 rad outside the closed form's interval
NEAR_COM = (np.array([[1.01e-4, 0.0], [5.85e-4, 0.0], [1e-6, 1e-6]]),
            np.array([[0.0, 1.0], [0.0, 1.0], [math.sin(1.0), math.cos(1.0)]]))


def _an_interval_describes(pts: np.ndarray, normals: np.ndarray) -> bool:
    """Whether the held reactions of these random contacts are what an interval of directions
    can describe, as they are for every contact set of a part in the cone:
    - no two contacts coincide: every moment about the com is then the same multiple of one
      force component, and the reactions make a line;
    - no contact right at the com (a point of contact_sets' grid): with no lever the set jumps
      there, and each method lands on another side of the jump (HYPOTHESIS_PROFILE=explore drew
      (0, 0) beside two contacts 0.1 mm away with antiparallel normals at mu 0: 1 pm off the
      com the closed form holds about [0, 180) deg, at the com none, the LP only 0 deg); in the
      cone the com is strictly inside the hull;
    - no two normals (nearly) opposite: contacts pressed from opposite sides can squeeze with
      forces that grow without bound, so the closed form holds reactions that the LP, at forces
      of 1e13 times the weight, calls infeasible to its tolerance (explore drew two contacts
      1 um beside the com, 0.17 mm apart, normals 5.7e-16 rad from opposite, at mu 0.5: every
      direction against none); in the cone the palms' normals are at most 180 - phi_min =
      160 deg apart, and pairs up to 170 deg apart are kept."""
    apart = min(np.linalg.norm(pts[i] - pts[j]) for i in range(len(pts)) for j in range(i)) > 1e-4
    off_com = np.min(np.linalg.norm(pts, axis=1)) > 0.0
    no_pinch = np.min(normals @ normals.T) > math.cos(math.radians(170.0))
    return bool(apart and off_com and no_pinch)


@PROPERTY
@given(st.one_of(contact_sets(), cone_contact_sets()), st.floats(0.0, 0.5), st.floats(-math.pi, math.pi),
       st.floats(-0.5, 1.5))
@example(TINY_LEVERS, 0.5, 0.0, -0.03125)
@example(NEAR_COM, 0.5, 0.0, -6.103515625e-05)
def test_closed_form_agrees_with_the_linear_program(contacts, mu, gamma, frac):
    pts, normals = contacts
    assume(_an_interval_describes(pts, normals))
    lo, hi = (float(x) for x in feasible_reactions(pts, normals, mu))
    if math.isfinite(lo) and math.isfinite(hi) and hi - lo > 1e-6:
        gamma = lo + frac * (hi - lo)            # probe inside and outside, near the ends too
        assume(min(abs(gamma - lo), abs(gamma - hi)) > 1e-6)
    elif math.isfinite(lo):
        assume(min(abs(_wrap(gamma - lo)), abs(_wrap(gamma - hi))) > 1e-6)
    reaction = np.array([math.sin(gamma), math.cos(gamma)])
    expected = _inside(lo, hi, gamma)
    event("held" if expected else "not held")
    assert held_by_lp(pts, normals, reaction, mu) is expected, (lo, hi, gamma)


@PROPERTY
@given(st.one_of(contact_sets(), cone_contact_sets()), st.floats(0.0, 0.5), st.floats(-math.pi, math.pi),
       st.floats(-0.5, 1.5), st.lists(st.sampled_from([-1, 0, 1]), min_size=3, max_size=10))
def test_half_cones_agree_with_the_linear_program(contacts, mu, gamma, frac, senses):
    """Sliding friction (a half of each cone) in the closed form and in the LP."""
    pts, normals = contacts
    assume(_an_interval_describes(pts, normals))
    assume(len(senses) >= len(pts))
    sense = np.array(senses[:len(pts)], float)
    lo, hi = (float(x) for x in feasible_reactions(pts, normals, mu, sense))
    if math.isfinite(lo) and math.isfinite(hi) and hi - lo > 1e-6:
        gamma = lo + frac * (hi - lo)
        assume(min(abs(gamma - lo), abs(gamma - hi)) > 1e-6)
    elif math.isfinite(lo):
        assume(min(abs(_wrap(gamma - lo)), abs(_wrap(gamma - hi))) > 1e-6)
    reaction = np.array([math.sin(gamma), math.cos(gamma)])
    expected = _inside(lo, hi, gamma)
    event("held" if expected else "not held")
    assert held_by_lp(pts, normals, reaction, mu, sense) is expected, (lo, hi, gamma)


def test_a_block_sliding_down_an_incline_stops_only_below_atan_mu():
    """Friction against the slip holds the block up to atan(mu); friction along the slip
    (the other half-cone) holds nothing on a downhill incline."""
    mu = 0.3
    contacts, normals = _block_on_incline(0.8 * math.atan(mu), 1.0, 0.5)
    up = np.array([0.0, 1.0])
    # sense is along the tangent (-n_y, n_x), which points downhill here; sliding down, the
    # friction points uphill: sense -1
    assert held_by_lp(contacts, normals, up, mu, np.array([-1.0, -1.0]))
    assert not held_by_lp(contacts, normals, up, mu, np.array([1.0, 1.0]))
    assert _inside(*(float(x) for x in feasible_reactions(contacts, normals, mu, np.array([-1.0, -1.0]))),
                   _angle(up))
    assert not _inside(*(float(x) for x in feasible_reactions(contacts, normals, mu, np.array([1.0, 1.0]))),
                       _angle(up))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


_DIRECTION = st.one_of(st.just(math.nan), st.floats(-math.pi, math.pi),
                       st.sampled_from([-math.pi, -math.pi / 2, 0.0, math.pi / 2, math.pi]))


def _on_a_line(directions: list[float], tol: float) -> bool:
    """Whether the directions lie on one line through the origin, two of them opposite (to tol)."""
    if not directions:
        return False
    d0 = directions[0]
    return (all(min((x - d0) % math.pi, -(x - d0) % math.pi) <= tol for x in directions)
            and any(abs((x - d0) % (2 * math.pi) - math.pi) <= tol for x in directions))


@PROPERTY
@given(st.integers(1, 6).flatmap(lambda k: st.lists(st.lists(_DIRECTION, min_size=k, max_size=k),
                                                    min_size=1, max_size=12)))
@example([[math.nan] * 6, [math.nan, math.nan, math.nan, 1e-12, 0.0, math.pi]])   # 1e-12 off a line
def test_angular_hull_shortcut_gives_the_general_methods_numbers(rows):
    """Rows spread over less than half a turn take the smallest-largest shortcut: every row
    must come out bit for bit as the sorting method gives it, nan and +-inf included, and the
    arc must hold each of its directions (to rounding: the arc is re-centred modulo a turn),
    but for two opposite directions alone, whose positive hull is a line: empty."""
    angles = np.array(rows, float)
    lo, hi = _angular_hull(angles.T)
    ref_lo, ref_hi = _angular_hull_sorted(angles)
    np.testing.assert_array_equal(lo, ref_lo)
    np.testing.assert_array_equal(hi, ref_hi)
    for row, a, b in zip(angles, lo, hi):
        finite = [float(x) for x in row if not math.isnan(x)]
        if _on_a_line(finite, 0.5e-12):
            assert math.isnan(a) and math.isnan(b), (row, a, b)
            continue
        if _on_a_line(finite, 2e-12) and math.isnan(a):
            continue          # off a line by the hull's own tolerance (1e-12), to rounding: either answer
        assert all(_inside(float(a) - 1e-12, float(b) + 1e-12, float(x)) for x in row if not math.isnan(x))
    one_lo, one_hi = _angular_hull(angles[0])
    assert (float(one_lo), float(one_hi)) == (float(lo[0]), float(hi[0])) or math.isnan(lo[0])


# ---------------------------------------------------------------- held regions

@PROPERTY
@given(convex_parts(), st.floats(20.0, 160.0), st.floats(0.0, 0.45), st.floats(0.001, 0.5))
def test_held_regions_grow_with_friction(part, phi_deg, mu1, dmu):
    mu2 = min(mu1 + dmu, 0.95)
    cfg = ConeMechanics(part, 10.0).configure(math.radians(phi_deg))
    lo1, hi1 = held_regions(cfg, mu1)
    lo2, hi2 = held_regions(cfg, mu2)
    for q in range(len(lo1)):
        if math.isnan(lo1[q]):
            continue
        assert not math.isnan(lo2[q]), q
        assert lo2[q] <= lo1[q] + 1e-9 and hi1[q] <= hi2[q] + 1e-9, (q, lo1[q], hi1[q], lo2[q], hi2[q])


@PROPERTY
@given(convex_parts(), st.floats(20.0, 160.0), st.floats(-1.0, 1.0), st.floats(0.0, 0.45), st.floats(0.001, 0.5))
def test_held_by_lp_is_monotone_in_mu(part, phi_deg, frac, mu1, dmu):
    phi = math.radians(phi_deg)
    beta = frac * half_span(phi)
    cfg = ConeMechanics(part, 10.0).configure(phi)
    g = gravity_reaction(beta)
    for q in range(2 * part.edge_count):
        if held_by_lp(cfg.contacts[q], cfg.contact_normals[q], g, mu1):
            assert held_by_lp(cfg.contacts[q], cfg.contact_normals[q], g, mu1 + dmu)


@PROPERTY
@given(convex_parts(), st.floats(20.0, 160.0))
def test_zero_friction_held_regions_are_the_frictionless_regions(part, phi_deg):
    cfg = ConeMechanics(part, 10.0).configure(math.radians(phi_deg))
    lo, hi = held_regions(cfg, 0.0)
    assert np.array_equal(np.isnan(lo), np.isnan(cfg.lo)) and np.array_equal(np.isnan(hi), np.isnan(cfg.hi))
    ok = ~np.isnan(cfg.lo)
    assert np.allclose(lo[ok], cfg.lo[ok], atol=1e-9, rtol=0) and np.allclose(hi[ok], cfg.hi[ok], atol=1e-9, rtol=0)


@PROPERTY
@given(convex_parts(), st.floats(20.0, 160.0), st.floats(-1.0, 1.0), st.floats(0.0, 0.5))
def test_held_regions_agree_with_the_linear_program_at_the_gravity_reaction(part, phi_deg, frac, mu):
    phi = math.radians(phi_deg)
    beta = frac * half_span(phi)
    cfg = ConeMechanics(part, 10.0).configure(phi)
    lo, hi = held_regions(cfg, mu)
    ends = np.concatenate([lo, hi])
    ends = ends[np.isfinite(ends)]
    assume(ends.size == 0 or np.min(np.abs(ends - beta)) > 1e-6)
    g = gravity_reaction(beta)
    event(f"{int(np.sum((lo <= beta) & (beta <= hi)))} held")
    for q in range(2 * part.edge_count):
        in_region = bool(lo[q] <= beta <= hi[q])
        assert held_by_lp(cfg.contacts[q], cfg.contact_normals[q], g, mu) is in_region, (q, math.degrees(beta))


def test_gravity_reaction_is_vertical_in_the_world():
    for beta in (-0.7, 0.0, 0.3):
        g = gravity_reaction(beta)
        assert np.linalg.norm(g) == pytest.approx(1.0)
        # rotate the cone frame back to the world by +beta: straight up
        c, s = math.cos(beta), math.sin(beta)
        world = np.array([c * g[0] - s * g[1], s * g[0] + c * g[1]])
        assert world == pytest.approx([0.0, 1.0], abs=1e-12)


# ---------------------------------------------------------------- rolling (paper section 4.3)

@pytest.mark.parametrize("mu_min,mu_max,expected", [
    (0.0, 0.0, "none"),
    (0.0, 0.1, "none"),
    (0.0, 0.15, "none"),           # mu_max must exceed mu_crit
    (0.0, 0.2, "possible"),
    (0.15, 0.2, "possible"),       # mu_min must exceed mu_crit for certainty
    (0.16, 0.2, "certain"),
    (0.3, 0.4, "certain"),
])
def test_roll_possibility(mu_min, mu_max, expected):
    roll = Roll(mu_crit=0.15, direction=1, elevation=math.atan(0.15))
    assert roll_possibility(roll, FrictionRange(mu_min, mu_max)) == expected
    assert roll_possibility(None, FrictionRange(mu_min, mu_max)) == "none"


def test_roll_of_uses_the_hinge_side_vertex():
    part = make_part(PENTAGON, units="mm")
    mech = ConeMechanics(part, 10.0)
    m = part.edge_count
    for e in range(m):
        w0, w1 = part.mu_crit(e)
        left, right = roll_of(mech, LEFT * m + e), roll_of(mech, RIGHT * m + e)
        assert (left.mu_crit, left.direction) == (pytest.approx(w1), -1)
        assert (right.mu_crit, right.direction) == (pytest.approx(w0), 1)
        assert left.elevation == pytest.approx(math.atan(w1))
    # the pentagon's lowest critical friction is about 0.15 (config/parts/pentagon.yaml)
    lowest = min(min(part.mu_crit(e)) for e in range(m))
    assert 0.1 < lowest < 0.2


def test_roll_of_an_unstable_edge_is_none():
    part = make_part(L_BRACKET, units="mm")
    mech = ConeMechanics(part, 10.0)
    unstable = [e for e in range(part.edge_count) if not part.is_statically_stable(e)]
    assert unstable
    for e in unstable:
        assert roll_of(mech, e) is None and roll_of(mech, part.edge_count + e) is None


def test_rectangle_rolls_at_atan_w_over_h():
    """80 x 30 mm standing on its short edge: mu_crit = 15/40; lying on its long edge: 40/15."""
    part = make_part([[0, 0], [80, 0], [80, 30], [0, 30]], units="mm")
    mech = ConeMechanics(part, 10.0)
    assert roll_of(mech, 1).mu_crit == pytest.approx(15 / 40)      # edge 1 (short) on the left palm
    assert roll_of(mech, 4).mu_crit == pytest.approx(40 / 15)      # edge 0 (long) on the right palm


# ---------------------------------------------------------------- the friction range

@pytest.mark.parametrize("mu_min,mu_max,words", [
    (-0.1, 0.2, "mu_min"),
    (0.0, -0.2, "mu_max"),
    (float("nan"), 0.2, "mu_min"),
    (0.0, float("inf"), "mu_max"),
    (0.3, 0.2, "greater than"),
    (0.0, 1.0, "below 1"),
    ("0.1", 0.2, "mu_min"),
])
def test_bad_friction_ranges_are_refused(mu_min, mu_max, words):
    with pytest.raises(PalmInputError) as err:
        FrictionRange(mu_min, mu_max)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_frictionless_means_mu_max_zero():
    assert FrictionRange().frictionless and FrictionRange(0.0, 0.0).frictionless
    assert not FrictionRange(0.0, 0.1).frictionless
    assert not FrictionRange(0.1, 0.1).frictionless
