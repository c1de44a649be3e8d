"""Planner bounds per request (issue 6 item 5) in the node's ROS-free core: too many vertices or
initial states are refused before any work; a request whose motion library is still being built
when its time budget runs out is answered "timed out ..." then, and the build goes on into the
cache."""
from __future__ import annotations

import json
import math
import threading
import time
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np
import pytest

from palm_planner.config import load_planner_settings
from palm_planner.errors import PalmInputError
from palm_planner.geometry import make_part
from palm_planner import homing_service
from palm_planner.homing_service import BAD_REQUEST, FAILED, NO_PLAN, PLANNED, HomingService
from palm_planner.motions import CCW
from palm_planner.part_io import load_part
from palm_planner.ros_convert import MessageTypes, homing_request, part_from_request
from part_strategies import WEDGED_AT_START  # this folder is on sys.path (conftest.py)

ROOT = Path(__file__).resolve().parents[3]
PENTAGON = load_part(ROOT / "config" / "parts" / "pentagon.yaml")
TYPES = MessageTypes(state=NS, step=NS, point=NS, request=NS)
FRICTIONLESS = load_planner_settings(ROOT / "config", 0.0, 0.0)


def _request(part=PENTAGON, goal=9, initial=None):
    return homing_request(part, goal, initial, (0.0, 0.0), TYPES)


def test_vertices_up_to_the_bound_are_planned_more_are_refused_before_any_work():
    service = HomingService(FRICTIONLESS, max_vertices=5)
    assert service.handle(_request(), TYPES).status == PLANNED
    hexagon = make_part(np.array([[math.cos(a), math.sin(a)] for a in np.arange(6) * math.pi / 3]) * 0.03,
                        name="hexagon", units="m")
    reply = service.handle(_request(hexagon, 0), TYPES)
    assert reply.status == BAD_REQUEST and not reply.success
    assert reply.message == "request: 6 vertices, more than the 5 this planner accepts (max_vertices)"
    assert len(service.cache) == 1                      # the hexagon's library was never built


def test_initial_states_beyond_the_bound_are_refused():
    service = HomingService(FRICTIONLESS, max_states=2)
    resting = service.handle(_request(), TYPES)
    assert resting.status == PLANNED
    req = _request()
    req.initial = [NS(edge=0, palm=0, normal=0.0, kind=0)] * 3
    reply = service.handle(req, TYPES)
    assert reply.status == BAD_REQUEST
    assert reply.message == "request: 3 initial states, more than the 2 this planner accepts (max_states)"


def _slow_builds(monkeypatch) -> threading.Event:
    """Planner builds in homing_service wait for the returned event (then build for real)."""
    release = threading.Event()
    real = homing_service.Planner

    def slow(part, settings, builds=None):
        release.wait(30.0)
        return real(part, settings, builds)

    monkeypatch.setattr(homing_service, "Planner", slow)
    return release


def test_a_request_whose_motion_library_is_still_being_built_is_answered_within_its_budget(monkeypatch):
    """The build goes on in the background: the request is answered "timed out" at its budget,
    and once the build is done the same request is planned from the cache."""
    release = _slow_builds(monkeypatch)
    service = HomingService(replace(FRICTIONLESS, search_time_budget=0.2))
    started = time.monotonic()
    reply = service.handle(_request(), TYPES)
    assert time.monotonic() - started < 2.0
    assert reply.status == FAILED and not reply.success and reply.plan_json == "" and reply.steps == []
    assert reply.message.startswith("timed out before searching for a plan to 4:right: motion library still being "
                                    "built after 0.2"), reply.message
    assert "time budget 0.2 s per request" in reply.message and "\n" not in reply.message
    release.set()
    deadline = time.monotonic() + 30.0
    while reply.status == FAILED and time.monotonic() < deadline:   # answered while the build ends
        reply = service.handle(_request(), TYPES)
    assert reply.status == PLANNED, reply.message
    again = service.handle(_request(), TYPES)
    assert again.status == PLANNED and "motion library cached" in again.message, again.message
    assert len(service.cache) == 1


