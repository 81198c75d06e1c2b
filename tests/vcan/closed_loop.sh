#!/usr/bin/env bash
# The closed loop over real SocketCAN, as two processes (run by guest.sh as a `step`, so vcan0
# is recorded with candump meanwhile):
#
#   tests/vcan/closed_loop.sh CHANNEL OUTDIR
#
#   1. `rtloop firmware --bus socketcan://CHANNEL --lockstep --scenario fig4` in the background
#      (the arm drive + plant of Fig. 4: 412 mm from the set point, payload 0 kg);
#   2. once it is up, `rtloop run --hal socketcan://CHANNEL?... --controller apd --stepped`
#      for 5 s of the case study (5000 lockstep cycles), its time series in OUTDIR/closed_loop.npz
#      and the host's own frame log in OUTDIR/closed_loop.host.log;
#   3. SIGTERM to the firmware (its report goes to OUTDIR/closed_loop.firmware.log).
#
# Exit status: that of `rtloop run` (0 = completed), or 2 when the firmware did not start.
# tests/vcan/check_closed_loop.py then checks the capture and the convergence. Lockstep makes
# the run independent of the emulated guest's speed (it is a functional test, not a timing one);
# the drive's wall-clock watchdog is raised to 5 s and the host waits up to 60 s for the drive's
# heartbeat, because each Python start takes 10-30 s in the guest.
set -uo pipefail
# shellcheck source=tests/vcan/firmware.sh
source "$(dirname "${BASH_SOURCE[0]}")/firmware.sh"
CHANNEL=${1:?usage: closed_loop.sh CHANNEL OUTDIR}
OUT=${2:?usage: closed_loop.sh CHANNEL OUTDIR}
RTLOOP=${RTLOOP:-rtloop}
FW_LOG=$OUT/closed_loop.firmware.log

start_firmware "$FW_LOG" ARM_DRIVE \
    "$RTLOOP" firmware --bus "socketcan://$CHANNEL" --lockstep --scenario fig4 \
    --watchdog-ms 5000

"$RTLOOP" run --hal "socketcan://$CHANNEL?heartbeat_ms=60000&log=$OUT/closed_loop.host.log" \
    --controller apd --stepped --duration 5 --log "$OUT/closed_loop.npz" --quiet
status=$?
echo "rtloop run: exit $status"
stop_firmware "$FW_LOG"
exit "$status"
