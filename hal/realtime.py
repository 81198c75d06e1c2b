"""Real-time set-up of the loop thread on Linux; every technique optional, none fatal.

Applied by ``RealtimeSession`` (a context manager) and undone at exit:

- SCHED_FIFO at ``fifo_priority`` (needs CAP_SYS_NICE or an rtprio limit);
- CPU affinity to ``cpu``;
- ``mlockall(MCL_CURRENT | MCL_FUTURE)`` (no page faults on the control path);
- ``gc.freeze()`` then ``gc.disable()`` (no collection pauses in the loop);
- timer slack of ``timer_slack_ns`` (``prctl(PR_SET_TIMERSLACK)``; default 50 us otherwise);
- a short interpreter switch interval, so a logging thread holding the GIL gives it back
  quickly when the loop wakes.

Each technique yields an ``RtItem`` (name, applied or not, detail): the loop reports them
at start and stores them in the log. A technique that fails is reported, never raised.
"""

from __future__ import annotations

import ctypes
import gc
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import TypeVar

_Arg = TypeVar("_Arg")

MCL_CURRENT, MCL_FUTURE = 1, 2
PR_SET_TIMERSLACK, PR_GET_TIMERSLACK = 29, 30


@dataclass(frozen=True)
class RealtimeOptions:
    """What to try; None or False skips a technique."""

    fifo_priority: int | None = 50
    cpu: int | None = None
    lock_memory: bool = True
    freeze_gc: bool = True
    timer_slack_ns: int | None = 1
    switch_interval_s: float | None = 50e-6

    def __post_init__(self) -> None:
        if self.fifo_priority is not None and not 1 <= self.fifo_priority <= 99:
            raise ValueError(f"fifo_priority = {self.fifo_priority!r}: SCHED_FIFO priorities "
                             "are 1..99 (None to keep the normal scheduler)")
        ncpu = os.cpu_count() or 1
        if self.cpu is not None and not 0 <= self.cpu < ncpu:
            raise ValueError(f"cpu = {self.cpu!r}: this machine has CPUs 0..{ncpu - 1}")


NONE = RealtimeOptions(None, None, False, False, None, None)


@dataclass(frozen=True)
class RtItem:
    name: str
    applied: bool
    detail: str

    def __str__(self) -> str:
        return f"{self.name}: {'on' if self.applied else 'unavailable'} ({self.detail})"


def _libc() -> ctypes.CDLL | None:
    try:
        return ctypes.CDLL(None, use_errno=True)
    except OSError:
        return None


def _unfreeze_gc(was_enabled: bool) -> None:
    gc.unfreeze()
    if was_enabled:
        gc.enable()


class RealtimeSession:
    """Apply ``RealtimeOptions`` to the calling thread; restore everything on exit."""

    def __init__(self, options: RealtimeOptions) -> None:
        self.options = options
        self.items: list[RtItem] = []
        # one restore action per technique applied, run in reverse order at exit
        self._undo: list[Callable[[], None]] = []

    def __enter__(self) -> RealtimeSession:
        o = self.options
        libc = _libc()
        if o.cpu is not None:
            self._try("affinity", self._affinity, o.cpu)
        if o.timer_slack_ns is not None:
            # before SCHED_FIFO: the kernel reports (and uses) no slack for RT threads
            self._try("timer slack", self._slack, (libc, o.timer_slack_ns))
        if o.fifo_priority is not None:
            self._try("SCHED_FIFO", self._fifo, o.fifo_priority)
        if o.lock_memory:
            self._try("mlockall", self._mlockall, libc)
        if o.switch_interval_s is not None:
            old = sys.getswitchinterval()
            sys.setswitchinterval(o.switch_interval_s)
            self._undo.append(lambda: sys.setswitchinterval(old))
            self.items.append(RtItem("switch interval", True,
                                     f"{o.switch_interval_s * 1e6:g} us, was {old * 1e6:g} us"))
        if o.freeze_gc:
            was = gc.isenabled()
            gc.collect()
            gc.freeze()
            gc.disable()
            self._undo.append(lambda: _unfreeze_gc(was))
            self.items.append(RtItem("gc", True, f"frozen {gc.get_freeze_count()} objects, "
                                                 "collector off in the loop"))
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        for restore in reversed(self._undo):
            try:
                restore()
            except OSError:
                pass
        self._undo.clear()

    def _try(self, name: str, fn: Callable[[_Arg], str], arg: _Arg) -> None:
        try:
            detail = fn(arg)
            self.items.append(RtItem(name, True, str(detail)))
        except (OSError, AttributeError, ValueError) as exc:
            self.items.append(RtItem(name, False, f"{type(exc).__name__}: {exc}"))

    def _affinity(self, cpu: int) -> str:
        old = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {cpu})
        self._undo.append(lambda: os.sched_setaffinity(0, old))
        return f"CPU {cpu}"

    def _fifo(self, prio: int) -> str:
        policy, old_prio = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
        self._undo.append(lambda: os.sched_setscheduler(0, policy, os.sched_param(old_prio)))
        return f"priority {prio}"

    def _mlockall(self, libc: ctypes.CDLL | None) -> str:
        if libc is None:
            raise OSError("libc not found")
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            err = ctypes.get_errno()
            raise OSError(err, os.strerror(err))
        self._undo.append(libc.munlockall)
        return "current and future pages locked"

    def _slack(self, arg: tuple[ctypes.CDLL | None, int]) -> str:
        libc, ns = arg
        if libc is None:
            raise OSError("libc not found")
        old = libc.prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
        if old < 0 or libc.prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(ns), 0, 0, 0) != 0:
            err = ctypes.get_errno()
            raise OSError(err, os.strerror(err))
        self._undo.append(
            lambda: libc.prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(int(old)), 0, 0, 0))
        return f"{ns} ns, was {old} ns"
