#!/usr/bin/env python3
"""Fault injection with the real programs and the sim configs. Each scenario starts
rtms-slave (simulated HP3J) and, where it needs one, rtms-master (scripted Touch, or a
UDP proxy in between), injects one fault, and judges what happened from the programs'
summaries and the slave's telemetry: the reaction, how long it took (in the slave's
own cycles), the state transitions, and that nothing was lost (telemetry rows = cycles
− counted drops; every datagram counted under a reason).

    fault_suite.py BIN_DIR SOURCE_DIR WORK_DIR [--only NAME ...] [--table FILE] [--flood N]
Prints one block per scenario, a results table, and 'N passed, N failed'."""
import argparse
import csv
import json
import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time

ap = argparse.ArgumentParser()
ap.add_argument("bin")
ap.add_argument("src")
ap.add_argument("work")
ap.add_argument("--only", nargs="*")
ap.add_argument("--table")
ap.add_argument("--flood", type=int, default=100_000)
args = ap.parse_args()
BIN, SRC, WORK = args.bin, args.src, args.work
os.makedirs(WORK, exist_ok=True)
TIMEOUT_MS = 100
results = []
failures = 0
checks = 0


def check(cond, what):
    global failures, checks
    checks += 1
    failures += 0 if cond else 1
    print(("  ok: " if cond else "  FAIL: ") + what, flush=True)
    return cond


def new_key(name):
    path = os.path.join(WORK, name)
    with open(path, "wb") as f:
        f.write(os.urandom(32))
    os.chmod(path, 0o600)
    return path


def ports():
    base = random.randint(20000, 60000) & ~3
    return base, base + 1, base + 2  # slave, master, proxy


