"""The arm as a bus device: the drive logic, the plant and the encoders behind one node.

``ArmDevice`` implements :class:`firmware_sim.device.Device`: TORQUE_CMD, CONTROL and
HOST_HEARTBEAT in; JOINT1..3_STATE (cyclic), ARM_HEARTBEAT and ARM_FAULT out. The plant is
``firmware_sim.plant.ArmPlant`` (RK4 under a held torque) stepped by a fixed period; the
holding brake is on whenever the drive is not ACTIVE, as in ``sim://``. Positions are
quantised by the encoder (``counts_per_rev``) and velocities saturate at the wire range.

Limits (``DriveSettings``): the drive checks every sample it measures, in ARMED and ACTIVE,
against ``position_min_rad .. position_max_rad`` and ``velocity_limit_rad_s``; the first
joint out of range latches FAULT (POSITION_LIMIT, or VELOCITY_LIMIT for a speed) on
that joint's channel, and the ARM_FAULT report goes out before the state frames that carry
the Fault bit, so a host names the fault, not only the bit. Each state frame names the newest
command the drive had and how many samples ago it came (``DriveUnit.command_echo``), from
which the host knows the sample's age. The torque ramp after ENABLE
(``torque_ramp_s``) runs on plant time, counted in the device's own steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from rtloop.control.casestudy import initial_offset_rad
from rtloop.control.config import Config
from rtloop.firmware_sim.device import Frame, TxCounters
from rtloop.firmware_sim.drive import (
    VELOCITY_LIMIT_CODE,
    ArmDrive,
    DriveDevice,
    DriveSettings,
)
from rtloop.firmware_sim.encoder import JointSensor
from rtloop.firmware_sim.plant import ArmPlant
from rtloop.hal.wire import (
    CONTROL_ID,
    ENCODER_COUNTS_PER_REV,
    HOST_HEARTBEAT_ID,
    JOINT_STATE_IDS,
    TORQUE_CMD_ID,
    FaultCode,
    NodeState,
    encode_joint_state,
    frame_spec,
)

PLANTS = ("tomei3",)
_VEL = frame_spec("JOINT1_STATE").signal("Velocity")
_POS = frame_spec("JOINT1_STATE").signal("Position")


@dataclass(frozen=True)
class ArmSettings:
    """The simulated arm: plant, initial condition and encoders.

    Args:
        plant: model name (``tomei3``).
        payload_kg: true payload; None = ``[robot] payload_kg`` of the configuration.
        q_init_rad: start at rest here; or
        initial_error_mm: start at rest at q0 - delta (1, 1, 1) this far (end effector) from
            the set point q0 of the configuration (the case-study scenarios); neither = q0.
        counts_per_rev: encoder counts per revolution (the wire's default 2^20).
        step_s: longest RK4 step; None = one step per period.
        noise_rad, noise_rad_s, seed: Gaussian measurement noise and its seed.
    """

    plant: str = "tomei3"
    payload_kg: float | None = None
    q_init_rad: tuple[float, float, float] | None = None
    initial_error_mm: float | None = None
    counts_per_rev: int = ENCODER_COUNTS_PER_REV
    step_s: float | None = None
    noise_rad: float = 0.0
    noise_rad_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise ValueError(f"plant = {self.plant!r}: expected one of {list(PLANTS)}")
        if self.payload_kg is not None and not (math.isfinite(self.payload_kg)
                                                and 0.0 <= self.payload_kg <= 1e3):
            raise ValueError(f"payload_kg = {self.payload_kg!r}: expected 0..1000 kg")
        if self.q_init_rad is not None and self.initial_error_mm is not None:
            raise ValueError("give q_init_rad or initial_error_mm, not both")
        if self.q_init_rad is not None and (len(self.q_init_rad) != 3 or not all(
                math.isfinite(x) for x in self.q_init_rad)):
            raise ValueError(f"q_init_rad = {self.q_init_rad!r}: expected three finite "
                             "angles in rad")
        if self.initial_error_mm is not None and not (0.0 <= self.initial_error_mm < 1000.0):
            raise ValueError(f"initial_error_mm = {self.initial_error_mm!r}: expected "
                             "0 <= mm < 1000")
        if isinstance(self.counts_per_rev, bool) or not isinstance(self.counts_per_rev, int) \
                or not 1 <= self.counts_per_rev <= 1 << 23:
            raise ValueError(f"counts_per_rev = {self.counts_per_rev!r}: expected an int in "
                             "1..2^23 (the wire's int24 position must hold one turn)")

    def initial_position_rad(self, config: Config) -> tuple[float, ...]:
        q0 = config.controller.setpoint_rad
        if self.q_init_rad is not None:
            return self.q_init_rad
        if self.initial_error_mm:
            delta = initial_offset_rad(q0, self.initial_error_mm,
                                       distance=config.robot.end_effector_distance_m)
            return tuple(x - delta for x in q0)
        return q0


def arm_drive_settings(config: Config, **firmware: Any) -> DriveSettings:
    """The arm drive's settings: its limits from ``config`` (``[robot] torque_limit_nm`` and
    the ``[drive]`` table, if any), the rest (watchdog, counters ...) from ``firmware``.

    One place turns the configuration the host's controller reads into the drive's limits,
    so ``rtloop firmware --config FILE`` and ``rtloop run --config FILE`` agree.
    """
    lim = config.robot.torque_limit_nm
    limits: dict[str, Any] = {"torque_limit_nm": (lim[0], lim[1], lim[2])}
    d = config.drive
    if d is not None:
        limits.update(position_min_rad=_three(d.position_min_rad),
                      position_max_rad=_three(d.position_max_rad),
                      velocity_limit_rad_s=_three(d.velocity_limit_rad_s),
                      torque_ramp_s=d.torque_ramp_s)
    return DriveSettings(**(limits | firmware))


def _three(v: tuple[float, ...]) -> tuple[float, float, float]:
    return (v[0], v[1], v[2])


class ArmDevice(DriveDevice):
    """Drive + plant + encoders of the 3-joint arm as one bus device (see the module doc)."""

    name = "ARM_DRIVE"
    rx_ids = frozenset({TORQUE_CMD_ID, CONTROL_ID, HOST_HEARTBEAT_ID})

    def __init__(self, config: Config, arm: ArmSettings, drive: DriveSettings,
                 period_s: float, start_s: float) -> None:
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f"period_s = {period_s!r}: expected a period > 0 s")
        payload = config.robot.payload_kg if arm.payload_kg is None else arm.payload_kg
        self.arm = arm
        self.period_s = period_s
        self.drive = ArmDrive(drive, start_s)
        self.plant = ArmPlant(config.robot.plant(payload), arm.initial_position_rad(config),
                              arm.step_s or period_s)
        self.sensor = JointSensor(3, arm.counts_per_rev, arm.noise_rad, arm.noise_rad_s,
                                  arm.seed)
        self._tx = TxCounters()
        self._pos_limit_rad = _POS.raw_max * math.tau / arm.counts_per_rev
        self.steps = 0
        self._active_s = 0.0             # plant time in ACTIVE since the last ENABLE
        self._enabled_at = math.nan      # the drive's enabled_s that _active_s counts from
        self._ramp_limited = (False, False, False)

    def step(self, dt_s: float, now_s: float) -> None:
        plant, drive = self.plant, self.drive
        if drive.state is NodeState.ACTIVE:
            if plant.brake_engaged:
                plant.release_brake()
            if drive.enabled_s != self._enabled_at:     # a new ENABLE: the ramp restarts
                self._enabled_at, self._active_s = drive.enabled_s, 0.0
            # the clamp this step is the ramp's value at its end (the first step gets dt/ramp)
            self._active_s += dt_s
            torque, cut = drive.ramped_outputs(now_s, self._active_s)
            self._ramp_limited = (cut[0], cut[1], cut[2])
            plant.hold(torque)
        else:
            self._ramp_limited = (False, False, False)
            if not plant.brake_engaged:
                plant.engage_brake()
        plant.advance_to(plant.t_s + dt_s)
        self.steps += 1

    def _check_limits(self, q: tuple[float, ...], qd: tuple[float, ...]) -> None:
        """Latch the first exceeded position or velocity limit (ARMED and ACTIVE only)."""
        drive = self.drive
        if drive.state not in (NodeState.ARMED, NodeState.ACTIVE):
            return
        st = drive.settings
        now = drive.start_s + self.plant.t_s
        for j in range(3):
            if not st.position_min_rad[j] <= q[j] <= st.position_max_rad[j]:
                drive.raise_limit_fault(
                    FaultCode.POSITION_LIMIT, j + 1,
                    f"POSITION_LIMIT on joint {j + 1}: {q[j]:.4f} rad outside "
                    f"{st.position_min_rad[j]:g} .. {st.position_max_rad[j]:g}", now)
                return
            if abs(qd[j]) > st.velocity_limit_rad_s[j]:
                drive.raise_limit_fault(
                    VELOCITY_LIMIT_CODE, j + 1,
                    f"VELOCITY_LIMIT on joint {j + 1}: |{qd[j]:.4f}| rad/s above "
                    f"{st.velocity_limit_rad_s[j]:g}", now)
                return

    def cyclic_frames(self) -> list[Frame]:
        q, qd = self.sensor.measure(self.plant.q, self.plant.qd)
        drive = self.drive
        self._check_limits(q, qd)
        enabled = drive.torque_enabled
        fault = drive.state in (NodeState.FAULT, NodeState.ESTOP)
        frames = drive.take_frames()     # a fault latched now is reported before the states
        lim = self._pos_limit_rad
        cmd_counter, cmd_age = drive.command_echo()
        for j, frame_id in enumerate(JOINT_STATE_IDS):
            pos = q[j]
            if not -lim <= pos <= lim:   # multi-turn range exceeded: saturate and latch
                drive.raise_fault(FaultCode.ENCODER_FAULT, j + 1, drive.start_s + self.plant.t_s)
                pos = min(max(pos, -lim), lim)
            vel = min(max(qd[j], _VEL.minimum), _VEL.maximum)
            frames.append((frame_id, encode_joint_state(
                j + 1, pos, vel, self._tx.take(frame_id), torque_enabled=enabled,
                torque_limited=drive.torque_limited[j] or self._ramp_limited[j], fault=fault,
                counts_per_rev=self.arm.counts_per_rev, cmd_counter=cmd_counter,
                cmd_age=cmd_age)))
        drive.note_sample()
        return frames

    def shutdown(self, now_s: float) -> list[Frame]:
        frames = self.drive.shutdown(now_s)
        self.plant.engage_brake()
        return frames + self.cyclic_frames()
