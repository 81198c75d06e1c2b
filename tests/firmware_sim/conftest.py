"""Make the shared helpers (tests/firmware_sim/fw_helpers.py) importable."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
