#!/usr/bin/env python3
"""Fault injection with the real programs and the sim configs. Each scenario starts
rtms-slave (simulated HP3J) and, where it needs one, rtms-master (scripted Touch, or a
UDP proxy in between), injects one fault, and judges what happened from the programs'
summaries and the slave's telemetry: the reaction, how long it took (in the slave's
own cycles), the state transitions, and that nothing was lost (telemetry rows = cycles
− counted drops; every datagram counted under a reason).

Every wait is for something the programs say (the slave's link and transition lines,
its telemetry on its own clock, its socket's queue draining), and every gate is a check.
The scenarios that run the slave's 1 kHz loop, and the CPU hog, need root; without it
they are skipped with the reason, and the suite exits 77 (skipped) if nothing failed.

    fault_suite.py BIN_DIR SOURCE_DIR WORK_DIR [--only NAME ...] [--table FILE] [--flood N]
Prints one block per scenario, a results table, and 'N passed, N failed'."""
import argparse
import os
import random
import signal
import socket
import struct
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tools"))
import rtms_harness as h  # noqa: E402
from rtms_harness import check  # noqa: E402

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
START_S = 20  # bound on a program's start-up (link up, first RUNNING) on a loaded machine
results = []
h.set_indent("  ")

# Each scenario's row in the table: what it is and the reaction it expects.
SCENARIO_ROWS = {
    "flood": ("garbage UDP flood ({flood:,} datagrams) during motion", "stays RUNNING; each datagram rejected under a reason"),
    "wrong-key-replay": ("wrong-key and replayed packets", "rejected (tag; old/duplicate); the arm follows only the real master"),
    "master-killed": ("master killed (SIGKILL) and restarted", "HOLD within the input timeout, force fades; follows again, no jump"),
    "master-paused": ("master paused (SIGSTOP) and resumed", "HOLD within the input timeout, force fades; follows again, no jump"),
    "sigterm": ("SIGTERM during motion", "controlled stop: the arm held until its brakes hold, then torque 0, drives off, force faded, telemetry flushed, summary"),
    "drive-fault": ("drive fault (sim drive, EMCY code 0x2310) and its reset", "FAULT, torque 0, latched; SIGUSR1 reset → follows again"),
    "drive-fault-rig": ("drive fault on the virtual rig (CiA 402 drive 2: EMCY 0x2310, fault statusword) and its reset",
                        "FAULT (detail 102), torque 0, latched; SIGUSR1 reset → follows again"),
    "bus-off-rig": ("bus-off of the drives' CAN buses on the virtual rig (each restarted after 100 ms)",
                    "FAULT within two cycles, torque 0, latched; SIGUSR1 reset → start-up re-run, follows again"),
    "cpu-hog": ("CPU hog (SCHED_FIFO 90) on the rt core", "overruns counted; storm → FAULT, servos off, latched"),
    "bad-config": ("config file with every class of error", "exit 2, every error with file:line:col, nothing starts"),
    "key-file": ("missing or world-readable key file", "refuses to start (exit 1), names the file and the fix"),
}


def title(key):
    name, expected = SCENARIO_ROWS[key]
    return name.format(flood=args.flood), expected


def new_key(name):
    return h.new_key(os.path.join(WORK, name))


def ports():
    base = random.randint(20000, 60000) & ~3
    return base, base + 1, base + 2  # slave, master, proxy


# Each scenario judges the reaction to the fault it injects. An overrun storm that the host
# makes (this VM stalls for milliseconds at times, SCHED_FIFO or not) is not that fault: it
# would fault the slave in the middle of, say, the paused master's HOLD and fail a reaction
# that was right. So the storm rule is moved out of the way in every scenario but the CPU
# hog's, which injects a storm and judges the rig's rule (overrun_action: fault).
STORM_RULE_OFF = ["--set", "supervisor.overrun_fault_per_s=1000",
                  "--set", "supervisor.overrun_fault_consecutive=1000"]


SIM = "config/sim.yaml"  # the simulated arm behind the `sim` drivers
RIG_SIM = "config/rig-sim.yaml"  # the virtual rig: the CANopen drivers on simulated buses


class Slave:
    def __init__(self, name, key, port, peer_port, extra=(), storm_rule=False, config=SIM):
        why = h.not_root_reason(h.RT_LOOP_NEEDS_ROOT)
        if why:
            h.skip_scenario(why)
        self.dir = os.path.join(WORK, name)
        os.makedirs(self.dir, exist_ok=True)
        self.log_path = os.path.join(self.dir, "slave.log")
        self.csv = os.path.join(self.dir, "slave.csv")
        if os.path.exists(self.csv):
            os.unlink(self.csv)
        cmd = [f"{BIN}/rtms-slave", "--config", f"{SRC}/{config}", "-q", "--set", f"net.key_file={key}",
               "--set", f"net.bind_port={port}", "--set", f"net.peer_port={peer_port}",
               "--set", f"supervisor.input_timeout_ms={TIMEOUT_MS}", "--telemetry", self.csv,
               *([] if storm_rule else STORM_RULE_OFF), *extra]
        self.p = h.Program(cmd, f"rtms-slave ({name})", log_path=self.log_path)
        self.tel = h.Telemetry(self.csv, self.p)
        # Its socket is bound before anything is sent to it: a datagram sent earlier
        # would be lost in the kernel, not counted by the slave.
        bound = h.slave_wait_bound(self.p, START_S)
        if bound != port:
            raise h.HarnessError(f"slave bound port {bound}, not {port}")

    def transition(self, to, timeout_s=START_S, start=0, from_=None):
        return self.p.wait_for_transition(to, timeout_s, start=start, from_=from_)

    def stop(self, sig=signal.SIGTERM):
        self.rc = self.p.stop(sig, timeout_s=20)
        self.summary = self.p.summary()
        self.rows = h.read_csv(self.csv, need=("t_s", "state", "rx_age_ms", "Fd_x", "Fd_y", "Fd_z")) \
            if os.path.exists(self.csv) else []
        return self.summary


