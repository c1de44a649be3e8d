"""Hypothesis strategies for random parts, shared by the planner's property tests, and parts
several test modules use."""
from __future__ import annotations

import math
import os

import numpy as np
from hypothesis import HealthCheck, assume, settings
from hypothesis import strategies as st

from palm_planner.errors import PalmInputError
from palm_planner.geometry import Part, convex_hull, make_part


def _property_scale() -> int:
    value = os.environ.get("PROPERTY_SCALE", "1")
    if not value.isdigit() or int(value) < 1:
        raise ValueError(f"PROPERTY_SCALE must be a positive integer, got {value!r}")
    return int(value)


# PROPERTY_SCALE=N gives the model's property tests N times their examples (`make
# property-long`): runs of 2500 examples found flaws of the friction model that 60 did not
PROPERTY_SCALE = _property_scale()


def property_settings(max_examples: int) -> settings:
    """Settings of a property test of the model: `max_examples` times PROPERTY_SCALE, no
    deadline; derandomized or not as the hypothesis profile says (conftest.py)."""
    return settings(max_examples=max_examples * PROPERTY_SCALE, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


# a near-square quadrilateral, mm (bench/plan_bench.py's random_outline(4, 7000), rounded): at
# [0, 0.2] each half tilt from the start pose may leave some initial state wedged on two vertices
WEDGED_AT_START = [[40.48, -1.11], [-12.57, 39.43], [-37.06, -15.53], [-8.83, -37.96]]


def polar(angles, radii):
    return np.c_[radii * np.cos(angles), radii * np.sin(angles)]


@st.composite
def convex_parts(draw) -> Part:
    """Hull of points on a noisy circle, 20-80 mm across."""
    n = draw(st.integers(3, 12))
    angles = np.sort(np.array(draw(st.lists(st.floats(0.0, 2 * math.pi, exclude_max=True),
                                            min_size=n, max_size=n, unique=True))))
    noise = np.array(draw(st.lists(st.floats(0.8, 1.2), min_size=n, max_size=n)))
    scale = draw(st.floats(10.0, 40.0))          # radius, mm
    try:
        return make_part(convex_hull(polar(angles, scale * noise), 1e-9), units="mm")
    except PalmInputError:
        assume(False)


@st.composite
def star_parts(draw) -> Part:
    """Star-shaped (generally non-convex) outline; the com is the outline's area centroid."""
    n = draw(st.integers(4, 14))
    gaps = np.array(draw(st.lists(st.floats(1.0, 1.9), min_size=n, max_size=n)))
    angles = draw(st.floats(0.0, 2 * math.pi)) + np.cumsum(gaps) / gaps.sum() * 2 * math.pi
    radii = np.array(draw(st.lists(st.floats(0.3, 1.0), min_size=n, max_size=n)))
    scale = draw(st.floats(10.0, 40.0))
    try:
        return make_part(polar(angles, scale * radii), units="mm")
    except PalmInputError:
        assume(False)


any_part = st.one_of(convex_parts(), star_parts())
