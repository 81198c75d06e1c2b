"""Assemble the arm firmware node from validated settings (used by ``rtloop firmware``)."""

from __future__ import annotations

from collections.abc import Iterable

from control.config import Config, load_config
from firmware_sim.arm_device import ArmDevice, ArmSettings
from firmware_sim.device import FramePort
from firmware_sim.drive import DriveSettings
from firmware_sim.faults import FaultSpec
from firmware_sim.node import FirmwareNode, NodeSettings

LOCKSTEP_WATCHDOG_S = 0.25   # lockstep hosts may be slow (emulated VMs): wall-time watchdog


def arm_node(port: FramePort, *, arm: ArmSettings = ArmSettings(),
             drive: DriveSettings | None = None, node: NodeSettings = NodeSettings(),
             faults: Iterable[FaultSpec] = (), config: Config | None = None) -> FirmwareNode:
    """A node playing the 3-joint arm behind ``port``.

    Args:
        arm: plant, initial condition, encoders.
        drive: drive firmware settings; None = defaults, with the watchdog at 5 ms paced or
            ``LOCKSTEP_WATCHDOG_S`` in lockstep, and the torque limit of the configuration.
        node: loop settings (period, lockstep, duration).
        faults: fault injection.
        config: robot configuration (default: the paper's arm).
    """
    cfg = config if config is not None else load_config()
    if drive is None:
        limit = tuple(cfg.robot.torque_limit_nm)
        drive = DriveSettings(watchdog_s=LOCKSTEP_WATCHDOG_S if node.lockstep else 0.005,
                              torque_limit_nm=(limit[0], limit[1], limit[2]))
    settings = drive

    def make(start_s: float) -> ArmDevice:
        return ArmDevice(cfg, arm, settings, node.period_s, start_s)

    return FirmwareNode(make, port, node, faults)
