"""BackgroundBuild: a value built once on its own thread, waited for as long as one chooses."""
from __future__ import annotations

import threading

import pytest

from palm_planner.background import BackgroundBuild


def test_a_build_is_waited_for_and_its_value_kept():
    release = threading.Event()
    calls = []

    def make():
        calls.append(1)
        release.wait(10.0)
        return "library"

    build = BackgroundBuild(make)
    assert not build.wait(0.05) and not build.done
    with pytest.raises(RuntimeError, match="has not ended"):
        build.result()
    release.set()
    assert build.wait(10.0) and build.done and not build.failed
    assert build.result() == "library" and build.result() == "library" and calls == [1]


def test_the_error_of_a_build_is_raised_to_every_caller():
    def make():
        raise ValueError("bad part")

    build = BackgroundBuild(make)
    assert build.wait(10.0) and build.failed
    for _ in range(2):
        with pytest.raises(ValueError, match="bad part"):
            build.result()


def test_a_negative_wait_does_not_block():
    build = BackgroundBuild(lambda: threading.Event().wait(1.0))
    assert build.wait(-5.0) is False