def master(name, key, port, dest_port, mode_args, extra=()):
    d = os.path.join(WORK, name)
    os.makedirs(d, exist_ok=True)
    cmd = [f"{BIN}/rtms-master", "--config", f"{SRC}/config/sim-master.yaml", "-q", "--set", f"net.key_file={key}",
           "--set", f"net.bind_port={port}", "--set", f"net.peer_port={dest_port}",
           "--telemetry", os.path.join(d, "master.csv"), *mode_args, *extra]
    return h.Program(cmd, f"rtms-master ({name})", log_path=os.path.join(d, "master.log"))


POSE = ["--set", "drivers.haptic.params.mode=pose", "--set", "drivers.haptic.params.ramp_s=0.5",
        "--set", "drivers.haptic.params.offset_deg=[0, 30, 20, 0, -50, 0]",
        "--set", "drivers.haptic.params.target_deg=[0, 79, 20, 0, -50, 0]"]
SINES = ["--set", "drivers.haptic.params.mode=sines"]


PROXY = os.path.join(os.path.dirname(os.path.abspath(__file__)), "udp_proxy.py")


class Proxy:
    """The network between the master and the slave (udp_proxy.py, a process of its own,
    at SCHED_FIFO 60 as root): forwards the master's datagrams to the slave and keeps the
    first `keep` of them for replays."""

    def __init__(self, name, listen_port, slave_port, keep=2000):
        self.keep, self.forwarded = keep, None
        os.makedirs(os.path.join(WORK, name), exist_ok=True)
        self.dump_path = os.path.join(WORK, name, "proxy-kept.bin")
        cmd = [sys.executable, PROXY, str(listen_port), str(slave_port), str(keep)]
        if os.geteuid() == 0:
            cmd = ["chrt", "-f", "60", *cmd]
        self.p = h.Program(cmd, f"udp proxy ({name})", log_path=os.path.join(WORK, name, "proxy.log"), stdin=True)
        self.p.wait_for_line(r"^proxy: forwarding ", START_S)
        h.on_teardown(self.close)

    def _ask(self, command, answer):
        mark = self.p.mark()
        self.p.send(command)
        return self.p.wait_for_line(answer, 10, start=mark, stream="out")

    def wait_full(self, timeout_s):
        """Waits until it keeps `keep` datagrams."""
        self.p.wait_for_line(rf"^proxy: kept {self.keep} \(full\)$", timeout_s, stream="out")

    def kept(self):
        """The datagrams kept so far."""
        n = int(self._ask(f"dump {self.dump_path}", r"^proxy: dumped (\d+)$").group(1))
        out = []
        with open(self.dump_path, "rb") as fh:
            data = fh.read()
        i = 0
        while i < len(data):
            (length,) = struct.unpack_from("<H", data, i)
            out.append(data[i + 2:i + 2 + length])
            i += 2 + length
        if len(out) != n:
            raise h.HarnessError(f"proxy dumped {n} datagrams, read {len(out)}")
        return out

    def pause(self):
        """Stops forwarding; then `forwarded` is final and every one of them was sent."""
        self.forwarded = int(self._ask("pause", r"^proxy: paused forwarded (\d+)$").group(1))

    def close(self):
        if self.p.alive():
            self._ask("quit", r"^proxy: quit forwarded \d+$")
            self.p.wait_exit(10)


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


def row(key, reaction, slave, ok, note=""):
    name, expected = title(key)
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
        n = h.fd_norm(rows[i])
        if n0 is None:
            n0 = n
        if prev is not None and n > prev + 1e-9:
            return None, n0
        if n == 0.0:
            return (f(rows[i], "t_s") - f(rows[start], "t_s")) * 1e3, n0
        prev = n
    return None, n0


def left_running(slave):
    """Transitions to HOLD or FAULT after the session first reached RUNNING, but for a
    HOLD the slave's own telemetry explains: the input was fresh (≤ a fifth of the
    timeout old) in its last cycle before a stall of its own loop, and went stale during
    that stall (a stall of the host, seen as the gap between two of its cycles: the
    flood or the intruder cannot stop a SCHED_FIFO loop). Returns (unexplained
    transitions, sentences for the explained ones)."""
    tr = slave.summary.get("transitions", [])
    first = next((i for i, t in enumerate(tr) if t["to"] == "RUNNING"), None)
    if first is None:
        return [{"to": "never RUNNING"}], []
    bad, explained = [], []
    for t in tr[first + 1:]:
        if t["to"] not in ("HOLD", "FAULT"):
            continue
        i = h.first_entry(slave.rows, "HOLD", t["t_s"], before="RUNNING") if t["to"] == "HOLD" else None
        if i is not None:
            gap_ms = (f(slave.rows[i], "t_s") - f(slave.rows[i - 1], "t_s")) * 1e3
            fresh_ms = f(slave.rows[i - 1], "rx_age_ms")
            if 0 <= fresh_ms <= TIMEOUT_MS / 5 and fresh_ms + gap_ms >= TIMEOUT_MS:
                explained.append(f"HOLD at {t['t_s']:.3f} s after the slave's own loop stalled {gap_ms:.0f} ms "
                                 f"(input {fresh_ms:.1f} ms old before it)")
                continue
        bad.append(t)
    return bad, explained


def stall_note(stalls):
    return f" ({len(stalls)} HOLD after a stall of the slave's own loop)" if stalls else ""


def hold_in_first_late_cycle(rows, i):
    """HOLD entered in the first cycle whose input was older than the timeout, judged on
    the slave's own input age in that row and the one before (a late cycle, on a loaded
    machine, makes the age at HOLD larger; it must not make HOLD come a cycle late)."""
    before, age = f(rows[i - 1], "rx_age_ms"), f(rows[i], "rx_age_ms")
    check(0 <= before <= TIMEOUT_MS + 0.001 and age > TIMEOUT_MS - 0.001,
          f"HOLD in the first cycle past the timeout: input age {before:.3f} ms → {age:.3f} ms (timeout {TIMEOUT_MS} ms)")
    return 0 <= before <= TIMEOUT_MS + 0.001 and age > TIMEOUT_MS - 0.001, age


