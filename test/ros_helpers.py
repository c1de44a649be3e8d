"""Shared end-to-end helpers: nodes as real processes, in a ROS domain of their own, and an
rclpy node in the test process to talk to them. The fixtures in conftest.py wrap these.

- `lease_domain()` (palm_driver.ros_domain, as the demo takes its domain): a ROS_DOMAIN_ID that
  no other run on this machine holds (one flock'ed file per id), with a log directory; `.env()`
  is the environment for node processes (ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST,
  ROS_LOG_DIR).
- `NodeProcess`: a command started in its own process group, output to a log file, stopped
  with a signal and, failing that, killed with its whole group.
- `RosSession`: an rclpy context and node in the test process, spun by a background thread:
  `wait_for_service`, `call`, `call_async` + `result`.
- `confirm_goal_path()`: a goal the server ends at once, sent until its response and its result
  come back: after it, a test's own goal is neither lost nor answered into the void.
- `quiet_session()`: a leased domain that no other node is seen in, and a RosSession in it (for
  tests that must be the only publisher of a topic, such as /joint_states).
"""
from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from palm_driver.ros_domain import SETTLE_S, DomainLease, lease_domain, quiet_lease

__all__ = ["ROOT", "VENV_BIN", "DomainLease", "lease_domain", "NodeProcess", "RosSession", "confirm_goal_path",
           "quiet_session", "quiet_domain"]

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = ROOT / ".venv" / "bin"
DISCOVERY_TIMEOUT = 15.0            # s; discovery sometimes takes 3 s on a loaded 2-core machine
RESEND_S = 15.0                     # s; a service call unanswered this long is sent again (RosSession.call)


class NodeProcess:
    """A node (any command) in its own process group; stdout and stderr go to `log`."""

    def __init__(self, cmd: list[str], env: dict[str, str], log: Path, cwd: Path = ROOT):
        self.cmd = [str(c) for c in cmd]
        self.log = log
        with log.open("w") as out:
            self.proc = subprocess.Popen(self.cmd, env=env, cwd=cwd, stdout=out, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL, start_new_session=True)

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        return self.log.read_text(errors="replace")

    def describe(self, lines: int = 20) -> str:
        """Whether it runs, and the end of its output: for failure messages."""
        state = "running" if self.alive else f"exited with status {self.proc.returncode}"
        tail = "\n".join(self.output().splitlines()[-lines:])
        return f"\n{self.cmd[0]} {state}; its output ends:\n{tail}"

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Send `sig` and wait for the exit status; kill the whole group if it does not exit."""
        if self.alive:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            stacks = self.stacks()
            self.kill()
            raise AssertionError(f"{self.cmd[0]} did not exit within {timeout:g} s of signal {sig}; "
                                 f"where its threads were:\n{stacks}{self.describe()}") from None

    def stacks(self) -> str:
        """The Python stacks of the running process, for a failure message."""
        return python_stacks(self.proc.pid)

    def kill(self) -> None:
        """SIGKILL to the process group (the node and anything it started)."""
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait()


def python_stacks(pid: int) -> str:
    """The Python stacks of a running process (py-spy, from the venv), for a failure message."""
    spy = VENV_BIN / "py-spy"
    if not spy.exists():
        return "(no py-spy in the venv)"
    try:
        out = subprocess.run([str(spy), "dump", "--pid", str(pid)], capture_output=True, text=True, timeout=20)
    except subprocess.TimeoutExpired:
        return "(py-spy did not answer within 20 s)"
    return out.stdout + out.stderr


class RosSession:
    """An rclpy context and node in the test process, in one domain, spun by a background thread.

    Single-threaded: rclpy 7's MultiThreadedExecutor re-offers ready callbacks in a tight loop,
    and with 100 Hz topics subscribed it kept a core busy and handed messages over seconds late
    on the CI's loaded machine (as it did in the driver node, see palm_driver.driver_node)."""

    def __init__(self, domain: DomainLease, name: str = "palm_test"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_LOG_DIR=str(domain.log_dir))
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)   # Ctrl-C stays pytest's
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients: dict[tuple[Any, str], Any] = {}
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def client(self, srv_type: Any, name: str) -> Any:
        key = (srv_type, name)
        if key not in self._clients:
            self._clients[key] = self.node.create_client(srv_type, name)
        return self._clients[key]

    def wait_for_service(self, srv_type: Any, name: str, timeout: float = DISCOVERY_TIMEOUT,
                         process: NodeProcess | None = None) -> None:
        """Wait until `name` is served; when it is not, say so with the end of `process`'s output."""
        if not self.client(srv_type, name).wait_for_service(timeout_sec=timeout):
            raise AssertionError(f"service {name} did not appear within {timeout:g} s"
                                 + (process.describe() if process else ""))

    def call_async(self, srv_type: Any, name: str, request: Any) -> Any:
        return self.client(srv_type, name).call_async(request)

    @staticmethod
    def result(future: Any, timeout: float = 60.0) -> Any:
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        if not done.wait(timeout):
            raise AssertionError(f"no response within {timeout:g} s")
        return future.result()

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 60.0,
             resend_s: float = RESEND_S) -> Any:
        """The response to `request`, sent again every `resend_s` while none has come: Fast DDS
        drops a response sent before the server has discovered the client's response reader
        (the server logs "failed to send response (timeout)"; a fresh clone's test_colcon met
        it on 2026-12-24), as palm-client knows. The services called here answer a request
        sent again alike: the planner shares one answer among equal requests, and a reset
        with a seed (or a state) places the part the same way."""
        client = self.client(srv_type, name)
        done = threading.Event()
        sent: list[Any] = []
        deadline = time.monotonic() + timeout
        try:
            while True:
                future = client.call_async(request)
                future.add_done_callback(lambda _: done.set())
                sent.append(future)
                if done.wait(max(0.0, min(resend_s, deadline - time.monotonic()))):
                    return next(f for f in sent if f.done()).result()
                if time.monotonic() >= deadline:
                    raise AssertionError(f"no response within {timeout:g} s ({len(sent)} sent)")
        finally:
            for future in sent:
                if not future.done():
                    client.remove_pending_request(future)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown(timeout_sec=5.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)


