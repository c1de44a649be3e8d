"""The joint-state silence watch: stale after the timeout when the checks run on time; a pause of
the checking process itself is not read as the device's silence."""
from palm_driver.staleness import SilenceWatch


def run_checks(watch: SilenceWatch, start: float, end: float, period: float = 0.05) -> list[tuple[float, float]]:
    """(time, silence) of every check from start to end that reports the device stale."""
    out, t = [], start
    while t <= end + 1e-12:
        age = watch.check(t)
        if age is not None:
            out.append((round(t, 6), age))
        t += period
    return out


def test_silence_beyond_the_timeout_is_reported_on_the_first_check_after_it():
    w = SilenceWatch(1.0, 0.05)
    w.heard(0.0)
    stale = run_checks(w, 0.0, 1.5)
    assert stale and 0.999 < stale[0][0] <= 1.051 and stale[0][1] > 1.0


def test_regular_messages_are_never_stale():
    w = SilenceWatch(1.0, 0.05)
    t = 0.0
    while t < 5.0:
        w.heard(t)
        assert w.check(t + 0.01) is None
        t += 0.05


def test_a_stall_of_the_checker_is_not_the_devices_silence():
    w = SilenceWatch(1.0, 0.05)
    w.heard(0.0)
    assert run_checks(w, 0.0, 0.5) == []
    # the process sleeps 2 s; the first check after the pause finds the last message 2.5 s old
    assert w.check(2.5) is None
    w.heard(2.52)                      # the queued joint state is read right after
    assert run_checks(w, 2.55, 3.3) == []


def test_a_device_still_silent_after_the_stall_is_reported_one_timeout_later():
    w = SilenceWatch(1.0, 0.05)
    w.heard(0.0)
    run_checks(w, 0.0, 0.5)
    assert w.check(2.5) is None
    stale = run_checks(w, 2.55, 4.0)
    assert stale and 3.4 < stale[0][0] <= 3.5 + 1e-9


def test_never_heard_is_infinitely_silent_but_not_reported_by_check():
    w = SilenceWatch(1.0, 0.05)
    assert w.silent_for(3.0) == float("inf") and w.check(3.0) is None