# Every forwarded or injected datagram must have been read by the slave before it stops:
# its socket's queue emptying once proves it (first in, first out). Within the input
# timeout, so that a paused stream cannot send the slave to HOLD meanwhile.
DRAIN_BOUND_S = 0.9 * TIMEOUT_MS / 1e3


# ---------------------------------------------------------------------------------
def scenario_flood():
    key = new_key("flood.key")
    sp, mp, pp = ports()
    slave = Slave("flood", key, sp, mp)
    proxy = Proxy("flood", pp, sp)
    m = master("flood-master", key, mp, pp, SINES)
    run = slave.transition("RUNNING")
    slave.tel.time_after(run["t_s"] + 1.0, START_S)  # 1 s of motion (slave time) before the flood
    junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    h.on_teardown(junk.close)
    rng = random.Random(7)
    kept = proxy.kept()
    h.require(len(kept) > 0, f"the proxy kept {len(kept)} datagrams of the real stream to replay")
    valid_like = kept[-1]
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
            d, kind = kept[rng.randrange(len(kept))], "replayed"
        kinds[kind] += 1
        junk.sendto(d, ("127.0.0.1", sp))
        if i % 2000 == 1999:
            time.sleep(0.01)  # the flood's rate (~150 k datagrams per second), not a wait: faster than the kernel's buffer drains at times
    flood_s = time.monotonic() - t_start
    h.wait_udp_drained(sp, 10)  # the slave has read the whole flood
    slave.tel.time_after(slave.tel.last_t() + 1.0, START_S)  # and runs on for 1 s (slave time) after it
    # Stop forwarding, let the slave read what was forwarded (well under the input
    # timeout), then stop the slave first, so the master's end is not in its record.
    proxy.pause()
    h.wait_udp_drained(sp, DRAIN_BOUND_S)
    s = slave.stop()
    m.stop()
    proxy.close()
    print(f"  flood: {n} datagrams in {flood_s:.2f} s: {kinds}")
    ok = check(slave.rc == 0, f"slave exit {slave.rc}")
    holds, stalls = left_running(slave)
    ok &= check(not holds, f"stayed RUNNING through the flood (transitions after start: {[t['to'] for t in holds]}"
                           f"{'; explained: ' + '; '.join(stalls) if stalls else ''})")
    ok &= check(s.get("rx_rejected", 0) + s.get("rx_kernel_drops", 0) >= n,
                f"garbage counted: rejected {s.get('rx_rejected')} + kernel drops {s.get('rx_kernel_drops')} ≥ {n}")
    # Every valid datagram the proxy forwarded is accepted or, if the kernel dropped it, counted as lost.
    ok &= check(s.get("rx_rejected", 0) == n and s.get("rx_accepted", 0) + s.get("rx_kernel_drops", 0) == proxy.forwarded,
                f"no valid sample rejected: forwarded {proxy.forwarded} = accepted {s.get('rx_accepted')} + kernel drops {s.get('rx_kernel_drops')}; rejected {s.get('rx_rejected')} = {n}")
    ok &= check(s.get("rx_received", 0) + s.get("rx_kernel_drops", 0) == n + proxy.forwarded,
                f"sent {n} + {proxy.forwarded} = received {s.get('rx_received')} + kernel drops {s.get('rx_kernel_drops')}")
    ok &= nothing_lost(slave)
    print("  rejected by reason:", {k: v for k, v in s.get("rx_rejected_by", {}).items() if v})
    row("flood", f"none needed; {s.get('rx_rejected', 0):,} rejected, 0 valid lost{stall_note(stalls)}", slave, ok)


def scenario_wrong_key_and_replay():
    key = new_key("wk.key")
    other = new_key("wk-other.key")
    sp, mp, pp = ports()
    slave = Slave("wrong-key", key, sp, mp)
    proxy = Proxy("wrong-key", pp, sp, keep=1000)
    m = master("wk-master", key, mp, pp, SINES)
    run = slave.transition("RUNNING")
    proxy.wait_full(START_S)  # the first second of the real stream, to replay later
    slave.tel.time_after(run["t_s"] + 1.5, START_S)  # the session runs on past the recorded part
    intruder = master("wk-intruder", other, mp + 4, sp, SINES, extra=["--duration-s", "2"])
    h.require(intruder.wait_exit(START_S + 10) == 0, f"the intruder ran its 2 s and exited 0 (exit {intruder.rc})")
    old = proxy.kept()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    h.on_teardown(sock.close)
    for d in old:
        sock.sendto(d, ("127.0.0.1", sp))
    h.wait_udp_drained(sp, 10)  # the slave has read every wrong-key and replayed datagram
    slave.tel.time_after(slave.tel.last_t() + 1.0, START_S)  # and follows the real master on for 1 s
    s = slave.stop()
    m.stop()
    proxy.close()
    si = intruder.summary()
    by = s.get("rx_rejected_by", {})
    ok = check(by.get("tag", 0) == si.get("tx_sent", -1), f"every wrong-key datagram rejected as tag: {by.get('tag')} of {si.get('tx_sent')}")
    ok &= check(by.get("old", 0) + by.get("duplicate", 0) == len(old),
                f"every replayed datagram rejected as old/duplicate: {by.get('old', 0)} + {by.get('duplicate', 0)} of {len(old)}")
    holds, stalls = left_running(slave)
    ok &= check(not holds, f"stayed RUNNING: neither moved the arm (transitions after start: {[t['to'] for t in holds]}"
                           f"{'; explained: ' + '; '.join(stalls) if stalls else ''})")
    ok &= nothing_lost(slave)
    row("wrong-key-replay", f"{by.get('tag', 0)} tag + {by.get('old', 0) + by.get('duplicate', 0)} replay rejections{stall_note(stalls)}",
        slave, ok)


