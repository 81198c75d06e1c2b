"""Check the vcan closed-loop run: every captured frame decodes against the DBC, and it converged.

    python tests/vcan/check_closed_loop.py --dbc hal/wire/rtloop.dbc \\
        --candump OUT/closed_loop.candump.log --host-log OUT/closed_loop.host.log \\
        --run OUT/closed_loop.npz

Checks (each failure is printed on one line; exit 1 if any):
- the candump capture (`candump -L` of vcan0) and the host's own python-can log both hold
  frames, and every frame decodes against the DBC (cantools, strict lengths and ranges) with a
  valid E2E CRC (commands in their session: hal.wire.capture_crc_failures); both directions
  are present (TORQUE_CMD and JOINT1..3_STATE);
- every TORQUE_CMD the host logged was seen on the bus by candump (same payloads, same order);
- the run completed with every cycle fresh, the end-effector error below 0.1 mm and the payload
  estimate within 0.1 kg of the truth (0 kg in Fig. 4).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import can
import cantools

from candump import read_log, undecodable  # tests/vcan/candump.py, next to this script
from rtloop.hal.log import load_log
from rtloop.hal.wire import FRAMES_BY_ID, JOINT_STATE_IDS, TORQUE_CMD_ID, capture_crc_failures

MAX_ERROR_MM = 0.1
MAX_ESTIMATE_ERROR_KG = 0.1
TRUE_PAYLOAD_KG = 0.0


def check_frames(name: str, frames: list[tuple[int, bytes]]) -> list[str]:
    problems = []
    if not frames:
        return [f"{name}: no frames"]
    ids = {fid for fid, _ in frames}
    for need in (TORQUE_CMD_ID, *JOINT_STATE_IDS):
        if need not in ids:
            problems.append(f"{name}: no frame 0x{need:03X} ({FRAMES_BY_ID[need].name})")
    bad_crc = capture_crc_failures(frames)   # commands in the session the capture names
    if bad_crc:
        fid, data = bad_crc[0]
        problems.append(f"{name}: {len(bad_crc)} frames fail the E2E CRC, first "
                        f"{fid:03X}#{data.hex().upper()}")
    return problems


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dbc", type=Path, required=True)
    p.add_argument("--candump", type=Path, required=True, help="candump -L capture of the bus")
    p.add_argument("--host-log", type=Path, required=True, help="the backend's log=PATH.log")
    p.add_argument("--run", type=Path, required=True, help="rtloop run --log FILE.npz")
    args = p.parse_args(argv)
    db = cantools.database.load_file(str(args.dbc))
    problems: list[str] = []

    captured = read_log(args.candump)
    for frame, reason in undecodable(captured, db)[:10]:
        problems.append(f"candump: {frame.can_id:03X}#{frame.data.hex().upper()}: {reason}")
    problems += check_frames("candump", [(f.can_id, f.data) for f in captured])

    host = list(can.LogReader(str(args.host_log)))
    for m in host:
        try:
            db.decode_message(m.arbitration_id, bytes(m.data))
        except Exception as error:  # noqa: BLE001 - any cantools failure is "does not decode"
            problems.append(f"host log: {m.arbitration_id:03X}#{m.data.hex().upper()}: {error}")
            break
    problems += check_frames("host log", [(m.arbitration_id, bytes(m.data)) for m in host])
    sent = [bytes(m.data) for m in host if not m.is_rx and m.arbitration_id == TORQUE_CMD_ID]
    on_bus = [f.data for f in captured if f.can_id == TORQUE_CMD_ID]
    if sent != on_bus:
        problems.append(f"TORQUE_CMD: host logged {len(sent)}, candump saw {len(on_bus)} "
                        "(or they differ)")

    arrays, meta = load_log(args.run)
    summary = meta.get("summary", {})
    err, est = summary.get("final_error_mm"), summary.get("final_payload_estimate_kg")
    if meta.get("outcome") != "completed":
        problems.append(f"run: outcome {meta.get('outcome')!r}: {meta.get('message')}")
    if not arrays["fresh"].all():
        problems.append(f"run: {int((~arrays['fresh']).sum())} stale cycles")
    if err is None or not err < MAX_ERROR_MM:
        problems.append(f"run: final error {err} mm, expected < {MAX_ERROR_MM} mm")
    if est is None or not abs(est - TRUE_PAYLOAD_KG) < MAX_ESTIMATE_ERROR_KG:
        problems.append(f"run: payload estimate {est} kg, expected {TRUE_PAYLOAD_KG} +- "
                        f"{MAX_ESTIMATE_ERROR_KG} kg")

    print(f"candump: {len(captured)} frames; host log: {len(host)} frames "
          f"({len(sent)} TORQUE_CMD); run: {meta.get('outcome')}, {len(arrays['fresh'])} cycles, "
          f"final error {err} mm, payload estimate {est} kg")
    for line in problems:
        print(f"FAIL {line}")
    print("closed loop: PASS" if not problems else f"closed loop: FAIL ({len(problems)})")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
