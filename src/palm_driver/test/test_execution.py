"""The driver's state machine, ticked with a simulated clock and an ideal device (joints at the
setpoint), a lagging one, and none: steps complete after the dwell, the outcome says why a goal
ended, and nothing is sent once it has."""
from palm_driver.execution import ABORTED, CANCELED, SUCCEEDED, PlanExecution
from palm_driver.limits import DriverSettings

SETTINGS = DriverSettings(settle_dwell_s=0.5, arrive_timeout_s=2.0)
PLAN = [[(90.0, 0.0), (90.0, 45.0)], [(90.0, 45.0), (60.0, 45.0), (60.0, -60.0)]]
DT = 0.01


def run(ex, device=lambda sp, t: sp, limit_s=60.0):
    """Tick until the outcome; returns (setpoints, steps done, outcome)."""
    joints, setpoints, done, t = PLAN[0][0], [], [], 0.0
    while t < limit_s:
        tick = ex.tick(t, joints)
        if tick.setpoint is not None:
            setpoints.append(tick.setpoint)
            joints = device(tick.setpoint, t)
        if tick.step_done is not None:
            done.append(tick.step_done)
        if tick.outcome is not None:
            return setpoints, done, tick.outcome
        t += DT
    raise AssertionError("no outcome")


def test_an_ideal_device_executes_every_step():
    setpoints, done, outcome = run(PlanExecution(PLAN, SETTINGS))
    assert outcome.status == SUCCEEDED and outcome.steps_done == 2 and done == [0, 1]
    assert setpoints[-1] == PLAN[-1][-1]
    assert (90.0, 45.0) in setpoints and (60.0, 45.0) in setpoints


def test_a_device_that_does_not_arrive_aborts_after_the_timeout():
    stuck = lambda sp, t: (sp[0], min(sp[1], 44.0))   # noqa: E731  never reaches beta 45
    _, done, outcome = run(PlanExecution(PLAN, SETTINGS), stuck)
    assert outcome.status == ABORTED and "did not reach" in outcome.message and done == []


def test_a_device_that_does_not_follow_aborts_on_the_tracking_error():
    _, _, outcome = run(PlanExecution(PLAN, SETTINGS), lambda sp, t: PLAN[0][0])
    assert outcome.status == ABORTED and "tracking error" in outcome.message


def test_nothing_is_sent_after_cancel_or_abort():
    for end in (PlanExecution.cancel, lambda e: e.abort("e-stop")):
        ex = PlanExecution(PLAN, SETTINGS)
        assert ex.tick(0.0, PLAN[0][0]).setpoint is not None
        outcome = end(ex)
        assert outcome.status in (CANCELED, ABORTED)
        after = ex.tick(0.5, PLAN[0][0])
        assert after.setpoint is None and after.outcome == outcome


def test_the_dwell_is_waited_at_the_end_of_each_step():
    ex = PlanExecution([PLAN[0]], SETTINGS)
    t, joints = 0.0, PLAN[0][0]
    while True:
        tick = ex.tick(t, joints)
        assert tick.outcome is None or tick.step_done is not None
        if tick.step_done is not None:
            break
        joints = tick.setpoint
        t += DT
    # 45 deg at 0.8 of 30 deg/s and of 120 deg/s^2: 0.25 s up, 1.625 s cruise, 0.25 s down; then the dwell
    assert t >= 2.125 + 0.5 - 1e-9


def test_a_clock_jump_slows_the_motion_instead_of_skipping_ahead():
    ex = PlanExecution([PLAN[0]], SETTINGS)
    first = ex.tick(0.0, PLAN[0][0]).setpoint
    after_jump = ex.tick(5.0, first).setpoint     # e.g. a simulator reset settled the part meanwhile
    assert after_jump[1] - first[1] <= 0.5 * 96.0 * ex.max_tick_s ** 2 + 1e-9   # still accelerating from rest


def test_a_device_near_the_plans_first_pose_is_moved_there_within_the_speed_limits():
    """The plan may start up to start_tolerance_deg (1 deg) from where the device is: the first
    setpoints go from the device's pose to the plan's, none farther from the one before than
    the speed limits allow in a cycle, instead of one jump in the first cycle."""
    device = (89.2, 0.6)
    lim = SETTINGS.motion_limits
    setpoints = []
    ex = PlanExecution(PLAN, SETTINGS, start=device)
    joints, t = device, 0.0
    while len(setpoints) < 300:
        tick = ex.tick(t, joints)
        assert tick.outcome is None
        if tick.setpoint is not None:
            setpoints.append(tick.setpoint)
            joints = tick.setpoint
        t += DT
    for a, b in zip([device, *setpoints], setpoints):
        assert abs(b[0] - a[0]) <= lim.hinge_speed_deg_s * DT + 1e-9, (a, b)
        assert abs(b[1] - a[1]) <= lim.tilt_speed_deg_s * DT + 1e-9, (a, b)
    first = PLAN[0][0]                                   # passed through, within a cycle's motion
    assert min(max(abs(p[0] - first[0]), abs(p[1] - first[1])) for p in setpoints) <= lim.tilt_speed_deg_s * DT
    _, done, outcome = run(PlanExecution(PLAN, SETTINGS, start=device))
    assert outcome.status == SUCCEEDED and done == [0, 1]
