#!/usr/bin/env bash
# net.thread in the programs: a link-thread step that fails (a CPU this machine lacks)
# is a warning that names the step, and the program runs; under loop.require_rt the
# program refuses to start (exit 3) naming the step, as for the loop's own steps. A
# priority the host allows takes effect on the running rtms-net thread.
#   link_thread_rt_test.sh BIN_DIR SOURCE_DIR WORK_DIR
# Exit 77 (ctest: skipped; SKIP_RETURN_CODE) when a check could not run here (no SCHED_FIFO,
# no locked memory) and none failed: a check that did not run is not a pass.
set -uo pipefail
bin=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work/out"
pass=0 fail=0 skipped=0
ok() { echo "ok: $*"; pass=$((pass + 1)); }
bad() { echo "FAIL: $*"; fail=$((fail + 1)); }
skip() { echo "SKIP: $*"; skipped=$((skipped + 1)); }
cd "$work" || exit 1
"$bin/rtms-keygen" out/rtms-sim.key >/dev/null || { echo "FAIL: rtms-keygen"; exit 1; }
# The kernel picks the ports: the shipped ones may be in use by a test running beside this one.
port=(--set net.bind_port=0)
[ "$(nproc --all)" -lt 1024 ] || { echo "SKIP: this machine has CPU 1023: cannot make the step fail"; exit 77; }

for prog in slave master; do
  case $prog in
    slave) config=$src/config/sim.yaml ;;
    master) config=$src/config/sim-master.yaml ;;
  esac
  "$bin/rtms-$prog" --config "$config" "${port[@]}" --set net.thread.cpu=1023 --duration-s 0.3 -q \
    >"$work/$prog-warn.out" 2>"$work/$prog-warn.err"
  rc=$?
  [ $rc -eq 0 ] && grep -q "^rtms-$prog: warning: link thread affinity: CPU 1023 refused" "$work/$prog-warn.out" \
    && ok "rtms-$prog: a failed link-thread step is a warning, exit 0" \
    || bad "rtms-$prog without require_rt: rc=$rc $(cat "$work/$prog-warn.out" "$work/$prog-warn.err" | head -5)"

  "$bin/rtms-$prog" --config "$config" "${port[@]}" --set loop.require_rt=true --set net.thread.cpu=1023 --duration-s 0.3 -q \
    >"$work/$prog-strict.out" 2>"$work/$prog-strict.err"
  rc=$?
  if grep -q "refusing to start (require_rt)" "$work/$prog-strict.err" && ! grep -q "link thread" "$work/$prog-strict.err"; then
    # The loop's own steps (memory lock, SCHED_FIFO) refused first: not this machine's privilege.
    skip "rtms-$prog: the loop's RT set-up refuses here before the link starts: $(head -3 "$work/$prog-strict.err")"
    continue
  fi
  [ $rc -eq 3 ] && grep -q "rtms-$prog: refusing to start (require_rt)" "$work/$prog-strict.err" \
    && grep -q "link thread affinity: CPU 1023 refused" "$work/$prog-strict.err" \
    && ! grep -q "rtms-summary" "$work/$prog-strict.out" \
    && ok "rtms-$prog: under loop.require_rt it refuses to start, exit 3, naming the step" \
    || bad "rtms-$prog with require_rt: rc=$rc $(cat "$work/$prog-strict.err" | head -5)"
done

# A priority the host allows: the running slave's rtms-net thread is SCHED_FIFO at it.
"$bin/rtms-slave" --config "$src/config/sim.yaml" "${port[@]}" --set net.thread.priority=5 --duration-s 3 -q \
  >"$work/prio.out" 2>"$work/prio.err" &
pid=$!
policy=""
for _ in $(seq 1 100); do
  for t in /proc/$pid/task/*; do
    if [ "$(cat "$t/comm" 2>/dev/null)" = rtms-net ]; then
      policy=$(awk '{print $41 " " $40}' "$t/stat" 2>/dev/null)
    fi
  done
  [ -n "$policy" ] && break
  sleep 0.05
done
wait $pid
rc=$?
if grep -q "warning: link thread scheduler: SCHED_FIFO 5 refused" "$work/prio.out"; then
  skip "SCHED_FIFO is not allowed here: $(grep 'link thread scheduler' "$work/prio.out")"
else
  # /proc/PID/task/TID/stat field 41 is the policy (1 = SCHED_FIFO), 40 the rt priority.
  [ $rc -eq 0 ] && [ "$policy" = "1 5" ] && ok "net.thread.priority 5: the slave's rtms-net thread runs SCHED_FIFO 5" \
    || bad "priority: rc=$rc policy/priority '$policy' $(head -3 "$work/prio.out")"
fi

echo "$pass passed, $fail failed, $skipped skipped"
[ $fail -eq 0 ] || exit 1
[ $skipped -eq 0 ] || exit 77
[ $pass -gt 0 ] || { echo "FAIL: no check ran"; exit 1; }
