#!/usr/bin/env python3
"""rtms-leak's goals: the best combination leaks ≤ 2 %, reaches 1.5 N before q2 = 84°
in every sweep, and stays ≤ 5 % with the rendering model's links 5 % wrong."""
import json
import subprocess
import sys

out = subprocess.run([sys.argv[1], "--json"], capture_output=True, text=True, check=True).stdout
data = json.loads(out.strip().splitlines()[-1])
rows = {(r["law"], r["mapping"], r["saturation"]): r for r in data["results"]}
failures = 0


def check(cond, what):
    global failures
    print(("ok: " if cond else "FAIL: ") + what)
    failures += 0 if cond else 1


check(len(rows) == 8, "every law x mapping x saturation is reported")
check(("paper", "jacobian", "per_axis") in rows, "the seed's combination is reported")
best = data["best"]
check(best is not None, "a best combination exists")
if best:
    r = rows[(best["law"], best["mapping"], best["saturation"])]
    check(r["mean_leak"] <= 0.02, f"best mean leak {r['mean_leak']} <= 0.02")
    check(r["sweeps_reaching"] == r["sweeps"], "best reaches 1.5 N before 84 deg in every sweep")
    check(r["q2_at_target_deg"] is not None and r["q2_at_target_deg"] < 84.0, "best reaches 1.5 N before 84 deg")
    check(r["mean_leak_model_error"] <= 0.05, f"best leak with model error {r['mean_leak_model_error']} <= 0.05")
seed = rows[("paper", "jacobian", "per_axis")]
check(seed["mean_leak"] > 0.5, f"the seed's combination leaks as the study found ({seed['mean_leak']})")
print(f"{0 if failures else 1} passed, {failures} failed")
sys.exit(1 if failures else 0)
