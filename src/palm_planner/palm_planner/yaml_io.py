"""Reading the project's YAML files (part files, config/*.yaml) with the numbers people write.

PyYAML resolves plain scalars by YAML 1.1, where a float needs a dot and a signed exponent:
`1e-3`, `2E5` or `5e+2` stay strings, so a part exported with Python's `repr` (`1e-05`) or a
parameter written `mu_max: 2e-1` was refused as "not a number", while ROS reads the same
parameter file (`--params-file`) as a double. The loader here also resolves YAML 1.2's floats
(the core schema: digits with an optional fraction and an optional exponent); quoted scalars
stay strings and every other rule of safe_load stays as it is.
"""
from __future__ import annotations

import re
from typing import Any

import yaml


class _Loader(yaml.SafeLoader):
    """safe_load's loader, with YAML 1.2 floats."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)[eE][-+]?[0-9]+$"),
    list("-+.0123456789"))


def load(text: str) -> Any:
    """The YAML document in `text`, as yaml.safe_load reads it but with YAML 1.2 floats."""
    return yaml.load(text, Loader=_Loader)