def test_a_motion_library_ready_only_as_the_budget_runs_out_leaves_no_time_to_search(monkeypatch):
    service = HomingService(replace(FRICTIONLESS, search_time_budget=0.3))
    planner = homing_service.Planner(PENTAGON, FRICTIONLESS)
    monkeypatch.setattr(service.cache, "get", lambda part, settings, timeout: (time.sleep(0.35), (planner, False))[1])
    reply = service.handle(_request(), TYPES)
    assert reply.status == FAILED
    assert reply.message.startswith("timed out before searching for a plan to 4:right: motion library built in 0.3"), \
        reply.message


def test_a_failed_build_is_raised_to_every_waiter_and_forgotten(monkeypatch):
    calls = []

    def broken(part, settings, builds=None):
        calls.append(part.name)
        raise RuntimeError("a planner bug")

    monkeypatch.setattr(homing_service, "Planner", broken)
    cache = homing_service.PlannerCache(2)
    for _ in range(2):
        with pytest.raises(RuntimeError, match="a planner bug"):
            cache.get(PENTAGON, FRICTIONLESS, timeout=10.0)
    assert calls == ["pentagon", "pentagon"]          # built again, not the error kept
    assert len(cache) <= 1


def test_a_cached_planner_forgets_its_memos_when_the_last_request_searching_with_it_ends(monkeypatch):
    """(Planner.forget: what tracking kept for the searches goes; a search still going keeps it.)"""
    service = HomingService(FRICTIONLESS)
    planner = homing_service.Planner(PENTAGON, FRICTIONLESS)
    monkeypatch.setattr(service.cache, "get", lambda part, settings, timeout: (planner, True))
    searching, release, forgotten = threading.Barrier(3), threading.Event(), []
    real_plan = planner.plan

    def slow_plan(*args):
        if threading.current_thread() is not threading.main_thread():
            searching.wait(10.0)
            release.wait(10.0)
        return real_plan(*args)

    monkeypatch.setattr(planner, "plan", slow_plan)
    monkeypatch.setattr(planner, "forget", lambda: forgotten.append(threading.current_thread().name))
    replies = {}

    def ask(name: str, goal: int) -> None:
        replies[name] = service.handle(_request(goal=goal), TYPES)

    threads = [threading.Thread(target=ask, args=(f"request-{g}", g), name=f"request-{g}") for g in (4, 9)]
    for t in threads:
        t.start()
    searching.wait(10.0)                  # both are searching with the planner
    release.set()
    for t in threads:
        t.join(30.0)
    assert sorted(r.status for r in replies.values()) == [PLANNED, PLANNED]
    assert len(forgotten) == 1            # once, by whichever ended last
    assert service.handle(_request(), TYPES).status == PLANNED and len(forgotten) == 2


def test_requests_for_a_planner_being_built_wait_for_that_build(monkeypatch):
    release = _slow_builds(monkeypatch)
    cache = homing_service.PlannerCache(2)
    assert cache.get(PENTAGON, FRICTIONLESS, timeout=0.05) == (None, False)
    assert cache.get(PENTAGON, FRICTIONLESS, timeout=0.05) == (None, False)
    release.set()
    first, cached = cache.get(PENTAGON, FRICTIONLESS, timeout=30.0)
    assert first is not None and not cached and len(cache) == 1
    assert cache.get(PENTAGON, FRICTIONLESS) == (first, True)


@pytest.mark.parametrize("bound", [0, -1, 2.5, True])
def test_bounds_must_be_positive_integers(bound):
    with pytest.raises(PalmInputError, match="must be a positive integer"):
        HomingService(FRICTIONLESS, max_vertices=bound)
    with pytest.raises(PalmInputError, match="must be a positive integer"):
        HomingService(FRICTIONLESS, max_states=bound)


