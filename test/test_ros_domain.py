"""palm_driver.ros_domain: leases keep concurrent runs apart, and a domain where other nodes
talk is passed over (the demo once met an orphaned driver and simulator in its domain)."""
from __future__ import annotations

import time

import pytest

from palm_driver.ros_domain import NoDomain, lease_domain, nodes_in_domain, quiet_lease


def test_two_leases_hold_two_domains(tmp_path):
    a, b = lease_domain(tmp_path / "a"), lease_domain(tmp_path / "b")
    try:
        assert a.domain_id != b.domain_id
        env = a.env({})
        assert env["ROS_DOMAIN_ID"] == str(a.domain_id) and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    finally:
        a.release()
        b.release()


def test_quiet_lease_passes_over_busy_domains_and_releases_them(tmp_path):
    tried = []

    def others(lease):
        tried.append(lease.domain_id)
        return ["palm_driver"] if len(tried) < 3 else []

    lease = quiet_lease(others, tmp_path)
    try:
        assert len(set(tried)) == 3 and lease.domain_id == tried[-1]
        again = lease_domain(tmp_path / "again")   # the busy ones were let go: the first is free again
        assert again.domain_id == tried[0]
        again.release()
    finally:
        lease.release()


def test_no_quiet_domain_is_one_clear_error(tmp_path):
    with pytest.raises(NoDomain, match="no quiet ROS domain: .*: palm_sim"):
        quiet_lease(lambda _: ["palm_sim"], tmp_path, attempts=2)


@pytest.mark.e2e
def test_nodes_in_domain_sees_a_running_node(start_node, tmp_path):
    from ros_helpers import VENV_BIN

    lease = lease_domain(tmp_path / "log")
    try:
        assert nodes_in_domain(lease.domain_id) == []
        node = start_node([VENV_BIN / "palm-planner-node"], lease, "planner")
        deadline = time.monotonic() + 30.0
        while "palm_planner" not in nodes_in_domain(lease.domain_id):
            assert time.monotonic() < deadline and node.alive, f"palm_planner not seen{node.describe()}"
        assert node.stop() == 0
    finally:
        lease.release()
