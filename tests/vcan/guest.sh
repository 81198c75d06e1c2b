#!/usr/bin/env bash
# Runs as root INSIDE the virtme-ng guest (started by tests/vcan/run_in_vm.sh): brings up vcan0,
# runs each step with candump recording the bus, and writes the verdict to $VCAN_OUT/rc.
#
# The guest sees the host's root file system read-only at the same paths, so the project and its
# venv are used in place; only $VCAN_OUT (passed with --rwdir) reaches the host. The console is
# unreliable, so everything goes to files in $VCAN_OUT:
#   guest.log            this script's own output           steps.tsv    step, rc, seconds
#   <step>.log           a step's output                    rc           0 = every step passed
#   <step>.candump.log   candump -L of vcan0 during a step  junit-vcan.xml  pytest's report
#
# ADDING A STEP (e.g. the closed-loop firmware/controller run): either put more
# @pytest.mark.vcan tests under tests/vcan/ (the `pytest` step collects them), or add a
# `step NAME COMMAND...` line in the block marked "MORE STEPS" below.
set -uo pipefail

PROJECT=${VCAN_PROJECT:-$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)}
OUT=${VCAN_OUT:?set VCAN_OUT to a writable folder (run_in_vm.sh passes it with --rwdir)}
CHANNEL=${RTLOOP_VCAN_CHANNEL:-vcan0}
PY=${VCAN_PYTHON:-$PROJECT/.venv/bin/python}

exec >>"$OUT/guest.log" 2>&1
rc=0
trap 'echo "$rc" > "$OUT/rc"' EXIT
log() { printf '[guest %8.2fs] %s\n' "$(cut -d' ' -f1 /proc/uptime)" "$*"; }
log "booted: kernel $(uname -r), $(nproc) cpus, project $PROJECT"

# --- Environment: nothing may write outside the writable places -------------------------
# virtme-ng exports / read-only; /tmp, /var/tmp and /run are guest-RAM (an overlay or tmpfs),
# $HOME (/root) is read-only. Scratch goes to /tmp, results worth keeping to $OUT.
scratch=$(mktemp -d /tmp/rtloop-vcan.XXXXXX 2>/dev/null) \
    || scratch=$(mktemp -d "$OUT/scratch.XXXXXX")
mkdir -p "$scratch/home" "$scratch/tmp"
export HOME=$scratch/home TMPDIR=$scratch/tmp XDG_CACHE_HOME=$scratch/home/.cache
export MPLCONFIGDIR=$scratch/home/.mpl MPLBACKEND=Agg
export PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1
export HYPOTHESIS_STORAGE_DIRECTORY=$OUT/hypothesis  # failing examples survive the VM
export RTLOOP_VCAN_REQUIRED=1 RTLOOP_VCAN_CHANNEL=$CHANNEL VCAN_OUT=$OUT
export PATH=$PROJECT/.venv/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
cd "$PROJECT" || { log "FAIL: cannot cd to $PROJECT"; rc=2; exit; }
[ -x "$PY" ] || { log "FAIL: no python at $PY (run 'make test' once on the host)"; rc=2; exit; }

# --- vcan0 ---------------------------------------------------------------------------------
setup_vcan() {
    modprobe vcan || return
    ip link show "$CHANNEL" >/dev/null 2>&1 || ip link add dev "$CHANNEL" type vcan || return
    # CAN interfaces default to txqueuelen 10: a burst of more than 10 frames from one sender
    # then fails with ENOBUFS ("No buffer space available") in send(). 1000 is the usual fix.
    ip link set dev "$CHANNEL" txqueuelen 1000 || return
    ip link set dev "$CHANNEL" up || return
    ip -details link show "$CHANNEL"
}

# --- candump recording ---------------------------------------------------------------------
receivers() { cat /proc/net/can/rcvlist_* 2>/dev/null | awk -v c="$CHANNEL" '$1 == c' | wc -l; }

candump_pid=
start_candump() {  # start_candump FILE: record every frame on $CHANNEL in log format
    local before; before=$(receivers)
    # -L: log format "(stamp) vcan0 123#DEADBEEF" on stdout (can-utils 2020.11 has no -f FILE)
    # -r: a 2 MiB receive buffer so candump never drops frames while the guest is busy
    candump -L -r 2097152 "$CHANNEL" >"$1" &
    candump_pid=$!
    for _ in $(seq 200); do  # wait until its socket is bound, or frames sent now are missed
        [ "$(receivers)" -gt "$before" ] && return 0
        kill -0 "$candump_pid" 2>/dev/null || { log "candump exited at start"; return 1; }
        sleep 0.05
    done
    log "WARNING: candump did not show up in /proc/net/can within 10 s"
}
stop_candump() {
    [ -n "$candump_pid" ] || return 0
    kill -INT "$candump_pid" 2>/dev/null  # candump flushes its output and exits on SIGINT
    wait "$candump_pid" 2>/dev/null
    candump_pid=
}