def test_equal_requests_at_the_same_time_share_one_answer(monkeypatch):
    """A client that sends again (its response lost) does not make the planner plan twice."""
    import threading
    import time

    service = HomingService(FRICTIONLESS)
    answered, release = [], threading.Event()
    real = service._answer

    def slow(req, types):
        answered.append(req.goal.edge)
        release.wait(10.0)
        return real(req, types)

    monkeypatch.setattr(service, "_answer", slow)
    requests = [_request(goal=9), _request(goal=9), _request(goal=9), _request(goal=2)]
    replies: list = [None] * len(requests)

    def ask(k: int) -> None:
        replies[k] = service.handle(requests[k], TYPES)

    threads = [threading.Thread(target=ask, args=(k,)) for k in range(len(requests))]
    for t in threads:
        t.start()
    deadline = time.monotonic() + 10.0
    while len(answered) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.2)                      # time for a third answer to begin, were there one
    release.set()
    for t in threads:
        t.join(10.0)
    assert sorted(answered) == [2, 4]    # one answer per distinct request (goal 9 is 4:right)
    assert replies[0] is replies[1] is replies[2] and replies[0].status == PLANNED
    assert replies[3].status == PLANNED and replies[3] is not replies[0]
    assert service.handle(_request(goal=9), TYPES).status == PLANNED and answered.count(4) == 2   # answered anew later


def _hexagon():
    return make_part(np.array([[math.cos(a), math.sin(a)] for a in np.arange(6) * math.pi / 3]) * 0.03,
                     name="hexagon", units="m")


def test_no_more_than_max_builds_libraries_are_built_at_once(monkeypatch):
    """A request that needs one build too many is answered "busy" at once and starts nothing; a
    request for a library being built still waits for that build; once a build ends, the
    refused request is planned."""
    release = _slow_builds(monkeypatch)
    service = HomingService(replace(FRICTIONLESS, search_time_budget=0.1), max_builds=1)
    first = service.handle(_request(), TYPES)
    assert first.status == FAILED and first.message.startswith("timed out"), first.message
    started = time.monotonic()
    busy = service.handle(_request(_hexagon(), 0), TYPES)
    assert time.monotonic() - started < 0.1                 # not waiting for anything
    assert busy.status == FAILED and busy.steps == [] and busy.plan_json == ""
    assert busy.message == ("busy: 1 motion library is being built (pentagon, 5 vertices, friction 0-0), "
                            "at most 1 at once (max_builds): no plan to 0:left searched (ask again when one is done)")
    assert len(service.cache) == 1                          # the hexagon's build was not started
    assert service.handle(_request(), TYPES).message.startswith("timed out")   # the same build, not busy
    release.set()
    deadline = time.monotonic() + 30.0
    reply = busy
    while reply.status != PLANNED and time.monotonic() < deadline:
        reply = service.handle(_request(_hexagon(), 0), TYPES)
        time.sleep(0.05)
    assert reply.status == PLANNED, reply.message


def test_a_build_evicted_from_the_cache_still_counts_until_it_ends(monkeypatch):
    release = _slow_builds(monkeypatch)
    cache = homing_service.PlannerCache(1, max_builds=2)
    assert cache.get(PENTAGON, FRICTIONLESS, timeout=0.01) == (None, False)
    assert cache.get(_hexagon(), FRICTIONLESS, timeout=0.01) == (None, False)    # evicts the pentagon's
    assert len(cache) == 1
    with pytest.raises(homing_service.BuildsBusy, match="2 motion libraries are being built"):
        cache.get(PENTAGON, replace(FRICTIONLESS, friction=replace(FRICTIONLESS.friction, mu_max=0.1)), timeout=0.01)
    release.set()
    planner, cached = cache.get(_hexagon(), FRICTIONLESS, timeout=30.0)
    assert planner is not None and not cached
    deadline = time.monotonic() + 30.0
    while cache.builds.running and time.monotonic() < deadline:
        time.sleep(0.05)
    assert cache.get(PENTAGON, FRICTIONLESS, timeout=30.0)[0] is not None   # room again


@pytest.mark.parametrize("bound", [0, -1, 2.5, True])
def test_max_builds_must_be_a_positive_integer(bound):
    with pytest.raises(PalmInputError, match="max_builds must be a positive integer"):
        HomingService(FRICTIONLESS, max_builds=bound)


