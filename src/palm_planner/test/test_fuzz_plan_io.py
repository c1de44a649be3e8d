"""Fuzz of the plan-file reader (plan_io.read_plan / plan_from_document): arbitrary JSON
documents, and real plans with one value replaced or one key dropped, end in a Plan or in a
PalmInputError of one line naming the source; never in another exception."""
from __future__ import annotations

import copy
import json
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from palm_planner.config import load_planner_settings
from palm_planner.errors import PalmInputError
from palm_planner.part_io import load_part
from palm_planner.plan_io import Plan, plan_document, plan_from_document, read_plan
from palm_planner.planning import Planner

ROOT = Path(__file__).resolve().parents[3]
FUZZ = settings(max_examples=1000, derandomize=True, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def _real_plan() -> dict:
    """A frictionless pentagon plan (planned in a fraction of a second) with at least two steps."""
    planner = Planner(load_part(ROOT / "config" / "parts" / "pentagon.yaml"),
                      load_planner_settings(ROOT / "config", 0.0, 0.0))
    doc = plan_document(planner.plan(9))
    assert doc["steps"] and len(doc["steps"]) >= 2
    return doc


PLAN = _real_plan()

_json_leaves = st.one_of(
    st.none(), st.booleans(), st.integers(), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1, 2, 99, 1e-300, 1e300, 90.0, 180.0, -0.0, "left", "right", "cw", "ccw", "",
                     "palm-plan/1", "mm", "m"]),
    st.text(max_size=8))
_json = st.recursive(_json_leaves, lambda kids: st.one_of(
    st.lists(kids, max_size=5), st.dictionaries(st.text(max_size=10), kids, max_size=5)), max_leaves=15)


def _paths(doc: object, prefix: tuple = ()) -> list[tuple]:
    """Every place in a JSON document: (key or index, ...) from the root."""
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, prefix + (i,))
    return out


PATHS = _paths(PLAN)[1:]


@st.composite
def _mutated_plans(draw) -> dict:
    """The real plan with 1-3 places replaced by arbitrary JSON, or dropped."""
    doc = copy.deepcopy(PLAN)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        parent = doc
        try:
            for key in path[:-1]:
                parent = parent[key]
            parent[path[-1]]                          # an earlier mutation may have removed it
        except (KeyError, IndexError, TypeError):
            continue
        if not isinstance(parent, (dict, list)):      # or made it a string, which indexes too
            continue
        if draw(st.booleans()) and isinstance(parent, dict):
            del parent[path[-1]]
        else:
            parent[path[-1]] = draw(_json)
    return doc


def _check(doc: object, source: str) -> None:
    try:
        plan = plan_from_document(doc, source)
    except PalmInputError as err:
        msg = str(err)
        assert msg.startswith(f"{source}: ") and "\n" not in msg, msg
        return
    assert isinstance(plan, Plan) and plan.initial
    for step in plan.steps or []:
        assert all(math.isfinite(p) and math.isfinite(b) and 0.0 < p < 180.0 for p, b in step.waypoints)


def test_real_plan_is_read_back():
    assert plan_from_document(copy.deepcopy(PLAN)).steps


@FUZZ
@given(st.one_of(_mutated_plans(), _json))
def test_fuzz_plan_from_document_returns_plan_or_palm_input_error(doc):
    _check(doc, "fuzz.json")


@FUZZ
@given(st.one_of(
    st.binary(max_size=60),
    _mutated_plans().map(lambda d: json.dumps(d).encode()),
    st.builds(lambda d, k: json.dumps(d).encode()[:k], _mutated_plans(), st.integers(0, 3000))))
def test_fuzz_read_plan_bytes_returns_plan_or_palm_input_error(data):
    """Truncated files, invalid UTF-8 and NaN/Infinity literals (which json accepts) included."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "fuzz.json"
        path.write_bytes(data)
        try:
            read_plan(path)
        except PalmInputError as err:
            msg = str(err)
            assert msg.startswith(str(path)) and "\n" not in msg, msg


@pytest.mark.parametrize("text", ["[" * 100000, '{"format": "palm-plan/1", "part": ' + "[" * 100000 + "]" * 100000 + "}"])
def test_deeply_nested_json_is_a_palm_input_error(tmp_path, text):
    path = tmp_path / "deep.json"
    path.write_text(text)
    with pytest.raises(PalmInputError):
        read_plan(path)
