#!/usr/bin/env bash
# The CiA 402 closed loop over real SocketCAN, as two processes (run by guest.sh as a `step`,
# so vcan0 is recorded with candump meanwhile):
#
#   tests/vcan/cia402_loop.sh CHANNEL OUTDIR [DURATION_S]                    (default 3)
#
#   1. `rtloop firmware --profile cia402 --bus socketcan://CHANNEL --lockstep --scenario fig4
#      --period-ms 2.05` in the background: three CiA 402 drives (nodes 1, 2, 3) on the arm of
#      Fig. 4; in lockstep each SYNC advances the plant one communication cycle, the 0x1006 the
#      host writes (its cycle_us, 2.05 ms); --period-ms only matches the node's own step to it;
#   2. once it is up, `rtloop run --hal "socketcan://CHANNEL?profile=cia402&..." --controller apd
#      --stepped --duration S`: NMT reset and boot-up, SDO configuration, the power state
#      machine, then one RPDO per drive + one SYNC per cycle; its run log in
#      OUTDIR/cia402_loop.mcap, the host's own frame log in OUTDIR/cia402_loop.host.log;
#   3. SIGTERM to the firmware (its report goes to OUTDIR/cia402_loop.firmware.log).
#
# Exit status: that of `rtloop run` (0 = completed), or 2 when the firmware did not start.
# tests/vcan/check_cia402_loop.py then checks the capture (COB-IDs, PDOs against the EDS, one
# SYNC per cycle) and the convergence. Lockstep makes the run independent of the emulated
# guest's speed; the waits are raised because Python is ~17x slower there: the drives' SYNC
# watchdog floor to 5 s (--watchdog-ms), their host-heartbeat consumer to 60 s (consumer_ms),
# the host's wait for boot-up to 60 s, for an SDO reply to 10 s, for a cycle's TPDOs to 5 s,
# and the drives' heartbeat period to 2 s (the host faults after 3 missing ones).
set -uo pipefail
# shellcheck source=tests/vcan/firmware.sh
source "$(dirname "${BASH_SOURCE[0]}")/firmware.sh"
CHANNEL=${1:?usage: cia402_loop.sh CHANNEL OUTDIR [DURATION_S]}
OUT=${2:?usage: cia402_loop.sh CHANNEL OUTDIR [DURATION_S]}
DURATION=${3:-3}
RTLOOP=${RTLOOP:-rtloop}
FW_LOG=$OUT/cia402_loop.firmware.log
HAL="socketcan://$CHANNEL?profile=cia402&consumer_ms=60000&boot_ms=60000&sdo_ms=10000"
HAL+="&cycle_deadline_ms=5000&drive_heartbeat_ms=2000&log=$OUT/cia402_loop.host.log"

start_firmware "$FW_LOG" CIA402_DRIVES \
    "$RTLOOP" firmware --profile cia402 --bus "socketcan://$CHANNEL" --lockstep --scenario fig4 \
    --period-ms 2.05 --watchdog-ms 5000

"$RTLOOP" run --hal "$HAL" --controller apd --stepped --duration "$DURATION" \
    --log "$OUT/cia402_loop.mcap" --quiet
status=$?
echo "rtloop run: exit $status"
stop_firmware "$FW_LOG"
exit "$status"
