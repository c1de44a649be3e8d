"""gc_pause: the cyclic collector is off while any planning section runs (nested, from
several threads) and back as it was once the last one ends."""
from __future__ import annotations

import gc
import threading

from palm_planner.gc_pause import collector_paused


def test_nested_pauses_restore_the_collector_after_the_outermost():
    assert gc.isenabled()
    with collector_paused():
        assert not gc.isenabled()
        with collector_paused():
            assert not gc.isenabled()
        assert not gc.isenabled()
    assert gc.isenabled()


def test_a_collector_that_was_off_stays_off():
    gc.disable()
    try:
        with collector_paused():
            assert not gc.isenabled()
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_the_collector_comes_back_when_the_last_thread_is_done_even_after_an_error():
    inside, release = threading.Barrier(3), threading.Event()

    def planning(fail: bool) -> None:
        try:
            with collector_paused():
                inside.wait()
                release.wait()
                if fail:
                    raise RuntimeError("bad request")
        except RuntimeError:
            pass

    threads = [threading.Thread(target=planning, args=(f,)) for f in (True, False)]
    for t in threads:
        t.start()
    inside.wait()
    assert not gc.isenabled()
    release.set()
    for t in threads:
        t.join()
    assert gc.isenabled()
