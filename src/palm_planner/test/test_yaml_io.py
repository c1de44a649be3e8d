"""Plain scalars in part files and parameter files (yaml_io) typed as rcl types them when a
node reads the same file with `--params-file`: `1e-3` and `+.5` are numbers, `1:30` and `1_000`
strings, and a quoted number is still a string. The values expected here are rclpy's, read from
a parameter file (test/test_yaml_rcl.py checks them against rcl itself)."""
from __future__ import annotations

import math

import pytest
import yaml

from palm_planner import yaml_io
from palm_planner.config import load_planner_settings, read_params
from palm_planner.errors import PalmInputError
from palm_planner.part_io import load_part


RCL_READS = [       # (plain scalar, what rclpy reads from a parameter file)
    ("1e-13", 1e-13), ("1E5", 1e5), ("-2e+3", -2e3), ("+5e1", 50.0), ("1.5e3", 1.5e3), (".5e1", 5.0),
    ("1.e3", 1e3), ("+.5", 0.5), ("0.5", 0.5), ("08", 8.0), ("09.5", 9.5), ("0.0e-999", 0.0),
    ("inf", math.inf), ("-Infinity", -math.inf), (".inf", math.inf), ("-.Inf", -math.inf), ("0x1p-3", 0.125),
    ("12", 12), ("012", 10), ("-012", -10), ("0x1A", 26), ("0X1a", 26), ("-0x1A", -26), ("0", 0), ("+5", 5),
    ("-9223372036854775808", -2 ** 63), ("9223372036854775808", 2.0 ** 63), ("99999999999999999999", 1e20),
    ("true", True), ("off", False), ("y", True), ("N", False), ("~", None), ("null", None),
    ("1:30", "1:30"), ("1_000", "1_000"), ("1:30.5", "1:30.5"), ("0b101", "0b101"), ("0o17", "0o17"),
    ("1e400", "1e400"), ("1e-400", "1e-400"), ("1e-310", "1e-310"), ("-.NAN", "-.NAN"), ("0x", "0x"),
    ("1e", "1e"), ("e5", "e5"), ("1e-", "1e-"), ("1e5x", "1e5x"),
]


@pytest.mark.parametrize("text, value", RCL_READS)
def test_plain_scalars_read_as_rcl_reads_them(text, value):
    assert yaml_io.load(f"[{text}]") == [value]


@pytest.mark.parametrize("text, value", [("'1e-3'", "1e-3"), ('"2E5"', "2E5"), ("'+5'", "+5"), ("''", ""),
                                         ('"true"', "true")])
def test_quoted_scalars_are_strings(text, value):
    assert yaml_io.load(f"[{text}]") == [value]


def test_where_yaml_1_1_reads_otherwise():
    """What made safe_load the wrong reader of a parameter file."""
    assert yaml.safe_load("[2e-1, +.5, 1:30, 1_000, y]") == ["2e-1", "+.5", 90, 1000, "y"]
    assert yaml_io.load("[2e-1, +.5, 1:30, 1_000, y]") == [0.2, 0.5, "1:30", "1_000", True]


@pytest.mark.parametrize("text", [".nan", ".NaN", "nan", "-NaN"])
def test_not_a_number(text):
    assert math.isnan(yaml_io.load(f"[{text}]")[0])


def test_loading_leaves_safe_load_as_it_was():
    yaml_io.load("[1e-3, 1:30, y]")
    assert yaml.safe_load("[1e-3, 1:30, y]") == ["1e-3", 90, "y"]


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


def test_numbers_outside_a_double_stay_strings_that_say_which_way():
    """As rcl keeps them (strtod's ERANGE); part_io names the problem from the flag."""
    big, small, hex_big, fine = yaml_io.load("[1e400, -1e-400, 0x1p99999, 1e-300]")
    assert isinstance(big, yaml_io.OutOfRange) and big == "1e400" and big.overflow
    assert isinstance(small, yaml_io.OutOfRange) and small == "-1e-400" and not small.overflow
    assert isinstance(hex_big, yaml_io.OutOfRange) and hex_big.overflow
    assert fine == 1e-300
