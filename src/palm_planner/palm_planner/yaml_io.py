"""Reading the project's YAML files (part files, config/*.yaml) with plain scalars typed as ROS
types them.

The config files are ROS parameter files: a node gets them through `--params-file`, which rcl
reads (rcl_yaml_param_parser's get_value), and palm-plan, the simulator's and the driver's
libraries read the same files here. PyYAML's safe_load types plain scalars by YAML 1.1, and
the two disagree: safe_load keeps `2e-1` and `+.5` a string and reads `1:30` as 90 and `1_000`
as 1000, where rcl reads the doubles 0.2 and 0.5 and the strings '1:30' and '1_000' (checked
against rclpy with a parameter file). A plain scalar here is what rcl makes of it: a boolean
by rcl's words, an integer where C's strtol (base 0: `0x1A`, octal `012`) takes all of it, else
a double where strtod does (`1e-3`, `08`, `inf`, `0x1p-3`) or it is one of YAML's `.inf`,
`.nan` forms rcl knows, else a string; null (`~`, `null`, nothing) stays None, and quoted
scalars stay strings.
"""
from __future__ import annotations

import math
import re
import sys
from typing import Any

import yaml

_BOOL, _INT, _FLOAT = ("tag:yaml.org,2002:" + t for t in ("bool", "int", "float"))
_TRUE = {"Y", "y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"}
_FALSE = {"N", "n", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF"}
_YAML_SPECIALS = {sign + "." + word: -math.inf if sign == "-" else math.inf
                  for sign in ("", "+", "-") for word in ("inf", "Inf", "INF")}
_YAML_SPECIALS.update({".nan": math.nan, ".NaN": math.nan, ".NAN": math.nan})
_STRTOL = r"[-+]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)"
_STRTOD_DECIMAL = r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?"
_STRTOD_HEX = r"[-+]?0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][-+]?[0-9]+)?"
_STRTOD_WORD = r"[-+]?(?:[iI][nN][fF](?:[iI][nN][iI][tT][yY])?|[nN][aA][nN])"


class OutOfRange(str):
    """A plain scalar that reads as a number outside a double's range: a string, as rcl keeps
    it, which says whether it was too large (else nonzero and below the smallest normal double)."""

    overflow: bool

    def __new__(cls, text: str, overflow: bool) -> OutOfRange:
        self = super().__new__(cls, text)
        self.overflow = overflow
        return self


def _resolved(tag: str, words: set[str] | None = None, pattern: str | None = None) -> list[tuple[str, re.Pattern]]:
    alternatives = [re.escape(w) for w in sorted(words or ())] + ([pattern] if pattern else [])
    return [(tag, re.compile("^(?:" + "|".join(alternatives) + ")$"))]


class _Loader(yaml.SafeLoader):
    """safe_load's loader with rcl's typing of plain scalars (null resolved as safe_load does)."""

    yaml_implicit_resolvers: dict = {
        first: [(tag, rx) for tag, rx in resolvers if tag not in (_BOOL, _INT, _FLOAT)]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}

    def construct_rcl_bool(self, node: yaml.ScalarNode) -> bool:
        return self.construct_scalar(node) in _TRUE

    def construct_rcl_int(self, node: yaml.ScalarNode) -> int | float | str:
        """An integer as strtol reads it; outside int64 (strtol's ERANGE) the double strtod reads."""
        text = str(self.construct_scalar(node))
        digits = text.lstrip("+-")
        sign = -1 if text.startswith("-") else 1
        if digits[:2] in ("0x", "0X"):
            value = sign * int(digits[2:], 16)
        else:
            value = sign * int(digits, 8 if len(digits) > 1 and digits[0] == "0" else 10)
        return value if -2 ** 63 <= value < 2 ** 63 else _strtod(text)

    def construct_rcl_float(self, node: yaml.ScalarNode) -> float | str:
        text = str(self.construct_scalar(node))
        return _YAML_SPECIALS[text] if text in _YAML_SPECIALS else _strtod(text)


def _strtod(text: str) -> float | str:
    """The double strtod reads from all of `text` (a number by the resolvers' patterns), or
    `text` itself (an OutOfRange) where strtod reports ERANGE (overflow, or a nonzero number
    below the smallest normal double), as rcl then keeps the scalar a string."""
    hexadecimal = "x" in text.lower()
    try:
        value = float.fromhex(text) if hexadecimal else float(text)
    except OverflowError:
        return OutOfRange(text, overflow=True)
    mantissa = re.split("[pP]" if hexadecimal else "[eE]", text.lstrip("+-")[2 if hexadecimal else 0:])[0]
    overflow = math.isinf(value) and text.lstrip("+-")[:1] not in ("i", "I")
    underflow = abs(value) < sys.float_info.min and re.search("[1-9a-fA-F]" if hexadecimal else "[1-9]", mantissa)
    return OutOfRange(text, overflow) if overflow or underflow else value


for _tag, _rx in (_resolved(_BOOL, _TRUE | _FALSE) + _resolved(_INT, pattern=_STRTOL)
                  + _resolved(_FLOAT, set(_YAML_SPECIALS), "|".join((_STRTOD_HEX, _STRTOD_DECIMAL, _STRTOD_WORD)))):
    _Loader.add_implicit_resolver(_tag, _rx, None)
_Loader.add_constructor(_BOOL, _Loader.construct_rcl_bool)
_Loader.add_constructor(_INT, _Loader.construct_rcl_int)
_Loader.add_constructor(_FLOAT, _Loader.construct_rcl_float)


def load(text: str) -> Any:
    """The YAML document in `text`, its plain scalars typed as rcl types a parameter file's."""
    return yaml.load(text, Loader=_Loader)