def test_the_library_of_every_distinct_map_counts_against_max_builds(monkeypatch):
    """A goal the margin leaves without a plan needs the Planner's own build of every distinct
    map: while max_builds others run it is answered "busy" (NO_PLAN, its reason naming them),
    nothing is started, and asked again once they have ended it is planned."""
    release = threading.Event()
    real = homing_service.Planner

    def slow_hexagon(part, settings, builds=None):
        if part.name == "hexagon":
            release.wait(30.0)
        return real(part, settings, builds)

    monkeypatch.setattr(homing_service, "Planner", slow_hexagon)
    wide = replace(FRICTIONLESS, min_margin=math.radians(20.0), search_time_budget=5.0)   # no goal planned under it
    service = HomingService(wide, max_builds=1)
    # the pentagon's library, cached (as a request's part: in metres)
    planner, _ = service.cache.get(part_from_request(_request()), wide, timeout=30.0)
    assert planner is not None and service.cache.builds.running == 0
    held = service.handle(_request(_hexagon(), 0), TYPES)
    assert held.status == FAILED and held.message.startswith("timed out"), held.message
    reply = service.handle(_request(), TYPES)
    assert reply.status == NO_PLAN and not reply.success, reply.message
    assert ("no homing sequence under the smallest margin reaches this goal, and the library of every distinct map "
            "was not started (busy: 1 motion library is being built (hexagon, 6 vertices, friction 0-0), at most 1 "
            "at once (max_builds); ask again when one is done)") in reply.message, reply.message
    assert "complete" not in planner._background and service.cache.builds.running == 1
    release.set()
    deadline = time.monotonic() + 30.0
    while service.cache.builds.running and time.monotonic() < deadline:
        time.sleep(0.05)
    again = service.handle(_request(), TYPES)
    assert again.status == PLANNED, again.message
    assert json.loads(again.plan_json)["model"]["min_phi_margin_deg"] == 0.0


def test_a_planner_without_a_build_limit_builds_every_distinct_map_unbounded():
    """The command line's Planner has no limit: its fallback build always starts."""
    from palm_planner.background import BackgroundBuild, BuildLimit
    from palm_planner.planning import Planner

    wide = replace(FRICTIONLESS, min_margin=math.radians(20.0))
    assert Planner(PENTAGON, wide).plan(9).steps is not None
    limit, release = BuildLimit(1), threading.Event()
    other = limit.start(lambda: release.wait(30.0), "other", "something else")
    limited = Planner(PENTAGON, wide, limit)
    plan = limited.plan(9)
    assert plan.steps is None and "busy: 1 motion library is being built (something else)" in plan.reason
    release.set()
    other.wait(30.0)
    assert limited.plan(9).steps is not None and isinstance(limited._background["complete"], BackgroundBuild)


def test_a_part_no_plan_can_start_from_is_answered_at_once_and_a_known_start_is_planned():
    """With friction, a part from whose unknown initial state neither half tilt is allowed (each
    may leave some state wedged) is cached with its half tilts only and answered NO_PLAN with
    that reason; a known initial state a half tilt is allowed from is planned, by a planner with
    the full tilts built for it."""
    part = make_part(np.array(WEDGED_AT_START), name="wedged", units="mm")
    settings = load_planner_settings(ROOT / "config", 0.0, 0.2)
    narrow = replace(settings.limits, phi_min=math.radians(80.0), phi_max=math.radians(100.0))   # a small library
    service = HomingService(replace(settings, limits=narrow, min_margin=0.0), max_builds=1)
    unknown = service.handle(homing_request(part, 0, None, (0.0, 0.2), TYPES), TYPES)
    assert unknown.status == NO_PLAN, unknown.message
    assert "every plan starts with a half tilt from the start pose, and neither is allowed" in unknown.message
    planner, cached = service.cache.get(part_from_request(homing_request(part, 0, None, (0.0, 0.2), TYPES)),
                                        replace(settings, limits=narrow, min_margin=0.0), timeout=30.0)
    assert cached and planner.library.full_deferred and service.cache.builds.running == 0
    known = service.handle(homing_request(part, 5, [0], (0.0, 0.2), TYPES), TYPES)
    assert known.status == PLANNED and json.loads(known.plan_json)["steps"], known.message
    assert planner._background["full"].result().library.full[CCW]       # planned with the full tilts
