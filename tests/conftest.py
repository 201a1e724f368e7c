"""Test configuration: Hypothesis explores at random locally, reproducibly on CI."""

from __future__ import annotations

import os

from hypothesis import settings

# On CI (CI=true) the examples are derived from each test's name, so a run is repeatable;
# locally they are random, which keeps looking for new counterexamples.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
    settings.load_profile("ci")