def hold_and_back(name, action, resume):
    key = new_key(f"{name}.key")
    sp, mp, _ = ports()
    slave = Slave(name, key, sp, mp)
    m = master(f"{name}-master", key, mp, sp, POSE)
    slave.transition("RUNNING")
    # The arm reaches 79°, inside the barrier: a force is rendered, built up and settled.
    slave.tel.wait_for_row(h.steady_force(), 30, what="a settled force while RUNNING")
    at_action, row_at_action = slave.p.mark(), slave.tel.mark()
    action(m)
    hold = slave.transition("HOLD", 10, start=at_action, from_="RUNNING")
    slave.tel.wait_for_row(lambda r: r["state"] == "HOLD" and h.fd_norm(r) == 0.0, 10, start=row_at_action,
                           what="F_d faded to 0 in HOLD")
    m2 = resume(m, key, mp, sp)
    back_tr = slave.transition("RUNNING", START_S, start=hold["index"], from_="HOLD")
    slave.tel.time_after(back_tr["t_s"] + 2.5, START_S)  # follows the master again for 2.5 s (slave time)
    s = slave.stop()
    (m2 or m).stop()
    rows = slave.rows
    # The HOLD the fault caused (on a loaded machine there can be others before it).
    i = h.first_entry(rows, "HOLD", hold["t_s"], before="RUNNING")
    ok = check(slave.rc == 0, f"slave exit {slave.rc}")
    reaction = "—"
    if check(i is not None, f"slave reached HOLD (t = {hold['t_s']:.3f} s)"):
        good, age = hold_in_first_late_cycle(rows, i)
        ok &= good
        fade, f0 = fade_ms(rows, i)
        ok &= check(fade is not None and fade <= f0 / 0.002 + 2, f"F_d {f0:.2f} N faded to 0 in {fade} ms, never rising")
        back = first_index(rows, lambda r: r["state"] == "RUNNING", start=i)
        ok &= check(back is not None, "RUNNING again after the master came back")
        reaction = f"HOLD {age - TIMEOUT_MS:.1f} ms after the timeout; force {f0:.2f} N → 0 in {fade if fade is not None else float('nan'):.0f} ms"
        driven = [(a, b) for a, b in zip(rows, rows[1:]) if a["state"] in ("RUNNING", "HOLD") and b["state"] in ("RUNNING", "HOLD")]
        # Per ms of elapsed time: a late cycle (a loaded machine) advances G_S by its real period.
        jump = max(abs(f(b, f"thd{k}_deg") - f(a, f"thd{k}_deg")) / ((f(b, "t_s") - f(a, "t_s")) * 1e3)
                   for a, b in driven for k in range(1, 7))
        ok &= check(jump < 0.05, f"no jump: fastest θ_d {jump:.4f}° per ms")
    else:
        ok = False
    ok &= nothing_lost(slave)
    return slave, ok, reaction


def scenario_master_killed():
    def kill(m):
        m.kill()

    def restart(_m, key, mp, sp):
        return master("killed-master2", key, mp, sp, POSE)

    slave, ok, reaction = hold_and_back("killed", kill, restart)
    row("master-killed", reaction, slave, ok)


def scenario_master_paused():
    def pause(m):
        m.send_signal(signal.SIGSTOP)

    def resume(m, *_):
        m.send_signal(signal.SIGCONT)
        return None

    slave, ok, reaction = hold_and_back("paused", pause, resume)
    row("master-paused", reaction, slave, ok)


def scenario_sigterm_in_motion():
    key = new_key("term.key")
    sp, mp, _ = ports()
    slave = Slave("sigterm", key, sp, mp)
    m = master("term-master", key, mp, sp, POSE)
    slave.transition("RUNNING")
    # In motion: the arm on its way into axis 2's barrier, a force rendered.
    slave.tel.wait_for_row(lambda r: r["state"] == "RUNNING" and f(r, "q2_deg") >= 75.0 and h.fd_norm(r) >= 1.0, 30,
                           start=0, what="q2 ≥ 75° and |F_d| ≥ 1 N while RUNNING")
    t_sig = time.monotonic()
    s = slave.stop(signal.SIGTERM)
    stop_wall = time.monotonic() - t_sig
    m.stop()
    rows = slave.rows
    i = first_index(rows, lambda r: r["state"] == "STOPPING")
    ok = check(slave.rc == 0, f"exit code {slave.rc}")
    ok &= check(bool(s), "rtms-summary printed")
    ok &= check(slave.p.summary_is_last(), "the summary is the last line")
    reaction = "—"
    stops = (s or {}).get("stops") or [{}]
    stop = stops[0]
    if check(i is not None, "STOPPING reached") and check(stop.get("held") is True, f"the stop held the arm: {stop}"):
        # The PID holds the arm until the brakes hold (docs/programs.md, "Stopping"), then
        # the torque is zero to the end.
        t_off = f(rows[i], "t_s") + stop["ms_to_disabled"] / 1000.0
        held = max(abs(f(r, f"u{k}")) for r in rows[i:] if f(r, "t_s") < t_off for k in range(1, 7))
        after = max((abs(f(r, f"u{k}")) for r in rows[i:] if f(r, "t_s") > t_off + 0.002 for k in range(1, 7)),
                    default=0.0)
        ok &= check(held > 0.0, f"torque on while held, until the brakes hold (max |u| {held:.3f})")
        ok &= check(after == 0.0, f"torque 0 once disabled (max |u| {after})")
        ok &= check(stop["ms_to_disabled"] - stop["ms_to_brakes_closed"] >= stop["brake_engage_ms"],
                    "the torque kept for the brakes' engage time")
        fade, f0 = fade_ms(rows, i)
        ok &= check(fade is not None, f"force {f0:.2f} N faded to 0 in {fade} ms before the end")
        sag = max(stop["sag_deg_max"][1:3])
        reaction = (f"held {stop['ms_to_standstill']:.0f} ms to standstill, brakes confirmed, torque 0 "
                    f"{stop['ms_to_disabled']:.0f} ms after SIGTERM (sag ≤ {sag:.3f}°); force {f0:.2f} N → 0 in "
                    f"{fade if fade is not None else float('nan'):.0f} ms; process ended {stop_wall:.2f} s after SIGTERM")
    else:
        ok = False
    ok &= nothing_lost(slave)
    row("sigterm", reaction, slave, ok)


