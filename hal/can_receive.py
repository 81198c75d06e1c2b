"""The receive half of a CAN cycle: joint states through E2E, the drive's system frames, counts.

A :class:`CycleReceiver` owns one ``E2EReceiver`` per JOINTn_STATE stream (and one each for
ARM_FAULT and ARM_HEARTBEAT). :meth:`CycleReceiver.receive` takes frames from the link until
every joint has one or the wait is over, then drains what is queued, so the newest frame per
joint wins; it never waits on a single reply. Frames are stamped with the caller's clock when
this loop gets them. Fault and heartbeat frames update :attr:`device_fault` /
:attr:`device_state`; one that must stop an active run is raised after the cycle's frames
are taken. No python-can here: frames arrive as python-can messages from ``hal.can_link``,
but only their ``arbitration_id``, ``data`` and flags are read.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hal.can_faults import FaultKind, can_error
from hal.errors import HalError
from hal.wire import (
    ARM_FAULT_ID,
    ARM_HEARTBEAT_ID,
    CONTROL_ID,
    FRESH,
    HOST_HEARTBEAT_ID,
    JOINT_STATE_IDS,
    TORQUE_CMD_ID,
    E2EReceiver,
    E2EStatus,
    FaultCode,
    JointState,
    NodeState,
    decode_fault,
    decode_heartbeat,
    decode_joint_state,
)

N_JOINTS = len(JOINT_STATE_IDS)
_JOINT_OF_ID = {fid: j for j, fid in enumerate(JOINT_STATE_IDS)}
_OWN_IDS = frozenset({TORQUE_CMD_ID, CONTROL_ID, HOST_HEARTBEAT_ID})
_BAD_STATES = frozenset({NodeState.FAULT, NodeState.ESTOP})
_ACCEPTED = FRESH | {E2EStatus.WRONG_SEQUENCE}  # system frames: a jump is still news
_E2E_NAMES = ("initial", "ok", "ok_some_lost", "repeated", "wrong_sequence", "error",
              "lost_frames")


@dataclass
class CanCounters:
    """Frame counts of one backend since configure() (joint-state E2E totals are added)."""

    frames_sent: int = 0
    frames_received: int = 0
    missing: int = 0            # joint states not received by a cycle's deadline
    stale_reads: int = 0        # reads that returned the last measurement (fresh False)
    polls: int = 0              # commands re-sent by read() (nothing sent since last read)
    torque_saturated: int = 0   # commands clipped to the wire's torque range
    drive_torque_limited: int = 0  # fresh samples with a TorqueLimited bit set by the drive
    unknown_frames: int = 0     # frames with an ID this backend does not expect
    bad_system_frames: int = 0  # heartbeat/fault frames failing their E2E check
    heartbeats: int = 0         # valid ARM_HEARTBEAT frames
    discarded: int = 0          # stale frames dropped unread at activate()


class CycleReceiver:
    """Per-cycle reception for the arm drive (see the module docstring)."""

    def __init__(self, description: str, counts_per_rev: int, max_delta_counter: int,
                 stats: CanCounters) -> None:
        self.description = description
        self.counts_per_rev = counts_per_rev
        self.stats = stats
        self.joints = tuple(E2EReceiver.for_frame(fid, max_delta_counter)
                            for fid in JOINT_STATE_IDS)
        self._fault_rx = E2EReceiver.for_frame(ARM_FAULT_ID, 14)
        self._heartbeat_rx = E2EReceiver.for_frame(ARM_HEARTBEAT_ID, 14)
        self.device_state: NodeState | None = None
        self.device_fault: FaultCode | None = None

    def restart_sequence(self) -> None:
        """Forget the joint streams' last counters (after dropping a backlog)."""
        for rx in self.joints:
            rx.reset()

    def e2e_counts(self) -> dict[str, int]:
        """Joint-state E2E totals over the three joints, ``state_<status>``."""
        out = {f"state_{n}": sum(getattr(rx.counts, n) for rx in self.joints)
               for n in _E2E_NAMES}
        out["state_crc_error"] = out.pop("state_error")
        return out

    def receive(self, link: Any, wait_s: float, now: Callable[[], float],
                active: bool) -> tuple[list[JointState | None], float, int]:
        """(fresh sample per joint or None, stamp of the newest, joints heard from)."""
        link.check_bus_state()
        monotonic = time.monotonic
        deadline = monotonic() + wait_s
        samples: list[JointState | None] = [None] * N_JOINTS
        seen = [False] * N_JOINTS
        n_seen = 0
        stamp = 0.0
        fault: HalError | None = None
        timeout = 0.0
        while True:
            msg = link.recv(timeout)
            if msg is None:
                if n_seen == N_JOINTS:
                    break
                timeout = deadline - monotonic()
                if timeout <= 0.0:
                    break
                continue
            t = now()
            self.stats.frames_received += 1
            j = _JOINT_OF_ID.get(msg.arbitration_id)
            if j is not None and not msg.is_error_frame and not msg.is_remote_frame:
                if not seen[j]:
                    seen[j] = True
                    n_seen += 1
                if self.joints[j].check(msg.data) in FRESH:
                    samples[j] = decode_joint_state(msg.data, j + 1, self.counts_per_rev)
                    stamp = t
            else:
                fault = fault or self.system_frame(link, msg, active)
            timeout = 0.0 if n_seen == N_JOINTS else max(0.0, deadline - monotonic())
        if fault is not None:
            raise fault
        return samples, stamp, n_seen

    def system_frame(self, link: Any, msg: Any, active: bool) -> HalError | None:
        """Handle a non-joint frame; the fault it reports (to raise after the cycle), or None.

        An error frame raises at once (``link.check_error_frame``).
        """
        link.check_error_frame(msg)
        fid, data = msg.arbitration_id, bytes(msg.data)
        if fid == ARM_FAULT_ID:
            if self._fault_rx.check(data) not in _ACCEPTED:
                self.stats.bad_system_frames += 1
                return None
            report = decode_fault(data, "ARM_DRIVE")
            self.device_fault = report.code if report.active else None
            if not (report.active and active):
                return None
            where = f"joint {report.channel}" if report.channel else "the unit"
            return can_error(self.description, FaultKind.DEVICE_FAULT,
                             f"the drive reports {report.code.name} on {where}")
        if fid == ARM_HEARTBEAT_ID:
            if self._heartbeat_rx.check(data) not in _ACCEPTED:
                self.stats.bad_system_frames += 1
                return None
            self.stats.heartbeats += 1
            self.device_state = decode_heartbeat(data, "ARM_DRIVE").state
            if active and self.device_state in _BAD_STATES:
                return can_error(self.description, FaultKind.DEVICE_STATE,
                                 f"the drive's heartbeat says {self.device_state.name}")
            return None
        if fid not in _OWN_IDS:
            self.stats.unknown_frames += 1
        return None
