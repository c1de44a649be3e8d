"""Frictionless maps as array operations (tiltmaps.py, ConeMechanics.configure_many) and the
frictionless motion library built from them (motions.py): the batched configuration is the
per-opening one bit for bit, the array maps are the tracker's (with and without a fall lag,
where they are set-valued), the fast sampling configuration agrees up to rounding, and the
library holds every map a fine scan finds and every map the grid-and-bisection library (the
general path) finds."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, example, given
from hypothesis import strategies as st

from palm_planner.config import load_planner_settings
from palm_planner.friction import FrictionRange
from palm_planner.geometry import make_part
from palm_planner.mechanics import PIVOT_TIE_ROUNDING, ConeMechanics, half_span, pivot_gap
from palm_planner.motions import CCW, CW, MotionLibrary
from palm_planner.part_io import load_part
from palm_planner.tiltmaps import ABSENT, FAIL, _once_each, fast_configurations, tilt_codes
from palm_planner.tracking import Tracker
from part_strategies import any_part, property_settings  # this folder is on sys.path (conftest.py)
from pathlib import Path

CONFIG = Path(__file__).resolve().parents[3] / "config"
PROPERTY = property_settings(50)
# palm lengths: one that never matters and short ones (contacts leave the palm at small openings)
PALMS = st.sampled_from([10.0, 0.0713, 0.0471])
LAGS = st.sampled_from([0.0, math.radians(3.0), math.radians(12.0)])    # fall lags (rad)
LAG = math.radians(12.0)              # planner.yaml's fall_time_s at device.yaml's tilt speed
openings = st.lists(st.floats(20.0, 160.0), min_size=1, max_size=12).map(
    lambda xs: np.radians(np.array(xs + [90.0])))


class _GeneralZeroFriction(FrictionRange):
    """Zero friction through the general code paths (the grid-and-bisection library)."""

    @property
    def frictionless(self) -> bool:
        return False


@PROPERTY
@given(any_part, openings, st.data())
def test_configure_many_is_configure_bit_for_bit(part, phis, data):
    mech = ConeMechanics(part, 10.0)
    many = mech.configure_many(phis, chunk_elements=64)       # several chunks
    # some states only, in any order (Tracker.held_at and reach_at ask about one)
    states = data.draw(st.lists(st.integers(0, mech.n_states - 1), min_size=1, max_size=3))
    few = mech.configure_many(phis, chunk_elements=64, states=states)
    for k, phi in enumerate(phis):
        one = mech.configure(float(phi))
        for name in ("psi", "contacts", "contact_normals", "reach", "margin_coef", "lo", "hi"):
            assert np.array_equal(getattr(one, name), getattr(many, name)[k], equal_nan=True), name
            assert np.array_equal(getattr(one, name)[states], getattr(few, name)[k], equal_nan=True), name


def _tracker_map(tracker: Tracker, phi: float, beta_a: float, beta_b: float) -> dict:
    a, b = (phi, beta_a), (phi, beta_b)
    out = {}
    for q in tracker.restable(a):
        o = tracker.track(q, [a, b])
        out[q] = FAIL if o.failure else o.states
    return out


def _decoded(code: int, n: int, sets: list) -> int | frozenset:
    """A map code as `_tracker_map` has it: FAIL, or the end states."""
    return FAIL if code == FAIL else frozenset([code]) if code < n else sets[code - n]


# a regular 14-gon (as `make PROPERTY_SCALE=10 property-long` drew it): at 90 deg state 4 leaves
# its region where its two pivots tie exactly, and the two paths' roundings picked other senses
# until exact ties took both
REGULAR_14_GON = [[9.0096886790241921, 4.3388373911755815], [6.2348980185873355, 7.8183148246802983],
                  [2.2252093395631443, 9.7492791218182369], [-2.2252093395631434, 9.7492791218182369],
                  [-6.2348980185873346, 7.8183148246802991], [-9.0096886790241903, 4.3388373911755824],
                  [-10.0, 1.2246467991473533e-15], [-9.0096886790241921, -4.3388373911755798],
                  [-6.2348980185873373, -7.8183148246802965], [-2.2252093395631460, -9.7492791218182369],
                  [2.2252093395631425, -9.7492791218182369], [6.2348980185873337, -7.8183148246802991],
                  [9.0096886790241903, -4.3388373911755833], [10.0, -2.4492935982947065e-15]]


@PROPERTY
@given(any_part, openings, PALMS)
@example(make_part(REGULAR_14_GON, units="mm"), np.radians(np.array([20.0, 90.0])), 10.0)
def test_array_maps_are_the_trackers_maps(part, phis, palm):
    """Full tilts both ways, and tilts from beta = 0 (the half tilts' start). Where a state's
    two pivots tie exactly both take both senses: the tracker's and the arrays' arithmetic
    differ in the last bit, so neither may pick one."""
    _check_array_maps(part, phis, palm, 0.0)


@PROPERTY
@given(any_part, openings, PALMS, st.sampled_from([math.radians(3.0), math.radians(12.0)]))
def test_array_maps_with_a_fall_lag_are_the_trackers_set_valued_maps(part, phis, palm, lag):
    _check_array_maps(part, phis, palm, lag)


@PROPERTY
@given(any_part, openings, PALMS, st.sampled_from([0.0, LAG]), st.sampled_from([math.radians(3.0), math.radians(30.0)]))
def test_array_maps_with_a_pivot_tie_are_the_trackers_set_valued_maps(part, phis, palm, lag, tie):
    _check_array_maps(part, phis, palm, lag, tie)


def _check_array_maps(part, phis, palm, lag: float, tie: float = 0.0) -> None:
    mech = ConeMechanics(part, palm)
    tracker = Tracker(mech, FrictionRange(0.0, 0.0), lag, tie)
    cfg = mech.configure_many(phis)
    h = 0.5 * (math.pi - phis)
    sets: list = []
    for up, start in ((False, h), (True, -h), (False, 0 * h), (True, 0 * h)):
        codes = tilt_codes(mech, cfg, up, start, lag=lag, sets=sets, tie=tie)
        for k, phi in enumerate(phis):
            want = _tracker_map(tracker, float(phi), float(start[k]), half_span(phi) if up else -half_span(phi))
            got = {q: _decoded(int(c), mech.n_states, sets) for q, c in enumerate(codes[k]) if c != ABSENT}
            assert got == want, (math.degrees(phi), up)
            if lag == 0 and tie == 0 and not np.any(pivot_gap(cfg.margin_coef[k]) < PIVOT_TIE_ROUNDING):
                assert all(c < mech.n_states for c in codes[k])


def test_a_fall_lag_makes_the_trapezoids_147_5_degree_tilt_set_valued():
    """The trapezoid's cw tilt at 147.5 deg from 3:left (test_tracking: the simulated part meets
    3:right, which holds only later in the tilt): 2:right alone without a lag, 2:right or
    3:right with planner.yaml's, in the array maps as in the tracker."""
    part = load_part(CONFIG / "parts" / "trapezoid.yaml")
    mech = ConeMechanics(part, 0.3)
    m = part.edge_count
    phis = np.radians([147.5])
    cfg = mech.configure_many(phis)
    h = 0.5 * (math.pi - phis)
    sets: list = []
    assert tilt_codes(mech, cfg, False, h)[0, 3] == m + 2
    code = int(tilt_codes(mech, cfg, False, h, lag=LAG, sets=sets)[0, 3])
    assert _decoded(code, mech.n_states, sets) == {m + 2, m + 3}


