"""Fixtures of the HAL tests: fail any test that leaves a backend open (python-can style)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from rtloop.hal.backend import open_backends


@pytest.fixture(autouse=True)
def no_backend_left_open() -> Iterator[None]:
    yield
    left = open_backends()
    for b in left:
        b.close()
    assert not left, f"test left backend(s) open: {[b.description for b in left]}"
