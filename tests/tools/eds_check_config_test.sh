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
[ $rc -eq 0 ] && grep -q "^rtms-slave: drivers.servo.params: cia402 axis 1 (node 1) against $work/copley.eds (Copley Controls Corp. Accelnet): 84 steps: 55 ok, 5 notes, 0 errors, 20 on branches the drive's answers decide (checked as alternatives), 4 the driver's checks and jumps, 0 not reached$" "$work/err" \
  && grep -q '^rtms-slave:   plan: mode 10 (cyclic synchronous torque), target torque 16 bit, torque actual 16 bit, 0x60C2 = 1 × 10^-3 s (from the EDS)$' "$work/err" \
  && grep -q '^rtms-slave:   step [0-9]*: write 0x6085:00 = 0x00032EE0 (208608) Profile abort acceleration: ok$' "$work/err" \
  && grep -q '^rtms-slave:   step [0-9]*: write 0x1400:05 = 0x000A RPDO1 deadline: note: not in the EDS: skipped' "$work/err" \
  && grep -q '^rtms-slave:   step [0-9]*: read 0x1A00:00 Number of mapped objects TPDO 1: alternative (if the device refuses steps [0-9]*-[0-9]*): ok' "$work/err" \
  && ! grep -q 'ERROR' "$work/err" \
  && grep -q '^rtms-slave:   periods (from the EDS.s 0x60C2:1/:2 limits): .*; 1000…255000 us in steps of 1000 us (index -3); .*; loop.period_us 1000: 0x60C2 = 1 × 10^-3 s$' "$work/err" \
  && [ "$steps" = $((6 * 84)) ] \
  && [ "$(grep -c '^rtms-slave:   warning: a dead master: the drive has no RPDO deadline (0x1400:05) and no heartbeat consumer (0x1016)' "$work/err")" = 6 ] \
  && [ "$(grep -c '^rtms-slave: drivers.encoder.params: cia402 encoder: the servo.s drives. own positions (0x6064' "$work/err")" = 1 ] \
  && ok "Copley's EDS: exit 0, every step of the six plans with its verdict (branches as alternatives), the plan, the periods, the dead-master warning, the drives' positions as the encoder" \
  || bad "Copley's EDS: rc=$rc steps=$steps $(head -c 3000 "$work/err")"
# The effective config keeps the key and reads back.
grep -q '^      eds: copley.eds$' "$work/out.yaml" && ok "  the effective config carries eds" || bad "effective config: $(grep eds "$work/out.yaml")"

# ---- a 32-bit target torque (the file typed so): the 6-byte RPDO in the bus budget -------
awk 'BEGIN{IGNORECASE=1} /^\[/{t = ($0 ~ /^\[6071\]/)} t && /^DataType=/{print "DataType=0x0004"; next} {print}' \
  "$work/copley.eds" >"$work/copley32.eds"
rig copley.eds
check && rc16=0 || rc16=$?
bits16=$(sed -n 's/^rtms-slave: can0: \([0-9]*\) bits per 1000 us cycle (\([0-9]*\) worst case).*/\2/p' "$work/err")
rig copley32.eds
check && rc=0 || rc=$?
bits32=$(sed -n 's/^rtms-slave: can0: \([0-9]*\) bits per 1000 us cycle (\([0-9]*\) worst case).*/\2/p' "$work/err")
[ $rc16 -eq 0 ] && [ $rc -eq 0 ] && [ -n "$bits16" ] && [ -n "$bits32" ] && [ "$bits32" -gt "$bits16" ] \
  && grep -q '^rtms-slave:   plan: mode 10 (cyclic synchronous torque), target torque 32 bit' "$work/err" \
  && ok "a 32-bit 0x6071: the plan maps 32 bits and can0's budget counts the longer RPDOs ($bits16 → $bits32 bits worst case)" \
  || bad "32-bit 0x6071: rc=$rc bits $bits16 → $bits32 $(grep -v '^rtms-slave:   step' "$work/err" | head -c 2000)"

# ---- the same file without 0x6085 (quick-stop deceleration, which the plan writes) --------
awk 'BEGIN{IGNORECASE=1} /^\[/{skip = ($0 ~ /^\[6085(\]|sub)/)} !skip' "$work/copley.eds" >"$work/no6085.eds"
! grep -qi '^\[6085' "$work/no6085.eds" && [ "$(wc -l <"$work/no6085.eds")" -lt "$(wc -l <"$work/copley.eds")" ] || bad "no6085.eds still has 0x6085"
rig no6085.eds
check && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q "rig.yaml: drivers.servo.params: cia402 axis 1 (node 1): step [0-9]* 0x6085:00 quick stop deceleration: not in the device's dictionary (the device would abort 0x06020000 or 0x06090011); fix: quick_stop_decel_rad_s2: 0 for this axis" "$work/err" \
  && grep -q 'cia402 axis 6 (node 6): step [0-9]* 0x6085:00' "$work/err" && grep -q '^rtms-slave: 6 error(s) in' "$work/err" \
  && grep -q '^rtms-slave:   step [0-9]*: write 0x6085:00 = 0x00032EE0 quick stop deceleration: ERROR' "$work/err" \
  && ok "an EDS without 0x6085: exit 2 naming each node, the object and the fix" \
  || bad "without 0x6085: rc=$rc $(grep -v '^rtms-slave:   step' "$work/err" | head -c 3000)"
