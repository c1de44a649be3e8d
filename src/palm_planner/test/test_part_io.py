"""Part files (CONTRACT section 2): every bad file is one PalmInputError line naming the file;
the example parts load; part documents round-trip; arbitrary documents never crash the loader."""
from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from palm_planner.errors import PalmInputError
from palm_planner.geometry import Part
from palm_planner.part_io import load_part, part_from_mapping, part_to_mapping

PARTS_DIR = Path(__file__).resolve().parents[3] / "config" / "parts"
EXAMPLES = sorted(PARTS_DIR.glob("*.yaml"))
GOOD = "units: mm\nvertices: [[0, 0], [60, 0], [60, 12], [12, 12], [12, 40], [0, 40]]\n"

BAD_FILES = {
    "self_intersecting": ("units: mm\nvertices: [[0, 0], [10, 10], [10, 0], [0, 10]]\n", "self-intersecting"),
    "collinear": ("units: mm\nvertices: [[0, 0], [1, 1], [2, 2], [3, 3]]\n", "collinear"),
    "too_few": ("units: mm\nvertices: [[0, 0], [1, 1]]\n", "fewer than 3"),
    "too_few_distinct": ("units: mm\nvertices: [[0, 0], [1, 1], [0, 0], [1, 1]]\n", "fewer than 3"),
    "nan": ("units: mm\nvertices: [[0, 0], [.nan, 0], [0, 1]]\n", "not a finite number"),
    "inf": ("units: mm\nvertices: [[0, 0], [1, 0], [0, -.inf]]\n", "not a finite number"),
    "com_nan": ("units: mm\nvertices: [[0, 0], [1, 0], [0, 1]]\ncenter_of_mass: [.nan, 0.2]\n", "not a finite number"),
    "com_outside": ("units: mm\nvertices: [[0, 0], [10, 0], [0, 10]]\ncenter_of_mass: [8, 8]\n", "not strictly inside"),
    "com_on_edge": ("units: mm\nvertices: [[0, 0], [10, 0], [0, 10]]\ncenter_of_mass: [5, 0]\n", "not strictly inside"),
    "com_triple": ("units: mm\nvertices: [[0, 0], [10, 0], [0, 10]]\ncenter_of_mass: [1, 1, 1]\n", "center_of_mass"),
    "unknown_units": ("units: furlongs\nvertices: [[0, 0], [1, 0], [0, 1]]\n", "unknown units"),
    "units_number": ("units: 5\nvertices: [[0, 0], [1, 0], [0, 1]]\n", "unknown units"),
    "missing_units": ("vertices: [[0, 0], [1, 0], [0, 1]]\n", "missing key 'units'"),
    "missing_vertices": ("units: mm\nname: x\n", "missing key 'vertices'"),
    "empty": ("", "empty"),
    "blank": ("  \n\n", "empty"),
    "only_comments": ("# nothing here\n", "empty"),
    "not_yaml": ("units: mm\nvertices: [[0, 0], [1, 0]\n", "not valid YAML at line"),
    "not_yaml_tab": ("units: mm\n\tvertices: 1\n", "not valid YAML at line 2"),
    "two_documents": ("units: mm\n---\nunits: m\n", "not valid YAML at line"),
    "python_tag": ("!!python/object/apply:os.system ['true']\n", "not valid YAML"),
    "control_character": ("units: mm\x00\n", "not valid YAML"),
    "top_list": ("- [0, 0]\n- [1, 0]\n- [0, 1]\n", "top level must be a mapping"),
    "top_scalar": ("just a string\n", "top level must be a mapping"),
    "strings_as_coordinates": ("units: mm\nvertices: [['0', '0'], ['1', '0'], ['0', '1']]\n", "must be a number"),
    "quoted_number": ("units: mm\nvertices: [[0, 0], [\"1.0\", 0], [0, 1]]\n", "must be a number, got '1.0'"),
    "booleans": ("units: mm\nvertices: [[0, 0], [true, 0], [0, 1]]\n", "must be a number, got True"),
    "null_coordinate": ("units: mm\nvertices: [[0, 0], [~, 0], [0, 1]]\n", "must be a number, got None"),
    "triple": ("units: mm\nvertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\n", "must be a pair"),
    "nested_wrong": ("units: mm\nvertices: [[[0, 0]], [[1, 0]], [[0, 1]]]\n", "must be a pair"),
    "flat_list": ("units: mm\nvertices: [0, 0, 1, 0, 0, 1]\n", "must be a pair"),
    "vertices_mapping": ("units: mm\nvertices: {a: 1, b: 2, c: 3}\n", "vertices must be a list"),
    "vertices_string": ("units: mm\nvertices: '[[0, 0], [1, 0], [0, 1]]'\n", "vertices must be a list"),
    "huge_integer": ("units: mm\nvertices: [[0, 0], [1" + "0" * 400 + ", 0], [0, 1]]\n", "too large"),
    "huge_exponent": ("units: mm\nvertices: [[0, 0], [1e400, 0], [0, 1]]\n", "too large to be a coordinate"),
    "tiny_exponent": ("units: mm\nvertices: [[0, 0], [1, 0], [0, 1e-400]]\n", "too small to be a coordinate"),
    "name_not_string": ("name: [a]\nunits: mm\nvertices: [[0, 0], [1, 0], [0, 1]]\n", "name must be"),
}


