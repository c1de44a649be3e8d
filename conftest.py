"""Hypothesis profiles for every test folder: `ci`, the default, derandomized so that a run
repeats the last one exactly and the CI never fails on a case nobody has seen before (the
fuzz tests are seeded, as issue 6 asks); `explore` (HYPOTHESIS_PROFILE=explore) draws new
random cases, for looking for bugs on purpose. Cases found that way go into the tests as
@example."""
import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
