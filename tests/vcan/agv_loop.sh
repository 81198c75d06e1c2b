#!/usr/bin/env bash
# The AGV mission over real SocketCAN, as two processes (run by guest.sh as a `step`, so vcan0
# is recorded with candump meanwhile):
#
#   tests/vcan/agv_loop.sh CHANNEL OUTDIR [DESTINATION_M [OBSTACLE_AT_M]]     (default 5, 2)
#
#   1. `rtloop agv track --length-m 12 --q-m 0.01` into OUTDIR/agv_track (both sides' map);
#   2. `rtloop firmware --bus socketcan://CHANNEL --plant agv --lockstep --obstacle-at-m X
#      --truth-out OUTDIR/agv_loop.truth.jsonl` in the background: the AGV base, its plant and
#      the obstacle (over CAN the world is the firmware's), writing the plant's truth per step;
#   3. once it is up, `rtloop agv drive --hal "socketcan://CHANNEL?plant=agv&..." --destination-m
#      D --cycles-out OUTDIR/agv_loop.cycles.jsonl --out OUTDIR/agv_loop`: the navigator, its
#      decoder per cycle in the cycles file, the host's own frame log in OUTDIR/agv_loop.host.log;
#   4. SIGTERM to the firmware (its report, with the true arc length at the end, goes to
#      OUTDIR/agv_loop.firmware.log).
#
# Exit status: that of `rtloop agv drive` (0 = stopped at D, no collision), or 2 when the track
# could not be made or the firmware did not start. tests/vcan/check_agv_loop.py then checks the
# capture, the stop at D within q/2 and the wrong locks. D = 5 m with the obstacle at 2 m: the
# detour (AVOID, TURN, SEEK, ALIGN) and a locked approach in about 4200 lockstep cycles; a
# mission whose in-process score is also zero wrong locks for every seed tried (0-9; D = 3 m,
# X = 1.5 m is not: seed 0 counts 5 there, so a failure would not be the wire's). Lockstep makes
# the run independent of the emulated guest's speed; the drive's wall-clock watchdog is raised
# to 5 s and the host waits up to 60 s for the drive's heartbeat (Python starts take 10-30 s in
# the guest).
set -uo pipefail
# shellcheck source=tests/vcan/firmware.sh
source "$(dirname "${BASH_SOURCE[0]}")/firmware.sh"
CHANNEL=${1:?usage: agv_loop.sh CHANNEL OUTDIR [DESTINATION_M [OBSTACLE_AT_M]]}
OUT=${2:?usage: agv_loop.sh CHANNEL OUTDIR [DESTINATION_M [OBSTACLE_AT_M]]}
D=${3:-5}
X=${4:-2}
RTLOOP=${RTLOOP:-rtloop}
FW_LOG=$OUT/agv_loop.firmware.log
TRACK=$OUT/agv_track/track.json

"$RTLOOP" agv track --length-m 12 --q-m 0.01 --out "$OUT/agv_track" \
    || { echo "rtloop agv track failed"; exit 2; }

start_firmware "$FW_LOG" AGV_DRIVE \
    "$RTLOOP" firmware --bus "socketcan://$CHANNEL" --plant agv --track "$TRACK" --lockstep \
    --obstacle-at-m "$X" --watchdog-ms 5000 --truth-out "$OUT/agv_loop.truth.jsonl"

"$RTLOOP" agv drive --track "$TRACK" --destination-m "$D" \
    --hal "socketcan://$CHANNEL?plant=agv&heartbeat_ms=60000&log=$OUT/agv_loop.host.log" \
    --cycles-out "$OUT/agv_loop.cycles.jsonl" --out "$OUT/agv_loop" --no-figure
status=$?
echo "rtloop agv drive: exit $status"
stop_firmware "$FW_LOG"
exit "$status"
