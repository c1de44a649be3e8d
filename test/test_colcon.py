"""src/ is a ROS 2 workspace too: colcon builds the repository, cloned into the src/ of a
temporary workspace as on a manipulator PC, and the planner node starts from the install tree
the way `ros2 run palm_planner planner_node` would start it (after `source install/setup.bash`,
from any working directory, no parameters), finds the device's files in the install's
share/palm_planner/config and serves the library's plans.

The venv stands in for /opt/ros/jazzy: its bin/ comes first on PATH and AMENT_PREFIX_PATH
names it while building, as sourcing a ROS install would; the node's shell has only what
install/setup.bash sets."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace as NS

import pytest

from ros_helpers import ROOT, VENV_BIN, RosSession, lease_domain

from palm_planner.config import load_planner_settings
from palm_planner.part_io import load_part
from palm_planner.plan_io import plan_document
from palm_planner.planning import Planner
from palm_planner.ros_convert import PLAN_HOMING, MessageTypes, homing_request, part_from_request

pytestmark = [pytest.mark.e2e, pytest.mark.colcon]

PACKAGES = ("palm_interfaces", "palm_planner", "palm_sim", "palm_driver")
VENV = VENV_BIN.parent
SITE = Path("lib") / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"


def shell_env() -> dict[str, str]:
    """A new shell with the venv activated: nothing of this test process's ROS environment."""
    drop = ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH", "PYTHONPATH", "AMENT_PREFIX_PATH",
            "CMAKE_PREFIX_PATH", "COLCON_PREFIX_PATH")
    env = {k: v for k, v in os.environ.items() if k not in drop}
    env.update(PATH=f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}", VIRTUAL_ENV=str(VENV))
    return env


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    ws = tmp_path_factory.mktemp("colcon-ws")
    clone = ws / "src" / "palm_orienter"       # the repository as `git clone` puts it in a workspace
    for p in PACKAGES:
        shutil.copytree(ROOT / "src" / p, clone / "src" / p, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    shutil.copytree(ROOT / "config", clone / "config")
    env = dict(shell_env(), AMENT_PREFIX_PATH=str(VENV), CMAKE_PREFIX_PATH=str(VENV))
    build = subprocess.run([str(VENV_BIN / "colcon"), "build", "--event-handlers", "console_direct-",
                            "--cmake-args", f"-DPython3_EXECUTABLE={VENV_BIN / 'python'}", "-DBUILD_TESTING=OFF"],
                           cwd=ws, env=env, capture_output=True, text=True, timeout=900)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    return ws


def test_colcon_install_tree_has_the_ros2_run_entries(workspace):
    install = workspace / "install"
    assert sorted(p.name for p in install.iterdir() if p.is_dir()) == sorted(PACKAGES)
    for package, script in (("palm_planner", "planner_node"), ("palm_planner", "palm-plan"),
                            ("palm_driver", "palm-client"), ("palm_sim", "palm-sim")):
        exe = install / package / "lib" / package / script
        assert exe.is_file() and os.access(exe, os.X_OK), exe
        assert (install / package / "share" / "ament_index" / "resource_index" / "packages" / package).is_file()
    assert (install / "palm_interfaces" / "share" / "palm_interfaces" / "srv" / "PlanHoming.srv").is_file()
    config = install / "palm_planner" / "share" / "palm_planner" / "config"
    assert (config / "device.yaml").read_text() == (ROOT / "config" / "device.yaml").read_text()
    assert (config / "parts" / "pentagon.yaml").is_file()


def test_planner_node_from_the_install_tree_serves(workspace, start_node, tmp_path):
    from palm_interfaces.srv import PlanHoming

    from palm_planner.ros_types import message_types

    exe = workspace / "install" / "palm_planner" / "lib" / "palm_planner" / "planner_node"
    command = f"cd / && source {workspace / 'install' / 'setup.bash'} && exec {exe}"
    domain = lease_domain(tmp_path / "log")
    session = RosSession(domain, "palm_test_colcon")
    try:
        node = start_node(["bash", "-c", command], domain, "colcon-planner", shell_env())
        session.wait_for_service(PlanHoming, PLAN_HOMING, process=node)
        pentagon = load_part(ROOT / "config" / "parts" / "pentagon.yaml")
        response = session.call(PlanHoming, PLAN_HOMING, homing_request(pentagon, 9, None, (0.0, 0.0),
                                                                        message_types()))
        assert response.success, response.message
        part_m = part_from_request(homing_request(pentagon, 9, None, None, MessageTypes(NS, NS, NS, NS)))
        expected = plan_document(Planner(part_m, load_planner_settings(ROOT / "config", 0.0, 0.0)).plan(9))
        assert json.loads(response.plan_json) == expected
        # the node's interface package is the install tree's (its C libraries may resolve to the
        # venv's copies, built from the same files: the ROS wheels' bootstrap reorders LD_LIBRARY_PATH)
        maps = Path(f"/proc/{node.proc.pid}/maps").read_text()
        assert str(workspace / "install" / "palm_interfaces" / SITE / "palm_interfaces") in maps
        assert node.stop(signal.SIGINT) == 0
    finally:
        session.close()
        start_node.kill_in(domain)
        domain.release()
    assert "Traceback" not in node.output()


def test_sourced_shell_imports_the_install_tree(workspace):
    """What the node's shell imports: the workspace's packages, not the venv's editable ones."""
    code = ("import palm_planner.planner_node as n, palm_interfaces as i, palm_planner.config as c; "
            "print(n.__file__); print(i.__file__); print(c.find_config_dir())")
    run = subprocess.run(["bash", "-c", f"source {workspace / 'install' / 'setup.bash'} && python -c '{code}'"],
                         env=shell_env(), cwd="/", capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    node_file, interfaces_file, config_dir = run.stdout.split()
    assert config_dir == str(workspace / "install" / "palm_planner" / "share" / "palm_planner" / "config")
    assert node_file == str(workspace / "install" / "palm_planner" / SITE / "palm_planner" / "planner_node.py")
    assert interfaces_file.startswith(str(workspace / "install" / "palm_interfaces"))