# The operator's reset, as often as the driver needs it: once. The sim drive clears at
# once; the cia402 driver's reset takes cycles (the bit-7 edge and a fault-free statusword;
# after a bus-off the whole CANopen start-up), and the slave leaves FAULT only once the
# servo reports no fault (SlaveExecutive's operator_reset), so it must not latch FAULT
# again on the fault being cleared. A re-latch READY → FAULT fails the scenario.
DRIVER_RESET_S = 1.0  # slave time for the driver's reset (the CANopen start-up takes ~0.12 s here)


def reset_until_running(slave, fault, resets):
    """Sends SIGUSR1 until the slave leaves FAULT for good (at most `resets` + 1 times);
    returns (the READY → RUNNING transition, the re-latches seen: READY → FAULT)."""
    start, relatched = fault["index"], []
    for n in range(resets + 1):
        slave.p.send_signal(signal.SIGUSR1)
        ready = h.gate(f"operator reset {n + 1} (SIGUSR1): FAULT → READY",
                       lambda: slave.transition("READY", 5, start=start, from_="FAULT"))
        nxt = h.gate("what follows READY", lambda: slave.transition("(?:RUNNING|FAULT)", 5, start=ready["index"], from_="READY"))
        if nxt["to"] == "RUNNING":
            return nxt, relatched
        relatched.append((ready, nxt))
        start = nxt["index"]
        slave.tel.time_after(nxt["t_s"] + DRIVER_RESET_S, 10)
    raise h.HarnessError(f"still FAULT after {resets + 1} resets: {[r[1] for r in relatched]}")


def fault_and_reset(name, config, inject, resets=1, detail=None, extra=()):
    """One body for the drive-fault scenarios: the arm in the barrier, `inject` (--set
    arguments) faults it, FAULT latches for 2 s (slave time), the operator resets (SIGUSR1,
    `resets` times as the driver needs), the slave follows again. Judges: FAULT with
    reason driver fault (and `detail`), torque 0 in every FAULT cycle, force faded, latched
    until the reset, READY → RUNNING again, nothing lost. Returns (slave, ok, reaction
    words, the FAULT transition)."""
    key = new_key(f"{name}.key")
    sp, mp, _ = ports()
    latch_s = 2.0
    slave = Slave(name, key, sp, mp, extra=[*inject, *extra], config=config)
    m = master(f"{name}-master", key, mp, sp, POSE)
    run = slave.transition("RUNNING")
    fault = h.gate("FAULT reached", lambda: slave.transition("FAULT", 15, start=run["index"]))
    slave.tel.time_after(fault["t_s"] + latch_s, 10)  # latched: no automatic reset for 2 s (slave time)
    run2, relatched = reset_until_running(slave, fault, resets)
    slave.tel.time_after(run2["t_s"] + 1.0, 10)
    s = slave.stop()
    m.stop()
    tr = s.get("transitions", [])
    k = next((j for j, t in enumerate(tr) if t["to"] == "FAULT"), None)
    ok = h.require(k is not None and k + 1 < len(tr), f"FAULT and what followed it in the summary: {[t['to'] for t in tr]}")
    nxt = tr[k + 1]
    rows = slave.rows
    i = first_index(rows, lambda r: r["state"] == "FAULT")
    h.require(i is not None, "FAULT rows in the telemetry")
    held = [r for r in rows if tr[k]["t_s"] <= f(r, "t_s") < nxt["t_s"] - 0.002]
    ok &= check(nxt["from"] == "FAULT" and nxt["to"] == "READY" and nxt["reason"] == "reset requested"
                and nxt["t_s"] - tr[k]["t_s"] >= latch_s and held and all(r["state"] == "FAULT" for r in held),
                f"the fault latched until the operator's reset: FAULT at {tr[k]['t_s']:.3f} s, "
                f"{nxt['from']} → {nxt['to']} ({nxt['reason']}) at {nxt['t_s']:.3f} s, {len(held)} rows between all FAULT")
    ok &= check(len(relatched) == resets - 1 and all(b["reason"] == "driver fault" and b["detail"] == fault["detail"]
                                                      and b["t_s"] - a["t_s"] <= 0.0026 * 2 for a, b in relatched),
                f"{resets} reset(s) needed, {len(relatched)} re-latch(es) READY → FAULT on the same driver fault within "
                f"two cycles: {[(round(b['t_s'] - a['t_s'], 4), b['detail']) for a, b in relatched]}")
    fault_row_t = f(rows[i], "t_s")
    faulted = [r for r in rows if r["state"] == "FAULT"]
    torque = max(abs(f(r, f"u{n}")) for r in faulted for n in range(1, 7))
    ok &= check(torque == 0.0, f"torque 0 in every FAULT cycle ({len(faulted)} of them)")
    fade, f0 = fade_ms(rows, i)
    ok &= check(fade is not None, f"force {f0:.2f} N faded in {fade} ms")
    ok &= check(tr[k]["reason"] == "driver fault" and (detail is None or tr[k]["detail"] == detail),
                f"reason: {tr[k]['reason']} (detail {tr[k]['detail']}{'' if detail is None else f', expected {detail}'})")
    ok &= check(any(t["from"] == "READY" and t["to"] == "RUNNING" and t["t_s"] > nxt["t_s"] for t in tr),
                f"READY → RUNNING after the reset ({transitions(s)})")
    ok &= nothing_lost(slave)
    words = (f"torque 0, force {f0:.2f} N → 0 in {fade if fade is not None else float('nan'):.0f} ms; latched until reset"
             + (f"; {resets} SIGUSR1 needed (READY → FAULT {1e3 * (relatched[0][1]['t_s'] - relatched[0][0]['t_s']):.1f} ms after the first)"
                if relatched else ""))
    return slave, ok, words, tr[k], fault_row_t


