#!/usr/bin/env bash
# Every shipped config passes --check-config; a broken one exits 2 naming every error
# with its line; a missing file is named; --list-drivers lists the compiled-in drivers.
# The CAN bus budget: the rig template passes with one load line per interface, each
# under its limit; all on one bus, or at 250 kbit/s, it exits 2 with the load line and
# the advice, and the start refuses it as well; an unknown driver parameter exits 2.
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

# ---- the CAN bus budget (docs/can-canopen.md, "Bus budget") ----------------------------
# The rig template: 1 kHz, the drives two a bus on can0, can1, can2 (523 worst-case bits each).
tmpl="$src/config/hp3j-canopen.yaml"
"$bin/rtms-slave" --check-config "$tmpl" >"$work/template.out" 2>"$work/budget.err" && rc=0 || rc=$?
loads=$(grep -c '^rtms-slave: can[0-9]*: [0-9]* bits per 1000 us cycle ([0-9]* worst case), [0-9]* % of [0-9]* kbit/s (limit 70 %)$' "$work/budget.err")
# Each interface under its limit: the percentage before " % of" is at most 70.
under=$(grep -o '), [0-9]* % of' "$work/budget.err" | tr -dc '0-9\n' | awk '$1 <= 70' | wc -l)
[ $rc -eq 0 ] && [ "$loads" = 3 ] && [ "$under" = 3 ] && grep -q '^  period_us: 1000\b' "$work/template.out" \
  && [ "$(grep -c '^rtms-slave: can[012]: 434 bits per 1000 us cycle (523 worst case), 52 % of 1000 kbit/s' "$work/budget.err")" = 3 ] \
  && ok "the rig template: loop.period_us 1000, exit 0, three buses each under the limit" || bad "rig template budget: rc=$rc $(cat "$work/budget.err")"
# Three drives a bus (two buses) at 1 kHz: 753 worst-case bits, 75 %, over.
"$bin/rtms-slave" --check-config "$tmpl" --set 'drivers.servo.params.interface=[can0, can0, can0, can1, can1, can1]' \
  >/dev/null 2>"$work/budget.err" && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q '^rtms-slave: can0: 624 bits per 1000 us cycle (753 worst case), 75 % of 1000 kbit/s' "$work/budget.err" && grep -q 'can1: the worst case, 75 % of the bitrate, is over' "$work/budget.err" \
  && ok "three drives a bus at 1 kHz: exit 2, 75 % each" || bad "three drives a bus: rc=$rc $(cat "$work/budget.err")"
# The 400 Hz two-channel layout (drives on can0, encoders on can1), and the budget's figures on it.
rig="$src/config/hp3j-canopen-2ch.yaml"
budget() { "$bin/rtms-slave" --check-config "$rig" "$@" >/dev/null 2>"$work/budget.err"; }
budget && rc=0 || rc=$?
[ $rc -eq 0 ] && grep -q '^rtms-slave: can0: 1209 bits per 2500 us cycle (1461 worst case), 58 % of 1000 kbit/s' "$work/budget.err" \
  && grep -q '^rtms-slave: can1: 617 bits per 2500 us cycle (929 worst case), 37 % of 1000 kbit/s' "$work/budget.err" \
  && ok "the two-channel layout (hp3j-canopen-2ch.yaml): exit 0, can0 58 %, can1 37 %" || bad "2ch budget: rc=$rc $(cat "$work/budget.err")"
# Every device on can0 at 1 Mbit/s and 1 ms: 1703 / 2293 bits, 229 % (the encoders' TPDOs
# are position only; their alarm reads by SDO count a whole read in the worst case; each
# encoder counted at the dearer of its heartbeat and its node guarding).
budget --set drivers.encoder.params.interface=can0 --set loop.period_us=1000 && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q '^rtms-slave: can0: 1703 bits per 1000 us cycle (2293 worst case), 229 % of 1000 kbit/s' "$work/budget.err" \
  && grep -q 'can0: the worst case, 229 % of the bitrate, is over max_bus_load 70 %; what would fit:' "$work/budget.err" \
  && grep -q 'the encoders (drivers.encoder.params) on an interface of their own: can0 145 %, the other 91 %: does not fit' "$work/budget.err" \
  && grep -q 'loop.period_us: 3334 or more' "$work/budget.err" \
  && grep -q 'on an interface of their own and loop.period_us: 2081 or more' "$work/budget.err" \
  && ok "every device on one bus at 1 ms: exit 2, the load line and what would fit" || bad "single bus at 1 ms: rc=$rc $(cat "$work/budget.err")"
