"""Shared hypothesis strategies for the arm tests."""

from __future__ import annotations

import math

from hypothesis import strategies as st

angles = st.floats(min_value=-math.pi, max_value=math.pi, allow_nan=False)
joint_positions = st.tuples(angles, angles, angles)
speeds = st.floats(min_value=-5.0, max_value=5.0, allow_nan=False)
joint_velocities = st.tuples(speeds, speeds, speeds)
payloads = st.floats(min_value=0.0, max_value=10.0, allow_nan=False)
torques = st.tuples(*(st.floats(min_value=-500.0, max_value=500.0, allow_nan=False),) * 3)
