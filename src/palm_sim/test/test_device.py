"""The simulated device behind the simulator node: setpoints clamped into the valid poses, the
palms moving along the straight line to the setpoint within the speed limits, and resets that
report the settled state."""
import math

from palm_sim.config import DeviceParams, SimParams
from palm_sim.device import SimDevice


def device(part):
    return SimDevice(part, 0.0, DeviceParams(), SimParams())


def test_setpoints_outside_the_valid_poses_are_clamped(pentagon):
    d = device(pentagon)
    assert d.set_target(90.0, 30.0) and d.target == (90.0, 30.0)
    assert not d.set_target(90.0, 60.0) and d.target == (90.0, 45.0)
    assert not d.set_target(5.0, 0.0) and d.target == (20.0, 0.0)
    assert not d.set_target(math.nan, 0.0) and d.target == (20.0, 0.0)


def test_the_palms_move_along_the_straight_line_within_the_speed_limit(pentagon):
    d = device(pentagon)
    d.reset(False, 1, 1, 0)
    d.set_target(120.0, -20.0)        # from (90, 0): phi +30, beta -20
    previous = d.world.pose
    for _ in range(20):               # 0.2 s: 6 deg of phi at 30 deg/s, not there yet
        d.advance()
        phi, beta = d.world.pose
        assert abs((phi - 90.0) * -20.0 - beta * 30.0) < 1e-6 * 30.0 * 20.0   # on the line
        assert abs(phi - previous[0]) <= 30.0 * 0.01 + 1e-9
        previous = (phi, beta)
    assert math.isclose(d.world.pose[0], 96.0, abs_tol=1e-6)


def test_reset_places_the_part_and_reports_the_settled_state(pentagon):
    d = device(pentagon)
    seen = d.reset(False, 1, 1, 0)
    assert (seen.kind, seen.key) == ("state", (1, "right"))
    assert max(abs(a - b) for a, b in zip(d.world.pose, (90.0, 0.0))) < 1e-9
    d.advance()
    assert d.observation().key == (1, "right")   # settled already: no 'moving' after a reset
