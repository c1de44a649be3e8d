"""Changes of opening (opening_changes.py): the legs jumped over are exactly those the tracker
would keep the state over, and a change is the same as tracking every leg of it."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from palm_planner.friction import FrictionRange
from palm_planner.geometry import make_part
from palm_planner.mechanics import LEFT, RIGHT, ConeMechanics, half_span
from palm_planner.opening_changes import OpeningChanges
from palm_planner.segments import SAMPLE_STEP
from palm_planner.tracking import Outcome, Tracker
from part_strategies import any_part, property_settings  # this folder is on sys.path (conftest.py)

PALM = 10.0
PROPERTY = property_settings(25)
PENTAGON = [[0, 30], [27, 0], [69, 16], [56, 61], [29, 77]]
TALL = [[0, 0], [12, 0], [12, 60], [0, 60]]    # mu_crit 0.2 standing: rolls within [0, 0.2]
frictions = st.sampled_from([FrictionRange(0.0, 0.2), FrictionRange(0.05, 0.2), FrictionRange(0.1, 0.1), FrictionRange(0.0, 0.6)])
openings = st.lists(st.floats(math.radians(20.0), math.radians(160.0)), min_size=1, max_size=12)


@PROPERTY
@given(any_part, frictions, openings)
def test_extreme_regions_are_the_regions_of_the_smallest_and_largest_friction_bit_for_bit(part, friction, phis):
    tracker = Tracker(ConeMechanics(part, PALM), friction)
    lo, hi, reach = tracker.extreme_regions(phis)
    for k, phi in enumerate(phis):
        reg = tracker.regions(phi)
        assert np.array_equal(lo[k], reg.lo[[0, -1]], equal_nan=True)
        assert np.array_equal(hi[k], reg.hi[[0, -1]], equal_nan=True)
        assert np.array_equal(reach[k], reg.cfg.reach)


@PROPERTY
@given(any_part, frictions, openings)
def test_push_tips_of_many_openings_are_those_of_one_opening_at_a_time_bit_for_bit(part, friction, phis):
    """Tracker.prepare's batch and push_tips_at (the grid of legs) against Regions.push alone."""
    batch, single = (Tracker(ConeMechanics(part, PALM), friction) for _ in range(2))
    batch.prepare(phis)
    anywhere = batch.push_tips_at(phis)
    for k, phi in enumerate(phis):
        one = single.regions(phi).push
        assert batch.regions(phi).push == one
        assert anywhere[k].tolist() == [any(levels) for levels in one]


def _poses(side: int, phi_a: float, phi_b: float):
    sign = 1.0 if side == LEFT else -1.0
    return (phi_a, sign * half_span(phi_a)), (phi_b, sign * half_span(phi_b))


@PROPERTY
@given(any_part, frictions, st.sampled_from([LEFT, RIGHT]))
@example(make_part(TALL, units="mm"), FrictionRange(0.0, 0.25), RIGHT)
def test_the_grid_of_legs_states_stay_over_is_the_trackers_stays_leg_by_leg(part, friction, side):
    tracker = Tracker(ConeMechanics(part, PALM), friction)
    changes = OpeningChanges(tracker, math.radians(60.0), math.radians(75.0))
    for up in (True, False):
        moving = changes._moving_legs(side, up)
        for k in range(changes.k0, changes.k1):
            a, b = k * SAMPLE_STEP, (k + 1) * SAMPLE_STEP
            for q in range(tracker.mech.n_states):
                stays = tracker.stays(q, *_poses(side, *((a, b) if up else (b, a))))
                assert stays == (k not in moving[q]), (q, k, up)


@PROPERTY
@given(any_part, frictions, st.floats(math.radians(20.0), math.radians(159.0)),
       st.floats(math.radians(0.01), math.radians(3.0)), st.sampled_from([1.0, -1.0]), st.sampled_from([LEFT, RIGHT]))
def test_a_state_the_tracker_says_stays_is_kept_by_the_general_event_loop(part, friction, phi, step, sense, side):
    tracker = Tracker(ConeMechanics(part, PALM), friction)
    a, b = _poses(side, phi, phi + sense * step)
    for q in range(tracker.mech.n_states):
        if tracker.stays(q, a, b):
            assert tracker._events(q, a, b) == Outcome(frozenset([q]))


def _leg_by_leg(tracker: Tracker, q: int, side: int, phi_from: float, phi_to: float,
                moving: set | None = None) -> Outcome:
    """The reference: every leg between the grid openings tracked by the general event loop,
    nothing jumped over; `moving` collects the legs (state, side, from, to) a state reached may
    leave (those `Tracker.stays` does not vouch for)."""
    lo, hi = sorted((phi_from, phi_to))
    inner = [k * SAMPLE_STEP for k in range(math.floor(lo / SAMPLE_STEP) + 1, math.ceil(hi / SAMPLE_STEP))]
    stops = [phi_from, *(inner if phi_to > phi_from else inner[::-1]), phi_to]
    current = {q}
    for a, b in zip(stops[:-1], stops[1:]):
        ends: set[int] = set()
        for s in current:
            poses = _poses(side, a, b)
            if moving is not None and not tracker.stays(s, *poses):
                moving.add((s, side, a, b))
            out = tracker._events(s, *poses)
            if out.failure:
                return out
            ends |= out.states
        current = ends
    return Outcome(frozenset(current))


