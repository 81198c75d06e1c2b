"""One run end to end: open the backend, run the loop, shut down safely, keep the log.

Order: check the controller's period against the loop's and parse the URL, checking its
device (errors raise ``HalConfigError`` before any I/O) -> create the log ->
install SIGINT/SIGTERM handlers -> ``configure()`` -> real-time set-up (paced only) ->
``ControlLoop.run()`` -> undo the real-time set-up -> ``close()`` -> final log write ->
restore the signal handlers. Everything from ``configure()`` on reports through
``LoopResult.outcome``; the shutdown steps run whatever happened.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rtloop.hal.adapter import Adapter
from rtloop.hal.clock import Clock, PacedClock, SteppedClock
from rtloop.hal.log import LogWriter, export_csv
from rtloop.hal.log_meta import provenance
from rtloop.hal.log_truth import with_truth
from rtloop.hal.loop import (
    ControlLoop,
    LoopResult,
    LoopSettings,
    Outcome,
    StopFlag,
    check_period,
)
from rtloop.hal.realtime import NONE, RealtimeOptions, RealtimeSession, RtItem
from rtloop.hal.recorder import Recorder
from rtloop.hal.timing import timing_stats
from rtloop.hal.url import open_backend


@dataclass(frozen=True)
class RunSpec:
    """What to run: the backend URL, the loop and the session's options.

    device: the device the controller drives (``"arm"``, ``"agv"``): a URL of another device
        is refused before any I/O; None accepts any. plant: a simulated plant's data for the
        backend (``hal.sim.SimArm`` from ``hal.sim.arm_from_config``); None: its default.
    command: how a refusal names the caller (``"rtloop run"``).
    """

    url: str
    loop: LoopSettings
    stepped: bool = True
    log_path: Path | None = None
    csv_path: Path | None = None
    realtime: RealtimeOptions = field(default_factory=RealtimeOptions)
    spin_s: float = 300e-6
    flush_every_s: float | None = None  # None: the log format's default (LogWriter)
    meta: dict[str, Any] = field(default_factory=dict)
    device: str | None = None
    plant: Any = None
    command: str = "this command"
    #: the resolved configuration, recorded in the log's provenance (never given to the HAL)
    config: Any = None


@dataclass
class SessionResult:
    loop: LoopResult
    timing: dict[str, Any]
    summary: dict[str, Any]
    realtime: list[RtItem]
    arrays: dict[str, np.ndarray] = field(repr=False)


@contextmanager
def stop_on_signals(stop: StopFlag) -> Iterator[bool]:
    """Turn SIGINT/SIGTERM into a stop request; yields False off the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield False
        return
    outcomes = {signal.SIGINT: Outcome.SIGINT, signal.SIGTERM: Outcome.SIGTERM}

    def handler(signum: int, frame: object) -> None:
        stop.outcome = outcomes[signal.Signals(signum)]
        stop.message = f"stopped by {signal.Signals(signum).name}"

    old = {s: signal.signal(s, handler) for s in outcomes}
    try:
        yield True
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def run_session(spec: RunSpec, controller: Any, adapter: Adapter, *,
                progress: Callable[[float], None] | None = None,
                on_start: Callable[[list[RtItem]], None] | None = None) -> SessionResult:
    """Run ``controller`` over ``spec.url``; see the module docstring for the sequence.

    The robot data of a simulated plant travel in ``spec.plant``, never as a configuration.
    """
    check_period(controller, spec.loop)
    clock: Clock = SteppedClock() if spec.stepped else PacedClock(spec.spin_s)
    backend = open_backend(spec.url, clock, spec.device, plant=spec.plant,
                           command=spec.command)
    adapter, fields = with_truth(adapter, backend)  # sim:// with an imperfect sensor
    recorder = Recorder(fields)
    meta = dict(spec.meta, url=spec.url, stepped=spec.stepped, loop=asdict(spec.loop),
                backend=backend.description)
    if spec.log_path is not None:  # what it takes to reproduce the run
        meta["provenance"] = provenance(spec.url, getattr(backend, "settings", None),
                                        spec.config)
    writer_prio = 1 if not spec.stepped and spec.realtime.fifo_priority else None
    writer = (LogWriter(spec.log_path, recorder, meta, adapter.derive, spec.flush_every_s,
                        writer_prio) if spec.log_path is not None else None)
    stop = StopFlag()
    items: list[RtItem] = []
    result = LoopResult(Outcome.FAULT, "not started")
    try:
        with stop_on_signals(stop):
            if writer is not None:
                writer.start()
            try:
                backend.configure()
            except Exception as exc:  # noqa: BLE001 - reported as the run's outcome
                result = LoopResult(Outcome.FAULT, f"configure failed: {exc}", error=exc)
            else:
                with RealtimeSession(NONE if spec.stepped else spec.realtime) as rt:
                    items = rt.items
                    if on_start is not None:
                        on_start(items)
                    loop = ControlLoop(backend, controller, adapter, clock, spec.loop,
                                       recorder, stop, progress)
                    result = loop.run()
            finally:
                backend.close()
    finally:
        arrays = recorder.arrays()
        timing = timing_stats(arrays, result.overruns, result.skipped_deadlines,
                              spec.loop.late_threshold_s)
        summary = adapter.summary(arrays)
        counters = getattr(backend, "counters", None)  # link counters (CAN backends)
        if callable(counters):
            summary["link"] = counters()
        if writer is not None:
            writer.close({
                "outcome": result.outcome.value, "message": result.message,
                "timing": timing, "summary": summary,
                "realtime": [asdict(i) for i in items],
                "last_command": asdict(result.last_command) if result.last_command else None,
                "zero_written": result.zero_written, "log_thread": writer.thread_note,
            })
        if spec.csv_path is not None:
            export_csv(arrays | adapter.derive(arrays), spec.csv_path)
    return SessionResult(result, timing, summary, items, arrays | adapter.derive(arrays))
