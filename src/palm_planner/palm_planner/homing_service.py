"""What the planner node does, without ROS: a PlanHoming request in, a reply out, with the
motion library (the expensive part of planning) cached per part and settings.

Thread-safe: the node answers requests on several executor threads at once.
"""
from __future__ import annotations

import json
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from typing import Any, cast

from palm_planner.background import BackgroundBuild, BuildLimit, BuildsBusy
from palm_planner.config import PlannerSettings
from palm_planner.errors import PalmInputError
from palm_planner.geometry import Part
from palm_planner.mechanics import State
from palm_planner.plan_io import plan_document
from palm_planner.planning import Planner, build_description
from palm_planner.ros_convert import (MessageTypes, friction_from_request, part_from_request,
                                      state_from_msg, step_msgs)

# palm_interfaces/srv/PlanHoming.Response STATUS_* constants
PLANNED, NO_PLAN, BAD_REQUEST, FAILED = 0, 1, 2, 3


@dataclass(frozen=True)
class Reply:
    """A PlanHoming response's fields."""

    status: int
    message: str
    steps: list[Any] = field(default_factory=list)
    plan_json: str = ""

    @property
    def success(self) -> bool:
        return self.status == PLANNED

    def fill(self, response: Any) -> Any:
        response.success = self.success
        response.status = self.status
        response.message = self.message
        response.steps = list(self.steps)
        response.plan_json = self.plan_json
        return response


