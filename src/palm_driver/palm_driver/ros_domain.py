"""ROS domains for runs on one machine that must not meet each other's nodes (the demo, the
end-to-end tests, the ROS benchmarks): a domain id held with one flock'ed file per id, and a
check that no other node talks in it.

The lock only keeps out runs that take it too. Nodes orphaned by a killed run (their parent
gone, the lock with it) or started by hand still talk in their domain, and a second driver or
simulator there answers goals and publishes joint states: a demo run once met one and printed
every feedback twice, its palms pulled two ways. `quiet_lease` therefore also looks at the
graph and passes over a domain where it sees anyone.
"""
from __future__ import annotations

import fcntl
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

DOMAIN_IDS = range(1, 102)   # 0 is the default domain people use by hand; 101 is the last Fast DDS maps
SETTLE_S = 3.0               # discovery of the nodes already there; ~3 s on a loaded 2-core machine


@dataclass
class DomainLease:
    """A ROS domain this process holds until `release()` (or its exit)."""

    domain_id: int
    log_dir: Path
    _lock: IO = field(repr=False)

    def env(self, base: dict[str, str] | None = None) -> dict[str, str]:
        """The environment for node processes in this domain, discovery on this host only."""
        env = dict(os.environ if base is None else base)
        env.update(ROS_DOMAIN_ID=str(self.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   ROS_LOG_DIR=str(self.log_dir), PYTHONUNBUFFERED="1", RCUTILS_COLORIZED_OUTPUT="0")
        return env

    def release(self) -> None:
        self._lock.close()


class NoDomain(Exception):
    """Every domain id is held, or busy with other nodes."""


def lease_domain(log_dir: Path | None = None) -> DomainLease:
    """The first free domain id, starting from one derived from the pid so that concurrent runs
    rarely even try the same ids; `log_dir` (default: a new temporary one) for ROS_LOG_DIR."""
    start = os.getpid() % len(DOMAIN_IDS)
    for k in range(len(DOMAIN_IDS)):
        domain = DOMAIN_IDS[(start + k) % len(DOMAIN_IDS)]
        f = open(Path(tempfile.gettempdir()) / f"palm-ros-domain-{domain}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.close()
            continue
        logs = Path(log_dir or tempfile.mkdtemp(prefix=f"palm-ros-log-{domain}-"))
        logs.mkdir(parents=True, exist_ok=True)
        return DomainLease(domain, logs, f)
    raise NoDomain(f"every ROS domain id {DOMAIN_IDS.start}..{DOMAIN_IDS.stop - 1} is held by another run "
                   "on this machine: set ROS_DOMAIN_ID")


def nodes_in_domain(domain_id: int, settle_s: float = SETTLE_S) -> list[str]:
    """The names of the nodes seen in `domain_id` (this host only) after `settle_s` of discovery,
    from a node of its own that then leaves."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("palm_domain_probe", context=context)
        time.sleep(settle_s)
        names = sorted(set(node.get_node_names()) - {"palm_domain_probe"})
        node.destroy_node()
        return names
    finally:
        rclpy.try_shutdown(context=context)


def quiet_lease(others: Callable[[DomainLease], list[str]], log_dir: Path | None = None,
                attempts: int = 5) -> DomainLease:
    """A leased domain in which `others(lease)` (the nodes it sees there) is empty. Domains found
    busy stay leased until a quiet one is found, so that each attempt takes another id."""
    busy: list[tuple[DomainLease, list[str]]] = []
    try:
        for k in range(attempts):
            lease = lease_domain(None if log_dir is None else log_dir / f"domain-{k}")
            seen = others(lease)
            if not seen:
                return lease
            busy.append((lease, seen))
        raise NoDomain("no quiet ROS domain: " + "; ".join(f"{b.domain_id}: {', '.join(o)}" for b, o in busy))
    finally:
        for lease, _ in busy:
            lease.release()