def _write(tmp_path: Path, stem: str, text: str) -> Path:
    path = tmp_path / f"{stem}.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def _assert_one_line_naming(err: PalmInputError, path: Path) -> str:
    msg = str(err)
    assert "\n" not in msg and "\r" not in msg, msg
    assert msg.startswith(str(path)), msg
    return msg


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_part_file_is_one_line_error_naming_the_file(tmp_path, case):
    text, words = BAD_FILES[case]
    path = _write(tmp_path, case, text)
    with pytest.raises(PalmInputError) as err:
        load_part(path)
    msg = _assert_one_line_naming(err.value, path)
    assert words in msg, msg


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere" / "part.yaml"
    with pytest.raises(PalmInputError) as err:
        load_part(path)
    assert "no such file" in _assert_one_line_naming(err.value, path)


def test_directory_instead_of_file(tmp_path):
    with pytest.raises(PalmInputError) as err:
        load_part(tmp_path)
    assert "directory" in _assert_one_line_naming(err.value, tmp_path)


def test_binary_file(tmp_path):
    path = tmp_path / "part.yaml"
    path.write_bytes(b"\xff\xfe\x00\x81garbage")
    with pytest.raises(PalmInputError) as err:
        load_part(path)
    _assert_one_line_naming(err.value, path)


def test_yaml_error_gives_line_number(tmp_path):
    path = _write(tmp_path, "bad", "name: x\nunits: mm\nvertices: [[0, 0], [1, 0]\ncenter_of_mass: [0, 0]\n")
    with pytest.raises(PalmInputError) as err:
        load_part(path)
    msg = _assert_one_line_naming(err.value, path)
    assert "line 4" in msg or "line 3" in msg, msg


def test_name_defaults_to_file_stem_and_extra_keys_are_ignored(tmp_path):
    path = _write(tmp_path, "my_bracket", GOOD + "material: aluminium\nnotes: {future: [1, 2]}\n")
    part = load_part(path)
    assert part.name == "my_bracket"
    assert part.units == "mm"
    assert part.hull.tolist() == [[0, 0], [60, 0], [60, 12], [12, 40], [0, 40]]
    assert load_part(_write(tmp_path, "other", "name: bracket\n" + GOOD)).name == "bracket"


def test_contract_example_loads(tmp_path):
    path = _write(tmp_path, "bracket", "name: bracket\n" + GOOD + "center_of_mass: [18.2, 14.1]\n")
    part = load_part(path)
    assert part.com_given and part.center_of_mass.tolist() == [18.2, 14.1]