def scenario_drive_fault():
    slave, ok, words, _, t = fault_and_reset("drive-fault", SIM, ["--set", "drivers.servo.params.fault_at_s=4.0",
                                                                  "--set", "drivers.servo.params.fault_axis=2"])
    row("drive-fault", f"FAULT in the same cycle (t = {t:.3f} s), {words}", slave, ok)


# ---------------------------------------------------------------------------------
# The virtual rig (config/rig-sim.yaml): the cia402 servo's drives over three simulated CAN
# buses, two on each (can0: 1, 2; can1: 3, 4; can2: 5, 6), their own positions the joint
# feedback. Its record (--record-can, candump format on the bus clock) shows the faults went
# through CANopen frames; its first SYNC on can0 is sent in the slave's first cycle (t_s 0).
RIG_PERIOD_S = 0.001  # loop.period_us of config/hp3j-canopen.yaml
RIG_BUSES = {"can0", "can1", "can2"}
RIG_SERVO_NODES = [1, 2, 3, 4, 5, 6]  # drivers.servo.params.node_ids of hp3j-canopen.yaml
# The drives' RPDO deadline (10 ms in the template) faults them on a stall of this host's
# (100 ms seen here), as the storm rule would: moved out of the way for the same reason.
# The injections come once the arm is in axis 2's barrier (a force rendered): the rig's arm
# gets there ~7.5 s after start.
RIG_STALL_RULE_OFF = ["--set", "drivers.servo.params.rpdo_deadline_ms=1000"]
RIG_FAULT_AT_S = 9.0
CAN_ERR_BUSOFF, CAN_ERR_RESTARTED = 0x20000040, 0x20000100  # linux/can/error.h, as candump writes them


def servo_fault_detail(axis):
    """The transition's detail for a servo fault on `axis` (1…6): kFaultDetailServoAxisBase
    + axis (executive/include/rtms/executive/fault_codes.hpp)."""
    return 100 + axis


def read_candump(path):
    """[(t_s on the bus clock, interface, id, data bytes)] of a candump log."""
    out = []
    with open(path) as fh:
        for line in fh:
            t, iface, frame = line.split()
            ident, _, data = frame.partition("#")
            out.append((float(t.strip("()")), iface, int(ident, 16), bytes.fromhex(data)))
    return out


def rig_bus_checks(slave):
    """The summary's can array: the drives' three buses, each carrying frames."""
    can = {c["interface"]: c for c in slave.summary.get("can", [])}
    return check(set(can) == RIG_BUSES and all(c["frames"] > 0 for c in can.values()),
                 "summary's can array: " + ", ".join(f"{n} {c['frames']} frames, load max {c['load_max']}"
                                                     for n, c in sorted(can.items())))


def since_first_sync(frames, iface="can0"):
    t0 = next(t for t, i, ident, _ in frames if i == iface and ident == 0x080)
    return lambda t: t - t0


def scenario_drive_fault_virtual_rig():
    name = "drive-fault-rig"
    rec = os.path.join(WORK, name, "can.log")
    axis, code = 2, 0x2310
    slave, ok, words, tr, t = fault_and_reset(
        name, RIG_SIM, ["--set", f"drivers.servo.params.sim_fault_at_s={RIG_FAULT_AT_S}", "--set", f"drivers.servo.params.sim_fault_axis={axis}",
                        "--set", f"drivers.servo.params.sim_fault_code={code}"],
        resets=1, detail=servo_fault_detail(axis), extra=["--record-can", rec, *RIG_STALL_RULE_OFF])
    ok &= rig_bus_checks(slave)
    frames = read_candump(rec)
    rel = since_first_sync(frames)
    node = RIG_SERVO_NODES[axis - 1]
    emcy = [(t_, d) for t_, i, ident, d in frames if i == "can0" and ident == 0x80 + node]
    hit = next(((t_, d) for t_, d in emcy if d[:2] == struct.pack("<H", code)), None)
    reaction = "—"
    if check(hit is not None, f"EMCY {code:#06x} from node {node} on can0 in the CAN record ({len(emcy)} EMCYs from it)"):
        t_emcy = hit[0]
        fault_sw = next((t_ for t_, i, ident, d in frames if i == "can0" and ident == 0x180 + node and t_ > t_emcy
                         and struct.unpack_from("<H", d)[0] & 0x08), None)
        ok &= check(fault_sw is not None, f"then its TPDO's statusword with the fault bit (bit 3) set, "
                                          f"{(fault_sw - t_emcy) * 1e3 if fault_sw else float('nan'):.1f} ms later")
        # Each drive's first RPDO of the cycle after the EMCY's, whichever bus it is on (the
        # other buses' RPDOs of the EMCY's own cycle may end on the wire after it: the master
        # reads the EMCY at its next poll).
        first = {}
        for t_, i, ident, d in frames:
            if i in RIG_BUSES and 0x201 <= ident <= 0x206 and t_ > t_emcy + RIG_PERIOD_S / 2:
                first.setdefault(ident, d)
        rpdos = sorted(first.items())
        ok &= check(len(rpdos) == 6 and all(struct.unpack_from("<h", d, 2)[0] == 0 for _, d in rpdos),
                    f"the driver's next RPDOs carry torque 0 on every axis: {[d.hex() for _, d in rpdos]}")
        cleared = any(i == "can0" and ident == 0x80 + node and d[:2] == b"\0\0" and t_ > t_emcy for t_, i, ident, d in frames)
        ok &= check(cleared, f"the reset reached the drive: its EMCY 0x0000 (error reset) on can0")
        cycles = (tr["t_s"] - rel(t_emcy)) / RIG_PERIOD_S
        ok &= check(0 < cycles <= 2.5, f"FAULT {cycles:.1f} cycles of {RIG_PERIOD_S * 1e3:g} ms after the EMCY "
                                       f"(EMCY at {rel(t_emcy):.4f} s, FAULT at {tr['t_s']:.4f} s)")
        reaction = (f"EMCY {code:#06x} (node {node}) at {rel(t_emcy):.3f} s → FAULT (detail {tr['detail']}) "
                    f"{cycles:.1f} cycles later, {words}")
    else:
        ok = False
    row("drive-fault-rig", reaction, slave, ok)


