"""palm_interfaces (src/palm_interfaces) has at least the contract's fields and constants
(CONTRACT.md section 5), the build lists every file, the installed package is the one in src/,
and the ROS-free code's numbering (states, directions, statuses) agrees with the constants."""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "src" / "palm_interfaces"

# file -> sections (request/response, goal/result/feedback) -> [(type, name)] that the contract fixes
CONTRACT = {
    "msg/PalmState.msg": [[("uint32", "edge"), ("uint8", "palm"), ("float64", "normal")]],
    "msg/Belief.msg": [[("std_msgs/Header", "header"), ("uint32", "step"), ("uint32", "steps_total"),
                        ("PalmState[]", "states")]],
    "msg/PlanStep.msg": [[("uint8", "direction"), ("float64", "phi"), ("float64[]", "waypoints_hinge"),
                          ("float64[]", "waypoints_tilt"), ("PalmState[]", "belief"), ("float64", "phi_margin")]],
    "srv/PlanHoming.srv": [
        [("geometry_msgs/Point[]", "vertices"), ("bool", "has_center_of_mass"),
         ("geometry_msgs/Point", "center_of_mass"), ("PalmState", "goal"), ("PalmState[]", "initial"),
         ("float64", "mu_min"), ("float64", "mu_max")],
        [("bool", "success"), ("string", "message"), ("PlanStep[]", "steps"), ("string", "plan_json")]],
    "srv/ResetPart.srv": [
        [("bool", "random_drop"), ("PalmState", "state"), ("uint32", "seed")],
        [("bool", "success"), ("string", "message"), ("PalmState", "observed")]],
    "action/ExecutePlan.action": [
        [("PlanStep[]", "steps")],
        [("bool", "success"), ("string", "message"), ("PalmState[]", "final_belief")],
        [("uint32", "step"), ("float64", "hinge"), ("float64", "tilt"), ("PalmState[]", "belief")]],
}
CONSTANTS = {"msg/PalmState.msg": {"LEFT": 0, "RIGHT": 1}, "msg/PlanStep.msg": {"CW": 0, "CCW": 1}}


def parse(path: Path) -> tuple[list[list[tuple[str, str]]], dict[str, int]]:
    """Fields per section and integer constants of a rosidl file."""
    sections: list[list[tuple[str, str]]] = [[]]
    constants: dict[str, int] = {}
    for raw in path.read_text().splitlines():
        line = raw.split("#", 1)[0].strip()
        if line == "---":
            sections.append([])
        elif "=" in line:
            name, value = line.split(None, 1)[1].split("=")
            constants[name.strip()] = int(value)
        elif line:
            typ, name = line.split()[:2]
            sections[-1].append((typ, name))
    return sections, constants


@pytest.mark.parametrize("name", sorted(CONTRACT))
def test_contract_fields_come_first_and_unchanged(name):
    sections, constants = parse(PKG / name)
    assert len(sections) == len(CONTRACT[name])
    for fields, wanted in zip(sections, CONTRACT[name]):
        assert fields[:len(wanted)] == wanted       # more fields may follow, never other ones
    for k, v in CONSTANTS.get(name, {}).items():
        assert constants[k] == v


def test_build_lists_every_interface_file():
    listed = set(re.findall(r'"((?:msg|srv|action)/\w+\.(?:msg|srv|action))"', (PKG / "CMakeLists.txt").read_text()))
    present = {str(p.relative_to(PKG)) for p in PKG.glob("*/*") if p.suffix in (".msg", ".srv", ".action")}
    assert listed == present == set(CONTRACT)


def test_manifest():
    root = ET.parse(PKG / "package.xml").getroot()
    assert root.findtext("name") == "palm_interfaces"
    assert root.findtext("export/build_type") == "ament_cmake"
    assert root.findtext("member_of_group") == "rosidl_interface_packages"
    deps = {e.text for e in root.findall("depend")}
    assert {"std_msgs", "geometry_msgs"} <= deps


def test_installed_package_is_the_source():
    """make setup built what src/palm_interfaces says (its stamp follows the files)."""
    from palm_interfaces.action import ExecutePlan
    from palm_interfaces.msg import Belief, PalmState, PlanStep
    from palm_interfaces.srv import PlanHoming, ResetPart

    classes = {"msg/PalmState.msg": [PalmState], "msg/Belief.msg": [Belief], "msg/PlanStep.msg": [PlanStep],
               "srv/PlanHoming.srv": [PlanHoming.Request, PlanHoming.Response],
               "srv/ResetPart.srv": [ResetPart.Request, ResetPart.Response],
               "action/ExecutePlan.action": [ExecutePlan.Goal, ExecutePlan.Result, ExecutePlan.Feedback]}
    for name, types in classes.items():
        sections, constants = parse(PKG / name)
        for cls, fields in zip(types, sections):
            assert list(cls.get_fields_and_field_types()) == [n for _, n in fields], name
        for k, v in constants.items():
            assert any(getattr(cls, k, None) == v for cls in types), (name, k)


def test_ros_free_numbering_matches_the_constants():
    from palm_interfaces.msg import PalmState, PlanStep
    from palm_interfaces.srv import PlanHoming

    from palm_planner import homing_service
    from palm_planner.mechanics import LEFT, PALM_NAMES, RIGHT
    from palm_planner.plan_io import DIRECTIONS

    assert (PalmState.LEFT, PalmState.RIGHT) == (LEFT, RIGHT) == (PALM_NAMES.index("left"), PALM_NAMES.index("right"))
    assert (PlanStep.CW, PlanStep.CCW) == (DIRECTIONS.index("cw"), DIRECTIONS.index("ccw"))
    r = PlanHoming.Response
    assert (r.STATUS_PLANNED, r.STATUS_NO_PLAN, r.STATUS_BAD_REQUEST, r.STATUS_FAILED) == (
        homing_service.PLANNED, homing_service.NO_PLAN, homing_service.BAD_REQUEST, homing_service.FAILED)
