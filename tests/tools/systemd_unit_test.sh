#!/usr/bin/env bash
# The shipped units pass `systemd-analyze verify` and `systemd-analyze security
# --offline=yes` rates them at an exposure of 2.0 or lower.
#   systemd_unit_test.sh BIN_DIR SOURCE_DIR WORK_DIR
set -uo pipefail
bin=$1 src=$2 work=$3
mkdir -p "$work"
pass=0 fail=0
ok() { echo "ok: $*"; pass=$((pass + 1)); }
bad() { echo "FAIL: $*"; fail=$((fail + 1)); }
if ! command -v systemd-analyze >/dev/null; then
  echo "systemd-analyze is not installed (Debian: package systemd)"; exit 1
fi
for unit in rtms-slave rtms-master; do
  # verify checks that ExecStart exists: point it at the build's binary.
  sed "s|/usr/bin/$unit|$bin/$unit|" "$src/config/systemd/$unit.service" >"$work/$unit.service"
  if out=$(systemd-analyze verify "$work/$unit.service" 2>&1) && [ -z "$out" ]; then
    ok "$unit.service: systemd-analyze verify is clean"
  else
    bad "$unit.service: verify: $out"
  fi
  level=$(systemd-analyze security --offline=yes "$work/$unit.service" 2>/dev/null | sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p')
  if [ -n "$level" ] && awk "BEGIN{exit !($level <= 2.0)}"; then ok "$unit.service: exposure $level <= 2.0"; else bad "$unit.service: exposure '$level'"; fi
  grep -q '^Restart=no' "$src/config/systemd/$unit.service" && ok "$unit.service: Restart=no" || bad "$unit.service: restart policy"
done
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
