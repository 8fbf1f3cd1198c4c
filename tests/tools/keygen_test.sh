#!/usr/bin/env bash
# rtms-keygen writes 32 random bytes with mode 0600 (whatever the umask), creating missing
# folders with mode 0700; two keys differ; it never replaces a file (exit 1, the file
# unchanged, symbolic links included); a bad command line exits 2; the key it makes is
# one rtms-slave accepts; and rtms-slave's missing-key error names the rtms-keygen
# command that makes it.
#   keygen_test.sh BIN_DIR SOURCE_DIR WORK_DIR
set -uo pipefail
bin=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
pass=0 fail=0
ok() { echo "ok: $*"; pass=$((pass + 1)); }
bad() { echo "FAIL: $*"; fail=$((fail + 1)); }
keygen=$bin/rtms-keygen

a=$work/new/deeper/a.key
(umask 077 && "$keygen" "$a") >"$work/stdout" 2>"$work/err"
rc=$?
[ $rc -eq 0 ] && ok "writes a key into missing folders, exit 0" || bad "first run: rc=$rc $(cat "$work/err")"
grep -qx "rtms-keygen: wrote a new 32-byte key to '$a' (mode 0600)" "$work/stdout" && [ "$(wc -l <"$work/stdout")" -eq 1 ] \
  && ok "one line says what it wrote" || bad "output: $(cat "$work/stdout")"
[ "$(stat -c %s "$a" 2>/dev/null)" = 32 ] && ok "32 bytes" || bad "size $(stat -c %s "$a" 2>&1)"
[ "$(stat -c %a "$a" 2>/dev/null)" = 600 ] && ok "mode 0600" || bad "mode $(stat -c %a "$a" 2>&1)"
[ "$(stat -c %a "$work/new")" = 700 ] && [ "$(stat -c %a "$work/new/deeper")" = 700 ] \
  && ok "missing folders made with mode 0700" || bad "folder modes $(stat -c %a "$work/new" "$work/new/deeper")"

# A umask that would take the owner's read bit still gives 0600.
b=$work/b.key
(umask 0377 && "$keygen" "$b") >/dev/null 2>"$work/err" && [ "$(stat -c %a "$b")" = 600 ] \
  && ok "mode 0600 under umask 0377" || bad "umask 0377: $(stat -c %a "$b" 2>&1) $(cat "$work/err")"
if [ -s "$a" ] && [ -s "$b" ]; then
  cmp -s "$a" "$b" && bad "two runs wrote the same key" || ok "two runs give different keys"
  [ "$(od -An -tx1 -v "$a" | tr -d ' \n')" != "$(printf '%064d' 0)" ] && ok "not all zeros" || bad "all zeros"
else
  bad "no keys to compare"
fi

cp "$a" "$work/a.before"
"$keygen" "$a" >"$work/stdout" 2>"$work/err"
rc=$?
[ $rc -eq 1 ] && ok "an existing file: exit 1" || bad "existing file: rc=$rc"
cmp -s "$a" "$work/a.before" && [ "$(stat -c %a "$a")" = 600 ] && ok "  the file is unchanged" || bad "  the file changed"
grep -q "key file '$a' already exists" "$work/err" && [ ! -s "$work/stdout" ] \
  && ok "  the error names the file" || bad "  error: $(cat "$work/err")"
ln -s "$work/target-of-link.key" "$work/link.key"
"$keygen" "$work/link.key" >/dev/null 2>&1
rc=$?
[ $rc -eq 1 ] && [ ! -e "$work/target-of-link.key" ] && ok "a dangling symbolic link: exit 1, nothing written through it" \
  || bad "symbolic link: rc=$rc"
touch "$work/plainfile"
"$keygen" "$work/plainfile/x.key" >/dev/null 2>"$work/err"
rc=$?
[ $rc -eq 1 ] && grep -q "folder '$work/plainfile' for key file '$work/plainfile/x.key' cannot be created" "$work/err" \
  && ok "a parent that is a file: exit 1, named" || bad "parent is a file: rc=$rc $(cat "$work/err")"

"$keygen" >/dev/null 2>&1; rc=$?
[ $rc -eq 2 ] && ok "no PATH: exit 2" || bad "no PATH: rc=$rc"
"$keygen" "$work/x.key" "$work/y.key" >/dev/null 2>&1; rc=$?
[ $rc -eq 2 ] && [ ! -e "$work/x.key" ] && ok "two paths: exit 2, nothing written" || bad "two paths: rc=$rc"
"$keygen" --bogus "$work/x.key" >/dev/null 2>&1; rc=$?
[ $rc -eq 2 ] && [ ! -e "$work/x.key" ] && ok "an unknown option: exit 2, nothing written" || bad "unknown option: rc=$rc"
"$keygen" --help >"$work/help" 2>&1; rc=$?
[ $rc -eq 0 ] && grep -q "PATH" "$work/help" && grep -q "never replaces" "$work/help" \
  && ok "--help: exit 0, says what it does" || bad "--help: rc=$rc"

# --token: the live view's token file, text, mode 0600, never replaced.
"$keygen" --token "$work/t/live.token" >"$work/stdout" 2>"$work/err"; rc=$?
mode=$(stat -c %a "$work/t/live.token" 2>/dev/null)
[ $rc -eq 0 ] && [ "$mode" = 600 ] && grep -qE '^[0-9a-f]{64}$' "$work/t/live.token" \
  && [ "$(wc -c <"$work/t/live.token")" -eq 65 ] \
  && ok "--token: 64 hex digits and a newline, mode 0600" || bad "--token: rc=$rc mode=$mode $(cat "$work/err")"
"$keygen" --token "$work/t/live2.token" >/dev/null 2>&1
cmp -s "$work/t/live.token" "$work/t/live2.token" && bad "--token: two tokens are equal" || ok "--token: each token is new"
before=$(cat "$work/t/live.token")
"$keygen" --token "$work/t/live.token" >/dev/null 2>"$work/err"; rc=$?
[ $rc -eq 1 ] && [ "$(cat "$work/t/live.token")" = "$before" ] && grep -q "token file '$work/t/live.token' already exists" "$work/err" \
  && ok "--token: an existing token is left as it is (exit 1)" || bad "--token over a file: rc=$rc $(cat "$work/err")"

# rtms-slave takes the key it made; a missing key's error names the command.
"$bin/rtms-slave" --check-config "$src/config/sim.yaml" >/dev/null 2>&1 || bad "sim.yaml does not check"
cd "$work" || exit 1
"$bin/rtms-slave" --config "$src/config/sim.yaml" --set net.key_file=out/missing.key --duration-s 1 -q \
  >"$work/slave.out" 2>"$work/slave.err"
rc=$?
[ $rc -ne 0 ] && grep -q "key file 'out/missing.key' cannot be opened: No such file or directory; make one with: rtms-keygen out/missing.key" "$work/slave.err" \
  && ok "rtms-slave: a missing key names 'rtms-keygen out/missing.key' (exit $rc)" || bad "missing key: rc=$rc $(cat "$work/slave.err")"
"$keygen" out/missing.key >/dev/null 2>&1 \
  && "$bin/rtms-slave" --config "$src/config/sim.yaml" --set net.key_file=out/missing.key --duration-s 0.2 -q \
    >"$work/slave.out" 2>"$work/slave.err" \
  && ok "  the command it names makes a key rtms-slave starts with" || bad "  with the new key: $(tail -3 "$work/slave.err")"

echo "$pass passed, $fail failed"
[ $fail -eq 0 ]