class PlannerCache:
    """The `size` most recently used Planners (each holds its part's motion library) by part and
    settings, each built on a thread of its own (BackgroundBuild): a request waits for its
    Planner only as long as its time budget allows, the build goes on, and requests that need a
    Planner being built wait for that build instead of starting another. A build that failed is
    forgotten, so the next request tries again.

    At most `max_builds` builds run at once (`builds`, a BuildLimit), evicted ones included, and
    so do the Planners' own builds of the library of every distinct map: a request that needs
    another one gets BuildsBusy and nothing is started."""

    def __init__(self, size: int, max_builds: int = 2):
        for name, value in (("cache_size", size), ("max_builds", max_builds)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise PalmInputError(f"{name} must be a positive integer, got {value!r}")
        self.size = size
        self._lock = threading.Lock()
        self._entries: OrderedDict[tuple, BackgroundBuild[Planner]] = OrderedDict()
        self.builds = BuildLimit(max_builds)

    @staticmethod
    def key(part: Part, settings: PlannerSettings) -> tuple:
        return (part.name, part.units, part.vertices.tobytes(), part.com_given,
                part.center_of_mass.tobytes(), settings)

    def get(self, part: Part, settings: PlannerSettings, timeout: float | None = None) -> tuple[Planner | None, bool]:
        """(the Planner, or None while it is still being built after `timeout` seconds; whether
        it was built before this call). BuildsBusy when it would be one build too many."""
        key = self.key(part, settings)
        with self._lock:
            build = self._entries.get(key)
            if build is not None and build.failed:
                build = None
            cached = build is not None and build.done
            if build is None:
                build = self._entries[key] = self.builds.start(lambda: Planner(part, settings, self.builds),
                                                               "planner-build", build_description(part, settings))
                while len(self._entries) > self.size:
                    self._entries.popitem(last=False)
            self._entries.move_to_end(key)
        if not build.wait(timeout):
            return None, False
        if build.failed:
            with self._lock:
                if self._entries.get(key) is build:
                    del self._entries[key]
        return build.result(), cached

    def __len__(self) -> int:
        return len(self._entries)


@dataclass
class _InFlight:
    """A request being answered, for equal requests that arrive meanwhile."""

    done: threading.Event = field(default_factory=threading.Event)
    reply: Reply | None = None
    error: BaseException | None = None


class HomingService:
    """Answers PlanHoming requests with the node's settings; a request may set the friction.

    Bounded per request: at most `max_vertices` outline points and `max_states` initial states
    (larger requests are refused before any work), and `settings.search_time_budget` seconds
    for building the motion library and searching together (answered "timed out ..."). A
    library build that overruns goes on in the background and stays cached for the next
    request; at most `max_builds` run at once (a request needing one more is answered "busy").

    A request equal to one still being answered waits for that answer instead of planning again:
    clients send a request again when its response seems lost (Fast DDS drops a response sent
    before the client's response reader is discovered), and a friction plan takes seconds."""

    def __init__(self, settings: PlannerSettings, cache_size: int = 8, max_vertices: int = 64,
                 max_states: int = 128, max_builds: int = 2):
        for name, value in (("max_vertices", max_vertices), ("max_states", max_states)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise PalmInputError(f"{name} must be a positive integer, got {value!r}")
        self.settings = settings
        self.cache = PlannerCache(cache_size, max_builds)
        self.max_vertices = max_vertices
        self.max_states = max_states
        self._in_flight: dict[str, _InFlight] = {}
        self._in_flight_lock = threading.Lock()
        self._searching: dict[int, int] = {}        # id(planner) -> requests searching with it
        self._searching_lock = threading.Lock()

    def handle(self, req: Any, types: MessageTypes) -> Reply:
        """A reply for every request: bad ones get BAD_REQUEST and the reason in one line. Equal
        requests at the same time share one answer (a message's repr names all its fields)."""
        key = repr(req)
        with self._in_flight_lock:
            shared = self._in_flight.get(key)
            owner = shared is None
            if shared is None:
                shared = self._in_flight[key] = _InFlight()
        if not owner:
            shared.done.wait()
            if shared.error is not None:
                raise shared.error
            return cast(Reply, shared.reply)     # (the owner set its reply, or else its error)
        try:
            shared.reply = self._answer(req, types)
            return shared.reply
        except BaseException as e:
            shared.error = e
            raise
        finally:
            with self._in_flight_lock:
                del self._in_flight[key]
            shared.done.set()

    def _done_searching(self, planner: Planner) -> None:
        """The last request searching with a planner has it forget what tracking kept for the
        searches (Planner.forget; it stays cached); while another still searches with it, the
        memos stay for that one. The freeing (75-120 ms for the pentagon at [0, 0.2]) is done
        outside the lock every request takes: one that starts meanwhile with the same planner
        only finds fewer memos, which are pure."""
        with self._searching_lock:
            left = self._searching.pop(id(planner)) - 1
            if left:
                self._searching[id(planner)] = left
        if not left:
            planner.forget()

    def _answer(self, req: Any, types: MessageTypes) -> Reply:
        try:
            if len(req.vertices) > self.max_vertices:
                raise PalmInputError(f"request: {len(req.vertices)} vertices, more than the "
                                     f"{self.max_vertices} this planner accepts (max_vertices)")
            if len(req.initial) > self.max_states:
                raise PalmInputError(f"request: {len(req.initial)} initial states, more than the "
                                     f"{self.max_states} this planner accepts (max_states)")
            part = part_from_request(req)
            goal = state_from_msg(part, req.goal, "goal")
            initial = [state_from_msg(part, s, f"initial[{k}]") for k, s in enumerate(req.initial)]
            friction = friction_from_request(req, self.settings.friction)
        except PalmInputError as e:
            return Reply(BAD_REQUEST, str(e))
        started = time.monotonic()
        budget = self.settings.search_time_budget
        goal_name = State.from_index(goal, part.edge_count)
        try:
            planner, cached = self.cache.get(part, replace(self.settings, friction=friction), budget)
        except BuildsBusy as e:
            return Reply(FAILED, f"{e}: no plan to {goal_name} searched (ask again when one is done)")
        built = time.monotonic()
        if planner is None:
            return Reply(FAILED, f"timed out before searching for a plan to {goal_name}: motion library still "
                                  f"being built after {built - started:.2f} s, time budget {budget:g} s per request "
                                  "(ask again: the build goes on and is kept)")
        library = "cached" if cached else f"built in {built - started:.2f} s"
        if built - started >= budget:
            return Reply(FAILED, f"timed out before searching for a plan to {goal_name}: motion library "
                                  f"{library}, time budget {budget:g} s per request (ask again: it is cached)")
        with self._searching_lock:
            self._searching[id(planner)] = self._searching.get(id(planner), 0) + 1
        try:
            plan = planner.plan(goal, initial or None, budget - (built - started))
        except PalmInputError as e:
            return Reply(BAD_REQUEST, f"request: {e}")
        finally:
            self._done_searching(planner)
        doc = plan_document(plan)
        elapsed = time.monotonic() - started
        timing = f"motion library {library}, search {time.monotonic() - built:.3f} s"
        if plan.steps is None and elapsed >= budget:
            return Reply(NO_PLAN, f"timed out after {elapsed:.2f} s (time budget {budget:g} s per request) "
                                  f"without a plan to {goal_name}: {plan.reason} ({timing})", plan_json=json.dumps(doc))
        if plan.steps is None:
            return Reply(NO_PLAN, f"no plan to {goal_name}: {plan.reason} ({timing})", plan_json=json.dumps(doc))
        steps = step_msgs(part, doc["steps"], types)
        return Reply(PLANNED, f"{len(steps)} steps to {goal_name} for friction "
                              f"{friction.mu_min:g}-{friction.mu_max:g} ({timing})", steps, json.dumps(doc))
