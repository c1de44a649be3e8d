"""The setpoint path: never beyond the joint speed and acceleration limits, exactly at each
waypoint at the end of its segment, on the straight line between waypoints, time increasing."""
import math

from hypothesis import example, given, settings, strategies as st

from palm_driver.limits import DeviceLimits
from palm_driver.trajectory import sample, trajectory

LIMITS = DeviceLimits()
RATE = 100.0

pose = st.tuples(st.floats(20.0, 160.0), st.floats(-80.0, 80.0))
paths = st.lists(pose, min_size=1, max_size=4)
limits = st.builds(DeviceLimits, hinge_speed_deg_s=st.floats(5, 90), tilt_speed_deg_s=st.floats(5, 90),
                   hinge_accel_deg_s2=st.floats(20, 400), tilt_accel_deg_s2=st.floats(20, 400))


@settings(max_examples=200, deadline=None)
@given(paths, limits)
def test_profile_within_limits_and_ends_at_the_waypoint(points, lim):
    traj = trajectory(points, lim)
    samples = sample(traj, RATE)
    times = [t for t, _ in samples]
    assert all(b > a for a, b in zip(times, times[1:]))
    assert samples[-1][1] == tuple(points[-1])
    # starts where the path does (a first move shorter than MIN_MOVE_DEG is made at once)
    assert max(abs(a - b) for a, b in zip(samples[0][1], points[0])) <= 1e-9 or traj.duration == 0.0
    dt = 1.0 / RATE
    regular = [p for t, p in samples[:-1]]   # the last sample may come sooner than dt
    for j, speed, accel in ((0, lim.hinge_speed_deg_s, lim.hinge_accel_deg_s2), (1, lim.tilt_speed_deg_s, lim.tilt_accel_deg_s2)):
        v = [(b[j] - a[j]) / dt for a, b in zip(regular, regular[1:])]
        assert all(abs(x) <= speed * (1 + 1e-9) + 1e-9 for x in v)
        a = [(y - x) / dt for x, y in zip(v, v[1:])]
        assert all(abs(x) <= accel * (1 + 1e-6) + 1e-6 for x in a)


@settings(max_examples=100, deadline=None)
@given(paths)
@example([(20.0, 0.0), (21.0, 0.0), (21.0, 3.151815074151209e-300)])   # a waypoint 1e-300 deg from the last (CI)
def test_each_waypoint_is_reached_exactly_and_the_path_is_the_straight_line(points):
    traj = trajectory(points, LIMITS)
    for seg, start in zip(traj.segments, traj.starts):
        assert traj.at(start + seg.duration) == seg.end or math.isclose(seg.duration, 0.0)
        mid = seg.at(seg.duration / 3)
        # on the line from start to end: cross product zero
        d = (seg.end[0] - seg.start[0], seg.end[1] - seg.start[1])
        m = (mid[0] - seg.start[0], mid[1] - seg.start[1])
        assert abs(d[0] * m[1] - d[1] * m[0]) <= 1e-6 * (1 + abs(d[0]) + abs(d[1])) ** 2


def test_a_long_move_cruises_at_the_speed_limit():
    traj = trajectory([(90.0, 0.0), (90.0, 45.0)], LIMITS)
    # 45 deg at 30 deg/s with 120 deg/s^2: 0.25 s to accelerate, 1.25 s cruise, 0.25 s to stop
    assert math.isclose(traj.duration, 1.75)
    (t0, p0), (t1, p1) = (0.8, traj.at(0.8)), (0.9, traj.at(0.9))
    assert math.isclose((p1[1] - p0[1]) / (t1 - t0), 30.0)


def test_the_slower_joint_sets_the_pace():
    lim = DeviceLimits(hinge_speed_deg_s=10.0, tilt_speed_deg_s=30.0)
    traj = trajectory([(90.0, 0.0), (110.0, -20.0)], lim)
    assert traj.duration > 20.0 / 10.0
