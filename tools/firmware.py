"""Play the hardware: the arm drive unit and its plant as a CAN bus node (firmware_sim).

Three joint drives with a latching command watchdog, the plant stepped at a fixed period,
quantised encoders, heartbeats and fault frames, speaking the DBC protocol of hal.wire.
--bus socketcan://CHANNEL puts the node on a SocketCAN interface; --slcan-pty makes it a
USB-CAN adapter on a new pseudo-terminal speaking SLCAN and prints "slcan pty: /dev/pts/N"
as its first line (connect with slcan:///dev/pts/N, or python-can's slcan interface).
virtual:// buses exist inside one process only: run FirmwareNode in a thread for those
(docs/firmware.md). Paced mode steps in real time; --lockstep steps one period per valid
torque command (deterministic, works on slow machines). Fault grammar: docs/firmware.md.

exit codes: 0 --duration reached, 2 usage/URL/config error, 130 SIGINT, 143 SIGTERM
(torque is zeroed and the last frames sent in every case).

examples:
  rtloop firmware --slcan-pty --lockstep --scenario fig4
  rtloop firmware --bus socketcan://vcan0 --payload-kg 0 --initial-error-mm 412 \\
      --fault corrupt-crc:every=50 --fault drive-fault:after=10
"""

from __future__ import annotations

import argparse
import signal
import threading
from types import FrameType

from control.casestudy import SCENARIOS
from control.config import load_config
from firmware_sim.app import LOCKSTEP_WATCHDOG_S, arm_node, format_report
from firmware_sim.arm_device import PLANTS, ArmSettings
from firmware_sim.device import FramePort
from firmware_sim.drive import DriveSettings
from firmware_sim.faults import GRAMMAR, parse_fault
from firmware_sim.node import NodeSettings
from hal.wire import ENCODER_COUNTS_PER_REV

HELP = "play the arm drive + plant as a CAN node (socketcan:// or an SLCAN pty)"
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


