"""Pausing Python's cyclic garbage collector while the planner works.

The library build and the search allocate millions of small objects and keep hundreds of
thousands of them (the tracker's regions, falls and opening changes); each full collection
walks every one, which cost about a fifth of the planning time with friction. The planner
makes almost no reference cycles (an example without a plan: 744 cycle objects after 8 s),
so reference counting frees its garbage anyway. Pauses nest and may come from several
threads; the collector runs again as soon as no planning is going on.

When it does, everything the planning allocated is still in the youngest generation, so the
first collection after the pause would walk all of it (150-190 ms after the pentagon's friction
library, 200-335 ms per all-goals planning, collecting nothing). So the pause hands those
objects to the oldest generation first (`gc.freeze()` then `gc.unfreeze()`, two list splices):
they are walked only by the next full collection, which frees any cycle among them as usual.
"""
from __future__ import annotations

import gc
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_lock = threading.Lock()
_active = 0            # planning sections going on, in any thread
_paused_here = False   # whether the collector was on when the first of them started


@contextmanager
def collector_paused() -> Iterator[None]:
    """Run the body with the cyclic collector off (if it was on), then restore it."""
    global _active, _paused_here
    with _lock:
        if _active == 0:
            _paused_here = gc.isenabled()
            gc.disable()
        _active += 1
    try:
        yield
    finally:
        with _lock:
            _active -= 1
            if _active == 0 and _paused_here:
                gc.freeze()       # every tracked object to the permanent generation, and from
                gc.unfreeze()     # there to the oldest one: none left for a young collection
                gc.enable()
