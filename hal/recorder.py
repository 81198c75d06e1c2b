"""Preallocated time-series buffers filled on the control path by plain index writes.

The loop writes row ``i`` of the current chunk's arrays and calls ``commit()``; when a
chunk is full it is appended to ``chunks`` (never touched again) and a fresh one, allocated
in advance, takes its place. ``arrays()`` concatenates everything recorded so far; the log
writer thread reads only completed chunks.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

Field = tuple[tuple[int, ...], str]  # (per-row shape, dtype)


class Recorder:
    """Rows of named fields, one array per field (see ``Field``)."""

    def __init__(self, fields: Mapping[str, Field], chunk_rows: int = 1000) -> None:
        if chunk_rows < 1:
            raise ValueError(f"chunk_rows = {chunk_rows!r}: must be >= 1")
        self.fields = dict(fields)
        self.chunk_rows = chunk_rows
        self.chunks: list[dict[str, np.ndarray]] = []
        self.row = 0
        self.cur = self._allocate()
        self._spare = self._allocate()

    def _allocate(self) -> dict[str, np.ndarray]:
        out = {}
        for name, (shape, dtype) in self.fields.items():
            a = np.empty((self.chunk_rows, *shape), dtype=dtype)
            if a.dtype.kind == "f":
                a.fill(np.nan)
            out[name] = a
        return out

    def commit(self) -> None:
        """Finish the current row."""
        self.row += 1
        if self.row == self.chunk_rows:
            self.chunks.append(self.cur)
            self.cur, self._spare = self._spare, self._allocate()
            self.row = 0

    @property
    def rows(self) -> int:
        return len(self.chunks) * self.chunk_rows + self.row

    def arrays(self, completed_only: bool = False) -> dict[str, np.ndarray]:
        """All rows recorded so far (only the completed chunks if asked)."""
        chunks = list(self.chunks)
        parts = chunks if completed_only else chunks + [{k: v[:self.row]
                                                          for k, v in self.cur.items()}]
        if not parts:
            return {k: np.empty((0, *shape), dtype=dtype)
                    for k, (shape, dtype) in self.fields.items()}
        return {k: np.concatenate([p[k] for p in parts]) for k in self.fields}