def test_integer_and_float_coordinates_and_clockwise_outline(tmp_path):
    part = load_part(_write(tmp_path, "cw", "units: cm\nvertices: [[0, 3.0], [8, 3], [8.0, 0], [0, 0]]\n"))
    assert part.hull.tolist() == [[0, 0], [8, 0], [8, 3], [0, 3]]


def test_part_from_mapping_names_its_source():
    with pytest.raises(PalmInputError) as err:
        part_from_mapping({"units": "mm", "vertices": [[0, 0], [1, 1], [2, 2]]}, "PlanHoming request")
    msg = str(err.value)
    assert msg.startswith("PlanHoming request: ") and "collinear" in msg and "\n" not in msg


def test_example_parts_exist():
    names = {p.stem for p in EXAMPLES}
    assert {"pentagon", "l_bracket", "right_triangle", "trapezoid", "rectangle", "square"} <= names


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_example_part_loads_and_is_documented(path):
    part = load_part(path)
    assert part.units == "mm"
    assert part.name == path.stem
    size = float(np.max(np.ptp(part.hull, axis=0)))
    assert 30 <= size <= 120
    assert path.read_text(encoding="utf-8").startswith("#"), "each example says what it is for"


def test_example_part_properties():
    parts = {p.stem: load_part(p) for p in EXAMPLES}
    assert parts["square"].symmetry_order == 4
    assert parts["rectangle"].symmetry_order == 2
    pent = parts["pentagon"]
    assert pent.symmetry_order == 1 and pent.edge_count == 5 and pent.stable_edges == [0, 1, 2, 3, 4]
    mus = sorted(m for i in range(5) for m in pent.mu_crit(i))
    assert 0.12 <= mus[0] <= 0.18 and sum(m > 0.3 for m in mus[1:]) >= 7
    assert parts["l_bracket"].edge_count == 5 and len(parts["l_bracket"].vertices) == 6


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_round_trip_through_mapping_and_yaml(path):
    part = load_part(path)
    doc = part_to_mapping(part)
    assert ("center_of_mass" in doc) == part.com_given
    assert all(isinstance(x, float) for p in doc["vertices"] for x in p)
    again = part_from_mapping(yaml.safe_load(yaml.safe_dump(doc)), "round trip")
    assert np.array_equal(again.hull, part.hull)
    assert np.allclose(again.center_of_mass, part.center_of_mass)
    assert again.name == part.name and again.units == part.units and again.com_given == part.com_given


def test_round_trip_keeps_given_center_of_mass():
    part = part_from_mapping({"units": "in", "vertices": [[0, 0], [2, 0], [0, 1]], "center_of_mass": [0.5, 0.25]}, "x")
    doc = part_to_mapping(part)
    assert doc == {"name": "x", "units": "in", "vertices": [[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]],
                   "center_of_mass": [0.5, 0.25]}


# ---------------------------------------------------------------- fuzz

_numbers = st.one_of(
    st.integers(-10**6, 10**6), st.integers(), st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-200, 200), st.sampled_from([0, 1, -1, 0.0, -0.0, 1e-300, 1e300, 5e-324, 1.7e308, -1.7e308]),
)
_leaves = st.one_of(
    st.none(), st.booleans(), _numbers, st.text(max_size=8),
    st.sampled_from(["mm", "cm", "m", "in", "1.0", "nan", ".inf", "vertices", ""]),
    st.dates(), st.binary(max_size=4),
)
_keys = st.one_of(st.sampled_from(["name", "units", "vertices", "center_of_mass"]), st.text(max_size=6),
                  st.integers(-3, 3), st.none(), st.booleans())
_anything = st.recursive(
    _leaves,
    lambda kids: st.one_of(st.lists(kids, max_size=6), st.tuples(kids, kids),
                           st.dictionaries(_keys, kids, max_size=5)),
    max_leaves=12,
)


