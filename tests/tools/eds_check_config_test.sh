#!/usr/bin/env bash
# rtms-slave --check-config with the drives' EDS (drivers.servo.params.eds): the plan of
# every node printed step by step against its dictionary, exit 0 for a real drive's file
# (Copley Accelnet, tests/data/eds); exit 2 naming the node, the object and the fix for a
# copy of it without 0x6085 (generated here); per-node lists with nodes left out; a
# relative path resolved against the config's folder; a malformed EDS named with its line.
#   eds_check_config_test.sh BIN_DIR SOURCE_DIR WORK_DIR
set -uo pipefail
bin=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
pass=0 fail=0
ok() { echo "ok: $*"; pass=$((pass + 1)); }
bad() { echo "FAIL: $*"; fail=$((fail + 1)); }

cp "$src/tests/data/eds/copley-accelnet.eds" "$work/copley.eds"
# Copley's dictionary has no 0x1016 (the heartbeat consumer): the rig's drives watch
# nothing then but their RPDO deadline, which Copley lacks as well — the check says so.
rig() {
  cat >"$work/rig.yaml" <<EOF
extends: $src/config/hp3j-canopen.yaml
drivers:
  servo:
    params:
      eds: $1
      drive_master_timeout_ms: 0
EOF
}
check() { (cd / && "$bin/rtms-slave" --check-config "$work/rig.yaml" "$@" >"$work/out.yaml" 2>"$work/err"); }

# ---- a real drive's dictionary: exit 0, the plan printed --------------------------------
rig copley.eds  # relative: next to rig.yaml, whatever the working directory (/ here)
check && rc=0 || rc=$?
steps=$(grep -c '^rtms-slave:   step [0-9]*: ' "$work/err")
[ $rc -eq 0 ] && grep -q "^rtms-slave: drivers.servo.params: cia402 axis 1 (node 1) against $work/copley.eds (Copley Controls Corp. Accelnet): 83 steps: .* 0 errors" "$work/err" \
  && grep -q '^rtms-slave:   step 81: write 0x6085:00 = 0x00032EE0 (208608) Profile abort acceleration: ok$' "$work/err" \
  && grep -q '^rtms-slave:   step 28: write 0x1400:05 = 0x000A RPDO1 deadline: note: not in the EDS: skipped' "$work/err" \
  && grep -q '^rtms-slave:   periods (from the EDS.s 0x60C2:1/:2 limits): 0x60C2 accepts .* loop.period_us 2500: accepted$' "$work/err" \
  && [ "$steps" = $((6 * 83)) ] \
  && [ "$(grep -c '^rtms-slave:   warning: a dead master: the drive has no RPDO deadline (0x1400:05) and no heartbeat consumer (0x1016)' "$work/err")" = 6 ] \
  && grep -q '^rtms-slave: drivers.encoder.params: cia406 encoders 1, 2, 3, 4, 5, 6 (nodes 11, 12, 13, 14, 15, 16, .* no eds: their plans are not checked' "$work/err" \
  && ok "Copley's EDS: exit 0, every step of the six plans with its verdict, the periods, the dead-master warning, the encoders unverified" \
  || bad "Copley's EDS: rc=$rc steps=$steps $(head -c 3000 "$work/err")"
# The effective config keeps the key and reads back.
grep -q '^      eds: copley.eds$' "$work/out.yaml" && ok "  the effective config carries eds" || bad "effective config: $(grep eds "$work/out.yaml")"

