"""The planner node's work without ROS (ros_convert.py, homing_service.py): requests in metres
and radians become library calls, bad requests one clear line, replies the library's plan;
the motion library cache. Messages are stand-ins (SimpleNamespace), as the module allows."""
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

from palm_planner import homing_service
from palm_planner.config import load_planner_settings, planner_params, settings_from_params
from palm_planner.errors import PalmInputError
from palm_planner.friction import FrictionRange
from palm_planner.homing_service import (BAD_REQUEST, NO_PLAN, PLANNED, HomingService, PlannerCache,
                                         Reply)
from palm_planner.part_io import load_part
from palm_planner.plan_io import plan_document
from palm_planner.planning import Planner
from palm_planner.ros_convert import (MessageTypes, friction_from_request, homing_request,
                                      part_from_request, state_from_msg, step_msgs)

ROOT = Path(__file__).resolve().parents[3]
CONFIG = ROOT / "config"
PENTAGON = load_part(CONFIG / "parts" / "pentagon.yaml")
TYPES = MessageTypes(state=NS, step=NS, point=NS, request=NS)
FRICTIONLESS = (0.0, 0.0)
GOAL = 9      # 4:right


def request(part=PENTAGON, to=GOAL, start=None, friction=FRICTIONLESS, **changes):
    """A request for `part` to state `to` from states `start` (None: unknown), then `changes`
    to its fields."""
    req = homing_request(part, to, start, friction, TYPES)
    for k, v in changes.items():
        setattr(req, k, v)
    return req


@pytest.fixture(scope="module")
def service() -> HomingService:
    return HomingService(load_planner_settings(CONFIG))


# --- requests -> library ---------------------------------------------------------------------

def test_request_is_in_metres_and_gives_back_the_same_part():
    req = request()
    assert [(p.x, p.y, p.z) for p in req.vertices] == [(x * 1e-3, y * 1e-3, 0.0) for x, y in PENTAGON.vertices]
    assert req.has_center_of_mass is False and req.part_name == "pentagon"
    part = part_from_request(req)
    assert part.units == "m" and part.name == "pentagon"
    assert np.array_equal(part.hull, PENTAGON.hull_m)
    assert np.allclose(part.center_of_mass, PENTAGON.com_m, rtol=1e-12)
    assert np.allclose(part.normals, PENTAGON.normals)


def test_request_center_of_mass_and_default_name():
    part = replace(PENTAGON, com_given=True, center_of_mass=np.array([30.0, 35.0]))
    req = request(part, part_name="  ")
    assert req.has_center_of_mass and (req.center_of_mass.x, req.center_of_mass.y) == (0.03, 0.035)
    back = part_from_request(req)
    assert back.com_given and np.allclose(back.center_of_mass, [0.03, 0.035]) and back.name == "part"


def test_states_travel_with_their_normals():
    req = request(start=[0, 6])
    assert [(s.edge, s.palm) for s in req.initial] == [(0, 0), (1, 1)]
    assert req.goal.normal == pytest.approx(math.radians(148.324531), abs=1e-8)
    part = part_from_request(req)
    assert state_from_msg(part, req.goal, "goal") == GOAL
    assert [state_from_msg(part, s, "initial") for s in req.initial] == [0, 6]


@pytest.mark.parametrize("state, accepted", [
    (NS(edge=4, palm=1, normal=0.0), True),                             # 0: no check
    (NS(edge=4, palm=1, normal=float(PENTAGON.normals[4]) - 2 * math.pi), True),
    (NS(edge=4, palm=1, normal=1.0), False),
    (NS(edge=5, palm=0, normal=0.0), False),
    (NS(edge=0, palm=2, normal=0.0), False),
    (NS(edge=0, palm=0, normal=math.nan), False),
])
def test_state_checks(state, accepted):
    if accepted:
        assert state_from_msg(PENTAGON, state, "goal") == state.palm * 5 + state.edge
    else:
        with pytest.raises(PalmInputError, match=r"^request: goal "):
            state_from_msg(PENTAGON, state, "goal")


@pytest.mark.parametrize("mu, words", [
    ((0.3, 0.1), "mu_min (0.3) is greater than mu_max (0.1)"),
    ((0.0, 1.0), "must be below 1"),
    ((math.nan, 0.1), "mu_min must be a finite number"),
    ((0.0, -0.1), "mu_max must be a finite number >= 0"),
])
def test_bad_friction(mu, words):
    with pytest.raises(PalmInputError, match=r"^request: ") as e:
        friction_from_request(request(friction=mu), FrictionRange(0.0, 0.1))
    assert words in str(e.value)


