"""Shared fixtures for the wire-protocol tests: the DBC loaded by cantools (the oracle) and
hypothesis strategies built valid by construction from the frame specs.

The strategies are handed out through the ``strategies`` fixture (use them with
``st.data()``) because pytest's importlib import mode cannot import a sibling helper module.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import pytest
from cantools.database.can import Database
from hypothesis import strategies as st

from rtloop.hal.wire.generate import load_dbc
from rtloop.hal.wire.layout import FrameSpec, SignalSpec


def raw_ranges(sig: SignalSpec) -> tuple[int, int]:
    """Raw integer range allowed by the signal's DBC min/max (and its bit width)."""
    lo = math.ceil((sig.minimum - sig.offset) / sig.scale - 1e-9)
    hi = math.floor((sig.maximum - sig.offset) / sig.scale + 1e-9)
    return max(lo, sig.raw_min), min(hi, sig.raw_max)


def physical_values(frame: FrameSpec) -> st.SearchStrategy[dict[str, Any]]:
    """Physical values of every signal except CRC, on the raw grid, inside the DBC range."""
    parts = {}
    for sig in frame.signals[1:]:
        lo, hi = raw_ranges(sig)
        if sig.scale == 1 and sig.offset == 0:
            parts[sig.name] = st.integers(lo, hi)
        else:
            parts[sig.name] = st.integers(lo, hi).map(
                lambda r, s=sig: r * s.scale + s.offset)
    return st.fixed_dictionaries(parts)


def payloads(frame: FrameSpec) -> st.SearchStrategy[bytes]:
    """Arbitrary byte strings of the frame's length."""
    return st.binary(min_size=frame.length, max_size=frame.length)


@pytest.fixture(scope="session")
def dbc() -> Database:
    return load_dbc()


@pytest.fixture(scope="session")
def strategies() -> SimpleNamespace:
    return SimpleNamespace(physical_values=physical_values, payloads=payloads)
