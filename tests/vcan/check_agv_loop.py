"""Check the vcan AGV run: every captured frame decodes, the mission stopped at D, no wrong lock.

    python tests/vcan/check_agv_loop.py --dbc hal/wire/rtloop.dbc --destination-m 3 \\
        --candump OUT/agv_loop.candump.log --host-log OUT/agv_loop.host.log \\
        --firmware-log OUT/agv_loop.firmware.log --truth OUT/agv_loop.truth.jsonl \\
        --cycles OUT/agv_loop.cycles.jsonl --result OUT/agv_loop/result.json [--expect-detour]

The inputs are those of tests/vcan/agv_loop.sh: `rtloop firmware --plant agv --lockstep
--truth-out T` (the plant, hence the truth, is in that process) and `rtloop agv drive --hal
"socketcan://vcan0?plant=agv&log=H" --cycles-out C --out DIR` (the navigator), with candump
recording vcan0. Checks (each failure is printed on one line; exit 1 if any):

- frames: the capture and the host's own log hold frames, every frame decodes against the DBC
  (cantools, strict lengths and ranges) with a valid E2E CRC (commands in their session:
  hal.wire.capture_crc_failures); both
  directions are present (WHEEL_CMD in; READING_HEADS, WHEEL_ODOMETRY, RANGE_SENSOR out); every
  WHEEL_CMD the host logged was on the bus (same payloads, same order), at least one per cycle;
- the mission: result.json says stopped at --destination-m without a collision (and, with
  --expect-detour, an AVOID state: the obstacle was seen through RANGE_SENSOR); the firmware's
  report gives the true arc length at the end within q/2 of D (q: the track's cell length, from
  the truth file's header), agrees with the last truth line, and shows no watchdog trip;
- wrong locks: none. The rule is the in-process one, `firmware_sim.agv_mission.lock_is_wrong`
  (LOCKED on a cell that is not one of the last two mid-cell edges the sync head truly
  crossed), applied to each host cycle and the firmware step whose state that cycle read.

Pairing cycles with steps: in lockstep the firmware steps once per fresh WHEEL_CMD (also the
host's first-sample polls) and the host takes the newest state frames, so cycle k reads some
step s(k), non-decreasing in k, not always k. The pairing is taken from the data instead of
assumed: s(k) is the first step at or after s(k-1) whose encoder ticks (relative to step 0) are
the ticks the host measured (relative to its cycle 0, read before any wheel moved). A cycle no
step matches fails the check. Where consecutive steps have the same ticks (the base at rest or
creeping less than a tick), the cycle may have read any of them: a lock wrong against every
such step counts as wrong, and one right against some but wrong against others as ambiguous,
which fails too (the check cannot vouch for it).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path
from typing import Any

import can
import cantools

from candump import read_log, undecodable  # tests/vcan/candump.py, next to this script
from rtloop.agv.decoder import DecoderState
from rtloop.firmware_sim.agv_mission import lock_is_wrong
from rtloop.hal.wire import (
    FRAMES_BY_ID,
    RANGE_SENSOR_ID,
    READING_HEADS_ID,
    WHEEL_CMD_ID,
    WHEEL_ODOMETRY_ID,
    capture_crc_failures,
)

TRUTH_FORMAT = "rtloop-agv-truth/1"     # firmware_sim.app.TruthLog
CYCLES_FORMAT = "rtloop-agv-cycles/1"   # tools.agv_drive.CycleLog
NEEDED_IDS = (WHEEL_CMD_ID, READING_HEADS_ID, WHEEL_ODOMETRY_ID, RANGE_SENSOR_ID)
REPORT_S = re.compile(r"agv: true arc length (-?[0-9.]+) m, lateral offset (-?[0-9.]+) mm, "
                      r"collided (yes|no)")
REPORT_TRIPS = re.compile(r"watchdog trips (\d+)")
REPORT_DIGITS_M = 1e-4                  # the report prints the arc length to 0.1 mm


def check_frames(name: str, frames: list[tuple[int, bytes]]) -> list[str]:
    """Each needed frame is present and every frame passes its E2E CRC."""
    if not frames:
        return [f"{name}: no frames"]
    ids = {fid for fid, _ in frames}
    problems = [f"{name}: no frame 0x{need:03X} ({FRAMES_BY_ID[need].name})"
                for need in NEEDED_IDS if need not in ids]
    bad_crc = capture_crc_failures(frames)   # commands in the session the capture names
    if bad_crc:
        fid, data = bad_crc[0]
        problems.append(f"{name}: {len(bad_crc)} frames fail the E2E CRC, first "
                        f"{fid:03X}#{data.hex().upper()}")
    return problems


def read_jsonl(path: Path, fmt: str) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """(header, records) of a JSON-lines file whose header names ``fmt``."""
    lines = [json.loads(line) for line in path.read_text(encoding="ascii").splitlines()
             if line.strip()]
    if not lines or lines[0].get("format") != fmt:
        raise ValueError(f"{path}: expected a first line with format {fmt!r}")
    return lines[0], lines[1:]


def ticks(rad: list[float], origin: list[float], counts_per_rev: int) -> tuple[int, int]:
    """Encoder angles relative to ``origin`` as whole ticks (both sides quantise to ticks)."""
    k = counts_per_rev / math.tau
    return round((rad[0] - origin[0]) * k), round((rad[1] - origin[1]) * k)


def score_locks(cycles: list[dict[str, Any]], steps: list[dict[str, Any]],
                counts_per_rev: int) -> tuple[dict[str, int], list[str]]:
    """Pair each cycle with the step it read (module doc) and count wrong locks.

    Returns counts (locked, wrong, ambiguous, max_lag, min_lag) and problems (unpaired).
    """
    counts = {"locked": 0, "wrong": 0, "ambiguous": 0, "max_lag": 0, "min_lag": 0}
    if not cycles or not steps:
        return counts, ["wrong locks: no cycles or no truth steps to pair"]
    step_ticks = [ticks(s["encoder_rad"], steps[0]["encoder_rad"], counts_per_rev)
                  for s in steps]
    lags: list[int] = []
    j = 0
    for c in cycles:
        want = ticks(c["wheel_rad"], cycles[0]["wheel_rad"], counts_per_rev)
        while j < len(steps) and step_ticks[j] != want:
            j += 1
        if j == len(steps):
            return counts, [f"wrong locks: cycle {c['cycle']} measured ticks {want} (from its "
                            "cycle 0), which no later firmware step has: the files do not "
                            "belong to one run"]
        end = j
        while end + 1 < len(steps) and step_ticks[end + 1] == want:
            end += 1
        lags.append(j - c["cycle"])
        if c["decoder"] != DecoderState.LOCKED.name:
            continue
        counts["locked"] += 1
        state = DecoderState[c["decoder"]]
        head = c["sync_head"]
        verdicts = {lock_is_wrong(state, c["position"], steps[i]["edge_cells"][head],
                                  steps[i + 1]["edge_cells"][head] if i + 1 < len(steps)
                                  else ())
                    for i in range(j, end + 1)}
        if verdicts == {True}:
            counts["wrong"] += 1
        elif len(verdicts) > 1:
            counts["ambiguous"] += 1
    counts["max_lag"], counts["min_lag"] = max(lags), min(lags)
    return counts, []


def check_bus(args: argparse.Namespace, db: Any, n_cycles: int) -> tuple[list[str], str]:
    problems: list[str] = []
    captured = read_log(args.candump)
    for frame, reason in undecodable(captured, db)[:10]:
        problems.append(f"candump: {frame.can_id:03X}#{frame.data.hex().upper()}: {reason}")
    problems += check_frames("candump", [(f.can_id, f.data) for f in captured])
    on_bus = [f.data for f in captured if f.can_id == WHEEL_CMD_ID]
    if len(on_bus) < n_cycles:
        problems.append(f"WHEEL_CMD: {len(on_bus)} on the bus for {n_cycles} host cycles")
    summary = f"candump {len(captured)} frames ({len(on_bus)} WHEEL_CMD)"
    if args.host_log is not None:
        host = list(can.LogReader(str(args.host_log)))
        for m in host:
            try:
                db.decode_message(m.arbitration_id, bytes(m.data))
            except Exception as error:  # noqa: BLE001 - any cantools failure is "no decode"
                problems.append(f"host log: {m.arbitration_id:03X}#{m.data.hex().upper()}: "
                                f"{error}")
                break
        problems += check_frames("host log", [(m.arbitration_id, bytes(m.data)) for m in host])
        sent = [bytes(m.data) for m in host if not m.is_rx and m.arbitration_id == WHEEL_CMD_ID]
        if sent != on_bus:
            problems.append(f"WHEEL_CMD: host logged {len(sent)}, candump saw {len(on_bus)} "
                            "(or they differ)")
        summary += f", host log {len(host)} frames"
    return problems, summary


def check_mission(args: argparse.Namespace, q_m: float, last_s_m: float
                  ) -> tuple[list[str], float | None]:
    problems: list[str] = []
    d = args.destination_m
    result = json.loads(args.result.read_text())
    if result.get("destination_m") != d:
        problems.append(f"result: destination {result.get('destination_m')} m, expected {d} m")
    if not result.get("stopped") or result.get("collided"):
        problems.append(f"result: stopped={result.get('stopped')} collided="
                        f"{result.get('collided')}: {result.get('message')}")
    states = [s["state"] for s in result.get("states", [])]
    if args.expect_detour and "AVOID" not in states:
        problems.append(f"result: no AVOID among the states {states}: the obstacle was not "
                        "seen through RANGE_SENSOR")
    report = args.firmware_log.read_text(errors="replace")
    found = REPORT_S.search(report)
    if found is None:
        return problems + ["firmware report: no 'agv: true arc length' line"], None
    true_s = float(found.group(1))
    if not abs(true_s - d) <= q_m / 2:
        problems.append(f"firmware report: true arc length {true_s} m, expected {d} m +- "
                        f"q/2 = {q_m / 2 * 1e3:g} mm")
    if found.group(3) != "no":
        problems.append("firmware report: collided yes")
    if not abs(true_s - last_s_m) <= REPORT_DIGITS_M:
        problems.append(f"firmware report: true arc length {true_s} m, but the last truth "
                        f"step has {last_s_m:.6f} m")
    trips = REPORT_TRIPS.search(report)
    if trips is None or trips.group(1) != "0":
        problems.append(f"firmware report: watchdog trips "
                        f"{None if trips is None else trips.group(1)}, expected 0")
    return problems, true_s


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dbc", type=Path, required=True)
    p.add_argument("--destination-m", type=float, required=True, help="the mission's D, m")
    p.add_argument("--candump", type=Path, required=True, help="candump -L capture of the bus")
    p.add_argument("--host-log", type=Path, help="the host backend's log=PATH.log (optional)")
    p.add_argument("--firmware-log", type=Path, required=True, help="rtloop firmware's output")
    p.add_argument("--truth", type=Path, required=True, help="rtloop firmware --truth-out")
    p.add_argument("--cycles", type=Path, required=True, help="rtloop agv drive --cycles-out")
    p.add_argument("--result", type=Path, required=True, help="agv drive's DIR/result.json")
    p.add_argument("--expect-detour", action="store_true",
                   help="the firmware had an obstacle: the mission must show AVOID")
    args = p.parse_args(argv)
    db = cantools.database.load_file(str(args.dbc))
    truth_head, steps = read_jsonl(args.truth, TRUTH_FORMAT)
    _, cycles = read_jsonl(args.cycles, CYCLES_FORMAT)
    problems: list[str] = []
    if [s["step"] for s in steps] != list(range(len(steps))):
        problems.append(f"truth: steps are not 0..{len(steps) - 1} in order")
    if not truth_head.get("lockstep"):
        problems.append("truth: the firmware did not run --lockstep (cycles cannot be paired)")

    bus_problems, bus = check_bus(args, db, len(cycles))
    q_m = float(truth_head["q_m"])
    mission_problems, true_s = check_mission(args, q_m, steps[-1]["s_m"] if steps else math.nan)
    counts, pair_problems = score_locks(cycles, steps, int(truth_head["counts_per_rev"]))
    problems += bus_problems + mission_problems + pair_problems
    if not pair_problems:
        if counts["wrong"]:
            problems.append(f"wrong locks: {counts['wrong']} of {counts['locked']} locked cycles")
        if counts["ambiguous"]:
            problems.append(f"wrong locks: {counts['ambiguous']} locked cycles are right or "
                            "wrong depending on which of the steps at the same ticks they read")
        if counts["locked"] == 0:
            problems.append("wrong locks: no cycle was LOCKED (nothing was scored)")
        if cycles and cycles[-1]["decoder"] != DecoderState.LOCKED.name:
            problems.append(f"cycles: the last cycle's decoder is {cycles[-1]['decoder']}, "
                            "expected LOCKED at the stop")

    err = "n/a" if true_s is None else f"{(true_s - args.destination_m) * 1e3:+.1f} mm"
    print(f"agv loop: {bus}; {len(cycles)} host cycles, {len(steps)} firmware steps "
          f"(step - cycle {counts['min_lag']}..{counts['max_lag']}); final true position "
          f"{true_s} m (D {args.destination_m:g} m, {err}, q/2 = {q_m / 2 * 1e3:g} mm); "
          f"wrong locks {counts['wrong']} of {counts['locked']} locked cycles, "
          f"ambiguous {counts['ambiguous']}")
    for line in problems:
        print(f"FAIL {line}")
    print("agv loop: PASS" if not problems else f"agv loop: FAIL ({len(problems)})")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
