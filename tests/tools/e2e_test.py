#!/usr/bin/env python3
"""End to end, two processes on loopback: rtms-slave (simulated arm) and rtms-master
(scripted Touch holding a pose inside axis 2's barrier, so a force is rendered).
  1. kill -9 the master: the slave reaches HOLD within its input timeout and F_d fades
     to zero through the slew limiter;
  2. restart the master: the slave follows again, and neither θ_d nor q jumps;
  3. SIGTERM the slave: it prints its summary, exits 0, telemetry rows = cycles − drops.
    e2e_test.py BIN_DIR SOURCE_DIR WORK_DIR
"""
import csv
import json
import os
import random
import signal
import subprocess
import sys
import time

bin_dir, src, work = sys.argv[1:4]
os.makedirs(work, exist_ok=True)
failures = 0
checks = 0


def check(cond, what):
    global failures, checks
    checks += 1
    failures += 0 if cond else 1
    print(("ok: " if cond else "FAIL: ") + what, flush=True)


key = os.path.join(work, "e2e.key")
with open(key, "wb") as f:
    f.write(os.urandom(32))
os.chmod(key, 0o600)
p_slave = random.randint(20000, 40000)
p_master = p_slave + 1
timeout_ms = 100
common = ["--set", f"net.key_file={key}", "-q"]
slave_cmd = [f"{bin_dir}/rtms-slave", "--config", f"{src}/config/sim.yaml", *common,
             "--set", f"net.bind_port={p_slave}", "--set", f"net.peer_port={p_master}",
             "--set", f"supervisor.input_timeout_ms={timeout_ms}", "--telemetry", f"{work}/slave.csv"]
master_cmd = [f"{bin_dir}/rtms-master", "--config", f"{src}/config/sim-master.yaml", *common,
              "--set", f"net.bind_port={p_master}", "--set", f"net.peer_port={p_slave}",
              "--set", "drivers.haptic.params.mode=pose", "--set", "drivers.haptic.params.ramp_s=0.5",
              "--set", "drivers.haptic.params.offset_deg=[0, 30, 20, 0, -50, 0]",
              "--set", "drivers.haptic.params.target_deg=[0, 79, 20, 0, -50, 0]"]

slave_log = open(os.path.join(work, "slave.log"), "w")
slave = subprocess.Popen(slave_cmd, stdout=slave_log, stderr=subprocess.STDOUT)
time.sleep(0.5)
m1 = subprocess.Popen(master_cmd + ["--telemetry", f"{work}/master1.csv"], stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
time.sleep(6.0)  # the slave reaches 79° (2 s of shaping lag) and the force builds up
m1.kill()  # a crash: no goodbye
m1.wait()
time.sleep(3.0)
m2 = subprocess.Popen(master_cmd + ["--telemetry", f"{work}/master2.csv"], stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
time.sleep(4.0)
slave.send_signal(signal.SIGTERM)
rc = slave.wait(timeout=20)
m2.send_signal(signal.SIGTERM)
m2.wait(timeout=20)
slave_log.close()

log = open(os.path.join(work, "slave.log")).read()
summary_lines = [l for l in log.splitlines() if l.startswith("rtms-summary ")]
check(rc == 0, f"slave exited {rc} after SIGTERM")
check(len(summary_lines) == 1 and log.rstrip().splitlines()[-1].startswith("rtms-summary "), "summary is the last line")
s = json.loads(summary_lines[-1][len("rtms-summary "):]) if summary_lines else {}
rows = list(csv.DictReader(open(os.path.join(work, "slave.csv"))))
check(len(rows) == s.get("cycles", -1) - s.get("telemetry_dropped", 0),
      f"telemetry rows {len(rows)} = cycles {s.get('cycles')} − dropped {s.get('telemetry_dropped')}")
check(s.get("allocations", -1) == 0, f"allocations {s.get('allocations')}")
check(s.get("rx_rejected", -1) == 0, f"rx_rejected {s.get('rx_rejected')}")

states = [r["state"] for r in rows]
f = lambda r, k: float(r[k])
norm = lambda r: (f(r, "Fd_x") ** 2 + f(r, "Fd_y") ** 2 + f(r, "Fd_z") ** 2) ** 0.5
trans = s.get("transitions", [])
holds = [t for t in trans if t["from"] == "RUNNING" and t["to"] == "HOLD"]
runs = [t for t in trans if t["from"] == "HOLD" and t["to"] == "RUNNING"]
check(len(holds) >= 1 and len(runs) >= 2, f"RUNNING → HOLD and back: {[(t['from'], t['to']) for t in trans]}")
first_hold = next((i for i, st in enumerate(states) if st == "HOLD" and i > 0 and states[i - 1] == "RUNNING"), None)
if first_hold is not None:
    age = f(rows[first_hold], "rx_age_ms")
    check(timeout_ms <= age <= timeout_ms + 20, f"HOLD entered at input age {age:.1f} ms (timeout {timeout_ms} ms)")
    f_before = norm(rows[first_hold - 1])
    check(f_before > 0.5, f"a force was rendered before the master died: {f_before:.2f} N")
    after = [norm(r) for r in rows[first_hold:first_hold + 3000]]
    zero_at = next((i for i, v in enumerate(after) if v == 0.0), None)
    check(zero_at is not None and zero_at <= f_before / 0.002 + 2, f"F_d faded to 0 in {zero_at} ms (slew bound {f_before / 0.002:.0f} ms)")
    check(all(b <= a + 1e-12 for a, b in zip(after, after[1:zero_at or 1])), "the fade never rises")
back = next((i for i in range(first_hold or 0, len(states)) if states[i] == "RUNNING"), None)
check(back is not None, "the slave follows the restarted master")
# While the servos drive the arm (RUNNING, HOLD): per ms of elapsed time.
driven = [(a, b) for a, b in zip(rows, rows[1:]) if a["state"] in ("RUNNING", "HOLD") and b["state"] in ("RUNNING", "HOLD")]
rate = lambda a, b, k: abs(f(b, k) - f(a, k)) / ((f(b, "t_s") - f(a, "t_s")) * 1e3)
jump_thd = max(rate(a, b, f"thd{i}_deg") for a, b in driven for i in range(1, 7))
# The simulated arm advances one timestep per cycle whatever the wall clock did: per cycle.
jump_q = max(abs(f(b, f"q{i}_deg") - f(a, f"q{i}_deg")) for a, b in driven for i in range(1, 7))
check(jump_thd < 0.05, f"fastest θ_d {jump_thd:.4f}° per ms while driven (no jump)")
check(jump_q < 0.1, f"largest q step {jump_q:.4f}° per cycle while driven (no jump)")
prop = subprocess.run([sys.executable, f"{src}/tests/tools/telemetry_properties.py", f"{work}/slave.csv"], capture_output=True, text=True)
check(prop.returncode == 0, "telemetry properties hold: " + prop.stdout.strip().splitlines()[-1])
print(f"{checks - failures} passed, {failures} failed")
sys.exit(1 if failures else 0)
