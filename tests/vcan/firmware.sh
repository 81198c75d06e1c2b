# Sourced by the two-process vcan steps (closed_loop.sh, agv_loop.sh, cia402_loop.sh): start the
# device process, wait until it is up, stop it and show its report.
#
#   start_firmware LOG NAME COMMAND...   run COMMAND in the background (output to LOG); wait up
#                                        to 120 s (a Python start in the guest takes 10-30 s)
#                                        for its start line "firmware: NAME"; exit 2 if it
#                                        dies first or never prints it. Sets $fw.
#   stop_firmware LOG                    SIGTERM, wait, then print the report from LOG.
#
# Until stop_firmware, an EXIT trap ends the firmware whatever happens to the step.

start_firmware() {
    local log=$1 name=$2
    shift 2
    "$@" >"$log" 2>&1 &
    fw=$!
    trap 'kill -TERM "$fw" 2>/dev/null; wait "$fw" 2>/dev/null' EXIT
    for _ in $(seq 1200); do
        grep -q "^firmware: $name" "$log" 2>/dev/null && break
        kill -0 "$fw" 2>/dev/null || { echo "firmware exited at start:"; cat "$log"; exit 2; }
        sleep 0.1
    done
    grep -q "^firmware: $name" "$log" || { echo "firmware did not start"; exit 2; }
    echo "firmware up: $(head -n 1 "$log")"
}

stop_firmware() {
    kill -TERM "$fw" 2>/dev/null
    wait "$fw" 2>/dev/null
    trap - EXIT
    echo "----- firmware report -----"
    cat "$1"
}
