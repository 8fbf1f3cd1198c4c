#!/usr/bin/env bash
# Every shipped config passes --check-config; a broken one exits 2 naming every error
# with its line; a missing file is named; --list-drivers lists the compiled-in drivers.
#   check_config_test.sh BIN_DIR SOURCE_DIR WORK_DIR
set -uo pipefail
bin=$1 src=$2 work=$3
mkdir -p "$work"
pass=0 fail=0
ok() { echo "ok: $*"; pass=$((pass + 1)); }
bad() { echo "FAIL: $*"; fail=$((fail + 1)); }
for f in "$src"/config/*.yaml; do
  case "$(basename "$f")" in
    *master*) prog=rtms-master ;;
    *) prog=rtms-slave ;;
  esac
  if "$bin/$prog" --check-config "$f" >"$work/eff.yaml" 2>"$work/err"; then
    ok "$prog --check-config $(basename "$f")"
    # The effective config is itself a valid config that reads back the same.
    "$bin/$prog" --check-config "$work/eff.yaml" >"$work/eff2.yaml" 2>/dev/null && cmp -s "$work/eff.yaml" "$work/eff2.yaml" \
      && ok "  its effective config reads back identically" || bad "  effective config of $(basename "$f") does not read back"
  else
    bad "$prog --check-config $(basename "$f"): $(cat "$work/err")"
  fi
done
printf 'loop:\n  period_us: -5\nshaping: {T_s: "slow"}\nnet: {auth: none}\nbogus: 1\n' >"$work/bad.yaml"
"$bin/rtms-slave" --check-config "$work/bad.yaml" >/dev/null 2>"$work/bad.err"
rc=$?
[ $rc -eq 2 ] && ok "a broken config exits 2" || bad "a broken config exited $rc"
grep -q 'bad.yaml:2:14: loop.period_us' "$work/bad.err" && grep -q 'bad.yaml:3:16: shaping.T_s' "$work/bad.err" \
  && grep -q 'bad.yaml:5:1: bogus: unknown key' "$work/bad.err" && grep -q '3 error(s)' "$work/bad.err" \
  && ok "every error named with its line and column" || bad "errors: $(cat "$work/bad.err")"
"$bin/rtms-slave" --config "$work/nonexistent.yaml" >/dev/null 2>"$work/missing.err"
rc=$?
[ $rc -eq 2 ] && grep -q "nonexistent.yaml' does not exist" "$work/missing.err" && ok "a missing config is named, exit 2" \
  || bad "missing config: rc=$rc $(cat "$work/missing.err")"
"$bin/rtms-slave" --list-drivers | grep -q '^encoder sim' && "$bin/rtms-master" --list-drivers | grep -q 'haptic  scripted' \
  && ok "--list-drivers" || bad "--list-drivers"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
