"""Fuzz of the PlanHoming request handling through its ROS-free core (homing_service, ros_convert):
random requests, mostly a frictionless pentagon's with fields broken (NaN, inf, huge or empty
vertices, goals and initial states off the part, friction out of range), always get a reply:
BAD_REQUEST with one "request: ..." line, or a plan / no plan that reads back as a plan file.
Messages are stand-ins (SimpleNamespace) with the fields' ROS ranges (uint32 edge, uint8 palm)."""
from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace as NS

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from palm_planner.config import load_planner_settings
from palm_planner.errors import PalmInputError
from palm_planner.friction import FrictionRange
from palm_planner.homing_service import BAD_REQUEST, FAILED, NO_PLAN, PLANNED, HomingService
from palm_planner.part_io import load_part
from palm_planner.plan_io import plan_from_document
from palm_planner.ros_convert import MessageTypes, homing_request

ROOT = Path(__file__).resolve().parents[3]
PENTAGON = load_part(ROOT / "config" / "parts" / "pentagon.yaml")
TYPES = MessageTypes(state=NS, step=NS, point=NS, request=NS)
# frictionless (a new part's library takes a fraction of a second) with a short search
SERVICE = HomingService(replace(load_planner_settings(ROOT / "config", 0.0, 0.0), search_time_budget=2.0))


def _mostly(good, bad, tenths: int = 7):
    return st.integers(0, 9).flatmap(lambda k: good if k < tenths else bad)


_special = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 1.7e308, 5e-324, 1e-12, 0.0, -0.0])
_coordinate = st.one_of(_special, st.floats(allow_nan=True, allow_infinity=True), st.floats(-0.1, 0.1))
_point = st.builds(lambda x, y, z: NS(x=x, y=y, z=z), _coordinate, _coordinate, _coordinate)
_edge = _mostly(st.integers(0, 6), st.integers(0, 2**32 - 1))
_palm = _mostly(st.integers(0, 1), st.integers(0, 255), tenths=8)
_normal = _mostly(st.just(0.0), st.one_of(_special, st.floats(allow_nan=True, allow_infinity=True)), tenths=6)
_state = st.builds(lambda e, p, n: NS(edge=e, palm=p, normal=n, kind=0), _edge, _palm, _normal)


def _valid_friction(m: tuple[float, float]) -> bool:
    try:
        FrictionRange(*m)
    except PalmInputError:
        return False
    return True


# (0, 0) is the only valid range here: any other builds a frictional library, which goes on in
# the background after its request timed out (with mu_max near 1, for minutes: it slowed the
# rest of the suite and kept the garbage collector paused under other tests)
_mu = _mostly(st.just((0.0, 0.0)),
              st.tuples(st.one_of(_special, st.floats(-2, 2)), st.one_of(_special, st.floats(-2, 2))).filter(
                  lambda m: not _valid_friction(m)))


@st.composite
def _vertices(draw, good: list) -> list:
    """The part's own vertices, one of them (or one coordinate) broken, reordered, cut, or random."""
    kind = draw(st.sampled_from(["same", "coordinate", "point", "cut", "reversed", "duplicated", "random"]))
    vs = [NS(x=p.x, y=p.y, z=p.z) for p in good]
    k = draw(st.integers(0, len(vs) - 1))
    if kind == "coordinate":
        setattr(vs[k], draw(st.sampled_from("xy")), draw(_coordinate))
    elif kind == "point":
        vs[k] = draw(_point)
    elif kind == "cut":
        vs = vs[:draw(st.integers(0, 3))]
    elif kind == "reversed":
        vs = vs[::-1]
    elif kind == "duplicated":
        vs.insert(k, NS(x=vs[k].x, y=vs[k].y, z=vs[k].z))
    elif kind == "random":
        vs = draw(st.lists(_point, max_size=8))
    return vs


@st.composite
def requests(draw) -> NS:
    req = homing_request(PENTAGON, 9, None, (0.0, 0.0), TYPES)
    req.vertices = draw(_vertices(req.vertices))
    req.has_center_of_mass = draw(st.booleans())
    req.center_of_mass = draw(_mostly(st.just(NS(x=0.0, y=0.0, z=0.0)), _point, tenths=5))
    req.goal = draw(_mostly(st.just(req.goal), _state, tenths=4))
    req.initial = draw(_mostly(st.just([]), st.lists(_state, max_size=4), tenths=5))
    req.mu_min, req.mu_max = draw(_mu)
    req.use_node_friction = draw(st.booleans())
    req.part_name = draw(st.one_of(st.just("pentagon"), st.text(max_size=12)))
    return req


@settings(max_examples=1000, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(requests())
def test_fuzz_plan_homing_always_replies_with_a_plan_or_one_clear_line(req):
    reply = SERVICE.handle(req, TYPES)
    event(f"status {reply.status}")
    assert reply.message and "\n" not in reply.message and "\r" not in reply.message, reply.message
    assert reply.success == (reply.status == PLANNED)
    if reply.status == FAILED:   # a friction request over the 2 s budget on a busy machine
        assert reply.message.startswith("timed out") and reply.steps == [], reply.message
        return
    assert reply.status in (PLANNED, NO_PLAN, BAD_REQUEST)
    if reply.status == BAD_REQUEST:
        assert reply.message.startswith("request") and reply.steps == [] and reply.plan_json == "", reply.message
        return
    plan = plan_from_document(json.loads(reply.plan_json), "reply")
    if reply.status == PLANNED:
        assert plan.steps is not None and len(reply.steps) == len(plan.steps)
        if not plan.steps:                       # already home: the start belief is the goal's
            assert set(plan.initial) <= set(plan.goal_class or [plan.goal])
        assert all(math.isfinite(h) and 0.0 < h < math.pi for s in reply.steps for h in s.waypoints_hinge)
    else:
        assert plan.steps is None and reply.steps == []


def test_part_that_cannot_rest_at_the_start_pose_is_refused():
    """Found by the fuzz: a 1 m sliver on 0.3 m palms rests in no state, and its empty belief
    was "homed" by one motion (a success with a plan of nothing)."""
    req = homing_request(PENTAGON, 9, None, (0.0, 0.0), TYPES)
    req.vertices[0] = NS(x=0.0, y=1.0, z=0.0)
    req.goal = NS(edge=0, palm=0, normal=0.0, kind=0)      # the sliver's hull has 3 edges
    reply = SERVICE.handle(req, TYPES)
    assert reply.status == BAD_REQUEST and "cannot rest at the start pose" in reply.message, reply.message
