"""Make the shared strategies module (tests/agv/agv_strategies.py) importable."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
