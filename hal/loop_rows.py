"""The control loop's row writer for an arm: one log row per cycle, written by index.

``ControlLoop._record`` writes any device's row through the recorder's dict of numpy arrays.
An arm's loop runs thousands of cycles a second, and there the dict lookups, the isinstance
tests and numpy's scalar conversion on each of the row's ~20 index writes cost as much as the
control law. ``ArmRows`` resolves all of that once per chunk of the recorder: it keeps the
chunk's flat memoryviews (``Recorder.flat_views``) in a tuple, writes each scalar by index
and each joint vector with one ``struct.pack_into``. The row is the same, field for field, as
``_record``'s: the timing, ``fresh``, ``q_rad``, ``qd_rad_s``, ``sample_age_s`` and
``torque_nm`` (NaN for the plant's signals on a cycle without a measurement) and the
adapter's extras, scalar or vector.
"""

from __future__ import annotations

import math
import struct
from typing import Any

from rtloop.hal.records import Command, Measurement
from rtloop.hal.recorder import Recorder

#: the per-cycle scalars ArmRows writes, in its column order ...
SCALAR_FIELDS = ("cycle", "t_s", "deadline_s", "lateness_s", "period_s", "measured_period_s",
                 "fresh", "read_s", "update_s", "write_s", "sample_age_s")
#: ... the joint vectors ...
VECTOR_FIELDS = ("q_rad", "qd_rad_s", "torque_nm")
#: ... together: every field of ``loop.log_fields`` for an arm, besides the adapter's extras
ARM_FIELDS = SCALAR_FIELDS + VECTOR_FIELDS


class ArmRows:
    """Writes the loop's rows for an arm of ``n_joints`` into ``recorder`` (module docstring).

    ``t0_s`` is the loop's start (``t_s`` is the sample's stamp from it); ``extras`` names
    the adapter's extra signals, each a scalar or a vector field of the recorder.
    """

    def __init__(self, recorder: Recorder, n_joints: int, extras: tuple[str, ...],
                 t0_s: float) -> None:
        missing = [f for f in (*ARM_FIELDS, *extras) if f not in recorder.fields]
        if missing:
            raise ValueError(f"the recorder has no field {missing[0]!r}: ArmRows writes "
                             f"{list(ARM_FIELDS)} and the extras")
        self.recorder = recorder
        self.n = n_joints
        self.t0_s = t0_s
        self.extras = extras
        self._vector = struct.Struct(f"{n_joints}d")  # one joint vector, native doubles
        self._nan_vector = (math.nan,) * n_joints
        self._scalar_extras = tuple(recorder.fields[x][0] == () for x in extras)
        self._refresh()

    def _refresh(self) -> None:
        """Take the views of the recorder's current chunk (after a chunk filled)."""
        views = self.recorder.flat_views()
        self._scalars = tuple(views[f] for f in SCALAR_FIELDS)
        self._vectors = tuple(views[f].cast("B") for f in VECTOR_FIELDS)  # for pack_into
        cur = self.recorder.cur
        self._extra_cols: tuple[Any, ...] = tuple(
            views[x] if scalar else cur[x] for x, scalar in zip(self.extras,
                                                                 self._scalar_extras))

    def write(self, k: int, m: Measurement | None, deadline_s: float, lateness_s: float,
              dt: float, measured_s: float, p0: float, p1: float, p2: float, p3: float,
              command: Command, extras: tuple[Any, ...]) -> None:
        """Row ``k``: the sample ``m`` (None: none this cycle), the cycle's timing (perf
        marks p0..p3 around read, update and write) and the command written."""
        i = self.recorder.row
        (cycle, t_s, deadline, lateness, period, measured, fresh, read_s, update_s, write_s,
         age) = self._scalars
        q_b, qd_b, torque_b = self._vectors
        pack = self._vector.pack_into
        offset = self._vector.size * i
        cycle[i] = k
        deadline[i] = deadline_s
        lateness[i] = lateness_s
        period[i] = dt
        measured[i] = measured_s
        read_s[i] = p1 - p0
        update_s[i] = p2 - p1
        write_s[i] = p3 - p2
        if m is not None:
            t_s[i] = m.stamp_s - self.t0_s
            fresh[i] = m.fresh
            pack(q_b, offset, *m.position_rad)
            pack(qd_b, offset, *m.velocity_rad_s)
            age[i] = m.age_s
        else:
            t_s[i] = age[i] = math.nan
            fresh[i] = False
            pack(q_b, offset, *self._nan_vector)
            pack(qd_b, offset, *self._nan_vector)
        pack(torque_b, offset, *command.torque_nm)
        for col, v in zip(self._extra_cols, extras):
            col[i] = v
        if self.recorder.commit():
            self._refresh()
