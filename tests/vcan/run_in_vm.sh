#!/usr/bin/env bash
# Boot a CAN-capable kernel under QEMU (TCG) with virtme-ng and run GUEST_SCRIPT in it as root.
#
#   tests/vcan/run_in_vm.sh [GUEST_SCRIPT]        (default: tests/vcan/guest.sh)
#
# The host kernel has no CAN, so real SocketCAN/vcan tests run in a guest that boots the newest
# /boot/vmlinuz-* over a read-only view of the host's root file system (the project and its venv
# appear at the same paths). The only writable folder shared with the host is the output folder;
# the guest script writes its logs and its verdict (file `rc`) there, because the guest console
# loses lines. Install the prerequisites first: tests/vcan/setup_host.sh (or `make test-vcan`).
#
# Environment (all optional):
#   VCAN_OUT          output folder, emptied at the start     (default <project>/out/vcan)
#   VCAN_TIMEOUT      boot + guest script limit, timeout(1)   (default 25m)
#   VCAN_VM_MEMORY    guest memory; 2G doubles the TCG boot   (default 1G)
#   VCAN_VM_CPUS      guest CPUs                              (default vng's: all host CPUs)
#   VCAN_KERNEL       kernel image                            (default newest /boot/vmlinuz-*)
#   VNG_VENV          virtme-ng venv from setup_host.sh       (default /opt/vng)
#   VCAN_PYTEST_ARGS  paths/options of guest.sh's pytest step (default tests/vcan)
#
# Exit status: 0 pass; 1 a guest step failed; 2 the VM did not boot; 3 the guest script did not
# finish; 124 timed out; 64 bad usage or missing prerequisites.
set -euo pipefail

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
PROJECT=$(cd "$HERE/../.." && pwd)
OUT=${VCAN_OUT:-$PROJECT/out/vcan}
TIMEOUT=${VCAN_TIMEOUT:-25m}
MEMORY=${VCAN_VM_MEMORY:-1G}
VNG_VENV=${VNG_VENV:-/opt/vng}

say() { printf 'run_in_vm: %s\n' "$*"; }
die() { local status=$1; shift; printf 'run_in_vm: ERROR: %s\n' "$*" >&2; exit "$status"; }