def test_a_pivot_tie_makes_the_pentagons_139_7_degree_tilt_set_valued():
    """The pentagon's cw tilt at 139.74 deg from 4:left, step 3 of the demo's plan to 2:left: the
    part leaves 4:left 0.5 deg before the tilt ends, its two pivots 1.2 deg from a tie
    (pivot_gap). The model without a tie band says 4:right; in CI (2026-12-21) the simulated part,
    driven by the driver node, fell the other way, to 0:right. With a band of 3 deg both."""
    part = load_part(CONFIG / "parts" / "pentagon.yaml")
    mech = ConeMechanics(part, 0.3)
    m = part.edge_count
    phis = np.radians([139.74375])
    cfg = mech.configure_many(phis)
    assert math.degrees(pivot_gap(cfg.margin_coef[0, 4])) == pytest.approx(1.22, abs=0.01)
    h = 0.5 * (math.pi - phis)
    tie = math.radians(3.0)
    sets: list = []
    assert _decoded(int(tilt_codes(mech, cfg, False, h, lag=LAG, sets=sets)[0, 4]), mech.n_states, sets) == {m + 4}
    code = int(tilt_codes(mech, cfg, False, h, lag=LAG, sets=sets, tie=tie)[0, 4])
    assert _decoded(code, mech.n_states, sets) == {m + 0, m + 4}