def add_arguments(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--bus", metavar="URL", help="socketcan://CHANNEL, e.g. socketcan://vcan0")
    where.add_argument("--slcan-pty", action="store_true",
                       help="be an SLCAN adapter on a new pty; prints its path first")
    p.add_argument("--plant", default="tomei3", choices=PLANTS, help="plant model")
    p.add_argument("--config", help="TOML configuration (default: the paper's arm)")
    p.add_argument("--scenario", choices=[s.name for s in SCENARIOS],
                   help="case-study scenario: sets --payload-kg and --initial-error-mm")
    p.add_argument("--payload-kg", type=float, metavar="KG",
                   help="true payload (default: [robot] payload_kg of the config)")
    start = p.add_mutually_exclusive_group()
    start.add_argument("--initial-error-mm", type=float, metavar="MM",
                       help="start at rest at q0 - delta(1,1,1), this far from the set point")
    start.add_argument("--q-init", metavar="RAD,RAD,RAD", help="start at rest here")
    p.add_argument("--counts-per-rev", type=int, default=ENCODER_COUNTS_PER_REV, metavar="N",
                   help="encoder counts per revolution (default 2^20)")
    p.add_argument("--period-ms", type=float, default=1.0, metavar="MS",
                   help="physics step and state period (default 1)")
    p.add_argument("--lockstep", action="store_true",
                   help="one physics step per valid torque command, states right after")
    p.add_argument("--watchdog-ms", type=float, metavar="MS",
                   help=f"command watchdog (default 5, lockstep {LOCKSTEP_WATCHDOG_S * 1e3:g})")
    p.add_argument("--max-delta-counter", type=int, default=2, metavar="N",
                   help="largest command counter step still fresh (default 2)")
    p.add_argument("--host-heartbeat-ms", type=float, metavar="MS",
                   help="latch HOST_HEARTBEAT_LOST after this long without one (default off)")
    p.add_argument("--fault", action="append", default=[], metavar="SPEC",
                   help=f"inject a fault, repeatable: {GRAMMAR}")
    p.add_argument("--duration", type=float, default=0.0, metavar="S",
                   help="stop after S seconds, 0 = until SIGINT/SIGTERM (default 0)")
    p.add_argument("--spin-us", type=float, default=200.0, metavar="US",
                   help="busy-wait tail before each paced deadline (default 200)")


def _q_init(text: str | None) -> tuple[float, float, float] | None:
    if text is None:
        return None
    try:
        q = tuple(float(x) for x in text.split(","))
    except ValueError:
        q = ()
    if len(q) != 3:
        raise ValueError(f"--q-init {text!r}: expected three comma-separated angles in rad, "
                         "e.g. 0,0.78,-1.57")
    return (q[0], q[1], q[2])


def _settings(args: argparse.Namespace) -> tuple[ArmSettings, NodeSettings, DriveSettings]:
    payload, error_mm = args.payload_kg, args.initial_error_mm
    if args.scenario is not None:
        if payload is not None or error_mm is not None or args.q_init is not None:
            raise ValueError(f"--scenario {args.scenario} sets the payload and the initial "
                             "error: do not also give --payload-kg, --initial-error-mm or --q-init")
        sc = next(s for s in SCENARIOS if s.name == args.scenario)
        payload, error_mm = sc.true_payload_kg, sc.initial_error_mm
    arm = ArmSettings(args.plant, payload, _q_init(args.q_init), error_mm, args.counts_per_rev)
    if args.duration < 0:
        raise ValueError(f"--duration {args.duration:g}: expected >= 0 s (0 = until a signal)")
    node = NodeSettings(period_s=args.period_ms / 1e3, lockstep=args.lockstep,
                        duration_s=args.duration or None, spin_s=args.spin_us / 1e6)
    config = load_config(args.config)
    watchdog_s = (args.watchdog_ms / 1e3 if args.watchdog_ms is not None
                  else LOCKSTEP_WATCHDOG_S if args.lockstep else 0.005)
    lim = config.robot.torque_limit_nm
    drive = DriveSettings(watchdog_s=watchdog_s, torque_limit_nm=(lim[0], lim[1], lim[2]),
                          max_delta_counter=args.max_delta_counter,
                          host_heartbeat_s=None if args.host_heartbeat_ms is None
                          else args.host_heartbeat_ms / 1e3)
    return arm, node, drive


def _open_port(args: argparse.Namespace) -> FramePort:
    if args.slcan_pty:
        from firmware_sim.slcan_pty import SlcanPty
        pty = SlcanPty()
        print(f"slcan pty: {pty.path}", flush=True)
        return pty
    from firmware_sim.bus import CanPort, parse_bus_url
    url = parse_bus_url(args.bus)
    if url.interface == "virtual":
        raise ValueError(f"--bus {args.bus}: virtual:// is python-can's in-process bus, no "
                         "other process can reach it; use socketcan://CHANNEL or --slcan-pty "
                         "(in-process: FirmwareNode in a NodeThread, see docs/firmware.md)")
    return CanPort.open(url)


def run(args: argparse.Namespace) -> int:
    arm, node_settings, drive = _settings(args)     # all validation before any I/O
    faults = [parse_fault(text) for text in args.fault]
    port = _open_port(args)
    stop = threading.Event()
    caught: list[int] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        caught.append(signum)
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in EXIT_CODES}
    node = arm_node(port, arm=arm, drive=drive, node=node_settings, faults=faults,
                    config=load_config(args.config))
    try:
        print(f"firmware: ARM_DRIVE {arm.plant}, "
              f"{'lockstep' if node_settings.lockstep else 'paced'} "
              f"{node_settings.period_s * 1e3:g} ms, watchdog {drive.watchdog_s * 1e3:g} ms, "
              f"faults: {', '.join(args.fault) or 'none'}", flush=True)
        node.run(stop)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        port.close()
        if node.device is not None:     # the report also follows an error or a signal
            print("\n".join(format_report(node, node.stats())), flush=True)
    return EXIT_CODES.get(signal.Signals(caught[0]), 1) if caught else 0
