#!/usr/bin/env python3
"""A demo-like session on a busy host: CPU hogs on both cores (stress-ng, SCHED_OTHER)
while rtms-slave (config/sim.yaml as shipped) follows rtms-master (the scripted Touch's
sines) over loopback. The session must complete, as tools/demo's must on a shared
machine: both programs exit 0 with their summary, the slave reaches RUNNING and never
FAULTs (an overrun storm holds it under `supervisor.overrun_action: hold` and it
returns by itself), it spends most of the session RUNNING, and its rt thread never
allocates. What the hogs did to the timing is printed, not judged.
    busy_host_test.py BIN_DIR SOURCE_DIR WORK_DIR
"""
import os
import random
import shutil
import signal
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import rtms_harness as h  # noqa: E402

bin_dir, src, work = sys.argv[1:4]
os.makedirs(work, exist_ok=True)
SESSION_S = 12
RUNNING_SHARE_MIN = 0.5  # of the cycles after the first RUNNING


def body():
    why = h.not_root_reason(h.RT_LOOP_NEEDS_ROOT)
    if why:
        h.skip(why)
    stress = shutil.which("stress-ng")
    h.require(stress is not None, "stress-ng is installed (tools/debian-packages.txt; tools/install-deps)")
    key = h.new_key(os.path.join(work, "busy.key"))
    p_slave = random.randint(20000, 40000)
    p_master = p_slave + 1
    common = ["--set", f"net.key_file={key}", "-q"]
    slave_csv = os.path.join(work, "slave.csv")
    # Two hogs, one per core, at the normal scheduler's priority: what other builds and
    # programs on a shared development machine are.
    hogs = h.Program([stress, "--cpu", "2", "--cpu-method", "matrixprod", "--timeout", f"{SESSION_S + 20}s"],
                     "stress-ng", log_path=os.path.join(work, "stress.log"))
    h.on_teardown(lambda: hogs.kill())
    slave = h.Program([f"{bin_dir}/rtms-slave", "--config", f"{src}/config/sim.yaml", *common,
                       "--set", f"net.bind_port={p_slave}", "--set", f"net.peer_port={p_master}",
                       "--duration-s", str(SESSION_S + 2), "--telemetry", slave_csv],
                      "rtms-slave", log_path=os.path.join(work, "slave.log"))
    h.require(h.slave_wait_bound(slave) == p_slave, f"slave bound UDP port {p_slave}")
    master = h.Program([f"{bin_dir}/rtms-master", "--config", f"{src}/config/sim-master.yaml", *common,
                        "--set", f"net.bind_port={p_master}", "--set", f"net.peer_port={p_slave}",
                        "--duration-s", str(SESSION_S), "--telemetry", os.path.join(work, "master.csv")],
                       "rtms-master", log_path=os.path.join(work, "master.log"))
    rc_master = master.wait_exit(SESSION_S + 30)
    rc_slave = slave.wait_exit(30)
    hogs.stop(signal.SIGTERM, timeout_s=10)

    s, tr = h.check_clean_session(rc_master, rc_slave, slave)
    holds = [t for t in tr if t["to"] == "HOLD" and t["from"] == "RUNNING"]
    rows = h.read_csv(slave_csv, need=("t_s", "state", "wake_us"))
    first = next((i for i, r in enumerate(rows) if r["state"] == "RUNNING"), None)
    h.require(first is not None, "a RUNNING row in the telemetry")
    after = rows[first:]
    running = sum(1 for r in after if r["state"] == "RUNNING")
    h.check(running / len(after) >= RUNNING_SHARE_MIN,
            f"RUNNING in {running} of {len(after)} cycles after the first ({running / len(after):.3f} ≥ {RUNNING_SHARE_MIN})")
    h.check(s.get("heap_calls", -1) == 0, f"heap calls on the rt thread {s.get('heap_calls')}")
    print(f"  host under the hogs: wake p99 {s.get('wake_p99_us')} µs, max {s.get('wake_max_us')} µs, "
          f"{s.get('overruns')} overruns, {len(holds)} HOLD episode(s) from RUNNING: "
          + "; ".join(f"t={t['t_s']:.2f} s {t['reason']}" for t in holds))


h.main(body)
