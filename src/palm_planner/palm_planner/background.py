"""A value built once on a thread of its own, so that whoever needs it can wait only as long as
their time budget allows: building a motion library with friction takes seconds to minutes
and cannot be interrupted halfway without losing the work, but a request must be answered in
time. The build goes on when a waiter gives up, and the next one finds it done. Since a build
cannot be stopped either, `BuildLimit` bounds how many are started at once."""
from __future__ import annotations

import threading
from typing import Callable, Generic, TypeVar, cast

T = TypeVar("T")


class BackgroundBuild(Generic[T]):
    """`make()` run once on a daemon thread; `wait` for it, then `result` (its value, or the
    exception it raised, raised again)."""

    def __init__(self, make: Callable[[], T], name: str = "build"):
        self._done = threading.Event()
        self._value: T | None = None
        self._error: BaseException | None = None
        self._make: Callable[[], T] | None = make
        threading.Thread(target=self._run, name=name, daemon=True).start()

    def _run(self) -> None:
        try:
            self._value = cast(Callable[[], T], self._make)()
        except BaseException as e:    # handed to every caller of result()
            self._error = e
        finally:
            self._make = None         # nothing the build needed is kept alive by it
            self._done.set()

    @property
    def done(self) -> bool:
        return self._done.is_set()

    @property
    def failed(self) -> bool:
        return self._done.is_set() and self._error is not None

    def wait(self, timeout: float | None = None) -> bool:
        """Whether the build has ended, waiting at most `timeout` seconds (None: until it has)."""
        return self._done.wait(None if timeout is None else max(timeout, 0.0))

    def result(self) -> T:
        if not self._done.is_set():
            raise RuntimeError("the build has not ended yet")
        if self._error is not None:
            raise self._error
        return cast(T, self._value)


class BuildsBusy(Exception):
    """A build was needed while the most allowed were running already."""


class BuildLimit:
    """At most `limit` of the builds started through it run at once (one with friction near 1
    runs for minutes and holds hundreds of MB, and none can be stopped halfway): starting one
    more raises BuildsBusy, naming what is being built, and starts nothing."""

    def __init__(self, limit: int):
        self.limit = limit
        self._lock = threading.Lock()
        self._running: dict[BackgroundBuild, str] = {}      # builds not ended -> what they build

    def start(self, make: Callable[[], T], name: str, what: str) -> BackgroundBuild[T]:
        """`BackgroundBuild(make, name)` if fewer than `limit` run; `what` names it to others."""
        with self._lock:
            self._running = {b: w for b, w in self._running.items() if not b.done}
            n = len(self._running)
            if n >= self.limit:
                raise BuildsBusy(f"busy: {n} motion {'library is' if n == 1 else 'libraries are'} being built "
                                 f"({'; '.join(self._running.values())}), at most {self.limit} at once (max_builds)")
            build = BackgroundBuild(make, name=name)
            self._running[build] = what
            return build

    @property
    def running(self) -> int:
        """How many builds started through it have not ended."""
        with self._lock:
            return sum(not b.done for b in self._running)
