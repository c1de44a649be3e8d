import math

import numpy as np
import pytest

from palm_planner.geometry import make_part
from palm_sim.config import DeviceParams
from palm_sim.observer import observe
from palm_sim.placement import place
from palm_sim.world import PalmWorld


def test_pose_conventions(rectangle):
    w = PalmWorld(rectangle, 0.0)
    w.reset(90, 45, (0.0, 1.0), 0.0)
    assert w.elevations == pytest.approx((0.0, 90.0))
    d, n = w.palm_frame("left")
    assert d == pytest.approx([-1.0, 0.0]) and n == pytest.approx([0.0, 1.0])
    w.reset(90, -45, (0.0, 1.0), 0.0)
    assert w.elevations == pytest.approx((90.0, 0.0))
    w.reset(60, 10, (0.0, 1.0), 0.0)
    assert w.pose == pytest.approx((60.0, 10.0))
    assert w.elevations == pytest.approx((50.0, 70.0))
    with pytest.raises(ValueError):
        w.reset(90, 46, (0.0, 1.0), 0.0)


def test_palms_move_by_velocity_within_the_joint_limits(rectangle):
    device = DeviceParams(hinge_speed_deg_s=10.0, tilt_speed_deg_s=20.0,
                          hinge_accel_deg_s2=40.0, tilt_accel_deg_s2=120.0)
    w = PalmWorld(rectangle, 0.0, device)
    place(w, 0, "left", 90, 0)
    t0 = w.time
    fractions = w._profile(np.array([-20.0, 30.0]))
    assert fractions.sum() == pytest.approx(1.0)
    assert w.move_to(70, 30)
    # the hinge sets the pace: 2 s of travel at 10 deg/s plus 0.25 s lost accelerating at 40 deg/s^2
    assert w.time - t0 == pytest.approx(2.25, abs=2 * w.dt)
    assert w.pose == pytest.approx((70.0, 30.0), abs=1e-9)
    speed = np.abs(np.diff(np.concatenate([[0.0], np.cumsum(fractions)]))) / w.dt
    assert 20.0 * speed.max() <= 10.0 + 1e-9
    assert 20.0 * np.abs(np.diff(speed)).max() / w.dt <= 40.0 + 1e-6
    w.drive_toward(80, 30, 0.5)       # streamed setpoint, speed limited
    assert w.pose == pytest.approx((75.0, 30.0), abs=1e-6)


def test_center_of_mass_given_off_the_centroid_is_the_body_centre_of_gravity():
    part = make_part([[0, 0], [40, 0], [40, 20], [0, 20]], center_of_mass=[10, 8], units="mm")
    w = PalmWorld(part, 0.0)
    w.reset(90, 0, (0.1, 0.2), math.radians(30))
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    expected = np.array([0.1, 0.2]) + np.array([[c, -s], [s, c]]) @ part.com_m
    assert w.com_world() == pytest.approx(expected)


@pytest.mark.parametrize("beta,palm", [(45, "left"), (-45, "right")])
def test_stable_state_on_a_horizontal_palm_stays_for_two_seconds(rectangle, pentagon, l_bracket, beta, palm):
    for part in (rectangle, pentagon, l_bracket):
        for edge in part.stable_edges:
            w = PalmWorld(part, 0.0)
            place(w, edge, palm, 90, beta)
            start = np.array(w.part_pose)
            w.step(round(2.0 / w.dt))
            assert observe(w).key == (edge, palm)
            moved = np.array(w.part_pose) - start
            assert np.linalg.norm(moved[:2]) < 0.01 * w.unit      # sinks into the slop at most
            assert abs(moved[2]) < math.radians(0.05)
