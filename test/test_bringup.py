"""palm-bringup as a real process: it starts the three nodes, `palm-client execute` runs a plan
file through the driver in simulation (exit 0), and SIGTERM stops everything with exit status 0
and no traceback; so does a terminal's Ctrl-C (SIGINT to bringup's whole process group); a
SIGKILL takes the nodes with it; bad flags exit 2 before anything starts."""
from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from ros_helpers import ROOT, VENV_BIN, python_stacks

from palm_planner.config import load_planner_settings
from palm_planner.part_io import load_part
from palm_planner.plan_io import plan_document, write_json_atomic
from palm_planner.planning import Planner

CONFIG = ROOT / "config"
PENTAGON_FILE = CONFIG / "parts" / "pentagon.yaml"


@pytest.mark.parametrize("argv, words", [
    (["--mu", "-1"], "--mu must be a finite number >= 0"),
    (["--sim-time-scale", "0"], "--sim-time-scale must be positive"),
    (["--no-sim", "--mu", "0.1"], "not with --no-sim"),
    (["--part", "/no/such/part.yaml"], "no such file"),
    (["--frobnicate"], "unrecognized arguments"),
])
def test_bad_flags_exit_2_with_one_line(argv, words):
    done = subprocess.run([VENV_BIN / "palm-bringup", *argv], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.startswith("palm-bringup: ") and done.stderr.count("\n") == 1 and words in done.stderr


@pytest.mark.e2e
def test_bringup_runs_a_plan_file_and_stops_cleanly(ros_domain, start_node, ros, tmp_path):
    from palm_interfaces.srv import PlanHoming, ResetPart
    plan_file = tmp_path / "plan.json"
    part = load_part(PENTAGON_FILE)
    # 2:right: its plan leaves no state near a pivot tie (README); 2:left's cw 139.74 from 4:left, where
    # seed 5's drop leads, may end elsewhere (CI, 2026-12-21)
    goal = part.edge_count + 2
    write_json_atomic(plan_file, plan_document(Planner(part, load_planner_settings(CONFIG, 0.0, 0.0)).plan(goal)))
    bringup = start_node([VENV_BIN / "palm-bringup", "--mu", "0", "--sim-time-scale", "3"], ros_domain, "bringup")
    ros.wait_for_service(ResetPart, "/palm_sim/reset", process=bringup)
    ros.wait_for_service(PlanHoming, "/palm_planner/plan_homing", process=bringup)
    assert ros.call(ResetPart, "/palm_sim/reset", ResetPart.Request(random_drop=True, seed=5), timeout=30.0).success
    done = subprocess.run([VENV_BIN / "palm-client", "execute", plan_file, "--wait", "15"], capture_output=True,
                          text=True, timeout=180, cwd=ROOT, env=ros_domain.env())
    assert done.returncode == 0, done.stdout + done.stderr + bringup.describe()
    lines = done.stdout.splitlines()
    assert lines[0].startswith("step 1/6 done") and lines[-1].startswith("done: executed 6 steps; final belief {2:right}")
    assert bringup.stop(signal.SIGTERM, timeout=30.0) == 0, bringup.describe()
    out = bringup.output()
    assert "Traceback" not in out
    for name in ("planner", "driver", "sim"):
        assert f"[{name}] " in out


def _children(pid: int) -> list[int]:
    """Processes whose parent is `pid` (from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.e2e
def test_no_node_outlives_a_killed_bringup(ros_domain, start_node, ros):
    """A SIGKILLed palm-bringup (a test's teardown, an OOM kill) takes its nodes with it: left
    behind, they would answer in the next user's ROS domain."""
    from palm_interfaces.srv import ResetPart
    bringup = start_node([VENV_BIN / "palm-bringup", "--mu", "0"], ros_domain, "bringup-killed")
    ros.wait_for_service(ResetPart, "/palm_sim/reset", process=bringup)
    nodes = _children(bringup.proc.pid)
    assert len(nodes) == 3, nodes
    bringup.proc.kill()
    bringup.proc.wait()
    deadline = time.monotonic() + 15.0
    while left := [p for p in nodes if _state(p) not in ("gone", "Z")]:
        if time.monotonic() > deadline:
            # where a node hangs instead of exiting (seen once in a fresh clone's run), then
            # the node is killed, so that it does not answer in the next test's domain
            report = "\n".join(f"pid {p}: {_cmdline(p)}\n{python_stacks(p)}" for p in left)
            for p in left:
                try:
                    os.kill(p, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            pytest.fail(f"{len(left)} node(s) still running 15 s after bringup's SIGKILL:\n{report}")
        time.sleep(0.1)


@pytest.mark.e2e
def test_ctrl_c_stops_every_node_and_exits_0(ros_domain, start_node, ros):
    """Ctrl-C in a terminal sends SIGINT to the foreground process group: bringup (its group's
    leader here) forwards it to the nodes, which run in sessions of their own, and every node
    exits 0 (bringup's status would be 1 otherwise)."""
    from palm_interfaces.srv import PlanHoming, ResetPart
    bringup = start_node([VENV_BIN / "palm-bringup", "--mu", "0"], ros_domain, "bringup-ctrl-c")
    ros.wait_for_service(ResetPart, "/palm_sim/reset", process=bringup)
    ros.wait_for_service(PlanHoming, "/palm_planner/plan_homing", process=bringup)
    nodes = _children(bringup.proc.pid)
    assert len(nodes) == 3, nodes
    os.killpg(bringup.proc.pid, signal.SIGINT)
    assert bringup.proc.wait(30.0) == 0, bringup.describe()
    assert all(_state(p) == "gone" for p in nodes), [(p, _state(p)) for p in nodes]
    out = bringup.output()
    assert "Traceback" not in out and "did not stop" not in out, bringup.describe()
    for name in ("planner", "driver", "sim"):
        assert f"[{name}] " in out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
    except OSError:
        return "(gone)"


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "gone"
