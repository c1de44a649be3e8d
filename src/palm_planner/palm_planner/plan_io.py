"""palm-plan/1 and palm-goals/1 documents (CONTRACT section 3): building, validating, reading,
and writing them so that nothing is ever half-written.

Internally a state is the index `palm * m + edge`; in files it is
`{"edge", "palm", "normal_deg"}` and the normal must agree with the hull.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from palm_planner.atomic_file import replacing
from palm_planner.errors import PalmInputError
from palm_planner.geometry import Part
from palm_planner.mechanics import PALM_NAMES, half_span
from palm_planner.part_io import part_from_mapping, part_to_mapping

PLAN_FORMAT = "palm-plan/1"
GOALS_FORMAT = "palm-goals/1"
DIRECTIONS = ("cw", "ccw")
NORMAL_TOL_DEG = 1e-3
POSE_TOL_DEG = 1e-6


@dataclass(frozen=True)
class PlanStep:
    direction: str                          # "cw" | "ccw"
    phi_deg: float
    waypoints: list[tuple[float, float]]    # (phi_deg, beta_deg)
    belief: list[int]                       # state indices
    phi_margin_deg: float


@dataclass(frozen=True)
class Plan:
    """A plan as the contract defines it; `steps` is None when no plan exists."""

    part: Part
    model: dict
    start_pose: tuple[float, float]          # (phi_deg, beta_deg)
    initial: list[int]
    goal: int
    steps: list[PlanStep] | None
    goal_class: list[int] | None = None
    reason: str | None = None
    # no plan, and the search proved none exists under the model (not stopped, nor busy); the
    # planner's own knowledge, not written to the file (its reason says it to people)
    unreachable: bool = False


def state_json(part: Part, q: int) -> dict:
    m = part.edge_count
    return {"edge": q % m, "palm": PALM_NAMES[q // m], "normal_deg": round(float(part.normal_deg[q % m]), 6)}


def state_from_json(part: Part, obj: object, where: str) -> int:
    if not isinstance(obj, dict):
        raise PalmInputError(f"{where}: a state must be an object with edge, palm and normal_deg")
    edge, palm = obj.get("edge"), obj.get("palm")
    if isinstance(edge, bool) or not isinstance(edge, int) or not 0 <= edge < part.edge_count:
        raise PalmInputError(f"{where}: edge {edge!r} is not an edge of the hull (0..{part.edge_count - 1})")
    if palm not in PALM_NAMES:
        raise PalmInputError(f"{where}: palm {palm!r} must be 'left' or 'right'")
    if "normal_deg" in obj:
        n = obj["normal_deg"]
        if isinstance(n, bool) or not isinstance(n, (int, float)) or not math.isfinite(n):
            raise PalmInputError(f"{where}: normal_deg must be a finite number")
        diff = (float(n) - float(part.normal_deg[edge]) + 180.0) % 360.0 - 180.0
        if abs(diff) > NORMAL_TOL_DEG:
            raise PalmInputError(f"{where}: normal_deg {n} does not match edge {edge} "
                                 f"({part.normal_deg[edge]:.6f} degrees)")
    return PALM_NAMES.index(palm) * part.edge_count + edge


def plan_document(plan: Plan) -> dict:
    part = plan.part
    doc: dict[str, Any] = {
        "format": PLAN_FORMAT,
        "part": part_to_mapping(part),
        "hull": [[float(x), float(y)] for x, y in part.hull],
        "model": plan.model,
        "start_pose": {"phi_deg": plan.start_pose[0], "beta_deg": plan.start_pose[1]},
        "initial": [state_json(part, q) for q in plan.initial],
        "goal": state_json(part, plan.goal),
    }
    if plan.goal_class is not None:
        doc["goal_class"] = [state_json(part, q) for q in plan.goal_class]
    if plan.steps is None:
        doc["steps"] = None
        doc["reason"] = plan.reason or "no plan"
    else:
        doc["steps"] = [{
            "direction": s.direction,
            "phi_deg": round(s.phi_deg, 6),
            "waypoints": [list(_rounded_pose(p, b)) for p, b in s.waypoints],
            "belief": [state_json(part, q) for q in s.belief],
            "phi_margin_deg": round(s.phi_margin_deg, 6),
        } for s in plan.steps]
    return doc


def _rounded_pose(phi_deg: float, beta_deg: float) -> tuple[float, float]:
    """A pose rounded to 1e-6 degrees without leaving the valid poses: the tilt is rounded
    towards zero and never past the rounded opening's limit."""
    phi = round(phi_deg, 6)
    limit = math.floor((180.0 - phi) / 2.0 * 1e6) / 1e6
    beta = min(math.floor(abs(beta_deg) * 1e6 + 1e-6) / 1e6, limit)
    return phi, math.copysign(beta, beta_deg) + 0.0