[ $# -le 1 ] || die 64 "usage: $0 [GUEST_SCRIPT]"
GUEST=${1:-$HERE/guest.sh}
[ -f "$GUEST" ] || die 64 "guest script $GUEST does not exist"
GUEST=$(cd "$(dirname "$GUEST")" && pwd)/$(basename "$GUEST")

export PATH=$VNG_VENV/bin:$PATH  # vng runs virtme-run from PATH
command -v vng >/dev/null || die 64 "no vng in $VNG_VENV/bin: run tests/vcan/setup_host.sh first"
command -v qemu-system-x86_64 >/dev/null \
    || die 64 "no qemu-system-x86_64: run tests/vcan/setup_host.sh first"
KERNEL=${VCAN_KERNEL:-$(printf '%s\n' /boot/vmlinuz-* | sort -V | tail -n 1)}
if [ ! -r "$KERNEL" ]; then
    die 64 "no readable kernel image ($KERNEL): run tests/vcan/setup_host.sh"
fi
[ -x "$PROJECT/.venv/bin/python" ] \
    || say "warning: no project venv at $PROJECT/.venv (make creates it); the guest needs it"

# A fresh output folder per run; refuse to empty a folder this script did not make.
mkdir -p "$(dirname "$OUT")"
exec 9>"$OUT.lock"
flock -n 9 || die 64 "another run is using $OUT (lock $OUT.lock)"
if [ -e "$OUT" ]; then
    [ -e "$OUT/.vcan-out" ] || [ -z "$(ls -A "$OUT")" ] \
        || die 64 "refusing to empty $OUT: not an output folder of this script (no .vcan-out)"
    rm -rf "$OUT"
fi
mkdir -p "$OUT"
touch "$OUT/.vcan-out"
OUT=$(cd "$OUT" && pwd)

q() { printf '%q' "$1"; }
# The wrapper marks the boot, runs the script, and writes rc itself if the script did not.
rc_file=$(q "$OUT/rc")
guest_cmd="echo booted > $(q "$OUT/booted");"
guest_cmd+=" VCAN_OUT=$(q "$OUT") VCAN_PROJECT=$(q "$PROJECT")"
guest_cmd+=" VCAN_PYTEST_ARGS=$(q "${VCAN_PYTEST_ARGS:-tests/vcan}")"
guest_cmd+=" /bin/bash $(q "$GUEST"); s=\$?; [ -s $rc_file ] || echo \$s > $rc_file"

vng_args=(--disable-kvm  # /dev/kvm exists here but a KVM guest hangs after "Probing EDD"
    --memory "$MEMORY" --rwdir "$OUT" --cwd "$PROJECT" --user root --run "$KERNEL")
[ -z "${VCAN_VM_CPUS:-}" ] || vng_args+=(--cpus "$VCAN_VM_CPUS")

say "project $PROJECT"
say "kernel $KERNEL, memory $MEMORY, timeout $TIMEOUT, output $OUT"
say "guest script $GUEST"
started=$(date +%s)
# timeout(1) puts vng and qemu in its own process group and signals the whole group.
timeout --kill-after=60 "$TIMEOUT" vng "${vng_args[@]}" --exec "$guest_cmd" \
    </dev/null >"$OUT/console.log" 2>&1 &
vm_pid=$!
trap 'kill -TERM "$vm_pid" 2>/dev/null' INT TERM

booted_s=
last_report=$started
while kill -0 "$vm_pid" 2>/dev/null; do
    sleep 2
    now=$(date +%s)
    if [ -z "$booted_s" ] && [ -e "$OUT/booted" ]; then
        booted_s=$((now - started))
        say "guest booted after ~${booted_s} s"
    fi
    if [ $((now - last_report)) -ge 60 ]; then
        last_report=$now
        progress=$(tail -n 1 "$OUT/guest.log" 2>/dev/null || echo 'still booting')
        say "$((now - started)) s: $progress"
    fi
done
vm_rc=0
wait "$vm_pid" || vm_rc=$?
trap - INT TERM
total_s=$(( $(date +%s) - started ))
[ -n "$booted_s" ] || { [ -e "$OUT/booted" ] && booted_s="<$total_s"; } || true

# The last line is the guest pytest's count, in the plain "N passed, N failed" form.
summary() {
    [ -s "$OUT/junit-vcan.xml" ] || return 0
    python3 - "$OUT/junit-vcan.xml" <<'PY' || true
import sys, xml.etree.ElementTree as ET
suites = ET.parse(sys.argv[1]).getroot().iter("testsuite")
n = {k: 0 for k in ("tests", "failures", "errors", "skipped")}
for suite in suites:
    for k in n:
        n[k] += int(suite.get(k, 0))
passed = n["tests"] - n["failures"] - n["errors"] - n["skipped"]
print(f"vcan: {passed} passed, {n['failures'] + n['errors']} failed, {n['skipped']} skipped")
PY
}
trap summary EXIT

# Everything the guest wrote is already in $OUT (the shared folder): show it.
show() { [ -s "$1" ] || return 0; echo "===== $(basename "$1") ====="; cat "$1"; }
show "$OUT/guest.log"
for log in "$OUT"/*.log; do
    case $log in
        */guest.log | */console.log | *.candump.log) ;;
        *) show "$log" ;;
    esac
done
for log in "$OUT"/*.candump.log; do
    [ -e "$log" ] && say "$(basename "$log"): $(wc -l <"$log") frames"
done
show "$OUT/steps.tsv"
printf 'boot_s\t%s\ntotal_s\t%s\nvm_rc\t%s\n' "${booted_s:-none}" "$total_s" "$vm_rc" \
    >"$OUT/timings.tsv"
say "timings: boot ~${booted_s:-none} s, total ${total_s} s (steps.tsv has each step)"

if [ "$vm_rc" -eq 124 ] || [ "$vm_rc" -eq 137 ]; then
    tail -n 30 "$OUT/console.log" >&2 || true
    die 124 "TIMEOUT: the VM did not finish within $TIMEOUT (raise VCAN_TIMEOUT?); output in $OUT"
fi
if [ ! -e "$OUT/booted" ]; then
    echo "----- console.log (last 40 lines) -----" >&2
    tail -n 40 "$OUT/console.log" >&2 || true
    die 2 "the VM did not boot (vng exit $vm_rc); see $OUT/console.log"
fi
if [ ! -s "$OUT/rc" ]; then
    tail -n 40 "$OUT/console.log" >&2 || true
    die 3 "the guest script did not finish (no $OUT/rc; vng exit $vm_rc): crashed or out of memory?"
fi
guest_rc=$(tr -d '[:space:]' <"$OUT/rc")
[ "$guest_rc" = 0 ] \
    || die 1 "FAIL: guest step(s) failed (rc=$guest_rc); see $OUT/steps.tsv and the logs above"
say "PASS: every guest step passed (output in $OUT)"
