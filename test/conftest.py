"""Fixtures of the end-to-end tests, on the helpers of ros_helpers.py (this folder is put on
sys.path: pytest runs with --import-mode=importlib, which does not do that).

- `ros_domain` (session): a DomainLease, the ROS domain of this test run, one in which no other
  node was seen (ros_helpers.quiet_session: orphaned nodes of a killed run keep talking).
- `ros` (session): a RosSession in that domain.
- `types`, `PlanHoming` (session): palm_planner.ros_types' message types and the service type.
- `start_node` (session): `start_node(cmd, domain, name, base_env=None)` starts a NodeProcess
  with the domain's environment (on `base_env`, default this process's) and a log in a
  temporary folder; `start_node.kill_in(domain)` kills those of a domain that still run (a
  test does so before it releases a domain of its own); whatever still runs at the end is
  killed.
"""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from palm_driver.ros_domain import DomainLease  # noqa: E402
from ros_helpers import NodeProcess, quiet_domain  # noqa: E402


@pytest.fixture(scope="session")
def _quiet_domain(tmp_path_factory):
    with quiet_domain(tmp_path_factory.mktemp("ros-log"), "palm_test") as quiet:
        yield quiet


@pytest.fixture(scope="session")
def ros_domain(_quiet_domain):
    return _quiet_domain[0]


@pytest.fixture(scope="session")
def ros(_quiet_domain):
    return _quiet_domain[1]


class NodeStarter:
    """`start_node`: starts NodeProcesses in a domain and kills what still runs in one."""

    def __init__(self, tmp_path_factory):
        self._tmp = tmp_path_factory
        self.started: list[tuple[NodeProcess, DomainLease]] = []

    def __call__(self, cmd, domain: DomainLease, name: str, base_env=None) -> NodeProcess:
        node = NodeProcess(cmd, domain.env(base_env), self._tmp.mktemp(name) / "output.log")
        self.started.append((node, domain))
        return node

    def kill_in(self, domain: DomainLease) -> None:
        """Kill every node started in `domain` that still runs: before a test releases a domain
        of its own. Leases take the first free id, so the next test gets the same one, and a
        node left there by a failed test answered that test's requests (a fresh clone's run,
        2026-12-24: one failure became five)."""
        for node, where in self.started:
            if where is domain and node.alive:
                node.kill()


@pytest.fixture(scope="session")
def start_node(tmp_path_factory):
    starter = NodeStarter(tmp_path_factory)
    yield starter
    for node, _ in starter.started:
        if node.alive:
            node.kill()


@pytest.fixture(scope="session")
def types():
    from palm_planner.ros_types import message_types
    return message_types()


@pytest.fixture(scope="session")
def PlanHoming():
    from palm_interfaces.srv import PlanHoming
    return PlanHoming
