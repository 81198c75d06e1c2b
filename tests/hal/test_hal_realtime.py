"""Real-time set-up: each technique reported, everything restored afterwards."""

from __future__ import annotations

import gc
import os
import sys

import pytest

from rtloop.hal.clock import PacedClock, SteppedClock
from rtloop.hal.realtime import RealtimeOptions, RealtimeSession


def test_session_reports_each_technique_and_restores_the_thread() -> None:
    before = (os.sched_getscheduler(0), os.sched_getaffinity(0), sys.getswitchinterval(),
              gc.isenabled())
    opts = RealtimeOptions(fifo_priority=10, cpu=0, lock_memory=False, timer_slack_ns=1000,
                           switch_interval_s=1e-4)
    with RealtimeSession(opts) as rt:
        names = [i.name for i in rt.items]
        inside = {i.name: i.applied for i in rt.items}
        assert not gc.isenabled() and sys.getswitchinterval() == pytest.approx(1e-4)
        if inside["SCHED_FIFO"]:
            assert os.sched_getscheduler(0) == os.SCHED_FIFO
        if inside["affinity"]:
            assert os.sched_getaffinity(0) == {0}
    assert names == ["affinity", "timer slack", "SCHED_FIFO", "switch interval", "gc"]
    assert all(str(i).startswith(i.name) for i in rt.items)
    after = (os.sched_getscheduler(0), os.sched_getaffinity(0), sys.getswitchinterval(),
             gc.isenabled())
    assert after == before


def test_options_are_validated() -> None:
    with pytest.raises(ValueError, match="fifo_priority"):
        RealtimeOptions(fifo_priority=100)
    with pytest.raises(ValueError, match="cpu"):
        RealtimeOptions(cpu=10_000)
    with pytest.raises(ValueError, match="spin_s"):
        PacedClock(spin_s=-1.0)


def test_clocks() -> None:
    s = SteppedClock()
    s.sleep_until(0.5)
    s.sleep_until(0.25)  # never backwards
    assert s.now() == 0.5
    p = PacedClock(spin_s=200e-6)
    target = p.now() + 0.01
    p.sleep_until(target)
    assert p.now() >= target  # never early; how late is a benchmark figure, not a test