def test_node_friction_unless_the_request_sets_it():
    node = FrictionRange(0.0, 0.1)
    assert friction_from_request(request(friction=None), node) is node
    assert request(friction=None).use_node_friction is True
    assert friction_from_request(request(friction=(0.05, 0.2)), node) == FrictionRange(0.05, 0.2)


def test_steps_are_the_documents_in_radians():
    doc = plan_document(Planner(PENTAGON, load_planner_settings(CONFIG, 0.0, 0.0)).plan(GOAL))
    msgs = step_msgs(PENTAGON, doc["steps"], TYPES)
    assert len(msgs) == len(doc["steps"]) > 1
    for msg, st in zip(msgs, doc["steps"]):
        assert msg.direction == ("cw", "ccw").index(st["direction"])
        assert msg.phi == math.radians(st["phi_deg"])
        assert msg.waypoints_hinge == [math.radians(p) for p, _ in st["waypoints"]]
        assert msg.waypoints_tilt == [math.radians(b) for _, b in st["waypoints"]]
        assert [(s.edge, s.palm) for s in msg.belief] == [(b["edge"], ("left", "right").index(b["palm"]))
                                                          for b in st["belief"]]
        assert [s.normal for s in msg.belief] == [float(PENTAGON.normals[b["edge"]]) for b in st["belief"]]
        assert msg.phi_margin == math.radians(st["phi_margin_deg"])


# --- the service ------------------------------------------------------------------------------

def test_plan_is_the_librarys(service):
    reply = service.handle(request(), TYPES)
    assert reply.status == PLANNED and reply.success, reply.message
    settings = replace(service.settings, friction=FrictionRange(0.0, 0.0))
    expected = plan_document(Planner(part_from_request(request()), settings).plan(GOAL))
    assert json.loads(reply.plan_json) == expected
    # the library's plan for the part file in mm is the same plan
    library = plan_document(Planner(PENTAGON, settings).plan(GOAL))
    for key in ("steps", "initial", "goal", "model", "start_pose"):
        assert expected[key] == library[key], key
    assert len(reply.steps) == len(expected["steps"])
    for msg, st in zip(reply.steps, expected["steps"]):
        assert msg.direction == ("cw", "ccw").index(st["direction"])
        assert msg.waypoints_hinge == [math.radians(p) for p, _ in st["waypoints"]]
        assert msg.waypoints_tilt == [math.radians(b) for _, b in st["waypoints"]]
        assert [(s.edge, s.palm) for s in msg.belief] == [(b["edge"], ("left", "right").index(b["palm"]))
                                                          for b in st["belief"]]
    assert reply.steps[-1].belief == [NS(edge=4, palm=1, normal=float(PENTAGON.normals[4]))]
    assert "steps to 4:right" in reply.message


def test_known_initial_state(service):
    reply = service.handle(request(start=[9]), TYPES)
    assert reply.status == PLANNED and reply.steps == []
    assert json.loads(reply.plan_json)["steps"] == []