def confirm_goal_path(session: RosSession, client: Any, goal: Any, ready: Any = lambda result: True,
                      attempt_s: float = 3.0, within_s: float = 60.0) -> Any:
    """The result of `goal` (one the server ends at once, such as a plan with no steps), sent
    again until a response and a result come back and `ready(result)` holds; AssertionError
    after `within_s`. wait_for_server returns once the test sees the server's endpoints, but
    Fast DDS drops a request sent before the server's request reader has matched the test's
    writer, and a response or result sent before the server has matched the test's reader
    (a CI run lost a goal response after wait_for_server and 3 s more): once one goal has gone
    the whole way, the test's own goals do. An unanswered probe may still have run; it ends at
    once, as its kind of goal does."""
    deadline = time.monotonic() + within_s
    attempts, last = 0, "no answer"
    while time.monotonic() < deadline:
        attempts += 1
        try:
            handle = session.result(client.send_goal_async(goal), timeout=attempt_s)
            if handle.accepted:
                result = session.result(handle.get_result_async(), timeout=attempt_s).result
                if ready(result):
                    return result
                last = f"not ready: {result}"
            else:
                last = "rejected"
        except AssertionError:
            last = "no answer"
        time.sleep(0.2)
    raise AssertionError(f"no goal answered within {within_s:g} s ({attempts} sent, the last: {last})")


def quiet_session(log_dir: Path, name: str, settle: float = SETTLE_S) -> tuple[DomainLease, RosSession]:
    """A leased domain in which no node but the session's own is seen after `settle` s, and that
    session (palm_driver.ros_domain.quiet_lease, the session itself looking at the graph)."""
    kept: list[RosSession] = []

    def others(lease: DomainLease) -> list[str]:
        session = RosSession(lease, name)
        time.sleep(settle)
        seen = sorted(set(session.node.get_node_names()) - {name})
        if seen:
            session.close()
        else:
            kept.append(session)
        return seen

    lease = quiet_lease(others, log_dir)
    return lease, kept[0]


@contextmanager
def quiet_domain(log_dir: Path, name: str) -> Iterator[tuple[DomainLease, RosSession]]:
    """quiet_session's lease and session, closed and released on leaving the block."""
    lease, session = quiet_session(log_dir, name)
    try:
        yield lease, session
    finally:
        session.close()
        lease.release()