# ---- the same file without 0x6085 (quick-stop deceleration, which the plan writes) --------
awk 'BEGIN{IGNORECASE=1} /^\[/{skip = ($0 ~ /^\[6085(\]|sub)/)} !skip' "$work/copley.eds" >"$work/no6085.eds"
! grep -qi '^\[6085' "$work/no6085.eds" && [ "$(wc -l <"$work/no6085.eds")" -lt "$(wc -l <"$work/copley.eds")" ] || bad "no6085.eds still has 0x6085"
rig no6085.eds
check && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q "rig.yaml: drivers.servo.params: cia402 axis 1 (node 1): step 81 0x6085:00 quick stop deceleration: not in the device's dictionary (the device would abort 0x06020000 or 0x06090011); fix: quick_stop_decel_rad_s2: 0 for this axis" "$work/err" \
  && grep -q 'cia402 axis 6 (node 6): step 81 0x6085:00' "$work/err" && grep -q '^rtms-slave: 6 error(s) in' "$work/err" \
  && grep -q '^rtms-slave:   step 81: write 0x6085:00 = 0x00032EE0 quick stop deceleration: ERROR' "$work/err" \
  && ok "an EDS without 0x6085: exit 2 naming each node, the object and the fix" \
  || bad "without 0x6085: rc=$rc $(grep -v '^rtms-slave:   step' "$work/err" | head -c 3000)"
# The fix works: without the write, the plan passes.
check --set drivers.servo.params.quick_stop_decel_rad_s2=[0,0,0,0,0,0] && rc=0 || rc=$?
[ $rc -eq 0 ] && ! grep -q 'write 0x6085' "$work/err" && grep -q '(Copley Controls Corp. Accelnet): 82 steps: .* 0 errors' "$work/err" && ok "  the fix (quick_stop_decel_rad_s2: 0) passes" \
  || bad "the fix: rc=$rc $(grep -v '^rtms-slave:   step' "$work/err" | head -c 2000)"
# The start refuses it as the check does, before anything opens.
(cd / && "$bin/rtms-slave" --config "$work/rig.yaml" --set loop.require_rt=false >/dev/null 2>"$work/start.err") && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q 'nothing started' "$work/start.err" && grep -q 'step 81 0x6085:00' "$work/start.err" \
  && ok "rtms-slave --config refuses it with exit 2" || bad "start: rc=$rc $(head -c 2000 "$work/start.err")"

# ---- one file per node; null and "" for nodes without one ---------------------------------
rig '[copley.eds, null, "", ~, null, null]'
check && rc=0 || rc=$?
[ $rc -eq 0 ] && grep -q 'cia402 axis 1 (node 1) against' "$work/err" && ! grep -q 'cia402 axis 2 (node 2) against' "$work/err" \
  && grep -q 'drivers.servo.params: cia402 axes 2, 3, 4, 5, 6 (nodes 2, 3, 4, 5, 6, 83 start-up steps each): no eds' "$work/err" \
  && ok "per-node eds: axis 1 checked, the rest said unverified in one line" || bad "per-node: rc=$rc $(grep -v '^rtms-slave:   step' "$work/err" | head -c 2000)"
rig '[copley.eds, copley.eds]'
check && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q 'drivers.servo.params.eds = .*expected one string, or a list of 6' "$work/err" \
  && ok "a list of 2 for 6 nodes: exit 2, named" || bad "list of 2: rc=$rc $(head -c 1000 "$work/err")"

# ---- files that cannot be read ---------------------------------------------------------
rig missing.eds
check && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q 'drivers.servo.params.eds: .*missing.eds' "$work/err" && ok "a missing EDS: exit 2, named" \
  || bad "missing EDS: rc=$rc $(head -c 1000 "$work/err")"
sed '/^\[6077\]/,/^$/ s/^DataType=3/DataType=INTEGER16/' "$work/copley.eds" >"$work/broken.eds"
line=$(grep -n '^DataType=INTEGER16' "$work/broken.eds" | cut -d: -f1)
rig broken.eds
check && rc=0 || rc=$?
[ $rc -eq 2 ] && [ -n "$line" ] && grep -q "rig.yaml:[0-9]*:[0-9]*: drivers.servo.params.eds: $work/broken.eds:$line: \[6077\] DataType: 'INTEGER16' is not a number" "$work/err" \
  && ok "a malformed EDS: exit 2 naming the key and the file:line" || bad "malformed EDS: rc=$rc line=$line $(head -c 1000 "$work/err")"

echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
