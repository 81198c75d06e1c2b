"""Shared fixtures for the wire-protocol tests: the DBC loaded by cantools (the oracle)."""

from __future__ import annotations

import pytest
from cantools.database.can import Database

from hal.wire.generate import load_dbc


@pytest.fixture(scope="session")
def dbc() -> Database:
    return load_dbc()