# --- steps ---------------------------------------------------------------------------------
# step NAME COMMAND...: run COMMAND with candump recording $OUT/NAME.candump.log, output in
# $OUT/NAME.log; a non-zero exit fails the run (later steps still run).
step() {
    local name=$1 started status; shift
    log "step $name: $*"
    if ! start_candump "$OUT/$name.candump.log"; then
        echo -e "$name\tcandump\t0" >>"$OUT/steps.tsv"
        rc=1
        return
    fi
    started=$(date +%s.%N)
    "$@" >"$OUT/$name.log" 2>&1
    status=$?
    stop_candump
    local took; took=$(awk -v a="$started" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
    echo -e "$name\t$status\t$took" >>"$OUT/steps.tsv"
    log "step $name: rc=$status in ${took}s ($(wc -l <"$OUT/$name.candump.log") frames logged)"
    [ "$status" -eq 0 ] || rc=1
}

if ! setup_vcan; then
    log "FAIL: could not bring up $CHANNEL (is CONFIG_CAN_VCAN in this kernel?)"
    rc=3
    exit
fi

read -r -a pytest_args <<<"${VCAN_PYTEST_ARGS:-tests/vcan}"  # paths and options, space-separated
step pytest "$PY" -m pytest -m vcan -p no:cacheprovider -v -rA \
    --junitxml="$OUT/junit-vcan.xml" "${pytest_args[@]}"
# every frame candump recorded must be a well-formed log line (checks the reader on real output)
step candump_check "$PY" tests/vcan/candump.py "$OUT/pytest.candump.log"

# --- MORE STEPS ----------------------------------------------------------------------------
# The closed loop over socketcan://vcan0 as two processes (rtloop firmware --lockstep and
# rtloop run --controller apd --stepped, Fig. 4), with vcan0 recorded by candump; then every
# captured frame is decoded against the DBC and the convergence is checked (docs/can-backend.md).
step closed_loop bash tests/vcan/closed_loop.sh "$CHANNEL" "$OUT"
step closed_loop_check "$PY" tests/vcan/check_closed_loop.py --dbc hal/wire/rtloop.dbc \
    --candump "$OUT/closed_loop.candump.log" --host-log "$OUT/closed_loop.host.log" \
    --run "$OUT/closed_loop.npz"
# The AGV mission over socketcan://$CHANNEL as two processes (rtloop firmware --plant agv
# --lockstep with the obstacle, rtloop agv drive --hal ...?plant=agv), vcan0 recorded; then every
# frame is checked against the DBC and its E2E CRC, the stop at D within q/2 and the wrong locks
# (firmware --truth-out against agv drive --cycles-out; docs/vcan.md).
AGV_D=5 AGV_X=2
step agv_loop bash tests/vcan/agv_loop.sh "$CHANNEL" "$OUT" "$AGV_D" "$AGV_X"
step agv_loop_check "$PY" tests/vcan/check_agv_loop.py --dbc hal/wire/rtloop.dbc \
    --destination-m "$AGV_D" --expect-detour --candump "$OUT/agv_loop.candump.log" \
    --host-log "$OUT/agv_loop.host.log" --firmware-log "$OUT/agv_loop.firmware.log" \
    --truth "$OUT/agv_loop.truth.jsonl" --cycles "$OUT/agv_loop.cycles.jsonl" \
    --result "$OUT/agv_loop/result.json"
# The CiA 402 closed loop over socketcan://$CHANNEL as two processes (rtloop firmware --profile
# cia402 --lockstep, three drives; rtloop run --hal ...?profile=cia402 --controller apd
# --stepped, Fig. 4 for 3 s at the 2.05 ms cycle), vcan0 recorded; then every frame's COB-ID is
# a CANopen service in use, every PDO decodes with the EDS mapping the host configured, one
# SYNC per cycle, and the run converged (docs/vcan.md).
CIA402_S=3
step cia402_loop bash tests/vcan/cia402_loop.sh "$CHANNEL" "$OUT" "$CIA402_S"
step cia402_loop_check "$PY" tests/vcan/check_cia402_loop.py \
    --candump "$OUT/cia402_loop.candump.log" --run "$OUT/cia402_loop.mcap" \
    --duration-s "$CIA402_S"
# ---------------------------------------------------------------------------------------------

ip -statistics link show "$CHANNEL"
log "done: rc=$rc"
exit "$rc"
