"""palm-client: usage and bad input end with exit status 2 and one line, before any ROS traffic
(the calls themselves are in test/test_planner_node.py)."""
from pathlib import Path

import pytest

from palm_driver.client import main

ROOT = Path(__file__).resolve().parents[3]
PENTAGON = str(ROOT / "config" / "parts" / "pentagon.yaml")


@pytest.mark.parametrize("argv, words", [
    ([], "usage:"),
    (["plan", PENTAGON], "the following arguments are required: --goal"),
    (["plan", PENTAGON, "--goal", "4:right", "--mu-min", "0"], "give --mu-min and --mu-max together"),
    (["plan", PENTAGON, "--goal", "4:right", "--mu-max", "x", "--mu-min", "0"], "'x' is not a number"),
    (["plan", PENTAGON, "--goal", "4:middle"], "must be EDGE:PALM"),
    (["plan", PENTAGON, "--goal", "5:left"], "the hull has edges 0..4"),
    (["plan", PENTAGON, "--goal", "4:right", "--initial", "1:left,9:left"], "the hull has edges 0..4"),
    (["plan", "/no/such/part.yaml", "--goal", "0:left"], "no such file"),
    (["plan", PENTAGON, "--goal", "0:left", "--out", "/no/such/dir/plan.json"], "the directory does not exist"),
    (["plan", PENTAGON, "--goal", "0:left", "--wait", "0"], "must be a positive number of seconds"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    (["execute"], "the following arguments are required: plan"),
    (["execute", "/no/such/plan.json"], "no such file"),
    (["execute", PENTAGON], "not JSON"),
    (["execute", "/no/such/plan.json", "--timeout", "-1"], "must be a positive number of seconds"),
])
def test_bad_usage_exits_2_with_one_line(argv, words, capsys):
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("palm-client: ") and err.count("\n") == 1
    assert words in err
