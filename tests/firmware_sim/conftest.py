"""Make the shared helpers (tests/firmware_sim/fw_helpers.py) importable."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))


import pytest  # noqa: E402

from fw_helpers import TEST_SESSION  # noqa: E402


@pytest.fixture(autouse=True)
def _pinned_session_nonce(monkeypatch: pytest.MonkeyPatch) -> None:
    """In-process drives draw TEST_SESSION, the session a ``fw_helpers.Host()`` speaks."""
    import rtloop.firmware_sim.drive as drive
    monkeypatch.setattr(drive, "random_session", lambda: TEST_SESSION)
