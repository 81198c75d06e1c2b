"""Hypothesis profiles: exploring locally, reproducible in CI.

Locally every run draws new examples. With CI set (CI runs `.ci/run` with CI=true), every run
tests the same examples (derandomize), so that a submission passes or fails on its code, not
on the draw. Both profiles allow slow data generation: these machines are shared.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from tests.fresh_install import FreshInstall, make_fresh_install

settings.register_profile("dev", suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("ci", derandomize=True, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci" if os.environ.get("CI") else "dev")


@pytest.fixture(scope="session")
def fresh_install(tmp_path_factory: pytest.TempPathFactory) -> FreshInstall:
    """The project installed from a copy into a new venv, beside python-control (slow)."""
    return make_fresh_install(Path(tmp_path_factory.mktemp("fresh")))