@PROPERTY
@given(any_part, st.lists(st.floats(20.0, 160.0), min_size=1, max_size=12), PALMS, LAGS)
def test_fast_configurations_agree_up_to_rounding(part, phis_deg, palm, lag):
    """At random openings (no edge flush on a palm, where the two may pick different support
    vertices of the same flush rest), the same regions up to rounding and the same maps."""
    phis = np.radians(np.array(phis_deg))
    mech = ConeMechanics(part, palm)
    assume(not any(any(mech.twins(float(phi))) for phi in phis))
    exact, fast = mech.configure_many(phis), fast_configurations(mech, phis)
    for name in ("psi", "reach", "margin_coef", "lo", "hi"):
        a, b = getattr(exact, name), getattr(fast, name)
        assert np.array_equal(np.isnan(a), np.isnan(b)) and np.array_equal(np.isinf(a), np.isinf(b)), name
        ok = np.isfinite(a)
        assert np.allclose(a[ok], b[ok], rtol=0, atol=1e-9), name
    h = 0.5 * (math.pi - phis)
    for up, start in ((False, h), (True, -h)):
        sets: list = []
        assert np.array_equal(tilt_codes(mech, exact, up, start, lag=lag, sets=sets),
                              tilt_codes(mech, fast, up, start, lag=lag, sets=sets))


# ---------------------------------------------------------------- the library

def _library(name: str, general: bool = False, palm: float | None = None, lag: float = 0.0) -> MotionLibrary:
    settings_ = load_planner_settings(CONFIG, mu_max=0.0)
    friction = _GeneralZeroFriction(0.0, 0.0) if general else FrictionRange(0.0, 0.0)
    mech = ConeMechanics(load_part(CONFIG / "parts" / f"{name}.yaml"), palm or settings_.limits.palm_length)
    return MotionLibrary(Tracker(mech, friction, lag), settings_.limits, settings_.resolution)


PART_NAMES = ["pentagon", "trapezoid", "l_bracket", "rectangle", "square", "right_triangle"]


@pytest.mark.parametrize("lag", [0.0, LAG])
@pytest.mark.parametrize("name", PART_NAMES)
def test_library_motions_are_the_trackers_maps_and_tile_the_range(name, lag):
    lib = _library(name, lag=lag)
    for d in (CW, CCW):
        motions = lib.full[d]
        # the motions' intervals and the unresolved ones (narrower than the resolution) tile the range
        tiles = sorted([(mo.phi_lo, mo.phi_hi, mo) for mo in motions] + [(a, b, None) for a, b in lib.unresolved[d]],
                       key=lambda t: t[0])
        assert tiles[0][0] == lib.limits.phi_min and tiles[-1][1] == lib.limits.phi_max
        for (_, a_hi, a), (b_lo, _, b) in zip(tiles, tiles[1:]):
            assert a_hi == b_lo
            if a is not None and b is not None:
                assert a.transitions != b.transitions
        for a, b in lib.unresolved[d]:
            assert b - a < lib.resolution
        for mo in motions:
            assert mo.phi_lo <= mo.phi <= mo.phi_hi
            assert mo.transitions == lib.tilt_map(d, mo.phi), (d, math.degrees(mo.phi))
    for mo in lib.half:
        assert mo.transitions == lib.half_map(mo.direction, mo.phi)


@pytest.mark.parametrize("lag", [0.0, LAG])
@pytest.mark.parametrize("name", ["pentagon", "trapezoid", "right_triangle", "l_bracket"])
def test_library_has_every_map_of_a_fine_scan(name, lag):
    """Maps on a 0.01 degree scan (exact numbers): each one that holds at two neighbouring
    scan points (over at least 0.01 degrees) is in the library, and each scan point's map is
    that of the motion covering it, except within the location tolerance of a cut and inside
    the unresolved intervals (two changes closer than the resolution: no motion there)."""
    lib = _library(name, lag=lag)
    lo, hi = lib.limits.phi_min, lib.limits.phi_max
    scan = np.linspace(lo, hi, int(round(math.degrees(hi - lo) / 0.01)) + 1)
    tol = math.radians(0.05) / 2
    for d in (CW, CCW):
        codes = lib._codes(d, scan, exact=True)
        maps = {tuple(m_.transitions.items()): m_ for m_ in lib.full[d]}
        motion_codes = [lib._codes(d, np.array([m_.phi]), exact=True)[0] for m_ in lib.full[d]]

        def unresolved(phi: float) -> bool:
            return any(a - tol <= phi <= b + tol for a, b in lib.unresolved[d])

        for k in range(len(scan) - 1):
            if np.array_equal(codes[k], codes[k + 1]) and not unresolved(scan[k]):
                assert any(np.array_equal(codes[k], c) for c in motion_codes), (d, math.degrees(scan[k]))
        for k, phi in enumerate(scan):
            if unresolved(phi):
                continue
            covering = [i for i, m_ in enumerate(lib.full[d]) if m_.phi_lo - tol <= phi <= m_.phi_hi + tol]
            assert any(np.array_equal(codes[k], motion_codes[i]) for i in covering), (d, math.degrees(phi))
        assert maps


