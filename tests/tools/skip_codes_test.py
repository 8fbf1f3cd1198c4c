#!/usr/bin/env python3
"""A test that can skip shows as skipped in ctest, not passed: from this build's own test list
(ctest --show-only=json-v1),
- every GoogleTest case carries gtest_discover_tests' SKIP_REGULAR_EXPRESSION '[  SKIPPED ]',
  so a GTEST_SKIP case is skipped (CMake 3.25 sets it; a PROPERTIES override would lose it);
- every script test (.py, .sh) that can skip (exit 77, rtms_harness's h.skip or
  skip_scenario, a 'SKIP:' line) has SKIP_RETURN_CODE 77;
- every case of a suite named *WallClock (wall-clock figures) is RUN_SERIAL.
It first judges a made-up list with each fault once, so a judge that finds nothing fails.

Usage: skip_codes_test.py CTEST BUILD_DIR SOURCE_DIR"""
import json
import os
import re
import subprocess
import sys

# What a script that can skip says: a shell script's `exit 77` (not in a comment) or its own
# skip function; a Python one's rtms_harness h.skip / skip_scenario or exit with the code.
CAN_SKIP = {
    ".sh": re.compile(r"^[^#\n]*\bexit 77\b|^\s*skip\s", re.M),
    ".py": re.compile(r"\bh\.skip\(|\bskip_scenario\(|sys\.exit\((?:77|h\.SKIP_RETURN_CODE|SKIP_RETURN_CODE)\)"),
}


def props(test):
    return {p["name"]: p["value"] for p in test.get("properties", [])}


def scripts(test, src):
    """The source-tree scripts a test's command runs."""
    return [a for a in test.get("command", []) if a.startswith(src) and a.endswith((".py", ".sh"))
            and os.path.isfile(a)]


def can_skip(path):
    with open(path, encoding="utf-8") as f:
        text = f.read()
    return bool(CAN_SKIP[os.path.splitext(path)[1]].search(text))


def problems(tests, src):
    out = []
    for t in tests:
        name, cmd, p = t["name"], t.get("command", []), props(t)
        if any(a.startswith("--gtest_filter=") for a in cmd):
            if not any("SKIPPED" in rx for rx in p.get("SKIP_REGULAR_EXPRESSION", [])):
                out.append(f"{name}: a GoogleTest case without SKIP_REGULAR_EXPRESSION '[  SKIPPED ]': "
                           "a GTEST_SKIP would show as passed")
            suite = next(a for a in cmd if a.startswith("--gtest_filter=")).split("=", 1)[1].split(".")[0]
            if suite.endswith("WallClock") and not p.get("RUN_SERIAL"):
                out.append(f"{name}: a *WallClock case (wall-clock figures) that is not RUN_SERIAL")
            continue
        skipping = [s for s in scripts(t, src) if can_skip(s)]
        if skipping and p.get("SKIP_RETURN_CODE") != 77:
            out.append(f"{name}: {', '.join(os.path.relpath(s, src) for s in skipping)} can skip (exit 77) but the "
                       f"test has SKIP_RETURN_CODE {p.get('SKIP_RETURN_CODE')}: a skip would show as failed")
    return out


def self_test(src):
    """Each fault once, in a made-up list: the judge must name every one, and nothing else."""
    sh = os.path.join(src, "tests", "tools", "link_thread_rt_test.sh")
    py = os.path.join(src, "tests", "tools", "e2e_test.py")
    quiet = os.path.join(src, "tests", "tools", "rtms_kin_test.py")
    made_up = [
        {"name": "ok.gtest", "command": ["t", "--gtest_filter=A.B"],
         "properties": [{"name": "SKIP_REGULAR_EXPRESSION", "value": ["\\[  SKIPPED \\]"]}]},
        {"name": "bad.gtest", "command": ["t", "--gtest_filter=A.C"], "properties": []},
        {"name": "bad.wallclock", "command": ["t", "--gtest_filter=AWallClock.C"],
         "properties": [{"name": "SKIP_REGULAR_EXPRESSION", "value": ["\\[  SKIPPED \\]"]}]},
        {"name": "ok.wallclock", "command": ["t", "--gtest_filter=AWallClock.D"],
         "properties": [{"name": "SKIP_REGULAR_EXPRESSION", "value": ["\\[  SKIPPED \\]"]},
                        {"name": "RUN_SERIAL", "value": True}]},
        {"name": "ok.sh", "command": ["bash", sh], "properties": [{"name": "SKIP_RETURN_CODE", "value": 77}]},
        {"name": "bad.sh", "command": ["bash", sh], "properties": []},
        {"name": "bad.py", "command": ["python3", py], "properties": []},
        {"name": "ok.quiet", "command": ["python3", quiet], "properties": []},
    ]
    found = problems(made_up, src)
    named = sorted(f.split(":")[0] for f in found)
    want = ["bad.gtest", "bad.py", "bad.sh", "bad.wallclock"]
    if named != want:
        print(f"FAIL: the judge on a made-up list named {named}, not {want}:")
        for f in found:
            print(f"  {f}")
        return False
    print(f"ok: the judge names each made-up fault ({', '.join(want)}) and nothing else")
    return True


def main(ctest, build, src):
    src = os.path.realpath(src)
    ok = self_test(src)
    r = subprocess.run([ctest, "--show-only=json-v1"], cwd=build, capture_output=True, text=True)
    if r.returncode != 0:
        print(f"FAIL: ctest --show-only=json-v1 in {build}: exit {r.returncode}: {r.stderr.strip()}")
        return 1
    tests = json.loads(r.stdout)["tests"]
    for t in tests:  # the source tree by its real path, as the judge compares it
        t["command"] = [os.path.realpath(a) if a.startswith("/") and os.path.exists(a) else a
                        for a in t.get("command", [])]
    gtests = sum(1 for t in tests if any(a.startswith("--gtest_filter=") for a in t.get("command", [])))
    skippers = sum(1 for t in tests if any(can_skip(s) for s in scripts(t, src)))
    if gtests == 0 or skippers == 0:
        print(f"FAIL: {len(tests)} tests, {gtests} GoogleTest cases, {skippers} scripts that can skip: "
              "the list is not this build's (are the test binaries built?)")
        return 1
    found = problems(tests, src)
    for f in found:
        print(f"FAIL: {f}")
    print(f"{'ok' if not found else 'FAIL'}: {len(tests)} tests: {gtests} GoogleTest cases, "
          f"{skippers} script tests that can skip; {len(found)} would not show a skip as skipped")
    return 0 if ok and not found else 1


if __name__ == "__main__":
    if len(sys.argv) != 4:
        print(__doc__.split("Usage: ")[1], file=sys.stderr)
        sys.exit(2)
    sys.exit(main(*sys.argv[1:]))
