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
from typing import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node

from palm_planner.errors import PalmInputError


class PalmNode(Node):
    def start(self) -> None:
        """Begin work that runs beside the executor."""

    def stop(self) -> bool:
        """End the node's own work; True when threads are left that Python would wait for."""
        return False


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
    executor = make_executor(node)
    executor.add_node(node)
    node.start()
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:   # RCLError, or pybind11's conversion error, from a context shut down under it
        if rclpy.ok():
            raise
        # the signal handler shut the context down while the executor was building its wait set
        # (RCLError) or taking a message (RuntimeError "Unable to convert call argument", seen once
        # in the driver on SIGTERM in a fresh-clone run)
    abandon = node.stop()
    executor.shutdown(timeout_sec=0 if abandon else 1.0)
    node.destroy_node()
    rclpy.try_shutdown()
    if abandon:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)
    return 0
