"""node_runner.spin_until_shutdown: an executor whose context is shut down natively, as rclpy's
SIGINT/SIGTERM handler shuts it down (rcl_shutdown from a thread of its own, without the context's
on_shutdown callbacks, so without executor.wake), stops spinning within SHUTDOWN_POLL_S; a plain
executor.spin() goes on waiting (the planner node answered a long request 10 s after a SIGTERM
before exiting). No node is created: the executors wait on their own guard conditions only, and
nothing joins a ROS domain."""
from __future__ import annotations

import threading
import time

import pytest
import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from palm_planner.node_runner import SHUTDOWN_POLL_S, run_node, shut_down_soon, spin_until_shutdown

EXECUTORS = {"multi-threaded": lambda c: MultiThreadedExecutor(num_threads=2, context=c),
             "single-threaded": lambda c: SingleThreadedExecutor(context=c)}


def _spinning(spin, executor) -> threading.Thread:
    """`spin(executor)` in a thread; ExternalShutdownException (the single-threaded executor's
    way of ending on a shut-down context) is a normal end, as in run_node."""
    def run():
        try:
            spin(executor)
        except ExternalShutdownException:
            pass
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    time.sleep(0.3)                      # in its wait set by now
    assert thread.is_alive()
    return thread


def _shut_down_natively(context: rclpy.Context) -> None:
    """What rclpy's signal handler does: rcl_shutdown on the native context, nothing else."""
    context._Context__context.shutdown()
    assert not context.ok()


@pytest.mark.parametrize("make", EXECUTORS.values(), ids=EXECUTORS.keys())
def test_spin_ends_soon_after_a_native_shutdown_that_wakes_nothing(make):
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = make(context)
    try:
        # plain spin: still waiting a second after the shutdown (what the planner node did)
        plain = _spinning(lambda e: e.spin(), executor)
        _shut_down_natively(context)
        plain.join(1.0)
        assert plain.is_alive(), "plain spin returned by itself: the test would show nothing"
        executor.wake()
        plain.join(5.0)
        assert not plain.is_alive()
    finally:
        executor.shutdown()

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = make(context)
    try:
        watched = _spinning(spin_until_shutdown, executor)
        _shut_down_natively(context)
        started = time.monotonic()
        watched.join(5.0)
        assert not watched.is_alive(), "spin_until_shutdown still spinning 5 s after the shutdown"
        assert time.monotonic() - started < SHUTDOWN_POLL_S + 0.5
    finally:
        executor.shutdown()


def test_spin_until_shutdown_returns_on_an_ordinary_shutdown_too():
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor(context=context)
    try:
        watched = _spinning(spin_until_shutdown, executor)
        rclpy.shutdown(context=context)
        watched.join(5.0)
        assert not watched.is_alive()
    finally:
        executor.shutdown()


def test_an_error_in_spin_counts_as_the_signals_only_if_the_context_is_shut_down_soon():
    """run_node's rule for a RuntimeError out of spin: the signal's doing (exit 0) when the
    context is shut down within the grace time, even if that comes after the error (the
    signal handler's shutdown runs on a thread of its own); otherwise a real error."""
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        started = time.monotonic()
        assert not shut_down_soon(context, grace=0.3)
        assert time.monotonic() - started >= 0.3
        later = threading.Timer(0.2, _shut_down_natively, args=(context,))
        later.start()
        assert shut_down_soon(context, grace=3.0)
        later.join()
        assert shut_down_soon(context, grace=0.0)
    finally:
        rclpy.try_shutdown(context=context)


def test_ctrl_c_while_the_node_is_being_made_is_a_clean_stop():
    """SIGINT may come while a node's constructor still runs (after its services are visible):
    Python's KeyboardInterrupt there ends the process with status 0, as anywhere else."""
    def interrupted():
        raise KeyboardInterrupt

    assert run_node("palm-test-node", interrupted, lambda node: SingleThreadedExecutor(), argv=[]) == 0
    assert not rclpy.ok()