def write_json_atomic(path: str | os.PathLike, doc: dict) -> None:
    """Write JSON so that readers never see half a file and a failed write leaves the old one."""
    with replacing(path) as tmp, open(tmp, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


def _number(obj: object, where: str) -> float:
    if isinstance(obj, bool) or not isinstance(obj, (int, float)) or not math.isfinite(obj):
        raise PalmInputError(f"{where} must be a finite number, got {obj!r}")
    return float(obj)


def _pose(obj: object, where: str) -> tuple[float, float]:
    if not isinstance(obj, (list, tuple)) or len(obj) != 2:
        raise PalmInputError(f"{where} must be a [phi_deg, beta_deg] pair")
    phi, beta = _number(obj[0], f"{where} phi_deg"), _number(obj[1], f"{where} beta_deg")
    if not 0.0 < phi < 180.0 or abs(beta) > math.degrees(half_span(math.radians(phi))) + POSE_TOL_DEG:
        raise PalmInputError(f"{where} ({phi}, {beta}) is not a valid pose: a palm would go below horizontal")
    return phi, beta


def plan_from_document(doc: object, source: str = "plan") -> Plan:
    """Validate a palm-plan/1 document; raises PalmInputError with one line."""
    if not isinstance(doc, dict):
        raise PalmInputError(f"{source}: a plan must be a JSON object")
    if doc.get("format") != PLAN_FORMAT:
        raise PalmInputError(f"{source}: format must be {PLAN_FORMAT!r}, got {doc.get('format')!r}")
    part = part_from_mapping(doc.get("part"), f"{source}: part")
    hull = doc.get("hull")
    try:
        hull_arr = np.asarray(hull, dtype=float)
    except (TypeError, ValueError):
        raise PalmInputError(f"{source}: hull must be a list of [x, y] points") from None
    if hull_arr.shape != part.hull.shape or not np.allclose(hull_arr, part.hull, atol=1e-6 * part.radius_of_gyration):
        raise PalmInputError(f"{source}: hull does not match the convex hull of the part (contract numbering)")
    model = doc.get("model")
    if not isinstance(model, dict):
        raise PalmInputError(f"{source}: model must be an object")
    sp = doc.get("start_pose")
    if not isinstance(sp, dict):
        raise PalmInputError(f"{source}: start_pose must be an object with phi_deg and beta_deg")
    start = _pose([sp.get("phi_deg"), sp.get("beta_deg")], f"{source}: start_pose")
    initial_raw = doc.get("initial")
    if not isinstance(initial_raw, list) or not initial_raw:
        raise PalmInputError(f"{source}: initial must be a non-empty list of states")
    initial = [state_from_json(part, s, f"{source}: initial[{k}]") for k, s in enumerate(initial_raw)]
    goal = state_from_json(part, doc.get("goal"), f"{source}: goal")
    goal_class = None
    if doc.get("goal_class") is not None:
        if not isinstance(doc["goal_class"], list):
            raise PalmInputError(f"{source}: goal_class must be a list of states")
        goal_class = [state_from_json(part, s, f"{source}: goal_class[{k}]") for k, s in enumerate(doc["goal_class"])]
    steps_raw = doc.get("steps")
    if steps_raw is None:
        return Plan(part, model, start, initial, goal, None, goal_class, str(doc.get("reason", "")))
    if not isinstance(steps_raw, list):
        raise PalmInputError(f"{source}: steps must be a list or null")
    steps: list[PlanStep] = []
    previous = start
    for k, st in enumerate(steps_raw):
        where = f"{source}: steps[{k}]"
        if not isinstance(st, dict):
            raise PalmInputError(f"{where} must be an object")
        if st.get("direction") not in DIRECTIONS:
            raise PalmInputError(f"{where}: direction must be 'cw' or 'ccw', got {st.get('direction')!r}")
        wps_raw = st.get("waypoints")
        if not isinstance(wps_raw, list) or len(wps_raw) < 2:
            raise PalmInputError(f"{where}: waypoints must be a list of at least two poses")
        wps = [_pose(w, f"{where}: waypoint {i}") for i, w in enumerate(wps_raw)]
        if max(abs(wps[0][0] - previous[0]), abs(wps[0][1] - previous[1])) > POSE_TOL_DEG:
            raise PalmInputError(f"{where}: the first waypoint {list(wps[0])} is not where the device is "
                                 f"({list(previous)})")
        belief_raw = st.get("belief")
        if not isinstance(belief_raw, list) or not belief_raw:
            raise PalmInputError(f"{where}: belief must be a non-empty list of states")
        belief = [state_from_json(part, s, f"{where}: belief[{i}]") for i, s in enumerate(belief_raw)]
        steps.append(PlanStep(st["direction"], _number(st.get("phi_deg"), f"{where}: phi_deg"), wps, belief,
                              _number(st.get("phi_margin_deg", 0.0), f"{where}: phi_margin_deg")))
        previous = wps[-1]
    return Plan(part, model, start, initial, goal, steps, goal_class)


def read_plan(path: str | os.PathLike) -> Plan:
    """Read and validate a palm-plan/1 file."""
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise PalmInputError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise PalmInputError(f"{path}: cannot read ({e.__class__.__name__})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise PalmInputError(f"{path}: not JSON ({e.msg} at line {e.lineno})") from None
    except RecursionError:       # json's decoder recurses once per nesting level
        raise PalmInputError(f"{path}: not a plan file: JSON nested too deeply") from None
    return plan_from_document(doc, str(path))
