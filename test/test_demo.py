"""`palm-demo`, what `make demo` runs: the suite brought up in a domain of its own, a plan over
the service, two drops executed through the action into the goal, and every node gone after."""
from __future__ import annotations

import os
import re
import subprocess

import pytest

from ros_helpers import ROOT, VENV_BIN

from palm_driver.ros_domain import nodes_in_domain

pytestmark = pytest.mark.e2e


def test_the_demo_reaches_the_goal_and_leaves_no_node():
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}   # the demo finds a domain itself
    run = subprocess.run([str(VENV_BIN / "palm-demo"), "--seeds", "4,5"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "2/2 runs ended in 2:right" in run.stdout
    steps = re.findall(r"step (\d+)/(\d+): predicted \{[^}]*\}  observed (\S+)", run.stdout)
    assert steps and len(steps) == 2 * int(steps[0][1]), run.stdout   # each step's feedback once per run
    domain = int(re.search(r"in ROS domain (\d+)", run.stdout).group(1))
    assert nodes_in_domain(domain) == [], "nodes of the demo outlived it"