def scenario_bus_off_virtual_rig():
    name = "bus-off-rig"
    rec = os.path.join(WORK, name, "can.log")
    off_at = RIG_FAULT_AT_S
    # The drives' positions are the joint feedback: the reading goes down with the bus, and
    # the encoder's fault (detail 1, kFaultDetailEncoder) is the first the supervisor sees.
    slave, ok, words, tr, t = fault_and_reset(
        name, RIG_SIM, ["--set", f"drivers.servo.params.sim_bus_off_at_s={off_at}"],
        resets=1, detail=1, extra=["--record-can", rec, *RIG_STALL_RULE_OFF])
    ok &= rig_bus_checks(slave)
    frames = read_candump(rec)
    rel = since_first_sync(frames)
    off = next((t_ for t_, i, ident, _ in frames if i == "can0" and ident == CAN_ERR_BUSOFF), None)
    on = next((t_ for t_, i, ident, _ in frames if i == "can0" and ident == CAN_ERR_RESTARTED), None)
    reaction = "—"
    if check(off is not None and on is not None and on > off,
             f"bus-off error frame on can0 at {rel(off) if off else float('nan'):.4f} s, restarted "
             f"{(on - off) * 1e3 if off and on else float('nan'):.0f} ms later"):
        cycles = (tr["t_s"] - rel(off)) / RIG_PERIOD_S
        ok &= check(0 < cycles <= 2.5, f"FAULT {cycles:.1f} cycles of {RIG_PERIOD_S * 1e3:g} ms after the bus-off "
                                       f"(FAULT at {tr['t_s']:.4f} s)")
        # The reset re-runs the CANopen start-up: SDO requests to every drive after the restart
        # (sim_bus_off_at_s takes each of the servo's buses off and back).
        sdo = {ident - 0x600 for t_, i, ident, _ in frames if i in RIG_BUSES and 0x601 <= ident <= 0x67F and t_ > on}
        ok &= check(sdo == set(RIG_SERVO_NODES), f"the reset re-ran the start-up: SDO requests to nodes {sorted(sdo)} after the restart")
        reaction = (f"bus-off at {rel(off):.3f} s → FAULT (detail {tr['detail']}) {cycles:.1f} cycles later; "
                    f"bus back after {(on - off) * 1e3:.0f} ms; {words}; start-up re-run")
    else:
        ok = False
    row("bus-off-rig", reaction, slave, ok)


def scenario_cpu_hog():
    why = h.not_root_reason("a SCHED_FIFO 90 hog (chrt -f 90) on the rt core")
    if why:
        h.skip_scenario(why)
    key = new_key("hog.key")
    sp, mp, _ = ports()
    cpu = 1 if os.cpu_count() and os.cpu_count() > 1 else 0
    # The rig's rule (config/sim.yaml holds on a storm; the rig's template faults).
    slave = Slave("cpu-hog", key, sp, mp, extra=["--set", f"loop.cpu={cpu}", "--set", "supervisor.overrun_action=fault"],
                  storm_rule=True)
    m = master("hog-master", key, mp, sp, SINES, extra=["--set", f"loop.cpu={1 - cpu if cpu else 0}"])
    run = slave.transition("RUNNING")
    slave.tel.time_after(run["t_s"] + 1.0, START_S)  # 1 s of motion (slave time) first
    # A SCHED_FIFO 90 process on the rt core: 3 ms busy, 2 ms asleep, for up to 3 s.
    hog_code = "import time\nend=time.monotonic()+3\nwhile time.monotonic()<end:\n t=time.monotonic()+0.003\n while time.monotonic()<t: pass\n time.sleep(0.002)\n"
    hog = h.Program(["chrt", "-f", "90", "taskset", "-c", str(cpu), sys.executable, "-c", hog_code], "cpu hog")
    h.gate("FAULT on the overrun storm", lambda: slave.transition("FAULT", 6, start=run["index"]))
    h.require(hog.wait_exit(10) == 0, f"the hog ran under chrt -f 90 (exit {hog.rc})")
    slave.tel.time_after(slave.tel.last_t() + 0.5, 10)  # the slave runs on (latched) for 0.5 s
    s = slave.stop()
    m.stop()
    tr = next((t for t in s.get("transitions", []) if t["to"] == "FAULT"), None)
    ok = check(tr is not None, "FAULT in the summary's transitions")
    reaction = "—"
    if tr:
        ok &= check("overrun" in tr["reason"], f"reason: {tr['reason']} (detail {tr['detail']})")
        reaction = f"FAULT ({tr['reason']}, detail {tr['detail']}) after {s.get('overruns')} overruns in total"
        after = [t["to"] for t in s["transitions"] if t["t_s"] > tr["t_s"]]
        ok &= check(after == ["STOPPING"], f"latched: nothing but STOPPING after the FAULT ({after})")
    ok &= nothing_lost(slave)
    row("cpu-hog", reaction, slave, ok)


