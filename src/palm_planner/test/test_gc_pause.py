"""gc_pause: the cyclic collector is off while any planning section runs (nested, from
several threads) and back as it was once the last one ends; what the section allocated is then
in the oldest generation (no young collection walks it), and cycles among it are still freed."""
from __future__ import annotations

import gc
import threading
import weakref
from pathlib import Path

from palm_planner.gc_pause import collector_paused
from palm_planner.part_io import load_part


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


class _Node:
    def __init__(self) -> None:
        self.other: _Node | None = None


def test_what_a_pause_allocated_goes_to_the_oldest_generation_and_cycles_are_still_freed():
    with collector_paused():
        kept = [_Node() for _ in range(1000)]
        a, b = _Node(), _Node()
        a.other, b.other = b, a                    # a cycle, garbage once the names go
    assert not any(o is kept[0] for o in gc.get_objects(generation=0))
    assert any(o is kept[0] for o in gc.get_objects(generation=2))
    gone = weakref.ref(a)
    del a, b
    gc.collect()
    assert gone() is None


def test_a_planner_let_go_is_freed_by_reference_counting_alone():
    """What the collector's pause relies on: the planner makes no reference cycles, so what it
    keeps goes as soon as it does. Its segments kept a reference back to their tracker: every
    tracker, with all its regions and falls, was a cycle that only a full collection frees,
    and the pause all but never brought one (a loop planning parts with friction grew by
    150-200 MB per part, until the machine killed it)."""
    from pathlib import Path

    from palm_planner.config import load_planner_settings
    from palm_planner.part_io import load_part
    from palm_planner.planning import Planner

    root = Path(__file__).resolve().parents[3]
    planner = Planner(load_part(root / "config" / "parts" / "trapezoid.yaml"),
                      load_planner_settings(root / "config", mu_max=0.05))
    planner.plan_goals(planner.goal_states)
    wide = planner.library.full["cw"][0]
    planner.library.tilt_map(wide.direction, wide.phi)
    assert planner.tracker._segments       # (segments were made and kept)
    kept = [weakref.ref(x) for x in (planner.tracker, planner.library, next(iter(planner.tracker._segments.values())))]
    gc.disable()
    try:
        del planner
        assert [ref() for ref in kept] == [None] * len(kept)
    finally:
        gc.enable()


def _trapezoid_planner(mu_max: float):
    from palm_planner.config import load_planner_settings
    from palm_planner.planning import Planner

    root = Path(__file__).resolve().parents[3]
    return Planner(load_part(root / "config" / "parts" / "trapezoid.yaml"),
                   load_planner_settings(root / "config", mu_max=mu_max))


def _memos(planner) -> list[int]:
    t = planner.tracker
    return [len(t._regions_at), len(t._falls), len(t._pivots), len(t._segments)]


def test_a_planner_forgets_its_memos_and_plans_as_before():
    """The tracker's memos serve one build or one search; a planner in the node's cache held
    them all (the trapezoid's at [0, 0.2]: 120 of its 136 MB). Planner.forget drops them (its
    fallback planners' too), and the plans stay the same."""
    from palm_planner.plan_io import plan_document

    planner = _trapezoid_planner(0.2)          # (two of its goals planned by friction cells)
    plans = [plan_document(p) for p in planner.plan_goals(planner.goal_states)]
    kept = [b.result() for b in planner._background.values()]
    assert kept and min(_memos(planner)) > 0 and all(min(_memos(p)) > 0 for p in kept)
    planner.forget()
    assert _memos(planner) == [0, 0, 0, 0] and all(_memos(p) == [0, 0, 0, 0] for p in kept)
    assert [plan_document(p) for p in planner.plan_goals(planner.goal_states)] == plans


def test_the_planner_node_s_cache_keeps_no_memos_after_a_request():
    from types import SimpleNamespace as NS

    from palm_planner.config import load_planner_settings
    from palm_planner.homing_service import PLANNED, HomingService
    from palm_planner.ros_convert import MessageTypes, homing_request

    root = Path(__file__).resolve().parents[3]
    service = HomingService(load_planner_settings(root / "config", mu_max=0.05))
    part = load_part(root / "config" / "parts" / "pentagon.yaml")
    types = MessageTypes(state=NS, step=NS, point=NS, request=NS)
    reply = service.handle(homing_request(part, 2, None, (0.0, 0.05), types), types)
    assert reply.status == PLANNED
    (build,) = service.cache._entries.values()
    assert _memos(build.result()) == [0, 0, 0, 0]
