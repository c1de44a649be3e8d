"""Plans the driver refuses up front, each with its reason; and the limits' clamp."""
import math
from types import SimpleNamespace as NS

import pytest
from hypothesis import given, strategies as st

from palm_driver.limits import DeviceLimits
from palm_driver.plan_check import PlanRejected, check_plan, step_waypoints

LIMITS = DeviceLimits()


def step(*poses_deg):
    return NS(waypoints_hinge=[math.radians(p) for p, _ in poses_deg],
              waypoints_tilt=[math.radians(b) for _, b in poses_deg])


GOOD = [step((90, 0), (90, 45)), step((90, 45), (60, 45), (60, -60))]


def check(steps, current=(90.0, 0.0)):
    check_plan(step_waypoints(steps), LIMITS, current, 1.0)


def test_a_good_plan_passes():
    check(GOOD)


@pytest.mark.parametrize("steps, words", [
    ([], "no steps"),
    ([NS(waypoints_hinge=[1.0, 1.0], waypoints_tilt=[0.0])], "2 hinge waypoints but 1 tilt"),
    ([NS(waypoints_hinge=[], waypoints_tilt=[])], "no waypoints"),
    ([NS(waypoints_hinge=[math.nan], waypoints_tilt=[0.0])], "not a finite number"),
    ([step((90, 0), (10, 0))], "outside the joint limits"),
    ([step((90, 0), (170, 0))], "outside the joint limits"),
    ([step((90, 0), (90, 46))], "left palm below horizontal"),
    ([step((90, 0), (90, -46))], "right palm below horizontal"),
    ([step((90, 0), (90, 45)), step((90, 40), (90, 0))], "not where step 0 ended"),
])
def test_bad_plans_are_rejected_with_the_reason(steps, words):
    with pytest.raises(PlanRejected, match=words):
        check(steps)


def test_a_plan_that_does_not_start_where_the_device_is_is_rejected():
    with pytest.raises(PlanRejected, match="the device is at"):
        check(GOOD, current=(60.0, 0.0))


def test_the_margin_allows_a_little_below_horizontal():
    check_plan(step_waypoints([step((90, 0), (90, 46))]), DeviceLimits(horizontal_margin_deg=1.5), (90, 0), 1.0)


@given(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))
def test_clamp_always_gives_a_valid_pose(phi, beta):
    assert LIMITS.pose_error(*LIMITS.clamp(phi, beta)) is None