def scenario_bad_config():
    cfg = os.path.join(WORK, "bad.yaml")
    with open(cfg, "w") as fh:
        fh.write("loop:\n  period_us: fast\n  priorty: 80\nshaping:\n  T_s: 100\npid:\n  kp_nm_per_rad: [1, 2, 3]\n"
                 "reaction: {law: magic}\nforce: 3\nnet: {auth: key_file, allowed_peers: [\"10.0.0.300\"]}\n"
                 "kinematics: {master_from_slave: [1, 0, 0, 0, 1, 0, 0, 0, -1]}\nextra: 1\n")
    tel = os.path.join(WORK, "bad-telemetry.csv")
    if os.path.exists(tel):
        os.unlink(tel)
    t = time.monotonic()
    r = subprocess.run([f"{BIN}/rtms-slave", "--config", cfg, "--telemetry", tel], capture_output=True, text=True, timeout=60)
    dt = (time.monotonic() - t) * 1e3
    errs = [l for l in r.stderr.splitlines() if "bad.yaml" in l and ": " in l]
    classes = {"wrong type": "period_us: value 'fast'", "unknown key": "priorty: unknown key", "out of range": "T_s: value '100'",
               "wrong length": "kp_nm_per_rad: value a list of 3", "bad choice": "law: value 'magic'", "not a mapping": "force: expected a mapping",
               "bad address": "10.0.0.300", "cross-field": "det", "missing key file": "key_file is empty", "unknown section": "extra: unknown key"}
    ok = check(r.returncode == 2, f"exit code {r.returncode}")
    for what, text in classes.items():
        ok &= check(any(text in e for e in errs), f"{what} reported with file:line:col")
    ok &= check(not os.path.exists(tel), "nothing started (no telemetry file)")
    name, expected = title("bad-config")
    results.append({"scenario": name, "expected": expected,
                    "reaction": f"{len(errs)} errors reported at once, exit 2 in {dt:.0f} ms", "transitions": "— (never started)",
                    "lost": "—", "ok": ok})


def scenario_key_file():
    ok = True
    sp, mp, _ = ports()
    missing = os.path.join(WORK, "nonexistent.key")
    readable = new_key("world.key")
    os.chmod(readable, 0o644)
    for name, keyf, want in [("missing", missing, "nonexistent.key"), ("world-readable", readable, "world")]:
        tel = os.path.join(WORK, f"key-{name}.csv")
        if os.path.exists(tel):
            os.unlink(tel)
        r = subprocess.run([f"{BIN}/rtms-slave", "--config", f"{SRC}/config/sim.yaml", "--set", f"net.key_file={keyf}",
                            "--set", f"net.bind_port={sp}", "--telemetry", tel], capture_output=True, text=True, timeout=30)
        msg = [l for l in r.stderr.splitlines() if "cannot start" in l]
        ok &= check(r.returncode == 1, f"{name} key file: exit {r.returncode}")
        ok &= check(bool(msg) and want in msg[0] and keyf in msg[0], f"{name} key file: message names the file: {msg[0] if msg else r.stderr[-200:]}")
        ok &= check(not os.path.exists(tel) or os.path.getsize(tel) == 0, f"{name}: no cycle ran")
    name, expected = title("key-file")
    results.append({"scenario": name, "expected": expected,
                    "reaction": "refused before any cycle", "transitions": "— (never started)", "lost": "—", "ok": ok})


SCENARIOS = {
    "flood": scenario_flood, "wrong-key-replay": scenario_wrong_key_and_replay, "master-killed": scenario_master_killed,
    "master-paused": scenario_master_paused, "sigterm": scenario_sigterm_in_motion, "drive-fault": scenario_drive_fault,
    "drive-fault-rig": scenario_drive_fault_virtual_rig, "bus-off-rig": scenario_bus_off_virtual_rig,
    "cpu-hog": scenario_cpu_hog, "bad-config": scenario_bad_config, "key-file": scenario_key_file,
}
unknown = [n for n in args.only or [] if n not in SCENARIOS]
if unknown:
    sys.exit(f"fault_suite.py: no scenario {unknown}; the scenarios are {list(SCENARIOS)}")
skipped = []
for key, fn in SCENARIOS.items():
    if args.only and key not in args.only:
        continue
    print(f"== {key}", flush=True)
    try:
        fn()
    except h.Skipped as e:
        print(f"  SKIP: {e}", flush=True)
        skipped.append(f"{key}: {e}")
        name, expected = title(key)
        results.append({"scenario": name, "expected": expected, "reaction": f"not run: {e}", "transitions": "—",
                        "lost": "—", "ok": None})
    except Exception as e:  # a failed gate or a crashed harness is a failed scenario, not a silent one
        what = str(e) if isinstance(e, h.HarnessError) else f"scenario raised {type(e).__name__}: {e}"
        if not getattr(e, "counted", False):
            check(False, what)
        name, expected = title(key)
        first = what.splitlines()[0].replace("|", "/")
        results.append({"scenario": name, "expected": expected, "reaction": f"harness error: {first[:200]}",
                        "transitions": "", "lost": "", "ok": False})
    finally:
        h.teardown()

table = ["| scenario | expected reaction | measured | transitions | nothing lost | result |", "|---|---|---|---|---|---|"]
for r in results:
    result = "skipped" if r["ok"] is None else "pass" if r["ok"] else "FAIL"
    table.append(f"| {r['scenario']} | {r['expected']} | {r['reaction']} | {r['transitions']} | {r['lost']} | {result} |")
print("\n" + "\n".join(table))
if args.table:
    with open(args.table, "w") as fh:
        fh.write("\n".join(table) + "\n")
passed, failed = h.counts()
print(f"{passed} passed, {failed} failed")
if failed or passed == 0:
    sys.exit(1)
if skipped:
    print("SKIP: " + "; ".join(skipped), flush=True)
    sys.exit(h.SKIP_RETURN_CODE)
sys.exit(0)