CHANGES_DEG = [(90.0, 40.0), (40.0, 90.0), (30.0, 150.0), (150.0, 30.0), (70.3, 71.1), (71.1, 70.3), (22.0, 158.0)]


@pytest.mark.parametrize("outline", [PENTAGON, TALL], ids=["pentagon", "tall"])
@pytest.mark.parametrize("friction", [FrictionRange(0.0, 0.2), FrictionRange(0.05, 0.2), FrictionRange(0.1, 0.1)], ids=str)
@pytest.mark.parametrize("side", [LEFT, RIGHT])
def test_a_change_of_opening_is_every_leg_of_it_tracked(outline, friction, side):
    tracker = Tracker(ConeMechanics(make_part(outline, units="mm"), PALM), friction)
    changes = OpeningChanges(tracker, math.radians(20.0), math.radians(160.0))
    for phi_from, phi_to in (tuple(map(math.radians, c)) for c in CHANGES_DEG):
        for q in tracker.restable(_poses(side, phi_from, phi_from)[0]):
            one = OpeningChanges(tracker, math.radians(20.0), math.radians(160.0))
            moving: set = set()
            got, want = one.change(q, side, phi_from, phi_to), _leg_by_leg(tracker, q, side, phi_from, phi_to, moving)
            assert (got.failure is None) == (want.failure is None), (q, got, want)
            if want.failure is None:
                assert got.states == want.states, q
                assert set(one._legs) == moving, q      # exactly the legs that may move were tracked
            assert changes.change(q, side, phi_from, phi_to) == got    # the same with tails shared


@pytest.mark.parametrize("outline", [PENTAGON, TALL], ids=["pentagon", "tall"])
@pytest.mark.parametrize("side", [LEFT, RIGHT])
def test_changes_to_many_openings_in_one_sweep_are_each_change_tracked_leg_by_leg(outline, side):
    """The search asks for the changes from one opening to every library opening of a side at
    once (`changes_from`): each must be the change tracked on its own, leg by leg, from above
    and below, past grid openings and between two of them."""
    tracker = Tracker(ConeMechanics(make_part(outline, units="mm"), PALM), FrictionRange(0.0, 0.2))
    changes = OpeningChanges(tracker, math.radians(20.0), math.radians(160.0))
    targets = [math.radians(d) for d in (20.0, 21.3, 40.0, 69.9, 70.1, 70.2, 70.6, 88.0, 91.0, 120.0, 159.9, 160.0)]
    for phi_from in (math.radians(70.15), math.radians(90.0)):
        for q in tracker.restable(_poses(side, phi_from, phi_from)[0]):
            for phi_to, got in zip(targets, changes.changes_from(q, side, phi_from, targets)):
                want = _leg_by_leg(tracker, q, side, phi_from, phi_to)
                if want.failure:
                    assert isinstance(got, Outcome) and got.failure, (q, math.degrees(phi_to))
                else:
                    assert got == sum(1 << s for s in want.states), (q, math.degrees(phi_to))


@pytest.mark.parametrize("outline", [PENTAGON, TALL], ids=["pentagon", "tall"])
@pytest.mark.parametrize("side", [LEFT, RIGHT])
def test_a_change_with_a_band_of_openings_is_every_change_to_its_grid_openings_as_well(outline, side):
    """With a band per target (the openings a step's opening may be off to, by its margin),
    each answer is the union of the change to the target and the changes to every grid
    opening of its band, phi_from itself staying put, or a failure where one of them fails:
    bands on either side of phi_from, across it, and without a grid opening."""
    tracker = Tracker(ConeMechanics(make_part(outline, units="mm"), PALM), FrictionRange(0.0, 0.2))
    changes = OpeningChanges(tracker, math.radians(20.0), math.radians(160.0))
    cases = [(21.3, 20.0, 24.0), (40.0, 38.1, 41.9), (69.9, 69.8, 69.95), (88.0, 86.0, 91.0),
             (90.0, 89.6, 90.4), (120.0, 110.0, 130.0), (159.9, 158.0, 160.0)]
    targets = [math.radians(t) for t, _, _ in cases]
    bands = [(math.radians(lo), math.radians(hi)) for _, lo, hi in cases]
    widened = 0
    for phi_from in (math.radians(70.15), math.radians(90.0)):
        for q in tracker.restable(_poses(side, phi_from, phi_from)[0]):
            got_all = changes.changes_from(q, side, phi_from, targets, bands=bands)
            alone = changes.changes_from(q, side, phi_from, targets)
            widened += sum(a != b for a, b in zip(got_all, alone))
            for phi_to, (lo, hi), got in zip(targets, bands, got_all):
                ends = [phi_to] + [k * SAMPLE_STEP for k in range(math.ceil(lo / SAMPLE_STEP),
                                                                  math.floor(hi / SAMPLE_STEP) + 1)]
                outs = [Outcome(frozenset([q])) if abs(e - phi_from) < 1e-12
                        else _leg_by_leg(tracker, q, side, phi_from, e) for e in ends]
                where = (q, math.degrees(phi_from), math.degrees(phi_to))
                if any(o.failure for o in outs):
                    assert isinstance(got, Outcome) and got.failure, where
                else:
                    assert got == sum(1 << s for s in set().union(*(o.states for o in outs))), where
    assert widened      # some band's openings do take some state elsewhere than its target


