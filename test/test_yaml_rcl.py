"""yaml_io types a plain scalar as rcl does: a parameter file read by a real node (rclpy, in a
process of its own with `--params-file`) and by yaml_io give the same values, for the scalars of
the unit tests and for a few hundred random number-like ones."""
from __future__ import annotations

import json
import math
import random
import subprocess
import sys

import yaml

from palm_planner import yaml_io

_NODE = """
import json, sys
import rclpy
from rclpy.node import Node
rclpy.init(args=sys.argv)
node = Node("probe", automatically_declare_parameters_from_overrides=True)
def shown(v):
    return ["float", repr(v)] if isinstance(v, float) else [type(v).__name__, v]
names = [n for n in node.list_parameters([], 0).names if n.startswith("p")]      # (not rclpy's own)
print(json.dumps({p.name: shown(p.value) for p in node.get_parameters(names)}))
node.destroy_node()
rclpy.shutdown()
"""

CHOSEN = ["1e-13", "1E5", "-2e+3", "+.5", "08", "09.5", "0.0e-999", "inf", "-Infinity", ".inf", "-.Inf", ".NaN",
          "nan", "0x1p-3", "012", "-012", "0x1A", "0X1a", "+5", "-9223372036854775808", "9223372036854775808",
          "99999999999999999999", "true", "off", "y", "N", "1:30", "1_000", "0b101", "0o17", "1e400", "1e-400",
          "1e-310", "5e-324", "-.NAN", "0x", "1e", "e5", "1e5x"]


def _random_scalars(count: int, seed: int = 0) -> list[str]:
    """Number-like plain scalars: a sign, a body, an exponent, now and then a stray character;
    those that parse as one scalar in `key: scalar` and are not null (rcl has none)."""
    rng = random.Random(seed)

    def digits(alphabet: str = "0123456789") -> str:
        return "".join(rng.choice(alphabet) for _ in range(rng.randint(1, 4)))

    bodies = [lambda: digits(), lambda: "0" + digits("01234567"), lambda: digits() + "." + digits(),
              lambda: "." + digits(), lambda: digits() + ".", lambda: "0x" + digits("0123456789abcdefABCDEF"),
              lambda: "0X" + digits("0123456789abcdef") + "." + digits("0123456789abcdef"),
              lambda: rng.choice(["inf", "Inf", "INF", "infinity", "nan", "NaN", ".inf", ".Inf", ".nan", ".NAN"]),
              lambda: digits() + rng.choice("_:") + digits()]
    exponents = [lambda: "", lambda: "", lambda: rng.choice("eE") + rng.choice(["", "+", "-"]) + digits(),
                 lambda: rng.choice("pP") + rng.choice(["", "-"]) + digits(), lambda: "e"]
    out: list[str] = []
    while len(out) < count:
        text = (rng.choice(["", "", "+", "-"]) + rng.choice(bodies)() + rng.choice(exponents)()
                + (rng.choice("x_:.eE0") if rng.random() < 0.1 else ""))
        try:
            node = yaml.compose(f"k: {text}")
        except yaml.YAMLError:
            continue
        scalar = node.value[0][1] if isinstance(node, yaml.MappingNode) else None
        if isinstance(scalar, yaml.ScalarNode) and scalar.value == text and yaml_io.load(text) is not None:
            out.append(text)
    return out


def _shown(value) -> list:
    """As the node shows it (an OutOfRange is the string rcl keeps)."""
    if isinstance(value, str):
        return ["str", str(value)]
    return ["float", repr(value)] if isinstance(value, float) else [type(value).__name__, value]


def test_yaml_io_reads_a_parameter_file_as_rcl_does(tmp_path, ros_domain):
    scalars = CHOSEN + _random_scalars(300)
    params = tmp_path / "probe.yaml"
    params.write_text("probe:\n  ros__parameters:\n" + "".join(f"    p{i:03d}: {s}\n" for i, s in enumerate(scalars)))
    run = subprocess.run([sys.executable, "-c", _NODE, "--ros-args", "--params-file", str(params)],
                         env=ros_domain.env(), capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr[-2000:]
    rcl = json.loads(run.stdout.strip().splitlines()[-1])
    ours = yaml_io.load(params.read_text())["probe"]["ros__parameters"]
    differ = [(scalars[int(k[1:])], rcl[k], _shown(v)) for k, v in ours.items()
              if rcl[k] != _shown(v) and not (isinstance(v, float) and math.isnan(v) and rcl[k] == ["float", "nan"])]
    assert not differ, differ
    assert len(rcl) == len(scalars)
