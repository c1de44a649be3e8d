"""The lifecycle every node executable of the suite shares: parameters checked at construction
(bad ones: one line on stderr, exit status 2), spin until SIGINT or SIGTERM, then a clean stop
(exit status 0).

Nodes subclass PalmNode and override `start` (after the executor has the node) and `stop`
(after spinning ends; True when work is left in threads that cannot be interrupted, so the
process must exit without waiting for them).
"""
from __future__ import annotations

import os
import sys
import threading
import time
from typing import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node

from palm_planner.errors import PalmInputError

SHUTDOWN_POLL_S = 0.1   # how often spin_until_shutdown looks whether the context was shut down
SHUTDOWN_GRACE_S = 2.0  # how long an error in spin may come before the signal's shutdown of the context


class PalmNode(Node):
    def start(self) -> None:
        """Begin work that runs beside the executor."""

    def stop(self) -> bool:
        """End the node's own work; True when threads are left that Python would wait for."""
        return False


def spin_until_shutdown(executor: Executor) -> None:
    """`executor.spin()`, ended within SHUTDOWN_POLL_S of its context being shut down.

    rclpy's SIGINT/SIGTERM handler triggers the executors' signal guard condition at once and
    shuts the context down from a thread of its own, natively: the context's on_shutdown
    callbacks (executor.wake among them) are not called. An executor that wakes on the guard
    condition before that shutdown finds the context still ok and waits again, until some entity
    of its nodes becomes ready: a planner answering one long request then went on to answer it,
    10 s and more after a SIGTERM (test_signal_in_the_middle_of_a_request_exits_0, 2 runs of 5).
    A thread watching the context wakes the executor once the context is shut down; the wait then
    ends in ExternalShutdownException. (SIGINT never showed it, presumably because Python's own
    handler raises KeyboardInterrupt in the spinning thread as well.)"""
    context = executor.context
    done = threading.Event()

    def watch() -> None:
        while not done.wait(SHUTDOWN_POLL_S):
            if not context.ok():
                try:
                    executor.wake()
                except Exception:     # the executor is being shut down already: nothing to wake
                    pass
                return

    threading.Thread(target=watch, name="shutdown-watch", daemon=True).start()
    try:
        executor.spin()
    finally:
        done.set()


def shut_down_soon(context: rclpy.Context, grace: float = SHUTDOWN_GRACE_S) -> bool:
    """Whether the context is shut down within `grace` seconds: an error raised in spin just
    as a signal arrives is the signal's doing when it is. rclpy's handler shuts the context
    down from a thread of its own, and Python's raises KeyboardInterrupt in the spinning
    thread, which pybind11 turns into RuntimeError "Unable to convert call argument" when it
    lands inside a message's conversion, possibly before that shutdown has happened (the
    driver exited 1 on Ctrl-C so in one fresh-clone run)."""
    deadline = time.monotonic() + grace
    while context.ok():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def run_node(program: str, make_node: Callable[[], PalmNode], make_executor: Callable[[PalmNode], Executor],
             argv: list[str] | None = None) -> int:
    """Run one node until SIGINT or SIGTERM; the exit status (0, or 2 for bad parameters)."""
    rclpy.init(args=argv)
    try:
        node = make_node()
    except PalmInputError as e:
        print(f"{program}: {e}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    except KeyboardInterrupt:
        # Ctrl-C while the node is made (its services may be visible already, so a client can
        # have seen it and its user pressed Ctrl-C: bringup's test did so in one run of 12)
        rclpy.try_shutdown()
        return 0
    executor = make_executor(node)
    executor.add_node(node)
    node.start()
    try:
        spin_until_shutdown(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:   # RCLError, or pybind11's conversion error, from a context shut down under it
        # the signal handler shut the context down (or is about to) while the executor was
        # building its wait set (RCLError) or taking a message (RuntimeError "Unable to convert
        # call argument", seen in the driver on SIGTERM and on SIGINT in fresh-clone runs)
        if not shut_down_soon(executor.context):
            raise
    abandon = node.stop()
    executor.shutdown(timeout_sec=0 if abandon else 1.0)
    node.destroy_node()
    rclpy.try_shutdown()
    if abandon:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)
    return 0
