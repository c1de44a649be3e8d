"""YAML 1.2 floats in part files and parameter files (yaml_io): `1e-3` is a number, as ROS
reads it from a parameter file, and a quoted number is still a string."""
from __future__ import annotations

import math

import pytest
import yaml

from palm_planner import yaml_io
from palm_planner.config import load_planner_settings, read_params
from palm_planner.errors import PalmInputError
from palm_planner.part_io import load_part


@pytest.mark.parametrize("text, value", [
    ("1e-13", 1e-13), ("1E5", 1e5), ("-2e+3", -2e3), ("+5e1", 50.0), ("1.5e3", 1.5e3), (".5e1", 5.0),
    ("1.e3", 1e3), ("1e400", math.inf),
])
def test_exponent_notation_is_a_float(text, value):
    assert yaml.safe_load(f"[{text}]") == [text]          # what YAML 1.1 (safe_load) makes of it
    assert yaml_io.load(f"[{text}]") == [value]


@pytest.mark.parametrize("text, value", [
    ("'1e-3'", "1e-3"), ('"2E5"', "2E5"), ("1e", "1e"), ("e5", "e5"), ("1e-", "1e-"), ("1e5x", "1e5x"),
    ("0.5", 0.5), ("12", 12), ("1_000", 1000), (".inf", math.inf), ("true", True), ("~", None),
])
def test_everything_else_reads_as_safe_load_reads_it(text, value):
    assert yaml_io.load(f"[{text}]") == [value] == yaml.safe_load(f"[{text}]")


def test_loading_leaves_safe_load_as_it_was():
    yaml_io.load("[1e-3]")
    assert yaml.safe_load("[1e-3]") == ["1e-3"]


def test_a_part_written_in_exponent_notation_is_the_part(tmp_path):
    plain, exponents = tmp_path / "plain.yaml", tmp_path / "exponents.yaml"
    plain.write_text("units: m\nvertices: [[0, 0], [0.06, 0], [0.06, 0.012], [0, 0.04]]\ncenter_of_mass: [0.02, 0.01]\n")
    exponents.write_text("units: m\nvertices: [[0, 0], [6e-2, 0], [6E-2, 1.2e-2], [0, 4e-2]]\n"
                         "center_of_mass: [2e-2, 1e-2]\n")
    a, b = load_part(plain), load_part(exponents)
    assert a.hull.tolist() == b.hull.tolist() and a.center_of_mass.tolist() == b.center_of_mass.tolist()


def test_a_quoted_coordinate_is_still_refused(tmp_path):
    path = tmp_path / "quoted.yaml"
    path.write_text("units: mm\nvertices: [[0, 0], ['1e1', 0], [0, 10]]\n")
    with pytest.raises(PalmInputError, match="must be a number, got '1e1'"):
        load_part(path)


def test_parameters_in_exponent_notation_are_numbers(tmp_path):
    """As `--params-file` gives them to a node (rcl reads `2e-1` as the double 0.2)."""
    (tmp_path / "planner.yaml").write_text("palm_planner:\n  ros__parameters:\n    mu_min: 5e-2\n    mu_max: 2e-1\n")
    assert read_params(tmp_path / "planner.yaml", "palm_planner") == {"mu_min": 0.05, "mu_max": 0.2}
    settings = load_planner_settings(tmp_path)
    assert (settings.friction.mu_min, settings.friction.mu_max) == (0.05, 0.2)