# Every device on can0 at the template's own period: still over (93 %).
budget --set drivers.encoder.params.interface=can0 && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q '^rtms-slave: can0: .* 93 % of 1000 kbit/s' "$work/budget.err" && grep -q 'what would fit' "$work/budget.err" \
  && ok "every device on one bus at the template's period: exit 2" || bad "single bus at 2500 us: rc=$rc $(cat "$work/budget.err")"
# 250 kbit/s on the drives' bus: 1461 worst-case bits of 625, 234 %.
budget --set drivers.servo.params.bitrate=250000 && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q '^rtms-slave: can0: 1209 bits per 2500 us cycle (1461 worst case), 234 % of 250 kbit/s' "$work/budget.err" \
  && grep -q '^rtms-slave: can1: .* 37 % of 1000 kbit/s' "$work/budget.err" && grep -q 'bitrate: 1000000: 58 %: fits' "$work/budget.err" \
  && ok "bitrate 250000: exit 2, the load line and the bitrate that fits" || bad "bitrate 250000: rc=$rc $(cat "$work/budget.err")"
# The start refuses it too, before anything opens (exit 2, not 1 for a missing can0).
"$bin/rtms-slave" --config "$rig" --set loop.require_rt=false --set drivers.encoder.params.interface=can0 >/dev/null 2>"$work/start.err" && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q 'nothing started' "$work/start.err" && grep -q '^rtms-slave: can0: .* 93 % of' "$work/start.err" \
  && ok "rtms-slave --config refuses an overloaded bus with exit 2" || bad "start on an overloaded bus: rc=$rc $(cat "$work/start.err")"
# An unknown driver parameter is an invalid config, not a failure at open.
budget --set drivers.servo.params.bitrat=250000 && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q 'unknown driver parameter' "$work/budget.err" && grep -q 'drivers.servo.params.bitrat' "$work/budget.err" \
  && ok "an unknown driver parameter: exit 2, named" || bad "unknown driver parameter: rc=$rc $(cat "$work/budget.err")"
# The same for the simulated arm's drivers (config/sim.yaml), and the virtual rig's.
"$bin/rtms-slave" --check-config "$src/config/sim.yaml" --set drivers.servo.params.fualt_at_s=3 >/dev/null 2>"$work/sim.err" && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q 'drivers.servo.params.fualt_at_s' "$work/sim.err" \
  && ok "an unknown sim driver parameter: exit 2, named" || bad "unknown sim parameter: rc=$rc $(cat "$work/sim.err")"
"$bin/rtms-slave" --check-config "$src/config/rig-sim.yaml" >/dev/null 2>"$work/rigsim.err" && rc=0 || rc=$?
[ $rc -eq 0 ] && [ "$(grep -c '^rtms-slave: can[012]: .* 52 % of 1000 kbit/s (limit 70 %)' "$work/rigsim.err")" -eq 3 ] \
  && ok "the virtual rig (config/rig-sim.yaml): exit 0, the template's three load lines" || bad "rig-sim: rc=$rc $(cat "$work/rigsim.err")"
"$bin/rtms-slave" --check-config "$src/config/rig-sim.yaml" --set drivers.servo.params.sim_fault_axs=2 >/dev/null 2>"$work/rigsim.err" && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q 'sim_fault_axs' "$work/rigsim.err" \
  && ok "an unknown virtual-rig parameter: exit 2, named" || bad "rig-sim unknown parameter: rc=$rc $(cat "$work/rigsim.err")"
"$bin/rtms-slave" --check-config "$rig" --set drivers.servo.params.sim_fault_at_s=2 >/dev/null 2>"$work/rigsim.err" && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q 'sim_fault_at_s' "$work/rigsim.err" \
  && ok "a virtual-rig parameter on SocketCAN: exit 2, named" || bad "sim_ param with socketcan: rc=$rc $(cat "$work/rigsim.err")"
budget --set drivers.encoder.params.bitrate=2000000 && rc=0 || rc=$?
[ $rc -eq 2 ] && grep -q 'drivers.encoder.params.bitrate' "$work/budget.err" \
  && ok "a bitrate above classic CAN's 1 Mbit/s: exit 2" || bad "bitrate 2000000: rc=$rc $(cat "$work/budget.err")"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
