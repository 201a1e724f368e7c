"""Test configuration: Hypothesis explores at random locally, reproducibly on CI."""

from __future__ import annotations

import os

from hypothesis import settings

# On CI (CI=true) the examples are derived from each test's name, so a run is repeatable;
# locally they are random, which keeps looking for new counterexamples.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
    settings.load_profile("ci")

# The command line runs a first run interpreted while its compiled loop compiles in a
# detached background process (scara_pin.engines.warm).  The tests compile in the
# foreground instead, as the library does: no process outlives the test that started it,
# and whether a run is compiled does not depend on what an earlier test left in the cache.
# tests/test_first_run.py turns it on where it tests it.
os.environ["SCARA_PIN_BACKGROUND_COMPILE"] = "0"