class Slave:
    def __init__(self, name, key, port, peer_port, extra=()):
        self.dir = os.path.join(WORK, name)
        os.makedirs(self.dir, exist_ok=True)
        self.log_path = os.path.join(self.dir, "slave.log")
        self.csv = os.path.join(self.dir, "slave.csv")
        cmd = [f"{BIN}/rtms-slave", "--config", f"{SRC}/config/sim.yaml", "-q", "--set", f"net.key_file={key}",
               "--set", f"net.bind_port={port}", "--set", f"net.peer_port={peer_port}",
               "--set", f"supervisor.input_timeout_ms={TIMEOUT_MS}", "--telemetry", self.csv, *extra]
        self.log = open(self.log_path, "w")
        self.p = subprocess.Popen(cmd, stdout=self.log, stderr=subprocess.STDOUT)
        self.t0 = time.monotonic()
        # Its socket is bound before anything is sent to it: a datagram sent earlier
        # would be lost in the kernel, not counted by the slave.
        self.wait_for("link on UDP port")

    def wait_for(self, text, timeout=15.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if text in open(self.log_path).read():
                return True
            if self.p.poll() is not None:
                return False
            time.sleep(0.02)
        return False

    def stop(self, sig=signal.SIGTERM):
        if self.p.poll() is None:
            self.p.send_signal(sig)
        try:
            self.rc = self.p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.rc = self.p.wait()
        self.log.close()
        text = open(self.log_path).read()
        lines = [l for l in text.splitlines() if l.startswith("rtms-summary ")]
        self.summary = json.loads(lines[-1][13:]) if lines else {}
        self.rows = list(csv.DictReader(open(self.csv))) if os.path.exists(self.csv) else []
        return self.summary


def master(name, key, port, dest_port, mode_args, extra=()):
    d = os.path.join(WORK, name)
    os.makedirs(d, exist_ok=True)
    cmd = [f"{BIN}/rtms-master", "--config", f"{SRC}/config/sim-master.yaml", "-q", "--set", f"net.key_file={key}",
           "--set", f"net.bind_port={port}", "--set", f"net.peer_port={dest_port}",
           "--telemetry", os.path.join(d, "master.csv"), *mode_args, *extra]
    return subprocess.Popen(cmd, stdout=open(os.path.join(d, "master.log"), "w"), stderr=subprocess.STDOUT)


def master_summary(name):
    text = open(os.path.join(WORK, name, "master.log")).read()
    lines = [l for l in text.splitlines() if l.startswith("rtms-summary ")]
    return json.loads(lines[-1][13:]) if lines else {}


POSE = ["--set", "drivers.haptic.params.mode=pose", "--set", "drivers.haptic.params.ramp_s=0.5",
        "--set", "drivers.haptic.params.offset_deg=[0, 30, 20, 0, -50, 0]",
        "--set", "drivers.haptic.params.target_deg=[0, 79, 20, 0, -50, 0]"]
SINES = ["--set", "drivers.haptic.params.mode=sines"]


class Proxy:
    """Forwards the master's datagrams to the slave, keeping copies (for replay), and can
    inject datagrams of its own from a second socket."""

    def __init__(self, listen_port, slave_port, keep=2000):
        self.rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.rx.bind(("127.0.0.1", listen_port))
        self.rx.settimeout(0.05)
        self.tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.dest = ("127.0.0.1", slave_port)
        self.kept, self.keep, self.forwarded, self.running, self.paused = [], keep, 0, True, False
        self.t = threading.Thread(target=self.run, daemon=True)
        self.t.start()

    def run(self):
        while self.running:
            try:
                data = self.rx.recv(4096)
            except socket.timeout:
                continue
            if self.paused:
                continue
            if len(self.kept) < self.keep:
                self.kept.append(data)
            self.tx.sendto(data, self.dest)
            self.forwarded += 1

    def close(self):
        self.running = False
        self.t.join()


def transitions(s):
    return " → ".join([s["transitions"][0]["from"]] + [t["to"] for t in s.get("transitions", [])]) if s.get("transitions") else "?"


def nothing_lost(slave, extra_datagrams=None):
    s = slave.summary
    ok = check(len(slave.rows) == s.get("cycles", -1) - s.get("telemetry_dropped", 0),
               f"telemetry rows {len(slave.rows)} = cycles {s.get('cycles')} − dropped {s.get('telemetry_dropped')}")
    counted = s.get("rx_accepted", 0) + s.get("rx_rejected", 0)
    ok &= check(s.get("rx_received", -1) == counted,
                f"every datagram counted: received {s.get('rx_received')} = accepted {s.get('rx_accepted')} + rejected {s.get('rx_rejected')}")
    ok &= check(s.get("allocations", -1) == 0, f"allocations on the rt thread: {s.get('allocations')}")
    return ok


def row(name, expected, reaction, slave, ok, note=""):
    results.append({"scenario": name, "expected": expected, "reaction": reaction,
                    "transitions": transitions(slave.summary) if slave else "—",
                    "lost": note or (f"rows = cycles − {slave.summary.get('telemetry_dropped', 0)}; "
                                     f"{slave.summary.get('rx_received', 0)} datagrams all counted" if slave else "—"),
                    "ok": ok})


def f(r, k):
    return float(r[k])


def first_index(rows, cond, start=0):
    return next((i for i in range(start, len(rows)) if cond(rows[i])), None)


def fade_ms(rows, start):
    """ms from row `start` until F_d is zero (and never rises on the way)."""
    n0 = None
    prev = None
    for i in range(start, len(rows)):
        n = (f(rows[i], "Fd_x") ** 2 + f(rows[i], "Fd_y") ** 2 + f(rows[i], "Fd_z") ** 2) ** 0.5
        if n0 is None:
            n0 = n
        if prev is not None and n > prev + 1e-9:
            return None, n0
        if n == 0.0:
            return (f(rows[i], "t_s") - f(rows[start], "t_s")) * 1e3, n0
        prev = n
    return None, n0


# ---------------------------------------------------------------------------------
def scenario_flood():
    key = new_key("flood.key")
    sp, mp, pp = ports()
    slave = Slave("flood", key, sp, mp)
    proxy = Proxy(pp, sp)
    m = master("flood-master", key, mp, pp, SINES)
    ok = slave.wait_for("-> RUNNING")
    time.sleep(1.0)
    junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rng = random.Random(7)
    valid_like = proxy.kept[-1] if proxy.kept else b"RTMS" + bytes(116)
    n = args.flood
    kinds = {"random": 0, "truncated": 0, "oversized": 0, "bit-flipped": 0, "replayed": 0}
    t_start = time.monotonic()
    for i in range(n):
        k = i % 5
        if k == 0:
            d, kind = rng.randbytes(rng.randrange(0, 600)), "random"
        elif k == 1:
            d, kind = valid_like[: rng.randrange(0, len(valid_like))], "truncated"
        elif k == 2:
            d, kind = valid_like + rng.randbytes(rng.randrange(1, 1400)), "oversized"
        elif k == 3:
            b = bytearray(valid_like)
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
            d, kind = bytes(b), "bit-flipped"
        else:
            d, kind = proxy.kept[rng.randrange(len(proxy.kept))] if proxy.kept else valid_like, "replayed"
        kinds[kind] += 1
        junk.sendto(d, ("127.0.0.1", sp))
        if i % 2000 == 1999:
            time.sleep(0.01)  # ~150 k datagrams per second: faster than the kernel's buffer drains at times
    flood_s = time.monotonic() - t_start
    time.sleep(1.0)
    # Stop forwarding for 50 ms (under the input timeout) so that every forwarded
    # datagram has arrived when the slave stops, then stop the slave first, so the
    # master's end is not in its record.
    proxy.paused = True
    time.sleep(0.05)
    s = slave.stop()
    m.send_signal(signal.SIGTERM)
    m.wait(timeout=20)
    proxy.close()
    print(f"  flood: {n} datagrams in {flood_s:.2f} s: {kinds}")
    ok &= check(slave.rc == 0, f"slave exit {slave.rc}")
    states = {r["state"] for r in slave.rows[len(slave.rows) // 4:] if r["state"] not in ("STOPPING",)}
    holds = [t for t in s.get("transitions", []) if t["to"] in ("HOLD", "FAULT") and t["t_s"] > 1.0]
    ok &= check(not holds, f"stayed RUNNING through the flood (transitions after start: {[t['to'] for t in holds]})")
    ok &= check(s.get("rx_rejected", 0) + s.get("rx_kernel_drops", 0) >= n,
                f"garbage counted: rejected {s.get('rx_rejected')} + kernel drops {s.get('rx_kernel_drops')} ≥ {n}")
    # Every valid datagram the proxy forwarded is accepted or, if the kernel dropped it, counted as lost.
    ok &= check(s.get("rx_rejected", 0) == n and s.get("rx_accepted", 0) + s.get("rx_kernel_drops", 0) == proxy.forwarded,
                f"no valid sample rejected: forwarded {proxy.forwarded} = accepted {s.get('rx_accepted')} + kernel drops {s.get('rx_kernel_drops')}; rejected {s.get('rx_rejected')} = {n}")
    ok &= check(s.get("rx_received", 0) + s.get("rx_kernel_drops", 0) == n + proxy.forwarded,
                f"sent {n} + {proxy.forwarded} = received {s.get('rx_received')} + kernel drops {s.get('rx_kernel_drops')}")
    ok &= nothing_lost(slave)
    print("  rejected by reason:", {k: v for k, v in s.get("rx_rejected_by", {}).items() if v})
    row(f"garbage UDP flood ({n:,} datagrams) during motion", "stays RUNNING; each datagram rejected under a reason",
        f"none needed; {s.get('rx_rejected', 0):,} rejected, 0 valid lost", slave, ok)


def scenario_wrong_key_and_replay():
    key = new_key("wk.key")
    other = new_key("wk-other.key")
    sp, mp, pp = ports()
    slave = Slave("wrong-key", key, sp, mp)
    proxy = Proxy(pp, sp, keep=1000)
    m = master("wk-master", key, mp, pp, SINES)
    ok = slave.wait_for("-> RUNNING")
    time.sleep(1.5)
    intruder = master("wk-intruder", other, mp + 4, sp, SINES, extra=["--duration-s", "2"])
    intruder.wait(timeout=20)
    old = list(proxy.kept)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for d in old:
        sock.sendto(d, ("127.0.0.1", sp))
    time.sleep(1.0)
    s = slave.stop()
    m.send_signal(signal.SIGTERM)
    m.wait(timeout=20)
    proxy.close()
    si = master_summary("wk-intruder")
    by = s.get("rx_rejected_by", {})
    ok &= check(by.get("tag", 0) == si.get("tx_sent", -1), f"every wrong-key datagram rejected as tag: {by.get('tag')} of {si.get('tx_sent')}")
    ok &= check(by.get("old", 0) + by.get("duplicate", 0) == len(old),
                f"every replayed datagram rejected as old/duplicate: {by.get('old', 0)} + {by.get('duplicate', 0)} of {len(old)}")
    holds = [t for t in s.get("transitions", []) if t["to"] in ("HOLD", "FAULT") and t["t_s"] > 1.0]
    ok &= check(not holds, "stayed RUNNING: neither moved the arm")
    ok &= nothing_lost(slave)
    row("wrong-key and replayed packets", "rejected (tag; old/duplicate); the arm follows only the real master",
        f"{by.get('tag', 0)} tag + {by.get('old', 0) + by.get('duplicate', 0)} replay rejections", slave, ok)


def hold_and_back(name, action, resume):
    key = new_key(f"{name}.key")
    sp, mp, _ = ports()
    slave = Slave(name, key, sp, mp)
    m = master(f"{name}-master", key, mp, sp, POSE)
    ok = slave.wait_for("-> RUNNING")
    time.sleep(5.0)  # the arm reaches 79°, inside the barrier: a force is rendered
    action(m)
    time.sleep(2.5)
    m2 = resume(m, key, mp, sp)
    time.sleep(3.0)
    s = slave.stop()
    (m2 or m).send_signal(signal.SIGTERM)
    try:
        (m2 or m).wait(timeout=20)
    except subprocess.TimeoutExpired:
        (m2 or m).kill()
    rows = slave.rows
    i = first_index(rows, lambda r: r["state"] == "HOLD", start=first_index(rows, lambda r: r["state"] == "RUNNING") or 0)
    ok &= check(slave.rc == 0, f"slave exit {slave.rc}")
    reaction = "—"
    if check(i is not None, "slave reached HOLD"):
        age = f(rows[i], "rx_age_ms")
        ok &= check(TIMEOUT_MS <= age <= TIMEOUT_MS + 20, f"HOLD at input age {age:.1f} ms (timeout {TIMEOUT_MS} ms)")
        fade, f0 = fade_ms(rows, i)
        ok &= check(fade is not None and fade <= f0 / 0.002 + 2, f"F_d {f0:.2f} N faded to 0 in {fade} ms, never rising")
        back = first_index(rows, lambda r: r["state"] == "RUNNING", start=i)
        ok &= check(back is not None, "RUNNING again after the master came back")
        reaction = f"HOLD {age - TIMEOUT_MS:.1f} ms after the timeout; force {f0:.2f} N → 0 in {fade:.0f} ms"
        driven = [(a, b) for a, b in zip(rows, rows[1:]) if a["state"] in ("RUNNING", "HOLD") and b["state"] in ("RUNNING", "HOLD")]
        # Per ms of elapsed time: a late cycle (a loaded machine) advances G_S by its real period.
        jump = max(abs(f(b, f"thd{k}_deg") - f(a, f"thd{k}_deg")) / ((f(b, "t_s") - f(a, "t_s")) * 1e3)
                   for a, b in driven for k in range(1, 7))
        ok &= check(jump < 0.05, f"no jump: fastest θ_d {jump:.4f}° per ms")
    ok &= nothing_lost(slave)
    return slave, ok, reaction


def scenario_master_killed():
    def kill(m):
        m.kill()
        m.wait()

    def restart(_m, key, mp, sp):
        return master("killed-master2", key, mp, sp, POSE)

    slave, ok, reaction = hold_and_back("killed", kill, restart)
    row("master killed (SIGKILL) and restarted", "HOLD within the input timeout, force fades; follows again, no jump",
        reaction, slave, ok)


def scenario_master_paused():
    def pause(m):
        m.send_signal(signal.SIGSTOP)

    def resume(m, *_):
        m.send_signal(signal.SIGCONT)
        return None

    slave, ok, reaction = hold_and_back("paused", pause, resume)
    row("master paused (SIGSTOP) and resumed", "HOLD within the input timeout, force fades; follows again, no jump",
        reaction, slave, ok)


def scenario_sigterm_in_motion():
    key = new_key("term.key")
    sp, mp, _ = ports()
    slave = Slave("sigterm", key, sp, mp)
    m = master("term-master", key, mp, sp, POSE)
    ok = slave.wait_for("-> RUNNING")
    time.sleep(5.0)
    t_sig = time.monotonic()
    s = slave.stop(signal.SIGTERM)
    stop_wall = time.monotonic() - t_sig
    m.send_signal(signal.SIGTERM)
    m.wait(timeout=20)
    rows = slave.rows
    i = first_index(rows, lambda r: r["state"] == "STOPPING")
    ok &= check(slave.rc == 0, f"exit code {slave.rc}")
    ok &= check(bool(s), "rtms-summary printed")
    reaction = "—"
    if check(i is not None, "STOPPING reached"):
        torque = max(abs(f(r, f"u{k}")) for r in rows[i:] for k in range(1, 7))
        ok &= check(torque == 0.0, f"torque 0 from the first STOPPING cycle (max |u| {torque})")
        fade, f0 = fade_ms(rows, i)
        ok &= check(fade is not None, f"force {f0:.2f} N faded to 0 in {fade} ms before the end")
        reaction = f"torque 0 at once; force {f0:.2f} N → 0 in {fade:.0f} ms; process ended {stop_wall:.2f} s after SIGTERM"
    ok &= nothing_lost(slave)
    row("SIGTERM during motion", "controlled stop: torque 0, drives off, force faded, telemetry flushed, summary",
        reaction, slave, ok)


def scenario_drive_fault():
    key = new_key("fault.key")
    sp, mp, _ = ports()
    fault_at = 4.0
    slave = Slave("drive-fault", key, sp, mp, extra=["--set", f"drivers.servo.params.fault_at_s={fault_at}",
                                                     "--set", "drivers.servo.params.fault_axis=2"])
    m = master("fault-master", key, mp, sp, POSE)
    ok = slave.wait_for("-> RUNNING")
    ok &= check(slave.wait_for("-> FAULT", timeout=15), "FAULT reached")
    time.sleep(2.0)  # latched: no automatic reset
    latched = "FAULT -> READY" not in open(slave.log_path).read()
    slave.p.send_signal(signal.SIGUSR1)  # the operator's reset
    ok &= check(slave.wait_for("FAULT -> READY", timeout=5), "operator reset (SIGUSR1): FAULT → READY")
    end = time.monotonic() + 5
    while time.monotonic() < end and open(slave.log_path).read().count("-> RUNNING") < 2:
        time.sleep(0.05)
    ok &= check(open(slave.log_path).read().count("-> RUNNING") >= 2, "follows the master again after the reset")
    time.sleep(1.0)
    s = slave.stop()
    m.send_signal(signal.SIGTERM)
    m.wait(timeout=20)
    ok &= check(latched, "the fault latched for 2 s until the operator's reset")
    rows = slave.rows
    i = first_index(rows, lambda r: r["state"] == "FAULT")
    reaction = "—"
    if i is not None:
        fault_row_t = f(rows[i], "t_s")
        torque = max(abs(f(r, f"u{k}")) for r in rows[i:i + 1500] for k in range(1, 7))
        ok &= check(torque == 0.0, "torque 0 from the first FAULT cycle")
        fade, f0 = fade_ms(rows, i)
        ok &= check(fade is not None, f"force {f0:.2f} N faded in {fade} ms")
        tr = next(t for t in s["transitions"] if t["to"] == "FAULT")
        ok &= check(tr["reason"] == "driver fault" or "driver" in tr["reason"], f"reason: {tr['reason']} (detail {tr['detail']})")
        reaction = f"FAULT in the same cycle (t = {fault_row_t:.3f} s), torque 0, force {f0:.2f} N → 0 in {fade:.0f} ms; latched until reset"
    ok &= nothing_lost(slave)
    row("drive fault (sim drive, EMCY code 0x2310) and its reset", "FAULT, torque 0, latched; SIGUSR1 reset → follows again",
        reaction, slave, ok)


def scenario_cpu_hog():
    key = new_key("hog.key")
    sp, mp, _ = ports()
    cpu = 1 if os.cpu_count() and os.cpu_count() > 1 else 0
    slave = Slave("cpu-hog", key, sp, mp, extra=["--set", f"loop.cpu={cpu}"])
    m = master("hog-master", key, mp, sp, SINES, extra=["--set", f"loop.cpu={1 - cpu if cpu else 0}"])
    ok = slave.wait_for("-> RUNNING")
    time.sleep(1.0)
    # A SCHED_FIFO 90 process on the rt core: 3 ms busy, 2 ms asleep, for up to 3 s.
    hog_code = "import time\nend=time.monotonic()+3\nwhile time.monotonic()<end:\n t=time.monotonic()+0.003\n while time.monotonic()<t: pass\n time.sleep(0.002)\n"
    hog = subprocess.Popen(["chrt", "-f", "90", "taskset", "-c", str(cpu), sys.executable, "-c", hog_code])
    faulted = slave.wait_for("-> FAULT", timeout=6)
    hog.wait(timeout=10)
    time.sleep(0.5)
    s = slave.stop()
    m.send_signal(signal.SIGTERM)
    m.wait(timeout=20)
    ok &= check(faulted, "FAULT on the overrun storm")
    tr = next((t for t in s.get("transitions", []) if t["to"] == "FAULT"), None)
    reaction = "—"
    if tr:
        ok &= check("overrun" in tr["reason"], f"reason: {tr['reason']} (detail {tr['detail']})")
        reaction = f"FAULT ({tr['reason']}, detail {tr['detail']}) after {s.get('overruns')} overruns in total"
    ok &= nothing_lost(slave)
    row("CPU hog (SCHED_FIFO 90) on the rt core", "overruns counted; storm → FAULT, servos off, latched", reaction, slave, ok)


def scenario_bad_config():
    cfg = os.path.join(WORK, "bad.yaml")
    with open(cfg, "w") as fh:
        fh.write("loop:\n  period_us: fast\n  priorty: 80\nshaping:\n  T_s: 100\npid:\n  kp_nm_per_rad: [1, 2, 3]\n"
                 "reaction: {law: magic}\nforce: 3\nnet: {auth: key_file, allowed_peers: [\"10.0.0.300\"]}\n"
                 "kinematics: {master_from_slave: [1, 0, 0, 0, 1, 0, 0, 0, -1]}\nextra: 1\n")
    tel = os.path.join(WORK, "bad-telemetry.csv")
    t = time.monotonic()
    r = subprocess.run([f"{BIN}/rtms-slave", "--config", cfg, "--telemetry", tel], capture_output=True, text=True)
    dt = (time.monotonic() - t) * 1e3
    errs = [l for l in r.stderr.splitlines() if "bad.yaml" in l and ": " in l]
    classes = {"wrong type": "period_us: value 'fast'", "unknown key": "priorty: unknown key", "out of range": "T_s: value '100'",
               "wrong length": "kp_nm_per_rad: value a list of 3", "bad choice": "law: value 'magic'", "not a mapping": "force: expected a mapping",
               "bad address": "10.0.0.300", "cross-field": "det", "missing key file": "key_file is empty", "unknown section": "extra: unknown key"}
    ok = check(r.returncode == 2, f"exit code {r.returncode}")
    for what, text in classes.items():
        ok &= check(any(text in e for e in errs), f"{what} reported with file:line:col")
    ok &= check(not os.path.exists(tel), "nothing started (no telemetry file)")
    results.append({"scenario": "config file with every class of error", "expected": "exit 2, every error with file:line:col, nothing starts",
                    "reaction": f"{len(errs)} errors reported at once, exit 2 in {dt:.0f} ms", "transitions": "— (never started)",
                    "lost": "—", "ok": ok})


def scenario_key_file():
    ok = True
    sp, mp, _ = ports()
    missing = os.path.join(WORK, "nonexistent.key")
    readable = new_key("world.key")
    os.chmod(readable, 0o644)
    out = []
    for name, keyf, want in [("missing", missing, "nonexistent.key"), ("world-readable", readable, "world")]:
        tel = os.path.join(WORK, f"key-{name}.csv")
        r = subprocess.run([f"{BIN}/rtms-slave", "--config", f"{SRC}/config/sim.yaml", "--set", f"net.key_file={keyf}",
                            "--set", f"net.bind_port={sp}", "--telemetry", tel], capture_output=True, text=True, timeout=30)
        msg = [l for l in r.stderr.splitlines() if "cannot start" in l]
        ok &= check(r.returncode == 1, f"{name} key file: exit {r.returncode}")
        ok &= check(bool(msg) and want in msg[0] and keyf in msg[0], f"{name} key file: message names the file: {msg[0] if msg else r.stderr[-200:]}")
        ok &= check(not os.path.exists(tel) or os.path.getsize(tel) == 0, f"{name}: no cycle ran")
        out.append(name)
    results.append({"scenario": "missing or world-readable key file", "expected": "refuses to start (exit 1), names the file and the fix",
                    "reaction": "refused before any cycle", "transitions": "— (never started)", "lost": "—", "ok": ok})


SCENARIOS = {
    "flood": scenario_flood, "wrong-key-replay": scenario_wrong_key_and_replay, "master-killed": scenario_master_killed,
    "master-paused": scenario_master_paused, "sigterm": scenario_sigterm_in_motion, "drive-fault": scenario_drive_fault,
    "cpu-hog": scenario_cpu_hog, "bad-config": scenario_bad_config, "key-file": scenario_key_file,
}
for name, fn in SCENARIOS.items():
    if args.only and name not in args.only:
        continue
    print(f"== {name}", flush=True)
    try:
        fn()
    except Exception as e:  # a crashed harness is a failed scenario, not a silent one
        check(False, f"scenario raised {type(e).__name__}: {e}")
        results.append({"scenario": name, "expected": "", "reaction": f"harness error: {e}", "transitions": "", "lost": "", "ok": False})

table = ["| scenario | expected reaction | measured | transitions | nothing lost | result |", "|---|---|---|---|---|---|"]
for r in results:
    table.append(f"| {r['scenario']} | {r['expected']} | {r['reaction']} | {r['transitions']} | {r['lost']} | {'pass' if r['ok'] else 'FAIL'} |")
print("\n" + "\n".join(table))
if args.table:
    with open(args.table, "w") as fh:
        fh.write("\n".join(table) + "\n")
print(f"{checks - failures} passed, {failures} failed")
sys.exit(1 if failures else 0)