# The fix works: without the write, the plan passes.
check --set drivers.servo.params.quick_stop_decel_rad_s2=[0,0,0,0,0,0] && rc=0 || rc=$?
[ $rc -eq 0 ] && ! grep -q 'write 0x6085' "$work/err" && grep -q '(Copley Controls Corp. Accelnet): 83 steps: .* 0 errors' "$work/err" && ok "  the fix (quick_stop_decel_rad_s2: 0) passes" \
  || bad "the fix: rc=$rc $(grep -v '^rtms-slave:   step' "$work/err" | head -c 2000)"
# The start refuses it as the check does, before anything opens.
(cd / && "$bin/rtms-slave" --config "$work/rig.yaml" --set loop.require_rt=false >/dev/null 2>"$work/start.err") && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q 'nothing started' "$work/start.err" && grep -q 'step [0-9]* 0x6085:00' "$work/start.err" \
  && ok "rtms-slave --config refuses it with exit 2" || bad "start: rc=$rc $(head -c 2000 "$work/start.err")"

# ---- one file per node; null and "" for nodes without one ---------------------------------
rig '[copley.eds, null, "", ~, null, null]'
check && rc=0 || rc=$?
[ $rc -eq 0 ] && grep -q 'cia402 axis 1 (node 1) against' "$work/err" && ! grep -q 'cia402 axis 2 (node 2) against' "$work/err" \
  && grep -q 'drivers.servo.params: cia402 axes 2, 3, 4, 5, 6 (nodes 2, 3, 4, 5, 6, 103 start-up steps each): no eds' "$work/err" \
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

# ---- dictionaries the start-up refuses before any step: the servo's refusal, exit 2 -----
# Technosoft's iPOS offers no torque mode in its 0x6502; maxon's EPOS2 has no 0x6071.
for f in technosoft-ipos-v1.04.eds maxon-epos2-347717.eds; do cp "$src/tests/data/eds/$f" "$work/$f"; done
rig technosoft-ipos-v1.04.eds
check && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q "rig.yaml: drivers.servo.params: cia402 axis 1 (node 1): 0x6502 (supported drive modes) = 0x001F0065 in its EDS offers neither cyclic synchronous torque (bit 9) nor profile torque (bit 3): rtms commands torque only (use a drive or firmware with mode 10 or 4)" "$work/err" \
  && grep -q 'cia402 axis 6 (node 6): 0x6502' "$work/err" && grep -q '^rtms-slave: 6 error(s) in' "$work/err" \
  && grep -q "^rtms-slave: drivers.servo.params: cia402 axis 1 (node 1) against $work/technosoft-ipos-v1.04.eds (.*): refused before any step: 0x6502" "$work/err" \
  && ! grep -q '^rtms-slave:   step' "$work/err" \
  && ok "Technosoft's EDS (no torque mode): exit 2 naming each node, 0x6502 and the fix" \
  || bad "Technosoft: rc=$rc $(head -c 3000 "$work/err")"
rig '[maxon-epos2-347717.eds, copley.eds, copley.eds, copley.eds, copley.eds, copley.eds]'
check && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q "rig.yaml: drivers.servo.params: cia402 axis 1 (node 1): 0x6071 (target torque) is not in its EDS: rtms commands torque through RPDO1, so this drive cannot run it (use a drive with a mappable target torque)" "$work/err" \
  && grep -q '^rtms-slave: 1 error(s) in' "$work/err" \
  && grep -q "cia402 axis 2 (node 2) against $work/copley.eds (Copley Controls Corp. Accelnet): 84 steps: .* 0 errors" "$work/err" \
  && ok "EPOS2's EDS on axis 1 (no target torque): exit 2 naming node 1, 0x6071 and the fix; axes 2-6 still checked" \
  || bad "EPOS2: rc=$rc $(grep -v '^rtms-slave:   step' "$work/err" | head -c 3000)"

# ---- the 1 kHz template as it ships: no eds, one line per driver, exit 0 ----------------
(cd "$src" && "$bin/rtms-slave" --check-config config/hp3j-canopen.yaml >/dev/null 2>"$work/err") && rc=0 || rc=$?
[ $rc -eq 0 ] && [ "$(grep -c 'no eds: their plans are not checked' "$work/err")" = 1 ] \
  && grep -q '^rtms-slave: drivers.servo.params: cia402 axes 1, 2, 3, 4, 5, 6 (nodes 1, 2, 3, 4, 5, 6, [0-9]* start-up steps each): no eds' "$work/err" \
  && [ "$(grep -c '^rtms-slave: drivers.encoder.params: cia402 encoder: ' "$work/err")" = 1 ] \
  && ! grep -q '^rtms-slave:   step' "$work/err" \
  && ok "config/hp3j-canopen.yaml: exit 0, one unverified line for the servo, one for the cia402 encoder" \
  || bad "template: rc=$rc $(head -c 2000 "$work/err")"

echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