def _mostly(good, bad, tenths: int = 8):
    """`good` about tenths/10 of the time, else `bad` (one_of would flatten and weight by branch count)."""
    return st.integers(0, 9).flatmap(lambda k: good if k < tenths else bad)


_units = _mostly(st.sampled_from(["mm", "cm", "m", "in"]), _leaves)
_coordinate = _mostly(st.one_of(st.integers(-50, 50), st.floats(-100, 100)), st.one_of(_numbers, _leaves))
_pair = _mostly(st.lists(_coordinate, min_size=2, max_size=2),
                st.one_of(st.lists(_coordinate, max_size=3), _anything))
_clean_pair = _mostly(st.one_of(st.lists(st.floats(-100, 100), min_size=2, max_size=2),
                                st.lists(st.integers(-5, 5), min_size=2, max_size=2)),
                      st.one_of(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=2, max_size=2),
                                st.lists(st.sampled_from([0, 1, -1, 1e-300, 1e-160, 1e-80, 1e80, 1e150, -1e300]),
                                         min_size=2, max_size=2)))
_star = st.lists(st.tuples(st.floats(0, 2 * math.pi, exclude_max=True), st.floats(0.1, 100)),
                 min_size=3, max_size=9, unique_by=lambda p: p[0]).map(
    lambda ps: [[r * math.cos(a), r * math.sin(a)] for a, r in sorted(ps)])   # simple unless an angle gap >= pi
_vertices = _mostly(st.one_of(st.lists(_clean_pair, min_size=3, max_size=9), _star),
                    _mostly(st.lists(_pair, max_size=7), _anything, tenths=6), tenths=6)
_near_valid = st.fixed_dictionaries(
    {"units": _units, "vertices": _vertices},
    optional={"name": _mostly(st.text(max_size=10), _leaves),
              "center_of_mass": _mostly(st.one_of(_clean_pair, st.lists(st.floats(-10, 10), min_size=2, max_size=2)),
                                        _pair),
              "extra": _leaves},
)


@settings(max_examples=1000, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(_mostly(_near_valid, _anything))
def test_fuzz_part_from_mapping_returns_part_or_palm_input_error(doc):
    try:
        part = part_from_mapping(doc, "fuzz.yaml")
    except PalmInputError as err:
        msg = str(err)
        assert msg.startswith("fuzz.yaml: ") and "\n" not in msg
        return
    assert isinstance(part, Part)
    assert part.edge_count >= 3 and np.all(np.isfinite(part.hull))
    assert np.all(np.isfinite(part.center_of_mass)) and math.isfinite(part.radius_of_gyration)


def _dump(doc: object) -> str:
    try:
        return yaml.safe_dump(doc, default_flow_style=True)
    except yaml.YAMLError:        # e.g. tuples have no safe representation
        return repr(doc)


@settings(max_examples=1000, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.text(max_size=60),
                 st.builds(_dump, _near_valid),
                 st.builds(lambda a, b: a + b, st.sampled_from([GOOD, "units: mm\n", "- "]), st.text(max_size=20))))
def test_fuzz_load_part_text_returns_part_or_palm_input_error(text):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "fuzz.yaml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        try:
            load_part(path)
        except PalmInputError as err:
            _assert_one_line_naming(err, path)


@settings(max_examples=1000, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.binary(max_size=80),
                 st.builds(lambda a, b: a + b, st.sampled_from([GOOD.encode(), b"units: mm\n", b"\xef\xbb\xbf"]),
                           st.binary(max_size=24)),
                 st.builds(lambda t: t.encode("utf-16"), st.sampled_from([GOOD, "units: mm\n"]))))
def test_fuzz_load_part_bytes_returns_part_or_palm_input_error(data):
    """Files are bytes, not text: invalid UTF-8, BOMs, NULs and UTF-16 must all end in one line."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "fuzz.yaml"
        path.write_bytes(data)
        try:
            assert isinstance(load_part(path), Part)
        except PalmInputError as err:
            _assert_one_line_naming(err, path)
