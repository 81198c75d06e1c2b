"""The run log: a NumPy ``.npz`` file written off the control path, always loadable.

Format: one array per signal, row k = cycle k (see docs/architecture.md for the list),
plus ``meta_json``, a 0-d string array holding a JSON object (run settings, outcome,
timing statistics). ``numpy.load(path)`` reads it without ``allow_pickle``.

Writing: a daemon thread rewrites the file from the completed chunks every
``flush_every_s`` seconds, always to a temporary file then ``os.replace`` (atomic on POSIX),
so the file on disk is a complete log of some prefix of the run even if the process dies
between flushes. ``close()`` writes every row and the final metadata.

The thread shares the GIL with the loop. If an ordinary process preempts it while it holds
the GIL, a SCHED_FIFO loop waits for it (priority inversion: measured here, wake-ups up to
3.4 ms late). ``fifo_priority`` (paced runs: 1, below the loop) keeps it running until it
lets go; it costs a few ms of CPU per flush.
"""

from __future__ import annotations

import csv
import json
import os
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rtloop.hal.recorder import Recorder

Derive = Callable[[dict[str, np.ndarray]], dict[str, np.ndarray]]


def save_npz(path: Path, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    """Write ``arrays`` and ``meta`` to ``path`` atomically (tmp file + os.replace)."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        np.savez(f, meta_json=np.array(json.dumps(meta, default=str)), **arrays)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load_log(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and the metadata of a run log."""
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k != "meta_json"}
        meta = json.loads(str(data["meta_json"])) if "meta_json" in data.files else {}
    return arrays, meta


def export_csv(arrays: dict[str, np.ndarray], path: str | Path) -> None:
    """One column per scalar signal, ``name[i]`` per element of vector signals."""
    n = len(next(iter(arrays.values()))) if arrays else 0
    columns: list[tuple[str, np.ndarray]] = []
    for name, a in arrays.items():
        if a.ndim == 1:
            columns.append((name, a))
        else:
            flat = a.reshape(n, -1)
            columns += [(f"{name}[{i}]", flat[:, i]) for i in range(flat.shape[1])]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([c for c, _ in columns])
        for k in range(n):
            w.writerow([repr(float(a[k])) if a.dtype.kind == "f" else str(a[k])
                        for _, a in columns])


class LogWriter:
    """Persist a ``Recorder`` to ``path`` from a background thread (see module docstring)."""

    def __init__(self, path: str | Path, recorder: Recorder, meta: dict[str, Any],
                 derive: Derive | None = None, flush_every_s: float = 1.0,
                 fifo_priority: int | None = None) -> None:
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise FileNotFoundError(f"log directory {str(self.path.parent)!r} does not exist")
        if not flush_every_s >= 0.0:
            raise ValueError(f"flush_every_s = {flush_every_s!r}: must be >= 0 (0 = at the "
                             "end only)")
        self.recorder = recorder
        self.meta = dict(meta)
        self.derive = derive
        self.flush_every_s = flush_every_s
        self.flushes = 0
        self.fifo_priority = fifo_priority
        self.thread_note = "not started"
        self._flushed_chunks = -1
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._write(completed_only=True)  # the file exists (and loads) from the start

    def start(self) -> None:
        if self.flush_every_s > 0.0 and self._thread is None:
            self._thread = threading.Thread(target=self._run, name="rtloop-log", daemon=True)
            self._thread.start()

    def _run(self) -> None:
        self.thread_note = "normal scheduler"
        if self.fifo_priority is not None:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.fifo_priority))
                self.thread_note = f"SCHED_FIFO {self.fifo_priority}"
            except (OSError, AttributeError) as exc:
                self.thread_note = f"normal scheduler (SCHED_FIFO refused: {exc})"
        while not self._stop.wait(self.flush_every_s):
            if len(self.recorder.chunks) != self._flushed_chunks:
                self._write(completed_only=True)

    def _write(self, completed_only: bool) -> None:
        with self._lock:
            n_chunks = len(self.recorder.chunks)
            arrays = self.recorder.arrays(completed_only=completed_only)
            if self.derive is not None:
                arrays.update(self.derive(arrays))
            meta = dict(self.meta, rows=len(next(iter(arrays.values()), [])),
                        complete=not completed_only)
            save_npz(self.path, arrays, meta)
            self._flushed_chunks = n_chunks
            self.flushes += 1

    def close(self, final_meta: dict[str, Any] | None = None) -> None:
        """Stop the thread and write every row with the final metadata."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if final_meta:
            self.meta.update(final_meta)
        self._write(completed_only=False)