BAD = {
    "empty outline": (dict(vertices=[]), "outline has fewer than 3 points (0 given)"),
    "self-intersecting": (dict(vertices=[NS(x=0.0, y=0.0, z=0.0), NS(x=0.05, y=0.05, z=0.0),
                                         NS(x=0.05, y=0.0, z=0.0), NS(x=0.0, y=0.05, z=0.0)]),
                          "self-intersecting"),
    "NaN vertex": (dict(vertices=[NS(x=0.0, y=0.0, z=0.0), NS(x=math.nan, y=0.0, z=0.0),
                                  NS(x=0.0, y=0.05, z=0.0)]), "not a finite number"),
    "centre of mass outside": (dict(has_center_of_mass=True, center_of_mass=NS(x=1.0, y=1.0, z=0.0)),
                               "not strictly inside the convex hull"),
    "goal edge": (dict(goal=NS(edge=7, palm=0, normal=0.0)), "goal edge 7 is not an edge"),
    "goal palm": (dict(goal=NS(edge=1, palm=3, normal=0.0)), "goal palm 3 must be LEFT (0) or RIGHT (1)"),
    "mu_min > mu_max": (dict(mu_min=0.2, mu_max=0.1), "is greater than mu_max"),
    "mu_max >= 1": (dict(mu_max=1.0), "must be below 1"),
    "NaN friction": (dict(mu_max=math.nan), "mu_max must be a finite number"),
    "initial state": (dict(initial=[NS(edge=3, palm=0, normal=0.0)]), "cannot rest at the start pose"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_requests_get_one_line(service, case):
    changes, words = BAD[case]
    reply = service.handle(request(**changes), TYPES)
    assert reply.status == BAD_REQUEST and not reply.success
    assert reply.message.startswith("request: ") and words in reply.message
    assert "\n" not in reply.message and reply.plan_json == "" and reply.steps == []


def test_no_plan_has_the_document_and_the_reason():
    narrow = load_planner_settings(CONFIG)
    narrow = replace(narrow, limits=replace(narrow.limits, phi_min=math.radians(89), phi_max=math.radians(91)))
    reply = HomingService(narrow).handle(request(to=0), TYPES)
    assert reply.status == NO_PLAN and not reply.success and reply.steps == []
    doc = json.loads(reply.plan_json)
    assert doc["steps"] is None and doc["reason"] in reply.message
    assert reply.message.startswith("no plan to 0:left: ")


def test_fill_sets_every_response_field():
    r = Reply(NO_PLAN, "why", [], "{}").fill(NS())
    assert vars(r) == {"success": False, "status": NO_PLAN, "message": "why", "steps": [], "plan_json": "{}"}


# --- the cache ----------------------------------------------------------------------------------

def test_library_is_cached_per_part_and_settings():
    svc = HomingService(load_planner_settings(CONFIG))
    first = svc.handle(request(), TYPES)
    again = svc.handle(request(to=0), TYPES)
    assert "built in" in first.message and "cached" in again.message and len(svc.cache) == 1
    svc.handle(request(friction=(0.0, 0.0), part_name="other"), TYPES)
    assert len(svc.cache) == 2
    assert "cached" in svc.handle(request(), TYPES).message


def test_cache_keeps_the_most_recent():
    cache = PlannerCache(1)
    settings = load_planner_settings(CONFIG, 0.0, 0.0)
    a = part_from_request(request())
    b = part_from_request(request(part_name="b"))
    assert cache.get(a, settings)[1] is False and cache.get(a, settings)[1] is True
    cache.get(b, settings)
    assert len(cache) == 1 and cache.get(a, settings)[1] is False
    with pytest.raises(PalmInputError):
        PlannerCache(0)


def test_concurrent_requests_build_one_library(monkeypatch):
    built = []

    class SlowPlanner(Planner):
        def __init__(self, part, settings, builds=None):
            built.append(part.name)
            time.sleep(0.3)
            super().__init__(part, settings, builds)

    monkeypatch.setattr(homing_service, "Planner", SlowPlanner)
    svc = HomingService(load_planner_settings(CONFIG))
    replies = []
    threads = [threading.Thread(target=lambda g=g: replies.append(svc.handle(request(to=g), TYPES)))
               for g in (0, 9, 5)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert built == ["pentagon"]
    assert sorted(r.status for r in replies) == [PLANNED] * 3


# --- the node's parameters ----------------------------------------------------------------------

def test_parameters_give_the_files_settings():
    values = planner_params(CONFIG)
    assert set(values) == {"palm_length", "phi_min_deg", "phi_max_deg", "start_pose.phi_deg",
                           "start_pose.beta_deg", "tilt_speed_deg_s", "mu_min", "mu_max", "phi_resolution_deg",
                           "search_time_budget_s", "fall_time_s", "min_phi_margin_deg", "pivot_tie_deg"}
    assert settings_from_params(values) == load_planner_settings(CONFIG)
    values.update(mu_max=0, phi_max_deg=150)          # integers where floats are meant
    s = settings_from_params(values)
    assert s.friction.mu_max == 0.0 and s.limits.phi_max == math.radians(150)


@pytest.mark.parametrize("key, value, words", [
    ("mu_max", "0.1", "parameter: mu_max must be a finite number"),
    ("palm_length", True, "parameter: palm_length must be a finite number"),
    ("phi_resolution_deg", 0.0, "parameter: phi_resolution_deg must be positive"),
    ("start_pose.beta_deg", 80.0, "start pose must be a valid pose"),
    ("mu_min", 0.5, "mu_min (0.5) is greater than mu_max"),
    ("fall_time_s", -1.0, "parameter: fall_time_s must be zero or positive"),
    ("tilt_speed_deg_s", 0.0, "parameter: tilt_speed_deg_s must be positive"),
    ("min_phi_margin_deg", -0.5, "parameter: min_phi_margin_deg must be zero or positive"),
    ("pivot_tie_deg", -0.5, "parameter: pivot_tie_deg must be at least 0 and below 90"),
])
def test_bad_parameters(key, value, words):
    values = planner_params(CONFIG)
    values[key] = value
    with pytest.raises(PalmInputError) as e:
        settings_from_params(values)
    assert words in str(e.value)
