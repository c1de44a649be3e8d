"""Set-valued tracking (tracking.py): the frictionless fast path against the general tracker
run at zero friction, frictionless outcomes inside friction-aware ones, determinism at zero
friction, the horizontal-palm rule under opening changes, boxes flush on both palms, reach;
falls and jams that lead back at one pose (each state is followed once per pose)."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import assume, example, given
from hypothesis import strategies as st

from palm_planner import tracking
from palm_planner.friction import FrictionRange, feasible_reactions
from palm_planner.geometry import Part, make_part
from palm_planner.mechanics import (COINCIDENT_TOL, LEFT, PIVOT_TIE_ROUNDING, RIGHT, ConeMechanics, half_span,
                                   palm_normals, pivot_gap)
from palm_planner.tiltmaps import fast_configurations, tilt_codes
from palm_planner.segments import EXIT_HALVINGS, SAMPLE_STEP, VaryingOpening
from palm_planner.tracking import Outcome, Tracker
from part_strategies import any_part, property_settings  # this folder is on sys.path (conftest.py)

PALM = 10.0
PROPERTY = property_settings(60)
SQUARE = [[0, 0], [50, 0], [50, 50], [0, 50]]
RECTANGLE = [[0, 0], [80, 0], [80, 30], [0, 30]]
PENTAGON = [[0, 30], [27, 0], [69, 16], [56, 61], [29, 77]]


class _GeneralZeroFriction(FrictionRange):
    """mu_min = mu_max = 0, but not reported as frictionless: the tracker then takes its general
    event-driven path (friction levels, exit spans, falls) instead of the fast path."""

    @property
    def frictionless(self) -> bool:
        return False


@st.composite
def tilts(draw) -> tuple[float, float, float]:
    """(phi, beta_a, beta_b): a pure tilt, often a full one (palm horizontal to palm horizontal)."""
    phi = math.radians(draw(st.floats(20.0, 160.0)))
    h = half_span(phi)
    if draw(st.booleans()):
        s = draw(st.sampled_from([-1.0, 1.0]))
        return phi, s * h, -s * h
    a, b = draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0))
    assume(abs(a - b) > 1e-3)
    return phi, a * h, b * h


# ---------------------------------------------------------------- fast path = general tracker

@PROPERTY
@given(any_part, tilts())
def test_fast_frictionless_tilt_matches_the_general_tracker_at_zero_friction(part, tilt):
    phi, a, b = tilt
    mech = ConeMechanics(part, PALM)
    fast = Tracker(mech, FrictionRange(0.0, 0.0))
    general = Tracker(mech, _GeneralZeroFriction(0.0, 0.0))
    starts = mech.stable_states(phi, a)
    assert starts
    for q in starts:
        expected = fast.frictionless_tilt(q, phi, a, b)
        assert fast.track(q, [(phi, a), (phi, b)]) == expected          # track takes the fast path
        got = general.track(q, [(phi, a), (phi, b)])
        assert got == expected, (q, math.degrees(phi), math.degrees(a), math.degrees(b))
        assert expected.failure is None
        assert len(expected.states) == 1 or np.any(pivot_gap(mech.configure(phi).margin_coef) < PIVOT_TIE_ROUNDING)


def test_general_zero_friction_tracker_really_is_the_general_path(monkeypatch):
    """Guard for the comparison above: the subclass must not reach the fast path."""
    mech = ConeMechanics(make_part(PENTAGON, units="mm"), PALM)
    general = Tracker(mech, _GeneralZeroFriction(0.0, 0.0))

    def boom(*args, **kwargs):
        raise AssertionError("fast path used")

    monkeypatch.setattr(general, "frictionless_tilt", boom)
    phi = math.radians(90.0)
    general.track(0, [(phi, 0.0), (phi, -half_span(phi))])


# a regular decagon (HYPOTHESIS_PROFILE=explore drew it): at 90 deg its state 7 leaves its region
# where its two pivots tie exactly, and the general tracker (pivot at the middle of the exit
# span) and the fast path (at the exit) rounded to other senses until exact ties took both
REGULAR_DECAGON = [[-0.9548810667306613, 16.581903993179562], [-10.5191136327126, 12.853777120858481],
                   [-16.0654023225207, 4.215944272185225], [-15.475253368067397, -6.032235993787348],
                   [-8.974083611528634, -13.976307138293654], [0.9548810667306593, -16.581903993179562],
                   [10.519113632712598, -12.853777120858483], [16.0654023225207, -4.215944272185227],
                   [15.4752533680674, 6.032235993787347], [8.974083611528636, 13.976307138293654]]


# a square turned 45 deg (HYPOTHESIS_PROFILE=explore drew it): at 90 deg every state is flush
# on both palms, and tilting from 45 to 0 deg ends exactly where each left state's region
# begins; the fast path kept it there, the general tracker left it for its twin until a pure
# tilt's closed region held it at its very end too
SQUARE_AT_45 = [[6.1232340e-16, 10.0], [-10.0, 1.2246468e-15], [-1.8369702e-15, -10.0], [10.0, -2.4492936e-15]]


@PROPERTY
@given(any_part, tilts(), st.floats(1.0, 25.0))
@example(make_part(REGULAR_DECAGON, units="mm"), (0.5 * math.pi, 0.25 * math.pi, -0.25 * math.pi), 1.0)
@example(make_part(SQUARE_AT_45, units="mm"), (0.5 * math.pi, 0.25 * math.pi, 0.0), 1.0)
def test_a_fall_lag_only_adds_outcomes_and_the_fast_path_still_matches(part, tilt, lag_deg):
    """With a fall lag the part may also land where a kink holds within that much more tilt:
    the lag-free outcome stays possible, and the fast path equals the general tracker."""
    phi, a, b = tilt
    mech = ConeMechanics(part, PALM)
    lag = math.radians(lag_deg)
    plain = Tracker(mech, FrictionRange(0.0, 0.0))
    fast = Tracker(mech, FrictionRange(0.0, 0.0), lag)
    general = Tracker(mech, _GeneralZeroFriction(0.0, 0.0), lag)
    for q in mech.stable_states(phi, a):
        lagged = fast.track(q, [(phi, a), (phi, b)])
        assert lagged.failure is None
        assert plain.track(q, [(phi, a), (phi, b)]).states <= lagged.states
        assert general.track(q, [(phi, a), (phi, b)]) == lagged, (q, math.degrees(phi), lag_deg)
        assert all(mech.is_stable(r, phi, b) for r in lagged.states)


# an outline whose states 6 and 4 are twins at 30 deg, 6's region ending 13.2 deg of tilt before
# 4's begins (HYPOTHESIS_PROFILE=explore make property-long drew it)
TWIN_GAP_OUTLINE = [[r * math.cos(a), r * math.sin(a)]
                    for a, r in zip(np.radians([60.0, 120.0, 180.0, 240.0, 300.0, 360.0]),
                                    [10.0, 5.0, 10.0, 10.0, 10.0, 10.0])]


# a square of radius 15 mm turned 2 rad: at 90 deg its states 7 and 2 are one rest flush on
# both palms, whose regions (-inf, 0] and [2.2e-16, inf) rounding parted
# (HYPOTHESIS_PROFILE=explore make property-long drew it)
TURNED_SQUARE = [[15.0 * math.cos(a), 15.0 * math.sin(a)] for a in 2.0 + np.arange(1, 5) * 0.5 * math.pi]
IN_THE_ROUNDING_GAP = 5.914968007093737e-59


def test_the_labels_of_a_rest_flush_on_both_palms_meet_where_rounding_parted_them():
    """No tilt between two twins' regions is left without a label at rest: each reaches the
    other's end, the same numbers from configure, configure_many (all states, or a few whose
    twin is not among them) and fast_configurations, and tracking settles there."""
    mech = ConeMechanics(make_part(TURNED_SQUARE, units="mm"), PALM)
    phi = 0.5 * math.pi
    assert mech.twins(phi)[7] == (2,)
    one = mech.configure(phi)
    assert one.lo[2] <= IN_THE_ROUNDING_GAP <= one.hi[7]
    assert mech.is_stable(7, phi, IN_THE_ROUNDING_GAP) and mech.is_stable(2, phi, IN_THE_ROUNDING_GAP)
    phis = np.array([math.radians(20.0), phi])
    for states in (None, [2], [7], [2, 5, 7]):
        many = mech.configure_many(phis, states=states)
        cols = list(range(mech.n_states)) if states is None else states
        assert np.array_equal(many.lo[1], one.lo[cols]) and np.array_equal(many.hi[1], one.hi[cols])
    fast = fast_configurations(mech, phis)
    assert any(fast.lo[1, q] <= IN_THE_ROUNDING_GAP <= fast.hi[1, q] for q in (2, 7))    # (its own rounding)
    for tracker in (Tracker(mech, FrictionRange(0.0, 0.0)), Tracker(mech, _GeneralZeroFriction(0.0, 0.0)),
                    Tracker(mech, FrictionRange(0.0, 0.2))):
        for path in ([(phi, 0.0), (phi, IN_THE_ROUNDING_GAP)],
                     [(math.radians(20.0), 0.0), (phi, IN_THE_ROUNDING_GAP)]):
            for q in tracker.restable(path[0]):
                out = tracker.track(q, path)
                assert out.failure is None and out.states, (q, path, out)
                assert all(tracker.regions(phi).held(len(tracker.levels) - 1, r, path[-1][1]) for r in out.states)


def test_a_twin_holding_within_the_fall_lag_catches_the_part():
    """A part that leaves a rest flush on both palms falls slowly (the fall lag): where the
    other label of that rest holds within the lag, it may stay there, as it may on any other
    kink that holds within the lag. At 30 deg, 6 and 4 are twins, 6 leaves at beta -51.2 deg
    and 4 holds from -38.0 deg on: with a lag of 14 deg (the planner's is 12) 6 -> {0, 4},
    with one of 10 deg 6 -> {0}, in the general tracker, its fast path and the array maps."""
    mech = ConeMechanics(make_part(TWIN_GAP_OUTLINE, units="mm"), PALM)
    phi = math.radians(30.0)
    tilt = [(phi, -half_span(phi)), (phi, half_span(phi))]
    assert mech.twins(phi)[6] == (4,)
    cfg = mech.configure_many(np.array([phi]))
    for lag_deg, expected in ((14.0, {0, 4}), (10.0, {0})):
        lag = math.radians(lag_deg)
        general = Tracker(mech, _GeneralZeroFriction(0.0, 0.0), lag).track(6, tilt)
        assert general.states == expected
        assert Tracker(mech, FrictionRange(0.0, 0.0), lag).track(6, tilt) == general
        sets: list[frozenset[int]] = []
        code = int(tilt_codes(mech, cfg, True, np.array([-half_span(phi)]), lag=lag, sets=sets)[0, 6])
        assert (set(sets[code - mech.n_states]) if code >= mech.n_states else {code}) == expected


@PROPERTY
@given(any_part, tilts(), st.floats(0.5, 30.0), st.sampled_from([0.0, 12.0]))
def test_a_pivot_tie_only_adds_outcomes_and_the_fast_path_still_matches(part, tilt, tie_deg, lag_deg):
    """Near a pivot tie the part may also fall in the other sense: the outcome without the tie
    band stays possible, and the fast path equals the general tracker."""
    phi, a, b = tilt
    mech = ConeMechanics(part, PALM)
    lag, tie = math.radians(lag_deg), math.radians(tie_deg)
    plain = Tracker(mech, FrictionRange(0.0, 0.0), lag)
    fast = Tracker(mech, FrictionRange(0.0, 0.0), lag, tie)
    general = Tracker(mech, _GeneralZeroFriction(0.0, 0.0), lag, tie)
    for q in mech.stable_states(phi, a):
        tied = fast.track(q, [(phi, a), (phi, b)])
        before = plain.track(q, [(phi, a), (phi, b)])
        assert tied.failure is not None or before.states <= tied.states
        assert general.track(q, [(phi, a), (phi, b)]) == tied, (q, math.degrees(phi), tie_deg)
        assert all(mech.is_stable(r, phi, b) for r in tied.states)


def test_pivot_gap_is_the_tilt_between_the_zeros_of_the_two_margins():
    """With margins R cos(beta - c), where one margin is zero the other is R' sin(gap): zero at
    a tie, and the gap wraps round a full turn."""
    for c0, c1 in ((70.38, 69.17), (10.0, -50.0), (170.0, -170.0)):
        coef = np.array([[2.0 * math.sin(math.radians(c0)), 2.0 * math.cos(math.radians(c0))],
                         [0.5 * math.sin(math.radians(c1)), 0.5 * math.cos(math.radians(c1))]])
        gap = float(pivot_gap(coef))
        assert math.degrees(gap) == pytest.approx(min(abs(c0 - c1), 360 - abs(c0 - c1)))
        zero = math.radians(c0 + 90.0)                   # margin 0 is zero here
        other = coef[1] @ np.array([math.sin(zero), math.cos(zero)])
        assert abs(other) == pytest.approx(0.5 * math.sin(gap), abs=1e-12)


def test_a_slow_fall_may_land_in_a_well_the_tilt_opens_meanwhile():
    """The example trapezoid, cw tilt at 147.5 deg from 3:left. At the exit the model's
    frictionless fall passes 3:right, which holds only a little later in the tilt, and lands
    on 2:left, then 2:right. The simulated part leaves its balance slowly and meets 3:right
    about 11 deg of tilt later, where it holds (bench/agreement.py, docs/agreement.md): with a
    fall lag of a few degrees 3:right is a possible end, with or without friction."""
    part = make_part([[0, 0], [90, 0], [65, 40], [20, 40]], units="mm")
    mech = ConeMechanics(part, 0.3)
    phi = math.radians(147.5)
    path = [(phi, half_span(phi)), (phi, -half_span(phi))]
    two_right, three_right = RIGHT * part.edge_count + 2, RIGHT * part.edge_count + 3
    lag = math.radians(3.0)
    assert Tracker(mech, FrictionRange()).track(3, path).states == {two_right}
    assert Tracker(mech, FrictionRange(), lag).track(3, path).states == {two_right, three_right}
    assert {two_right, three_right} <= Tracker(mech, FrictionRange(0.0, 0.1), lag).track(3, path).states


# ---------------------------------------------------------------- friction-aware outcomes

@PROPERTY
@given(any_part, tilts())
def test_frictionless_outcome_is_inside_the_friction_aware_outcome(part, tilt):
    phi, a, b = tilt
    mech = ConeMechanics(part, PALM)
    zero = Tracker(mech, FrictionRange(0.0, 0.0))
    rough = Tracker(mech, FrictionRange(0.0, 0.2))
    for q in mech.stable_states(phi, a):
        with_friction = rough.track(q, [(phi, a), (phi, b)])
        if with_friction.failure:
            continue
        frictionless = zero.track(q, [(phi, a), (phi, b)])
        assert frictionless.states <= with_friction.states, \
            (q, math.degrees(phi), math.degrees(a), math.degrees(b), frictionless, with_friction)


# a triangle whose state 4 is left, in a full ccw tilt at 20 deg, where the held regions of
# every level from 0.125 to 0.2 end together: at 0.2 the fall may jam to the end of the tilt
EVEN_END_TRIANGLE = [[0.70737202, 9.97494987], [10.0, 0.0], [5.40302306, 8.41470985]]


@PROPERTY
@given(any_part, tilts(), st.sampled_from([0.025, 0.1, 0.2]))
@example(make_part(EVEN_END_TRIANGLE, units="mm"),
         (math.radians(20.0), -half_span(math.radians(20.0)), half_span(math.radians(20.0))), 0.2)
def test_a_friction_coefficient_inside_the_range_ends_inside_the_ranges_outcome(part, tilt, mu):
    """What the part may do for one friction coefficient it may do for the range that holds it
    (the plans are valid for every friction in their range): a tilt that one coefficient may
    end wedged is not used over the range, and otherwise its end states are the range's too.
    Where the held regions of several levels end at one tilt, every one of those levels leaves
    the state there, so the fall from it is taken with the largest."""
    phi, a, b = tilt
    _assert_one_friction_inside_the_range(part, mu, (phi, a), (phi, b))


def _assert_one_friction_inside_the_range(part: Part, mu: float, a, b) -> None:
    """From every state friction mu alone lets rest at pose a, the segment a-b with mu alone
    ends inside what it ends in over [0, 0.2] (where that is no failure). Where mu alone does
    not settle (its falls only lead back and forth at one pose), it says nothing to compare."""
    mech = ConeMechanics(part, PALM)
    over_range = Tracker(mech, FrictionRange(0.0, 0.2))
    one = Tracker(mech, FrictionRange(mu, mu))
    for q in one.restable(a):
        ranged = over_range.track(q, [a, b])
        if ranged.failure:
            continue
        alone = one.track(q, [a, b])
        if alone.failure and "did not settle" in alone.failure:
            continue
        assert alone.failure is None and alone.states <= ranged.states, (q, mu, a, b, alone, ranged)


@PROPERTY
@given(any_part, st.floats(20.0, 160.0), st.floats(-3.0, 3.0), st.sampled_from([1.0, -1.0]),
       st.sampled_from([0.025, 0.1, 0.2]))
def test_a_friction_coefficient_inside_the_range_ends_inside_the_ranges_outcome_as_the_opening_changes(
        part, phi_deg, step_deg, sign, mu):
    """The same along a change of opening with a palm kept horizontal (exits found by sign
    change and bisection there)."""
    phi_a = math.radians(phi_deg)
    phi_b = min(max(phi_a + math.radians(step_deg), math.radians(20.0)), math.radians(160.0))
    _assert_one_friction_inside_the_range(part, mu, (phi_a, sign * half_span(phi_a)), (phi_b, sign * half_span(phi_b)))


@PROPERTY
@given(any_part, tilts(), st.sampled_from([(0.0, 0.2), (0.05, 0.1), (0.0, 0.5)]))
def test_a_state_every_holding_friction_keeps_to_the_end_stays(part, tilt, mus):
    """The part rests in q at the tilt's start only for a friction that holds it there. Where
    every friction level that holds q at the start holds it over the whole tilt, and the level
    below the lowest of them holds q at the tilt's end (a palm turning towards horizontal: its
    region lies further along the tilt), every friction between those two levels holds q over
    the whole tilt too (regions are intervals that grow with friction), so q is never left: the
    outcome is q alone. Before, a state the smallest friction did not hold at the start was
    taken as left anywhere along the tilt, with the friction of the far end, and the falls from
    there added states no friction of the range gives (the pentagon's 150 deg ccw tilt from
    state 0: {0, 4, 5})."""
    phi, a, b = tilt
    tracker = Tracker(ConeMechanics(part, PALM), FrictionRange(*mus))
    reg = tracker.regions(phi)
    for q in tracker.restable((phi, a)):
        holding = [k for k in range(len(reg.levels)) if reg.held(k, q, a)]
        if (tracker.roll_kind[q] == "none" and reg.cfg.reach[q] <= PALM
                and (holding[0] == 0 or reg.held(holding[0] - 1, q, b))
                and all(reg.rows.lo[k][q] <= min(a, b) and max(a, b) <= reg.rows.hi[k][q] for k in holding)):
            assert tracker.track(q, [(phi, a), (phi, b)]) == Outcome(frozenset({q})), (q, holding)


def test_the_pentagon_held_by_friction_at_a_tilts_start_stays():
    """The pentagon (config/parts) in a full ccw tilt at 150 deg: state 0 rests at the start for
    friction 0.05 or more (of the levels; not for 0.025 or less), and each such friction holds it
    to the end."""
    mech = ConeMechanics(make_part(PENTAGON, units="mm"), 0.3)
    phi = math.radians(150.0)
    a, b = (phi, -half_span(phi)), (phi, half_span(phi))
    tracker = Tracker(mech, FrictionRange(0.0, 0.2))
    assert not tracker.regions(phi).held(0, 0, a[1]) and 0 in tracker.restable(a)
    assert tracker.track(0, [a, b]) == Outcome(frozenset({0}))
    for mu in np.arange(0.0, 0.2001, 0.025):
        alone = Tracker(mech, FrictionRange(mu, mu))
        if alone.can_rest(0, a):
            assert alone.track(0, [a, b]) == Outcome(frozenset({0})), mu


# a star-shaped part: in a full ccw tilt at 91 deg with friction 0.2, state 10 falls into 9 at
# beta 3.884 deg, where 9's held region ends, and 9 falls back into 10, whose region ends there too
BACK_AND_FORTH_STAR = [[8.44658314, 4.06766005], [5.06585464, 6.35238080], [1.11260467, 4.87463956],
                       [-2.22520934, 9.74927912], [-2.33808676, 2.93186806], [-3.37863325, 1.62706402],
                       [-10.0, 0.0], [-4.50484434, -2.16941870], [-3.11744901, -3.90915741],
                       [-1.11260467, -4.87463956], [1.87752038, -8.22595426], [4.67617351, -5.86373612],
                       [4.50484434, -2.16941870], [5.0, 0.0]]


def test_falls_that_lead_back_and_forth_at_one_pose_do_not_settle():
    """Two states whose regions end at one tilt, each falling into the other there: the model
    does not say where the part goes, so the tracking fails (the motion is not used from that
    start) instead of ending in no state at all."""
    mech = ConeMechanics(make_part(BACK_AND_FORTH_STAR, units="mm"), PALM)
    phi = math.radians(91.0)
    tilt = [(phi, -half_span(phi)), (phi, half_span(phi))]
    out = Tracker(mech, FrictionRange(0.2, 0.2)).track(10, tilt)
    assert out.failure is not None and "did not settle" in out.failure, out
    assert Tracker(mech, FrictionRange(0.2, 0.2)).track(11, tilt).states      # a neighbour does end


# a random 9-gon: in a full ccw tilt at 21 deg its state 12 may roll (onto 11) from beta -72
# deg on, and state 11, left much later, may fall into 12
LATE_ROLL_NONAGON = [[3.61867019, 3.45039506], [-0.396249784, 4.98427388], [-4.15440048, 6.24427391],
                     [-9.87438889, 1.58001396], [-4.11838291, -2.83529932], [-3.33049959, -6.71995331],
                     [0.237909579, -4.99433670], [3.16633642, -3.01909568], [3.75, 0.0]]


def test_a_state_entered_past_the_pose_where_it_rolls_rolls_as_it_lands():
    """A state entered after its palm got steep enough for it to roll, by a fall whose friction
    may roll it, rolls as it lands, wherever in the tilt that is, not only where the palm first
    gets that steep: over [0, 0.2] the part may then end in 7, as some frictions alone say
    (with 0.1125-0.16 alone, 11 falls into 12 and 12 rolls back into 11 at once: most of them
    do not settle). Falls whose friction cannot roll it do not (test_fall_lag's pentagon)."""
    mech = ConeMechanics(make_part(LATE_ROLL_NONAGON, units="mm"), PALM)
    phi = math.radians(21.0)
    tilt = [(phi, -half_span(phi)), (phi, half_span(phi))]
    over_range = Tracker(mech, FrictionRange(0.0, 0.2)).track(11, tilt)
    settled = [out.states for out in (Tracker(mech, FrictionRange(mu, mu)).track(11, tilt)
                                      for mu in np.arange(0.1, 0.16, 0.0025)) if not out.failure]
    assert {7} in settled
    assert all(states <= over_range.states for states in settled), (over_range, settled)


# a regular nonagon of radius 3 mm, as star_parts drew it: in a cone of 20 deg at beta = 0 the
# region of its state 2 starts at beta = 0.0 exactly
REGULAR_NONAGON = np.c_[3.0 * np.cos(np.arange(1.0, 10.0) / 9.0 * 2 * math.pi),
                        3.0 * np.sin(np.arange(1.0, 10.0) / 9.0 * 2 * math.pi)]


@pytest.mark.parametrize("friction", [_GeneralZeroFriction(0.0, 0.0), FrictionRange(0.0, 0.2), FrictionRange(0.1, 0.2)])
def test_a_path_of_no_length_keeps_every_state_held_there(friction):
    """A pure tilt from a pose to itself moves nothing: every state the smallest friction holds
    there stays. The event loop took a region that starts right at the pose as not holding the
    part (the nonagon's state 2 at (20, 0) deg did not settle, state 0 at (60, 0) deg went to
    12, and with friction both gained a state), as a closed region does."""
    bad = []
    for part in (make_part(REGULAR_NONAGON, units="mm"), make_part(SQUARE, units="mm")):
        tracker = Tracker(ConeMechanics(part, PALM), friction)
        for phi in np.radians([20.0, 60.0, 90.0, 120.0]):
            for beta in (0.0, half_span(phi), -half_span(phi), 0.1):
                for q in tracker.restable((phi, beta)):
                    out = tracker.track(q, [(phi, beta), (phi, beta)])
                    if out.failure or (tracker.regions(phi).held(0, q, beta) and out.states != {q}):
                        bad.append((part.vertices.shape[0], math.degrees(phi), beta, q, out))
    assert not bad, bad


@st.composite
def paths(draw):
    phi = math.radians(draw(st.floats(20.0, 160.0)))
    path = [(phi, draw(st.floats(-1.0, 1.0)) * half_span(phi))]
    for _ in range(draw(st.integers(1, 3))):
        if draw(st.booleans()):
            phi = math.radians(draw(st.floats(20.0, 160.0)))
        path.append((phi, draw(st.floats(-1.0, 1.0)) * half_span(phi)))
    return path


@property_settings(40)
@given(any_part, paths())
@example(make_part(TURNED_SQUARE, units="mm"), [(math.radians(20.0), 0.0), (0.5 * math.pi, IN_THE_ROUNDING_GAP)])
@example(make_part(SQUARE_AT_45, units="mm"), [(0.5 * math.pi, -0.25 * math.pi), (0.5 * math.pi, IN_THE_ROUNDING_GAP)])
def test_zero_friction_tracking_is_deterministic(part, path):
    mech = ConeMechanics(part, PALM)
    tracker = Tracker(mech, FrictionRange(0.0, 0.0))
    general = Tracker(mech, _GeneralZeroFriction(0.0, 0.0))
    phi, beta = path[0]
    for q in mech.stable_states(phi, beta):
        for tr in (tracker, general):
            out = tr.track(q, path)
            assert out.failure is None
            assert len(out.states) == 1, (q, out)
            (r,) = out.states
            assert mech.is_stable(r, *path[-1]), "the end state must rest at the end pose"


@PROPERTY
@given(any_part, st.floats(20.0, 160.0))
@example(make_part(SQUARE_AT_45, units="mm"), 90.0)     # (explore: friction held 5 of the 8 labels at beta 0)
def test_restable_states(part, phi_deg):
    phi = math.radians(phi_deg)
    mech = ConeMechanics(part, PALM)
    zero = Tracker(mech, FrictionRange(0.0, 0.0))
    rough = Tracker(mech, FrictionRange(0.0, 0.3))
    for frac in (-1.0, -0.5, 0.0, 0.3, 1.0):
        pose = (phi, frac * half_span(phi))
        frictionless = zero.restable(pose)
        assert frictionless == mech.stable_states(*pose)
        assert set(frictionless) <= set(rough.restable(pose))


# ---------------------------------------------------------------- the horizontal palm

def _well_supported(part: Part) -> bool:
    size = float(np.max(np.ptp(part.hull, axis=0)))
    return all(min(abs(w0), abs(w1)) > 1e-3 * size
               for w0, w1 in (part.edge_support(i)[1:] for i in range(part.edge_count)))


@PROPERTY
@given(any_part, st.floats(20.0, 160.0), st.floats(20.0, 160.0), st.sampled_from([LEFT, RIGHT]))
def test_changing_the_opening_with_a_palm_horizontal_keeps_the_state(part, phi0, phi1, palm):
    """Fact 2 of the mechanics notes: frictionless, a statically stable edge on the horizontal
    palm stays put while the opening changes with that palm kept horizontal."""
    assume(_well_supported(part) and abs(phi1 - phi0) > 0.5)
    mech = ConeMechanics(part, PALM)
    tracker = Tracker(mech, FrictionRange(0.0, 0.0))
    sign = 1.0 if palm == LEFT else -1.0
    a = (math.radians(phi0), sign * half_span(math.radians(phi0)))
    b = (math.radians(phi1), sign * half_span(math.radians(phi1)))
    for e in part.stable_edges:
        q = palm * part.edge_count + e
        assert tracker.track(q, [a, b]).states == frozenset([q])


# ---------------------------------------------------------------- boxes flush on both palms

@pytest.mark.parametrize("vertices", [SQUARE, RECTANGLE], ids=["square", "rectangle"])
def test_box_in_a_right_angle_v_does_not_move_when_tilted(vertices):
    """At phi = 90 deg (the default start pose) a box sits flush on both palms, and it can
    balance gravity at every tilt: tilting it until one palm is horizontal leaves it where it
    was, so it ends on the edge that was flush on that palm (edge i on the left palm has edge
    i+1 flush on the right one)."""
    part = make_part(vertices, units="mm")
    m = part.edge_count
    mech = ConeMechanics(part, PALM)
    phi = math.pi / 2
    h = half_span(phi)
    for friction in (FrictionRange(0.0, 0.0), _GeneralZeroFriction(0.0, 0.0)):
        tracker = Tracker(mech, friction)
        for q in mech.stable_states(phi, 0.0):
            edge, palm = q % m, q // m
            left_edge = edge if palm == LEFT else (edge - 1) % m
            right = RIGHT * m + (left_edge + 1) % m
            left = LEFT * m + left_edge
            assert tracker.track(q, [(phi, 0.0), (phi, -h)]).states == frozenset([right]), q
            assert tracker.track(q, [(phi, 0.0), (phi, h)]).states == frozenset([left]), q


@pytest.mark.parametrize("vertices", [SQUARE, RECTANGLE], ids=["square", "rectangle"])
def test_box_in_a_right_angle_v_with_friction_stays_flush(vertices):
    """With friction the box may keep either label of its flush configuration, but it does not
    move and it cannot wedge: it is resting on two whole edges."""
    part = make_part(vertices, units="mm")
    m = part.edge_count
    mech = ConeMechanics(part, PALM)
    tracker = Tracker(mech, FrictionRange(0.0, 0.2))
    phi = math.pi / 2
    h = half_span(phi)
    for q in mech.stable_states(phi, 0.0):
        edge, palm = q % m, q // m
        left_edge = edge if palm == LEFT else (edge - 1) % m
        same = {LEFT * m + left_edge, RIGHT * m + (left_edge + 1) % m}
        for end in (-h, h):
            out = tracker.track(q, [(phi, 0.0), (phi, end)])
            assert out.failure is None, (q, end, out.failure)
            assert out.states and out.states <= same, (q, end, out.states)


# ---------------------------------------------------------------- hand-checked tilts

def test_pentagon_full_tilt_matches_the_fixed_step_picture():
    """Known frictionless transitions of the example pentagon at phi = 120 deg, cw: each state
    on the (horizontal) left palm ends on the right palm; the chain is deterministic."""
    part = make_part(PENTAGON, units="mm")
    mech = ConeMechanics(part, PALM)
    tracker = Tracker(mech, FrictionRange(0.0, 0.0))
    phi = math.radians(120.0)
    h = half_span(phi)
    ends = {q: tracker.track(q, [(phi, h), (phi, -h)]) for q in mech.stable_states(phi, h)}
    assert sorted(ends) == list(range(5))           # every edge is stable on the left palm
    for q, out in ends.items():
        (r,) = out.states
        assert r >= part.edge_count, "a full cw tilt ends on the right palm"
        assert part.is_statically_stable(r % part.edge_count)
    # the cw tilt turns the part cw in the world: the images are distinct right-palm edges
    assert len({next(iter(o.states)) for o in ends.values()}) >= 3


def test_a_contact_beyond_the_palm_is_a_failure():
    part = make_part(RECTANGLE, units="mm")
    phi = math.radians(60.0)
    short = ConeMechanics(part, 0.05)       # 5 cm palms: the 8 cm rectangle overhangs them
    tracker = Tracker(short, FrictionRange(0.0, 0.0))
    cfg = short.configure(phi)
    h = half_span(phi)
    far = [q for q in short.stable_states(phi, h) if cfg.reach[q] > 0.05]
    assert far, "some state reaches beyond a 5 cm palm"
    assert not set(far) & set(tracker.restable((phi, h)))
    out = tracker.track(far[0], [(phi, h), (phi, -h)])
    assert out.failure == "a contact would leave the palm" and not out.states


# a triangle with a jam at 20 deg whose zero-moment reactions are two opposite directions alone
# (make PROPERTY_SCALE=10 property-long found it): a line, not a half turn either side of it
OPPOSITE_RAYS_TRIANGLE = [[-5.279862988691869, 11.536711102850838], [15.75, 0.0],
                          [6.618703246884712, 10.308019563896732]]


@PROPERTY
@given(any_part, st.floats(20.0, 160.0), st.floats(0.02, 0.5), st.sampled_from([1, -1]))
@example(make_part(OPPOSITE_RAYS_TRIANGLE, units="mm"), 20.0, 0.49999999999999994, 1)
def test_a_sliding_fall_stops_only_where_a_static_jam_is_possible(part, phi_deg, mu, direction):
    """Sliding friction holds on half of each cone, so the tilts at which a falling part can
    come to rest on two vertices lie inside those at which such a rest can be held at all."""
    mech = ConeMechanics(part, 10.0)
    reg = Tracker(mech, FrictionRange(0.0, mu)).regions(math.radians(phi_deg))
    tables = [reg.jams(direction, gap, mech) for gap in range(reg.jam_psi.shape[0])]
    lo, hi = (np.array([t[k][-1] for t in tables]) for k in (0, 1))     # (gaps, samples) at mu
    r, _, jl, jr = mech.push_into_cone(reg.jam_psi.ravel(), reg.cfg.phi)
    idx = np.arange(reg.jam_psi.size)
    contacts = np.stack([r[idx, jl], r[idx, jr]], 1)
    normals = np.broadcast_to(np.array(palm_normals(reg.cfg.phi)), contacts.shape)
    full_lo, full_hi = (x.reshape(lo.shape) for x in feasible_reactions(contacts, normals, mu))
    some = ~np.isnan(lo)
    assert not np.any(some & np.isnan(full_lo))
    assert np.all(full_lo[some] <= lo[some] + 1e-12) and np.all(hi[some] <= full_hi[some] + 1e-12)


# ---------------------------------------------------------------- cycles at one pose

L_BRACKET = make_part([[0, 0], [60, 0], [60, 12], [12, 12], [12, 40], [0, 40]], [18.2, 14.1], units="mm")
# a 0.25-deg leg of an opening change in the motion library: 90.25 to 90.5 deg, left palm horizontal
L_BRACKET_LEG = [(1.5751596499248823, 0.7832165018324554), (1.5795229730548683, 0.7810348402674624)]


def _processed(monkeypatch) -> list[tuple[int, float]]:
    """Every (state, u) the tracker processes on segments whose opening changes, in order
    (each work item is checked against the palm's length first, once)."""
    processed: list[tuple[int, float]] = []
    off_palm = VaryingOpening.off_palm

    def spy(self, q: int, u: float) -> str | None:
        processed.append((q, u))
        return off_palm(self, q, u)

    monkeypatch.setattr(VaryingOpening, "off_palm", spy)
    return processed


def test_a_jam_let_go_as_the_cone_opens_is_not_met_again():
    """Falling from state 1 at [0, 0.1], the l_bracket jams on two vertices; the opening palm
    lets it go and the fall goes on. It went on a hair (1e-9 of the leg) further, where the
    same jam sample lies a hair further too: met again, let go again, ... more than 15 minutes
    for this leg. The part may stay in 1 (friction holds it to the end) or land in 2 or 8."""
    tracker = Tracker(ConeMechanics(L_BRACKET, 0.3), FrictionRange(0.0, 0.1))
    out = tracker.track(1, L_BRACKET_LEG, deadline=time.monotonic() + 5.0)   # OutOfTime, not a hang
    assert out == Outcome(frozenset({1, 2, 8}))


def test_a_jam_that_holds_at_one_tilt_alone_lets_the_fall_go_on(monkeypatch):
    """Falling from state 8 in a ccw tilt at 135.05 deg (fall lag 12 deg), the pentagon meets two
    jams whose reactions balance gravity at one tilt alone (lo = hi). clip_interval calls such
    an interval empty, so their release was nan, and the fall after each (and every state it
    leads to) was dropped: 14 falls of the pentagon's [0, 0.2] planning, 24 of the l_bracket's.
    Now every fall is taken at tilts that are numbers."""
    falls = []
    fall = Tracker.fall

    def spy(self, q, phi, betas, *args):
        falls.append(betas)
        return fall(self, q, phi, betas, *args)

    monkeypatch.setattr(Tracker, "fall", spy)
    tracker = Tracker(ConeMechanics(make_part(PENTAGON, units="mm"), 0.3), FrictionRange(0.0, 0.2), math.radians(12.0))
    phi = 2.3571384783695053
    out = tracker.track(8, [(phi, -half_span(phi)), (phi, half_span(phi))])
    assert out == Outcome(frozenset({1, 2, 7}))
    assert falls and all(not math.isnan(b) for betas in falls for b in betas)


# a random pentagon (with its com 1.5 mm from edge 2) on which state 1 rolls at the start pose
ROLLS_BACK = ([[-2.8717486630142246, 30.749722521481022], [-45.492506107577, -20.62756256275988],
               [-37.30541837116882, -25.409072732617286], [6.867851217775991, -35.55725881770591],
               [10.705782336621326, -27.601050904733565]], [7.700642933097015, -30.447300403792404])


@pytest.mark.parametrize("outline, com, phi_deg, half, expected, after_jam", [
    # from 0 and 3 the part jams, and where the jam lets it go no rest lies onward
    ([[0, 0], [60, 0], [60, 40], [0, 40]], [59.5, 20], 121.0, False,
     {0: None, 1: {5}, 2: {5, 6}, 3: None}, True),
    # 1 rolls over its vertex at once, and no rest lies onward but 1 itself
    (*ROLLS_BACK, 93.0, True, {1: None, 3: {9}, 6: {6}, 8: "may end wedged on two vertices after leaving state 8"},
     False),
])
def test_a_fall_with_no_rest_onward_makes_the_tilt_unusable(monkeypatch, outline, com, phi_deg, half, expected,
                                                              after_jam):
    """At [0, 0.2] with a 12 deg fall lag, parts with their com near an edge: at some of the
    tilts the part may still be falling at, no rest lies onward over a whole turn (U is
    periodic: it turns back, past rests it fell through after a jam let it go, or onto the
    state it rolled off). That raised RuntimeError and stopped palm-plan; the tilt is now not
    used from those states (None: TURNS_BACK), and the others keep their outcomes."""
    starts = []
    fall = Tracker._fall

    def spy(self, q, phi, betas, direction, mu, start=0.0, ahead=0.0):
        out = fall(self, q, phi, betas, direction, mu, start, ahead)
        if out.failure == tracking.TURNS_BACK:
            starts.append(start)
        return out

    monkeypatch.setattr(Tracker, "_fall", spy)
    tracker = Tracker(ConeMechanics(make_part(outline, com, units="mm"), 0.3), FrictionRange(0.0, 0.2),
                      math.radians(12.0))
    phi = math.radians(phi_deg)
    tilt = [(phi, 0.0 if half else half_span(phi)), (phi, -half_span(phi))]
    outcomes = {q: tracker.track(q, tilt) for q in tracker.restable(tilt[0])}
    assert outcomes == {q: Outcome(frozenset(), tracking.TURNS_BACK) if e is None else
                        Outcome(frozenset(), e) if isinstance(e, str) else Outcome(frozenset(e))
                        for q, e in expected.items()}
    assert starts and all((start > 0.0) == after_jam for start in starts)


def test_a_jam_to_the_end_of_a_tilt_within_a_degree_of_flush_is_the_rest_it_left(monkeypatch):
    """The pentagon in 9 at [0, 0.2], tilted ccw at 84 deg, is let go near the tilt's end by the
    smaller frictions and jams on two vertices 0.7 deg from its flush rest, a jam that holds to
    the end: the part lies flush in 9 to a degree (as the simulator's observer sees it), so the
    tilt ends in 9 or 3. Taken as a wedge, such jams came and went with the opening as the
    friction level that lets 9 go changed (a map of 84.3-84.95 deg between two wedged ones).
    In 8 at 34.3 deg the jam lies 1.7 deg from flush: a wedge, and that tilt is not used from 8."""
    jams = []
    fall = Tracker.fall

    def spy(self, *args):
        out = fall(self, *args)
        jams.extend(offset for offset, _, _ in out.jams)
        return out

    monkeypatch.setattr(Tracker, "fall", spy)

    def tilt(q: int, phi_deg: float) -> Outcome:
        tracker = Tracker(ConeMechanics(make_part(PENTAGON, units="mm"), 0.3), FrictionRange(0.0, 0.2),
                          math.radians(12.0))
        phi = math.radians(phi_deg)
        return tracker.track(q, [(phi, -half_span(phi)), (phi, half_span(phi))])

    assert tilt(9, 84.0) == Outcome(frozenset({3, 9}))
    assert jams and max(jams) < tracking.NEAR_FLUSH
    monkeypatch.setattr(tracking, "NEAR_FLUSH", 0.0)
    assert tilt(9, 84.0).failure == "may end wedged on two vertices after leaving state 9"
    monkeypatch.undo()
    jams.clear()
    monkeypatch.setattr(Tracker, "fall", spy)
    assert tilt(8, 34.3).failure == "may end wedged on two vertices after leaving state 8"
    assert math.degrees(max(jams)) == pytest.approx(1.72, abs=0.01)


def test_states_that_fall_into_each_other_at_a_pose_are_processed_once_there(monkeypatch):
    """Where 1 may fall into 2 or 8 on that leg, 8 may fall into 2 as well: the states the part
    may be in at that pose are the closure {1, 2, 8}, and each is followed on once. (Falls
    taken a hair past the pose where a state was entered made 2 met from 8 a new visit at a
    new pose: a cycle of such falls crept along the leg, one hair per event.)"""
    processed = _processed(monkeypatch)
    tracker = Tracker(ConeMechanics(L_BRACKET, 0.3), FrictionRange(0.0, 0.1))
    tracker.track(1, L_BRACKET_LEG, deadline=time.monotonic() + 5.0)
    assert sorted(q for q, _ in processed) == [1, 2, 8], processed


@PROPERTY
@given(any_part, st.integers(round(math.radians(20.0) / SAMPLE_STEP) + 1, round(math.radians(160.0) / SAMPLE_STEP) - 1),
       st.sampled_from([1, -1]), st.sampled_from([LEFT, RIGHT]))
def test_an_opening_leg_with_friction_processes_each_state_once_per_pose(part, k, step, side):
    """Legs of opening changes as the motion library tracks them, at [0, 0.2]: no state is
    processed again a hair (under 1e-6 of the leg) from a pose it was processed at (at that
    pose itself it may be, over another span of entries), and each start's tracking ends
    within a second."""
    mech = ConeMechanics(part, PALM)
    tracker = Tracker(mech, FrictionRange(0.0, 0.2))
    sign = 1.0 if side == LEFT else -1.0
    a, b = ((phi, sign * half_span(phi)) for phi in (k * SAMPLE_STEP, (k + step) * SAMPLE_STEP))
    with pytest.MonkeyPatch.context() as mp:
        processed = _processed(mp)
        for q in tracker.restable(a):
            processed.clear()
            tracker.track(q, [a, b], deadline=time.monotonic() + 1.0)
            for i, (s, u) in enumerate(processed):
                assert not any(s == t and 0.0 < abs(u - v) < 1e-6 for t, v in processed[:i]), (q, processed)


# ---------------------------------------------------------------- vectorised probes of exits

@PROPERTY
@given(any_part, st.floats(20.0, 160.0), st.floats(20.0, 160.0), st.floats(-1.0, 1.0))
def test_held_and_reach_at_many_poses_are_the_regions_numbers(part, phi0, phi1, s):
    """Tracker.held_at and reach_at (what bisection asks, many poses at once) agree with
    regions(phi) pose by pose, at every friction level including a frictionless one."""
    mech = ConeMechanics(part, PALM)
    tracker = Tracker(mech, FrictionRange(0.0, 0.2))
    phis = np.linspace(math.radians(phi0), math.radians(phi1), 17)
    betas = s * 0.5 * (math.pi - phis)
    for level in (0, 3, len(tracker.levels) - 1):
        for q in range(mech.n_states):
            want = [tracker.regions(float(p)).held(level, q, float(b)) for p, b in zip(phis, betas)]
            assert tracker.held_at(level, q, phis, betas).tolist() == want
    for q in range(mech.n_states):
        assert tracker.reach_at(q, phis).tolist() == [float(tracker.regions(float(p)).cfg.reach[q]) for p in phis]


def test_bisection_in_vectorised_rounds_is_one_by_one_bisection():
    """_first_false halves its bracket BISECTION_DEPTH times per vectorised step; the answer
    is the float the one-by-one bisection of the same bracket ends on, past the true exit by
    less than a tenth of the nudge (in opening) that the fall is taken at past it."""
    tracker = Tracker(ConeMechanics(make_part(PENTAGON), PALM), FrictionRange(0.0, 0.2))
    seg = VaryingOpening(tracker, (math.radians(40.0), 0.3), (math.radians(41.0), 0.1))
    rng = np.random.default_rng(7)
    for edge in rng.uniform(0.0, 1.0, 50):
        def pred(v, edge=edge):
            return v < edge

        def one_by_one(u):
            prev = u
            for s in seg.samples:
                if s > u and not pred(s):
                    lo, hi = prev, s
                    for _ in range(EXIT_HALVINGS):
                        mid = 0.5 * (lo + hi)
                        lo, hi = (mid, hi) if pred(mid) else (lo, mid)
                    return hi
                prev = s if s > u else prev
            return math.inf

        got = seg._first_false(pred, 0.0, lambda us, edge=edge: us < edge)
        assert got == one_by_one(0.0) and got >= edge
        assert (got - edge) * math.radians(1.0) < 0.1 * COINCIDENT_TOL / 10.0


@PROPERTY
@given(any_part, st.lists(st.floats(20.0, 160.0), min_size=1, max_size=12), st.sampled_from([(0.0, 0.2), (0.05, 0.1)]))
def test_regions_prepared_in_one_step_are_the_regions_of_each_opening(part, phis_deg, mus):
    """Tracker.prepare (many openings: configure_many, held_regions_many, configure_each, the
    jam rests of all in few steps) keeps exactly the Regions, jam rests included, that
    regions(phi) computes one opening at a time."""
    phis = [math.radians(p) for p in phis_deg]
    one, many = (Tracker(ConeMechanics(part, PALM), FrictionRange(*mus)) for _ in range(2))
    many.prepare(phis)
    for phi in phis:
        a, b = one.regions(phi), many.regions(phi)
        for name in ("lo", "hi", "ring", "ring_pos", "ring_psi", "jam_psi"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        for name in ("psi", "contacts", "contact_normals", "reach", "margin_coef", "lo", "hi"):
            np.testing.assert_array_equal(getattr(a.cfg, name), getattr(b.cfg, name))
        assert a.twins == b.twins and b.cfg is many.mech.configure(phi)
        assert "rests" in b.jam_tables          # prepared, not computed when first asked
        for direction in (1, -1):
            for gap in range(len(a.ring)):
                for x, y in zip(a.jams(direction, gap, one.mech), b.jams(direction, gap, many.mech)):
                    np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("palm", [LEFT, RIGHT])
@pytest.mark.parametrize("phi_deg", [95.889423, 90.0, 61.3, 24.585337])
def test_a_plan_files_rounded_poses_keep_their_palm_horizontal_for_the_push_rule(palm, phi_deg):
    """A plan file rounds its poses to 1e-6 deg, the tilt towards zero, so a palm the planner
    kept horizontal is read back a little above it; a change of opening from such a pose is
    still one that keeps that palm horizontal, so a closing palm's push applies to it as in the
    planning (a replay from the file once lost the push and missed a wedge)."""
    from palm_planner.plan_io import _rounded_pose
    tracker = Tracker(ConeMechanics(make_part([[0, 0], [12, 0], [12, 60], [0, 60]], units="mm"), 10.0),
                      FrictionRange(0.0, 0.2))

    def kept(phi: float) -> tuple[float, float]:
        return phi, half_span(phi) if palm == LEFT else -half_span(phi)

    for to_deg in (phi_deg - 10.0, phi_deg - 0.2):
        a, b = kept(math.radians(phi_deg)), kept(math.radians(to_deg))
        read_back = [tuple(math.radians(x) for x in _rounded_pose(*map(math.degrees, pose))) for pose in (a, b)]
        assert read_back != [a, b] or phi_deg == 90.0
        assert VaryingOpening(tracker, *read_back).pushed == palm
        assert VaryingOpening(tracker, b, a).pushed is None      # opening: no push
