"""Hypothesis profiles: exploring locally, reproducible in CI.

Locally every run draws new examples. With CI set (CI runs `.ci/run` with CI=true), every run
tests the same examples (derandomize), so that a submission passes or fails on its code, not
on the draw. Both profiles allow slow data generation: these machines are shared.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile("dev", suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("ci", derandomize=True, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci" if os.environ.get("CI") else "dev")
