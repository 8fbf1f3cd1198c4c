#!/usr/bin/env bash
# rtms-replay on the recorded sessions under tests/data/: byte-identical across runs,
# equal to the committed golden telemetry, and every telemetry property holds; the
# ramp's lag is 2T.
#   replay_test.sh BIN_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
bin=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
pass=0 fail=0
ok() { echo "ok: $*"; pass=$((pass + 1)); }
bad() { echo "FAIL: $*"; fail=$((fail + 1)); }

run() { "$bin/rtms-replay" --config "$src/config/sim.yaml" --master-csv "$src/tests/data/$1" --out "$work/$2" "${@:3}" >"$work/$2.log" 2>&1; }

run master-short.csv a
run master-short.csv b
if cmp -s "$work/a/telemetry.csv" "$work/b/telemetry.csv"; then ok "two replays are byte-identical"; else bad "two replays differ"; fi
grep -q '"allocations":0,' "$work/a.log" && ok "replay reports 0 allocations" || bad "replay allocated: $(grep rtms-summary "$work/a.log")"
rows=$(($(wc -l <"$work/a/telemetry.csv") - 1))
cycles=$(grep -o '"cycles":[0-9]*' "$work/a.log" | cut -d: -f2)
[ "$rows" = "$cycles" ] && ok "telemetry rows $rows = cycles $cycles" || bad "telemetry rows $rows != cycles $cycles"

# The golden file holds every 20th row (decimated in the replay itself).
run master-short.csv g --set telemetry.decimation=20
if cmp -s "$work/g/telemetry.csv" "$src/tests/data/golden-replay-short.csv"; then
  ok "replay equals tests/data/golden-replay-short.csv"
else
  bad "replay differs from the golden file: $(diff "$work/g/telemetry.csv" "$src/tests/data/golden-replay-short.csv" | head -4)"
fi

/usr/bin/env python3 "$src/tests/tools/telemetry_properties.py" "$work/a/telemetry.csv" && ok "properties of the short session" || bad "properties of the short session"
run master-ramp.csv r
/usr/bin/env python3 "$src/tests/tools/telemetry_properties.py" "$work/r/telemetry.csv" --lag-axis 1 --lag-from-s 3 --lag-s 2.0 --lag-tol-s 0.1 \
  && ok "ramp lag is 2T" || bad "ramp lag"

# The drivers issue's candump log (a fake CANopen session: 6 CiA 402 drives, 6 CiA 406
# encoders) through the same cycle on the virtual clock: the drives start up, the arm
# runs on the logged encoders, and when the log ends the silent bus faults it. The log
# has the CiA 406 encoders the two-channel layout (config/hp3j-canopen-2ch.yaml) reads, and
# was recorded at 1 ms: the layout's 2500 us period (its CAN budget) is set back to it,
# and its drives' rated torque (0x6076, which the start-up checks) is the log's 0.64 N·m.
log="$src/tests/data/can_session.log"
can=(--set loop.require_rt=false --set loop.period_us=1000 --set drivers.servo.params.transport=replay --set "drivers.servo.params.replay_log=$log"
     --set drivers.encoder.params.transport=replay --set "drivers.encoder.params.replay_log=$log"
     --set "drivers.servo.params.rated_torque_nm=[0.64, 0.64, 0.64, 0.64, 0.64, 0.64]")
"$bin/rtms-replay" --config "$src/config/hp3j-canopen-2ch.yaml" "${can[@]}" --master-csv "$src/tests/data/master-short.csv" \
  --out "$work/can1" --duration-s 0.6 >"$work/can1.log" 2>&1 && rc=0 || rc=$?
[ "$rc" = 4 ] && ok "candump session ends with exit 4 (a fault latched)" || bad "candump session exit $rc: $(tail -3 "$work/can1.log")"
"$bin/rtms-replay" --config "$src/config/hp3j-canopen-2ch.yaml" "${can[@]}" --master-csv "$src/tests/data/master-short.csv" \
  --out "$work/can2" --duration-s 0.6 >"$work/can2.log" 2>&1 || true
# Columns by name (the header), never by position: columns get added.
col() { awk -F, -v want="$1" 'NR == 1 { for (i = 1; i <= NF; ++i) if ($i == want) c = i; if (!c) exit 2; next } { print $c }' "$2"; }
states=$(col state "$work/can1/telemetry.csv" | uniq | tr '\n' ' ')
[ "$states" = "BOOT RUNNING FAULT " ] && ok "candump session: BOOT → RUNNING → FAULT when the log ends ($states)" || bad "candump session states: $states"
cmp -s "$work/can1/telemetry.csv" "$work/can2/telemetry.csv" && ok "candump session replays byte-identically" || bad "candump replays differ"
awk -F, 'NR == 1 { for (i = 1; i <= NF; ++i) { if ($i == "state") s = i; if ($i ~ /^u[1-6]$/) u[++n] = i }; if (!s || n != 6) bad = 2; next }
          $s == "FAULT" { ++faults; for (k = 1; k <= n; ++k) if ($u[k] != 0) bad = 1 }
          END { exit bad ? bad : !faults }' "$work/can1/telemetry.csv" \
  && ok "torque 0 in every FAULT cycle" || bad "torque in FAULT"

# Bad inputs: a malformed CSV is named with line and column; a bad config exits 2.
printf 't_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n0,1,2,3,4,5,x\n' >"$work/bad.csv"
set +e
"$bin/rtms-replay" --config "$src/config/sim.yaml" --master-csv "$work/bad.csv" --out "$work/x" 2>"$work/bad.err"
rc=$?
set -e
[ $rc -ne 0 ] && grep -q 'bad.csv:2:13: column 7' "$work/bad.err" && ok "malformed CSV rejected with line and column" || bad "malformed CSV: rc=$rc $(cat "$work/bad.err")"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
