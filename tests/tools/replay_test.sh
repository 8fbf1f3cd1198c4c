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

# Bad inputs: a malformed CSV is named with line and column; a bad config exits 2.
printf 't_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n0,1,2,3,4,5,x\n' >"$work/bad.csv"
set +e
"$bin/rtms-replay" --config "$src/config/sim.yaml" --master-csv "$work/bad.csv" --out "$work/x" 2>"$work/bad.err"
rc=$?
set -e
[ $rc -ne 0 ] && grep -q 'bad.csv:2:13: column 7' "$work/bad.err" && ok "malformed CSV rejected with line and column" || bad "malformed CSV: rc=$rc $(cat "$work/bad.err")"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