TRAPEZOID = [[0, 0], [60, 0], [45, 25], [15, 25]]


def test_a_state_the_smallest_friction_holds_again_on_the_way_is_not_left_there():
    """The trapezoid's leaning 1:left at [0.1, 0.125], the right palm horizontal, closing from
    90 to 60 deg: it falls at 90 deg for the smaller friction, and the region of 0.1 holds it
    again from 75 deg. One segment took a fall there too, found a jam and failed, while the
    legs (each entered afresh) said {6, 7}: a sample where the smallest friction of the range
    holds the state is no exit. (One segment and the legs do not agree everywhere: the legs
    may end wedged where one segment does not, e.g. this trapezoid's 0:right opening from 30
    to 150 deg with its left palm horizontal at [0, 0.2], where the legs take falls at their
    ends, one segment a hair past each grid opening; the planner uses the legs, the stricter
    there.)"""
    tracker = Tracker(ConeMechanics(make_part(TRAPEZOID, units="mm"), PALM), FrictionRange(0.1, 0.125))
    changes = OpeningChanges(tracker, math.radians(20.0), math.radians(160.0))
    phi_from, phi_to = math.radians(90.0), math.radians(60.0)
    start, end = _poses(RIGHT, phi_from, phi_to)
    leaning = 1
    assert leaning in tracker.restable(start)
    assert tracker.track(leaning, [start, end]) == Outcome(frozenset({6, 7}))
    assert changes.change(leaning, RIGHT, phi_from, phi_to) == Outcome(frozenset({6, 7}))


def test_a_leaning_pentagon_is_moved_by_a_change_of_opening():
    """Not every change is the identity: a state held by friction alone may fall on the way
    (the case the jumps must not skip)."""
    tracker = Tracker(ConeMechanics(make_part(PENTAGON, name="pentagon", units="mm"), PALM), FrictionRange(0.0, 0.2))
    changes = OpeningChanges(tracker, math.radians(20.0), math.radians(160.0))
    phi_from, phi_to = math.radians(90.0), math.radians(40.0)
    moved = {q: changes.change(q, RIGHT, phi_from, phi_to) for q in tracker.restable(_poses(RIGHT, phi_from, phi_from)[0])}
    assert any(o.failure or o.states != {q} for q, o in moved.items())
    for q, out in moved.items():
        want = _leg_by_leg(tracker, q, RIGHT, phi_from, phi_to)
        assert out.states == want.states and (out.failure is None) == (want.failure is None)


def test_closing_the_cone_onto_the_pentagons_3_left_tips_it_to_2_left_from_mu_0_092():
    """The pentagon in 3:left, the left palm horizontal, the right palm closing from 90 deg: the
    part must slide outward along its palm, and from mu 0.092 at 90 deg (0.102 at 80) the
    push of the right palm tips it over the vertex it shares with edge 2 (friction.push_tips).
    In the simulator (docs/agreement.md) it went to 2:left at mu 0.1 and 0.2 in every change
    of opening from 90 deg down to 20-46 deg, where the model had kept it in 3:left."""
    mech = ConeMechanics(make_part(PENTAGON, name="pentagon", units="mm"), 0.3)
    q, two_left = 3, 2
    a, b = _poses(LEFT, math.radians(90.0), math.radians(80.0))
    for friction, expected in ((FrictionRange(0.0, 0.0), {q}), (FrictionRange(0.0, 0.05), {q}),
                               (FrictionRange(0.1, 0.2), {two_left})):
        tracker = Tracker(mech, friction)
        assert tracker.track(q, [a, b]) == Outcome(frozenset(expected)), friction
        assert tracker.stays(q, a, b) is (expected == {q})
        changes = OpeningChanges(tracker, math.radians(20.0), math.radians(160.0))
        assert changes.change(q, LEFT, a[0], b[0]) == Outcome(frozenset(expected))
    # over [0, 0.1] the part may stay or tip; tipped, it may also lean on the right palm, and
    # that state wedges as the cone closes on: the change must not be made from 3:left
    out = Tracker(mech, FrictionRange(0.0, 0.1)).track(q, [a, b])
    assert out.failure is not None and "wedged" in out.failure
    # opening the cone pushes nothing
    tracker = Tracker(mech, FrictionRange(0.1, 0.2))
    assert tracker.stays(q, b, a) and tracker.track(q, [b, a]) == Outcome(frozenset({q}))
