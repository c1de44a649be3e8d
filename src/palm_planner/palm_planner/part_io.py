"""Part files (CONTRACT section 2): YAML in, a validated Part out, or one clear line saying why not.

Every way a part file can be wrong ends in a PalmInputError whose message is a single line that
starts with the file's name, so a command can print it as is and exit with status 2.
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import yaml

from palm_planner import yaml_io
from palm_planner.errors import PalmInputError, one_line
from palm_planner.geometry import METRES_PER_UNIT, Part, make_part


def _fail(source: str, problem: str) -> PalmInputError:
    return PalmInputError(one_line(f"{source}: {problem}"))


def _number(value: object, what: str, source: str) -> float:
    """A finite real number from YAML; strings, booleans and None are refused, not coerced,
    so a typo such as "1.0" in quotes is reported instead of silently accepted."""
    if isinstance(value, yaml_io.OutOfRange):
        size = "large" if value.overflow else "small"
        raise _fail(source, f"{what} is too {size} to be a coordinate (outside a double's range: {value[:40]})")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        shown = repr(value)[:40] if isinstance(value, (str, bool)) or value is None else type(value).__name__
        raise _fail(source, f"{what} must be a number, got {shown}")
    x = float(value)        # (an int from yaml_io is within int64)
    if not math.isfinite(x):
        raise _fail(source, f"{what} is not a finite number ({x})")
    return x


def _pair(value: object, what: str, source: str) -> list[float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        got = f"a list of {len(value)} items" if isinstance(value, (list, tuple)) else type(value).__name__
        raise _fail(source, f"{what} must be a pair [x, y], got {got}")
    return [_number(value[0], f"{what} x", source), _number(value[1], f"{what} y", source)]


def _default_name(source: str) -> str:
    stem = Path(source).stem
    return stem or "part"


def part_from_mapping(data: object, source: str, *, default_name: str | None = None) -> Part:
    """Build a Part from a parsed part document (CONTRACT section 2).

    `source` names where the document came from (a file path, "request", ...) and starts every
    error message. `name` defaults to `default_name`, or else to the stem of `source`. A null
    `name` or `center_of_mass` counts as absent. Unknown keys are ignored so the format can grow.
    """
    if not isinstance(data, Mapping):
        got = "empty" if data is None else f"a {type(data).__name__}"
        raise _fail(source, f"top level must be a mapping with keys name, units, vertices; got {got}")

    name = data.get("name")
    if name is None:
        name = default_name if default_name is not None else _default_name(source)
    elif not isinstance(name, str) or not name.strip():
        raise _fail(source, f"name must be a non-empty string, got {name!r}"[:200])

    if "units" not in data:
        raise _fail(source, f"missing key 'units' (one of {', '.join(METRES_PER_UNIT)})")
    units = data["units"]
    if not isinstance(units, str) or units not in METRES_PER_UNIT:
        shown = repr(units) if isinstance(units, (str, int, float, bool)) or units is None else f"a {type(units).__name__}"
        raise _fail(source, f"unknown units {shown[:60]}: use one of {', '.join(METRES_PER_UNIT)}")

    if "vertices" not in data:
        raise _fail(source, "missing key 'vertices' (a list of [x, y] pairs)")
    raw = data["vertices"]
    if not isinstance(raw, (list, tuple)):
        raise _fail(source, f"vertices must be a list of [x, y] pairs, got {type(raw).__name__}")
    if len(raw) < 3:
        raise _fail(source, f"outline has fewer than 3 points ({len(raw)} given)")
    vertices = [_pair(p, f"vertex {k}", source) for k, p in enumerate(raw)]

    com_raw = data.get("center_of_mass")
    com = None if com_raw is None else _pair(com_raw, "center_of_mass", source)

    try:
        return make_part(np.array(vertices, dtype=float), center_of_mass=com, name=name, units=units)
    except PalmInputError as exc:
        raise _fail(source, str(exc)) from None


def load_part(path: str | os.PathLike[str]) -> Part:
    """Read and validate a part YAML file; any problem is one PalmInputError line naming the file."""
    p = Path(path)
    source = str(p)
    if not p.exists():
        raise _fail(source, "no such file")
    if p.is_dir():
        raise _fail(source, "is a directory, not a part file")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise _fail(source, "not a text file (not valid UTF-8)") from None
    except OSError as exc:
        raise _fail(source, f"cannot read: {exc.strerror or exc}") from None
    if not text.strip():
        raise _fail(source, "file is empty")
    try:
        data = yaml_io.load(text)
    except yaml.YAMLError as exc:
        raise _fail(source, _yaml_problem(exc)) from None
    except RecursionError:
        raise _fail(source, "not a part file: YAML nested too deeply") from None
    if data is None:
        raise _fail(source, "file is empty (no YAML document, only comments or null)")
    return part_from_mapping(data, source, default_name=p.stem)


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """Short 'not YAML' reason with a line number, without PyYAML's multi-line excerpt."""
    if isinstance(exc, yaml.reader.ReaderError):     # bad character or encoding: no line mark
        return f"not valid YAML: {exc.reason} (character {exc.position + 1})"
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    problem = getattr(exc, "problem", None) or getattr(exc, "context", None) or type(exc).__name__
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return f"not valid YAML{where}: {problem}"


def part_to_mapping(part: Part) -> dict:
    """The part as a contract part document (plain lists and floats, ready for JSON or YAML);
    center_of_mass only when the part was given one, so a default centroid stays a default."""
    out: dict = {
        "name": part.name,
        "units": part.units,
        "vertices": [[float(x), float(y)] for x, y in part.vertices],
    }
    if part.com_given:
        out["center_of_mass"] = [float(part.center_of_mass[0]), float(part.center_of_mass[1])]
    return out
