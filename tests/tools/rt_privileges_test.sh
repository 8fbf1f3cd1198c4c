#!/usr/bin/env bash
# tools/rt-privileges on made-up /proc/self/status files and limits: root with CAP_SYS_NICE
# and CAP_IPC_LOCK passes, as does root with an rtprio limit of 90 and an unlimited memlock
# limit instead; each missing one fails (exit 1) naming the privilege and why it is needed;
# an unreadable status file is named. Then this process itself: the verdict matches its own
# CapEff, limits and uid.
#   rt_privileges_test.sh SOURCE_DIR WORK_DIR
set -uo pipefail
src=$1 work=$2
rm -rf "$work" && mkdir -p "$work"
tool=$src/tools/rt-privileges
pass=0 fail=0
ok() { echo "ok: $*"; pass=$((pass + 1)); }
bad() { echo "FAIL: $*"; fail=$((fail + 1)); }

# status UID CAPEFF: a status file with that effective uid and CapEff.
status() {
  printf 'Name:\tbash\nUid:\t%s\t%s\t%s\t%s\nCapEff:\t%s\n' "$1" "$1" "$1" "$1" "$2" >"$work/status"
}
# run LIMITS: the tool on $work/status with "RTPRIO MEMLOCK"; output in $work/out, code in rc.
run() {
  RTMS_RT_PROC_STATUS=$work/status RTMS_RT_ULIMITS=$1 "$tool" --as probe >"$work/out" 2>&1
  rc=$?
}
# CapEff bits: CAP_IPC_LOCK 14 (0x4000), CAP_SYS_NICE 23 (0x800000); root's full set.
both=0000000000804000 nice=0000000000800000 lock=0000000000004000 full=000001ffffffffff

status 0 "$full"; run "0 8192"
[ $rc -eq 0 ] && grep -q "CAP_SYS_NICE, CAP_IPC_LOCK, uid 0" "$work/out" && ok "root with every capability" \
  || bad "root, full set: rc=$rc $(cat "$work/out")"
status 0 "$both"; run "0 8192"
[ $rc -eq 0 ] && ok "root with just the two capabilities" || bad "root, two caps: rc=$rc $(cat "$work/out")"
status 0 0000000000000000; run "90 unlimited"
[ $rc -eq 0 ] && grep -q "rtprio limit 90, memlock limit unlimited" "$work/out" \
  && ok "root without the capabilities, with the limits instead" || bad "limits: rc=$rc $(cat "$work/out")"

status 0 "$lock"; run "89 unlimited"
[ $rc -eq 1 ] && grep -q "probe: cannot run the real-time tests here" "$work/out" \
  && grep -q "SCHED_FIFO: CAP_SYS_NICE, or an rtprio limit of 90 (ulimit -r is 89)" "$work/out" \
  && ! grep -q "locked memory:" "$work/out" && ok "no CAP_SYS_NICE, rtprio 89: SCHED_FIFO named, exit 1" \
  || bad "rtprio 89: rc=$rc $(cat "$work/out")"
status 0 "$nice"; run "0 65536"
[ $rc -eq 1 ] && grep -q "locked memory: CAP_IPC_LOCK, or an unlimited memlock limit (ulimit -l is 65536 KiB)" "$work/out" \
  && grep -q "mlockall" "$work/out" && ! grep -q "SCHED_FIFO:" "$work/out" \
  && ok "no CAP_IPC_LOCK, memlock 64 MiB: locked memory named with why, exit 1" \
  || bad "memlock: rc=$rc $(cat "$work/out")"
status 65534 "$both"; run "99 unlimited"
[ $rc -eq 1 ] && grep -q "uid 0 (this is uid 65534" "$work/out" && grep -q "chown" "$work/out" \
  && ok "not root, with both capabilities: uid 0 named with why, exit 1" || bad "uid: rc=$rc $(cat "$work/out")"
status 65534 0000000000000000; run "0 8192"
[ $rc -eq 1 ] && [ "$(grep -c '^  - ' "$work/out")" -eq 3 ] && ok "nobody: all three named" \
  || bad "nobody: rc=$rc $(cat "$work/out")"

RTMS_RT_PROC_STATUS=$work/nonexistent "$tool" >"$work/out" 2>&1
rc=$?
[ $rc -eq 1 ] && grep -q "cannot read $work/nonexistent" "$work/out" && ok "an unreadable status file is named" \
  || bad "unreadable: rc=$rc $(cat "$work/out")"

# This process: the tool's verdict against its own reading of the same facts.
cap=$(awk '$1 == "CapEff:" { print $2 }' /proc/self/status)
want=0
[ "$(id -u)" -eq 0 ] || want=1
[ $(((16#$cap >> 23) & 1)) -eq 1 ] || [ "$(ulimit -r)" = unlimited ] || [ "$(ulimit -r)" -ge 90 ] || want=1
[ $(((16#$cap >> 14) & 1)) -eq 1 ] || [ "$(ulimit -l)" = unlimited ] || want=1
"$tool" >"$work/out" 2>&1
rc=$?
[ $rc -eq $want ] && ok "this process (uid $(id -u), CapEff $cap): exit $rc, as expected" \
  || bad "this process: exit $rc, expected $want: $(cat "$work/out")"

echo "$pass passed, $fail failed"
[ $fail -eq 0 ] && [ $pass -gt 0 ]
