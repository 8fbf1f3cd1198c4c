#!/usr/bin/env python3
"""The real cyclic loop with the full ControlStep each cycle (rtms-jitter --workload
control), ≥ 5,000 cycles after warm-up: 0 heap calls and 0 page faults on the rt thread.
Timing is not asserted (shared machine); --abort-on-alloc makes a stray allocation fatal."""
import json
import subprocess
import sys

r = subprocess.run([sys.argv[1], "--cycles", "6000", "--interval-us", "500", "--priority", "80",
                    "--workload", "control", "--json", "--abort-on-alloc"], capture_output=True, text=True)
fails = 0
try:
    j = json.loads(r.stdout.strip().splitlines()[-1])
except (ValueError, IndexError):
    print("FAIL: no JSON line:", r.stdout[-500:], r.stderr[-500:])
    sys.exit(1)
for cond, what in [
    (r.returncode == 0, f"exit code {r.returncode}"),
    (j.get("workload") == "control", "workload control"),
    (j.get("guard_armed") is True, "the guard was armed"),
    (j.get("cycles", 0) - j.get("warmup_cycles", 0) >= 5000, f"{j.get('cycles')} cycles, {j.get('warmup_cycles')} warm-up"),
    (j.get("allocations") == 0 and j.get("heap_calls") == 0, f"heap calls {j.get('heap_calls')}"),
    (j.get("minor_faults") == 0 and j.get("major_faults") == 0, f"page faults {j.get('minor_faults')} minor, {j.get('major_faults')} major"),
]:
    print(("ok: " if cond else "FAIL: ") + what)
    fails += 0 if cond else 1
print(f"{6 - fails} passed, {fails} failed")
sys.exit(1 if fails else 0)