@pytest.mark.parametrize("lag", [0.0, LAG])
@pytest.mark.parametrize("name", ["pentagon", "trapezoid", "rectangle"])
def test_library_has_every_map_of_the_grid_and_bisection_library(name, lag):
    new, old = _library(name, lag=lag), _library(name, general=True, lag=lag)
    for d in (CW, CCW):
        have = [m_.transitions for m_ in new.full[d]]
        for m_ in old.full[d]:
            assert m_.transitions in have, (d, math.degrees(m_.phi))
    for a, b in zip(new.half, old.half):
        assert a.transitions == b.transitions
        assert abs(a.phi_lo - b.phi_lo) <= new.resolution and abs(a.phi_hi - b.phi_hi) <= new.resolution


@pytest.mark.parametrize("general", [False, True], ids=["arrays", "grid-and-bisection"])
def test_a_minimum_margin_leaves_out_the_narrow_motions_only(general):
    """With min_margin every full motion keeps at least that margin; the motions, the
    unresolved intervals and the narrow ones left out tile the range, and the motions kept
    are those of the library without a minimum."""
    base = _library("pentagon", general=general)
    lib = MotionLibrary(base.tracker, base.limits, base.resolution, min_margin=math.radians(0.5))
    assert any(lib.narrow.values()) and not any(base.narrow.values())
    for d in (CW, CCW):
        assert all(mo.margin >= lib.min_margin for mo in lib.full[d])
        assert [mo.transitions for mo in lib.full[d]] == [
            mo.transitions for mo in base.full[d] if mo.margin >= lib.min_margin]
        tiles = sorted([(mo.phi_lo, mo.phi_hi) for mo in lib.full[d]] + lib.unresolved[d] + lib.narrow[d])
        assert tiles[0][0] == lib.limits.phi_min and tiles[-1][1] == lib.limits.phi_max
        assert all(a_hi == b_lo for (_, a_hi), (b_lo, _) in zip(tiles, tiles[1:]))


def test_library_with_contacts_leaving_short_palms():
    """Short palms: some tilts are not allowed from some states (FAIL), and the library says so
    exactly as the tracker does."""
    lib = _library("pentagon", palm=0.0713)
    fails = 0
    for d in (CW, CCW):
        for mo in lib.full[d]:
            assert mo.transitions == lib.tilt_map(d, mo.phi)
            fails += sum(o.failure is not None for o in mo.transitions.values())
    assert fails


@property_settings(6)
@given(any_part)
def test_library_has_every_map_of_the_grid_and_bisection_library_on_random_parts(part):
    settings_ = load_planner_settings(CONFIG, mu_max=0.0)
    libs = [MotionLibrary(Tracker(ConeMechanics(part, settings_.limits.palm_length), friction),
                          settings_.limits, settings_.resolution)
            for friction in (FrictionRange(0.0, 0.0), _GeneralZeroFriction(0.0, 0.0))]
    new, old = libs
    for d in (CW, CCW):
        have = [m_.transitions for m_ in new.full[d]]
        for m_ in old.full[d]:
            # (an old interval narrower than the new bisection's last bracket may be missed; so
            # may one the new library finds narrower than the resolution, unresolved: the old
            # library locates each cut only to half the resolution, so its interval may be up
            # to one resolution wider than the new one and still kept)
            width = m_.phi_hi - m_.phi_lo
            unresolved = width < 2.0 * new.resolution and any(
                a < m_.phi_hi and m_.phi_lo < b for a, b in new.unresolved[d])
            assert m_.transitions in have or width < new._sample_step() / 4 or unresolved, (d, math.degrees(m_.phi))
        for m_ in new.full[d]:
            assert m_.transitions == new.tilt_map(d, m_.phi)


@given(st.lists(st.tuples(st.integers(0, 30), st.integers(0, 9)), max_size=60))
def test_a_frontier_keeps_each_chain_and_state_once_in_chain_order(pairs):
    """_once_each: the distinct (chain, state) pairs of a frontier sorted by chain, still
    sorted by chain (chain_sets relies on it)."""
    pairs.sort(key=lambda p: p[0])
    chain = np.array([c for c, _ in pairs], dtype=np.int64)
    state = np.array([s for _, s in pairs], dtype=np.int64)
    out_chain, out_state = _once_each(chain, state, 10)
    got = list(zip(out_chain.tolist(), out_state.tolist()))
    assert sorted(got) == sorted(set(pairs))
    assert len(got) == len(set(got))
    assert out_chain.tolist() == sorted(out_chain.tolist())
