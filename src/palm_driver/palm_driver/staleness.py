"""How long the device has been silent, judged only over time this process was awake to hear it.

A joint-state watchdog that reads the wall clock after its own process was descheduled (a busy
machine, a long garbage collection) would see the device silent for the whole pause, although
the device's messages are waiting unread in the queue: it would abort a plan for its own stall.
This watch, checked every check_period_s, counts a pause between two checks longer than
stall_factor periods as time it did not listen, and gives the queued messages one more period.
"""
from __future__ import annotations


class SilenceWatch:
    def __init__(self, timeout_s: float, check_period_s: float, stall_factor: float = 4.0):
        self.timeout_s = timeout_s
        self.check_period_s = check_period_s
        self.stall_s = stall_factor * check_period_s
        self.last_heard: float | None = None
        self._last_check: float | None = None

    def heard(self, now: float) -> None:
        self.last_heard = now

    def silent_for(self, now: float) -> float:
        """Seconds since the device was last heard (inf if never), not counting this process's
        own stalls."""
        if self.last_heard is None:
            return float("inf")
        return now - self.last_heard

    def check(self, now: float) -> float | None:
        """Called every check_period_s: the silence when it exceeds timeout_s, else None."""
        stalled = self._last_check is not None and now - self._last_check > self.stall_s
        self._last_check = now
        if self.last_heard is None:
            return None
        if stalled:
            self.last_heard = max(self.last_heard, now - self.check_period_s)
            return None
        age = now - self.last_heard
        return age if age > self.timeout_s else None
