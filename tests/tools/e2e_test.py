#!/usr/bin/env python3
"""End to end, two processes on loopback: rtms-slave (simulated arm) and rtms-master
(scripted Touch holding a pose inside axis 2's barrier, so a force is rendered).
  1. kill -9 the master once the force has built up: the slave reaches HOLD in the
     first cycle past its input timeout and F_d fades to zero through the slew limiter;
  2. restart the master: the slave follows again, and neither θ_d nor q jumps;
  3. SIGHUP the slave (systemctl reload): it re-reads its config and says what it applied
     (joint_map.scale, unchanged here) and that it runs on;
  4. SIGTERM the slave: it prints its summary, exits 0, telemetry rows = cycles − drops.
Every wait is for something the programs say (log lines, telemetry rows), and every
time is the slave's own (telemetry t_s, transition t_s).
    e2e_test.py BIN_DIR SOURCE_DIR WORK_DIR
"""
import os
import random
import signal
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import rtms_harness as h  # noqa: E402

bin_dir, src, work = sys.argv[1:4]
os.makedirs(work, exist_ok=True)
TIMEOUT_MS = 100
RUN_AFTER_RETURN_S = 2.0  # the session runs on this long (slave time) after the master is back


def body():
    why = h.not_root_reason(h.RT_LOOP_NEEDS_ROOT)
    if why:
        h.skip(why)
    key = h.new_key(os.path.join(work, "e2e.key"))
    p_slave = random.randint(20000, 40000)
    p_master = p_slave + 1
    common = ["--set", f"net.key_file={key}", "-q"]
    slave_csv = os.path.join(work, "slave.csv")
    if os.path.exists(slave_csv):
        os.unlink(slave_csv)
    slave_cmd = [f"{bin_dir}/rtms-slave", "--config", f"{src}/config/sim.yaml", *common,
                 "--set", f"net.bind_port={p_slave}", "--set", f"net.peer_port={p_master}",
                 "--set", f"supervisor.input_timeout_ms={TIMEOUT_MS}", "--telemetry", slave_csv,
                 # The session judges the link, the HOLD and the fade, not this host's stalls:
                 # an overrun storm the VM makes must not fault it (the fault suite's CPU-hog
                 # scenario tests the storm rule).
                 "--set", "supervisor.overrun_fault_per_s=1000",
                 "--set", "supervisor.overrun_fault_consecutive=1000"]
    master_cmd = [f"{bin_dir}/rtms-master", "--config", f"{src}/config/sim-master.yaml", *common,
                  "--set", f"net.bind_port={p_master}", "--set", f"net.peer_port={p_slave}",
                  "--set", "drivers.haptic.params.mode=pose", "--set", "drivers.haptic.params.ramp_s=0.5",
                  "--set", "drivers.haptic.params.offset_deg=[0, 30, 20, 0, -50, 0]",
                  "--set", "drivers.haptic.params.target_deg=[0, 79, 20, 0, -50, 0]"]

    slave = h.Program(slave_cmd, "rtms-slave", log_path=os.path.join(work, "slave.log"))
    h.require(h.slave_wait_bound(slave) == p_slave, f"slave bound UDP port {p_slave}")
    tel = h.Telemetry(slave_csv, slave)
    m1 = h.Program(master_cmd + ["--telemetry", f"{work}/master1.csv"], "rtms-master (1)",
                   log_path=os.path.join(work, "master1.log"))
    slave.wait_for_transition("RUNNING", 20)
    # The slave reaches 79° (2 s of shaping lag) and the force builds up and settles.
    tel.wait_for_row(h.steady_force(), 30, what="a settled force while RUNNING")
    at_kill, row_at_kill = slave.mark(), tel.mark()
    m1.kill()  # a crash: no goodbye
    hold = slave.wait_for_transition("HOLD", 10, start=at_kill, from_="RUNNING")
    tel.wait_for_row(lambda r: r["state"] == "HOLD" and h.fd_norm(r) == 0.0, 10, start=row_at_kill,
                     what="F_d faded to 0 in HOLD")
    m2 = h.Program(master_cmd + ["--telemetry", f"{work}/master2.csv"], "rtms-master (2)",
                   log_path=os.path.join(work, "master2.log"))
    back_tr = slave.wait_for_transition("RUNNING", 20, start=hold["index"], from_="HOLD")
    tel.time_after(back_tr["t_s"] + RUN_AFTER_RETURN_S, 20)
    at_hup = slave.mark()
    slave.send_signal(signal.SIGHUP)
    reload = slave.wait_for_line(r"reload: joint_map\.scale unchanged \[1, 1, 1, 1, 1, 1\]; other keys take "
                                 r"effect only on a restart", 10, start=at_hup)
    h.check(reload is not None and slave.alive(), "SIGHUP: the config re-read, the scale unchanged, still running")
    rc = slave.stop(signal.SIGTERM, timeout_s=20)
    m2.stop(signal.SIGTERM, timeout_s=20)

    h.check(rc == 0, f"slave exited {rc} after SIGTERM")
    h.check(slave.summary_is_last(), "summary is the last line")
    s = slave.summary()
    rows = h.read_csv(slave_csv, need=("t_s", "state", "rx_age_ms", "Fd_x", "Fd_y", "Fd_z"))
    h.check(len(rows) == s.get("cycles", -1) - s.get("telemetry_dropped", 0),
            f"telemetry rows {len(rows)} = cycles {s.get('cycles')} − dropped {s.get('telemetry_dropped')}")
    h.check(s.get("allocations", -1) == 0, f"allocations {s.get('allocations')}")
    h.check(s.get("rx_rejected", -1) == 0, f"rx_rejected {s.get('rx_rejected')}")

    f = h.fnum
    states = [r["state"] for r in rows]
    trans = s.get("transitions", [])
    holds = [t for t in trans if t["from"] == "RUNNING" and t["to"] == "HOLD"]
    runs = [t for t in trans if t["from"] == "HOLD" and t["to"] == "RUNNING"]
    h.check(len(holds) >= 1 and len(runs) >= 2, f"RUNNING → HOLD and back: {[(t['from'], t['to']) for t in trans]}")
    # The HOLD the killed master caused (on a loaded machine there can be others before it).
    first_hold = h.first_entry(rows, "HOLD", hold["t_s"], before="RUNNING")
    if h.check(first_hold is not None, f"the RUNNING → HOLD row of t = {hold['t_s']:.3f} s in the telemetry"):
        # HOLD in the first cycle whose input is older than the timeout, judged on the
        # slave's own input age in these two rows (a late cycle makes the age at HOLD larger).
        before, age = f(rows[first_hold - 1], "rx_age_ms"), f(rows[first_hold], "rx_age_ms")
        h.check(0 <= before <= TIMEOUT_MS + 0.001 and age > TIMEOUT_MS - 0.001,
                f"HOLD in the first cycle past the timeout: input age {before:.3f} ms → {age:.3f} ms (timeout {TIMEOUT_MS} ms)")
        f_before = h.fd_norm(rows[first_hold - 1])
        h.check(f_before > 0.5, f"a force was rendered before the master died: {f_before:.2f} N")
        after = [h.fd_norm(r) for r in rows[first_hold:first_hold + 3000]]
        zero_at = next((i for i, v in enumerate(after) if v == 0.0), None)
        h.check(zero_at is not None and zero_at <= f_before / 0.002 + 2,
                f"F_d faded to 0 in {zero_at} cycles (slew bound {f_before / 0.002:.0f} ms)")
        h.check(zero_at is not None and all(b <= a + 1e-12 for a, b in zip(after, after[1:zero_at + 1])),
                "the fade never rises")
    back = next((i for i in range((first_hold or 0) + 1, len(states)) if states[i] == "RUNNING"), None)
    h.check(back is not None and first_hold is not None, "the slave follows the restarted master")
    # While the servos drive the arm (RUNNING, HOLD): per ms of elapsed time.
    driven = [(a, b) for a, b in zip(rows, rows[1:]) if a["state"] in ("RUNNING", "HOLD") and b["state"] in ("RUNNING", "HOLD")]
    h.require(len(driven) > 1000, f"{len(driven)} driven cycle pairs")
    rate = lambda a, b, k: abs(f(b, k) - f(a, k)) / ((f(b, "t_s") - f(a, "t_s")) * 1e3)
    jump_thd = max(rate(a, b, f"thd{i}_deg") for a, b in driven for i in range(1, 7))
    # The simulated arm advances one timestep per cycle whatever the wall clock did: per cycle.
    jump_q = max(abs(f(b, f"q{i}_deg") - f(a, f"q{i}_deg")) for a, b in driven for i in range(1, 7))
    h.check(jump_thd < 0.05, f"fastest θ_d {jump_thd:.4f}° per ms while driven (no jump)")
    h.check(jump_q < 0.1, f"largest q step {jump_q:.4f}° per cycle while driven (no jump)")
    prop = subprocess.run([sys.executable, f"{src}/tests/tools/telemetry_properties.py", slave_csv],
                          capture_output=True, text=True)
    last = (prop.stdout.strip().splitlines() or ["(no output)"])[-1]
    h.check(prop.returncode == 0, "telemetry properties hold: " + last)
    if prop.returncode != 0:
        print(prop.stdout + prop.stderr)


h.main(body)
