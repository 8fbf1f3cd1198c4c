#!/usr/bin/env python3
"""The virtual rig at 1 kHz for a minute: rtms-slave on config/rig-sim.yaml as shipped (the
rig template's layout: three simulated 1 Mbit/s buses of two drives each, the drives' own
0x6064 the joint feedback) following rtms-master (the scripted Touch's sines) over
loopback for SESSION_S seconds. First the config check: loop.period_us 1000 and every
interface within max_bus_load, exit 0. Then the session's summary: RUNNING reached and
never FAULT, about one cycle a millisecond, 0 heap calls and 0 allocations on the rt
thread, and for each of the three buses 0 TPDOs missing, 0 RPDO deadline faults, 0 tx
queue full and its mean load within max_bus_load (the busiest cycle is printed: the held
stop's brake commands, an SDO write and its answer beside the cycle's PDOs, make it).
    rig_sim_test.py BIN_DIR SOURCE_DIR WORK_DIR [--stress]
--stress runs the session beside two CPU hogs (stress-ng --cpu 2, SCHED_OTHER), as a
shared development machine is.
"""
import os
import random
import re
import shutil
import signal
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import rtms_harness as h  # noqa: E402

bin_dir, src, work = sys.argv[1:4]
stress = "--stress" in sys.argv[4:]
os.makedirs(work, exist_ok=True)
SESSION_S = 60
PERIOD_US = 1000
MAX_BUS_LOAD = 0.7  # the template's max_bus_load
INTERFACES = ["can0", "can1", "can2"]
CONFIG = os.path.join(src, "config", "rig-sim.yaml")


def check_config(key):
    r = subprocess.run([f"{bin_dir}/rtms-slave", "--check-config", CONFIG, "--set", f"net.key_file={key}"],
                       capture_output=True, text=True, timeout=60)
    h.require(r.returncode == 0, f"--check-config exit {r.returncode}: {r.stderr[-800:]}")
    h.check(re.search(r"^  period_us: 1000\b", r.stdout, re.M) is not None, "the effective config's loop.period_us is 1000")
    lines = re.findall(r"^rtms-slave: (can\d+): \d+ bits per (\d+) us cycle \(\d+ worst case\), (\d+) % of 1000 kbit/s \(limit 70 %\)$",
                       r.stderr, re.M)
    h.check([l[0] for l in lines] == INTERFACES, f"one load line per interface: {lines}")
    for interface, period, pct in lines:
        h.check(int(period) == PERIOD_US and int(pct) <= 70, f"{interface}: {pct} % worst case of a {period} us cycle")


def body():
    why = h.not_root_reason(h.RT_LOOP_NEEDS_ROOT)
    if why:
        h.skip(why)
    key = h.new_key(os.path.join(work, "rig.key"))
    check_config(key)
    if stress:
        hog = shutil.which("stress-ng")
        h.require(hog is not None, "stress-ng is installed (tools/debian-packages.txt; tools/install-deps)")
        hogs = h.Program([hog, "--cpu", "2", "--cpu-method", "matrixprod", "--timeout", f"{SESSION_S + 30}s"],
                         "stress-ng", log_path=os.path.join(work, "stress.log"))
        h.on_teardown(lambda: hogs.kill())
    p_slave = random.randint(20000, 40000)
    p_master = p_slave + 1
    common = ["--set", f"net.key_file={key}", "-q"]
    slave = h.Program([f"{bin_dir}/rtms-slave", "--config", CONFIG, *common,
                       "--set", f"net.bind_port={p_slave}", "--set", f"net.peer_port={p_master}",
                       "--set", "telemetry.live.enabled=false",
                       "--duration-s", str(SESSION_S + 3), "--telemetry", os.path.join(work, "slave.csv")],
                      "rtms-slave", log_path=os.path.join(work, "slave.log"))
    h.require(h.slave_wait_bound(slave) == p_slave, f"slave bound UDP port {p_slave}")
    master = h.Program([f"{bin_dir}/rtms-master", "--config", f"{src}/config/sim-master.yaml", *common,
                        "--set", f"net.bind_port={p_master}", "--set", f"net.peer_port={p_slave}",
                        "--duration-s", str(SESSION_S), "--telemetry", os.path.join(work, "master.csv")],
                       "rtms-master", log_path=os.path.join(work, "master.log"))
    rc_master = master.wait_exit(SESSION_S + 30)
    rc_slave = slave.wait_exit(30)
    if stress:
        hogs.stop(signal.SIGTERM, timeout_s=10)
    s, _ = h.check_clean_session(rc_master, rc_slave, slave)
    cycles = s.get("cycles", 0)
    h.check(cycles >= (SESSION_S + 2) * 1000, f"{cycles} cycles in {SESSION_S + 3} s: 1 kHz")
    h.check(s.get("heap_calls", -1) == 0 and s.get("allocations", -1) == 0,
            f"heap calls on the rt thread {s.get('heap_calls')}, allocations {s.get('allocations')}")
    buses = {b["interface"]: b for b in s.get("can", [])}
    h.check(sorted(buses) == INTERFACES, f"the summary's buses: {sorted(buses)}")
    for interface in INTERFACES:
        b = buses.get(interface, {})
        h.check(b.get("tpdo_missing", -1) == 0, f"{interface}: TPDOs missing {b.get('tpdo_missing')}")
        h.check(b.get("rpdo_deadline_faults", -1) == 0, f"{interface}: RPDO deadline faults {b.get('rpdo_deadline_faults')}")
        h.check(b.get("tx_queue_full", -1) == 0, f"{interface}: tx queue full {b.get('tx_queue_full')}")
        h.check(0 < b.get("load_mean", 1) <= MAX_BUS_LOAD, f"{interface}: mean load {b.get('load_mean')}")
        h.check(b.get("cycles", 0) >= SESSION_S * 1000, f"{interface}: {b.get('cycles')} cycles measured")
        print(f"  {interface}: load mean {100 * b.get('load_mean', 0):.1f} % max {100 * b.get('load_max', 0):.1f} %, "
              f"{b.get('tpdo_late')} TPDOs late, longest RPDO gap {b.get('rpdo_gap_max_ms')} ms, "
              f"TPDO after SYNC p50 {b.get('tpdo_after_sync_p50_us')} p99 {b.get('tpdo_after_sync_p99_us')} us")
    print(f"  {'under stress-ng --cpu 2: ' if stress else ''}{cycles} cycles, {s.get('overruns')} overruns, "
          f"wake p99 {s.get('wake_p99_us')} us max {s.get('wake_max_us')} us, compute p99 {s.get('compute_p99_us')} us")


h.main(body)
