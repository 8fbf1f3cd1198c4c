#!/usr/bin/env python3
"""rtms-slave's commissioning modes on the virtual rig (config/rig-sim-2ch.yaml):
  1. --bringup --record-can: exit 0; every one of the twelve nodes (six drives on can0, six
     encoders on can1) listed with its identity and its start-up plan (each write beside
     the value the node has now), the bus budget printed; and in the candump log nothing
     that enables: no NMT start, no SYNC, and no RPDO (0x201…0x27F) — were there one, none
     may carry an enabling controlword (…0x07 switch on, …0x0F enable operation) or a
     torque;
  2. --jog 1: passes the direction check (exit 0, "ok:"); its log's RPDOs give the other
     five drives controlword 0 and no torque, and axis 1 at most the 5 % limit;
  3. --jog 1 with a wrong sign (drivers.servo.params.direction = -1 for axis 1, while the
     virtual rig's motor stays wired +1: sim_direction): refused, exit 1, both readings;
  3b. --brake-test 2 (the gravity-loaded axis): the brake closed by 0x60FE holds the 5 %
     torque, exit 0 "the brake held"; its log has the 0x60FE:01 write before any torque;
  4. startup.enable: manual on config/sim.yaml: the slave says it waits in READY, stays
     there (no transition out of READY for 1.5 s), and SIGUSR2 (the systemd unit's way)
     starts it; on a terminal (a pty as stdin), `enable` typed on the console starts it;
  6. --bringup on a bus where nothing answers (the rig's template replaying an empty
     candump log: a cabinet switched off): each node reset again twice, then exit 1
     naming every node that did not boot.
    bringup_test.py BIN_DIR SOURCE_DIR WORK_DIR
"""
import os
import pty
import re
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import rtms_harness as h  # noqa: E402

bin_dir, src, work = sys.argv[1:4]
os.makedirs(work, exist_ok=True)
slave = os.path.join(bin_dir, "rtms-slave")
# The two-channel layout (drives on can0, encoders on can1): the jog's direction check
# needs the encoders; the 1 kHz template's (drives on three buses, no encoders) is the
# last check's.
config = os.path.join(src, "config", "rig-sim-2ch.yaml")
failures = []


def check(ok, what):
    print(("ok    " if ok else "FAIL  ") + what)
    if not ok:
        failures.append(what)


def run_with(cfg, args):
    p = subprocess.run([slave, "--config", cfg] + args, cwd=src, capture_output=True,
                       text=True, timeout=60)
    return p.returncode, p.stdout, p.stderr


def run(args):
    return run_with(config, args)


def frames(path):
    """(interface, id, data bytes) of each candump line."""
    out = []
    with open(path) as f:
        for line in f:
            m = re.match(r"\(\d+\.\d+\) (\S+) ([0-9A-F]+)#([0-9A-F]*)", line.strip())
            if m:
                out.append((m.group(1), int(m.group(2), 16), bytes.fromhex(m.group(3))))
    return out


def rpdos(fr):
    """RPDO1s on can0 as (node, controlword, torque)."""
    out = []
    for iface, cid, data in fr:
        if iface == "can0" and 0x201 <= cid <= 0x27F and len(data) >= 4:
            cw = int.from_bytes(data[0:2], "little")
            torque = int.from_bytes(data[2:4], "little", signed=True)
            out.append((cid - 0x200, cw, torque))
    return out


def enabling(cw):
    return (cw & 0x0F) in (0x07, 0x0F)


# 1. The bring-up.
log = os.path.join(work, "bringup.log")
rc, out, err = run(["--bringup", "--record-can", log])
check(rc == 0, f"--bringup exits 0 (got {rc}; stderr: {err.strip()[-300:]})")
nodes = [(n, f"cia402 axis {n}", "can0") for n in range(1, 7)] + \
        [(10 + n, f"cia406 encoder {n}", "can1") for n in range(1, 7)]
for node, label, iface in nodes:
    who = f"node {node} ({label}, {iface})"
    check(f"{who}: identity: device type 0x" in out and "vendor 0x" in out, f"{who}: identity")
    check(f"{who}: name \"" in out, f"{who}: name and versions")
    check(f"{who}: start-up plan," in out, f"{who}: its plan")
check(len(re.findall(r"write  0x6072:00 = 0x03E8 \(1000\) \[optional\]; now ", out)) == 6,
      "each drive's 0x6072 write beside the value it has now")
check("bus budget: can0:" in out and "bus budget: can1:" in out, "the bus budget")
check("all 12 nodes answered; nothing enabled" in out, "the closing line")
fr = frames(log)
check(len(fr) > 12 * 30, f"the log has the bring-up's frames ({len(fr)})")
starts = [f for f in fr if f[1] == 0 and len(f[2]) >= 1 and f[2][0] == 0x01]
check(not starts, f"no NMT start ({len(starts)})")
check(not [f for f in fr if f[1] == 0x080], "no SYNC")
rp = rpdos(fr)
check(not rp, f"no RPDO at all ({len(rp)})")
bad = [r for r in rp if enabling(r[1]) or r[2] != 0]
check(not bad, f"no RPDO with an enabling controlword or a torque ({bad[:3]})")

# 2. The jog, right sign.
log = os.path.join(work, "jog.log")
rc, out, err = run(["--jog", "1", "--record-can", log])
check(rc == 0 and "ok: axis 1: the drive's 0x6064 moved" in out,
      f"--jog 1 passes its direction check (rc {rc}; {err.strip()[-300:]})")
rp = rpdos(frames(log))
others = [r for r in rp if r[0] != 1 and (r[1] != 0 or r[2] != 0)]
check(rp and not others, f"the other drives get controlword 0 and no torque ({others[:3]})")
check(any(r[0] == 1 and r[1] == 0x0F for r in rp), "axis 1 is enabled")
check(max(abs(r[2]) for r in rp if r[0] == 1) <= 50, "axis 1's torque within 5 % (50 ‰)")

# 3. The jog, wrong sign.
rc, out, err = run(["--jog", "1", "--set", "drivers.servo.params.direction=[-1,1,1,1,1,1]"])
check(rc == 1, f"a wrong sign exits 1 (got {rc})")
check("refused: axis 1: the drive's 0x6064 moved" in err and "the joint encoder" in err and
      "opposite ways" in err, f"refused with both readings: {err.strip()[-400:]}")

# 3b. The brake test on axis 2.
log = os.path.join(work, "brake.log")
rc, out, err = run(["--brake-test", "2", "--record-can", log])
check(rc == 0 and "the brake held" in out,
      f"--brake-test 2 holds (rc {rc}; {(out + err).strip()[-300:]})")
fr = frames(log)
# An expedited SDO download to node 2 (0x602) of 0x60FE:01: bytes 1..3 = FE 60 01.
brake_at = next((i for i, f in enumerate(fr) if f[1] == 0x602 and len(f[2]) == 8 and
                 f[2][1] == 0xFE and f[2][2] == 0x60 and f[2][3] == 0x01), None)
torque_at = next((i for i, f in enumerate(fr) if f[1] == 0x202 and len(f[2]) >= 4 and
                  (f[2][2] | f[2][3] << 8) != 0), None)
check(brake_at is not None and (torque_at is None or brake_at < torque_at),
      f"0x60FE:01 is written before any torque (frame {brake_at}, first torque {torque_at})")

# 4. startup.enable: manual, and SIGUSR2.
key = os.path.join(work, "manual.key")
h.new_key(key)
p = h.Program([slave, "--config", os.path.join(src, "config", "sim.yaml"), "--set",
               "startup.enable=manual", "--set", f"net.key_file={key}", "--set", "net.bind_port=0",
               "--set", "telemetry.enabled=false", "--set", "telemetry.live.enabled=false"],
              "rtms-slave", log_path=os.path.join(work, "manual.log"))
try:
    p.wait_for_line(r"READY: waiting for the operator's enable \(startup.enable: manual\)", 20)
    time.sleep(1.5)
    held = not any("READY -> " in line for line in p.stdout_lines())
    check(held and p.alive(), "manual: READY held for 1.5 s")
    p.send_signal(signal.SIGUSR2)
    # No master runs here: the start goes to HOLD ("started without fresh master input").
    p.wait_for_transition("[A-Z]+", 10, from_="READY")
    check(True, "manual: SIGUSR2 starts it (READY -> HOLD without a master)")
    rc = p.stop()
    check(rc == 0, f"manual: SIGTERM ends it with exit 0 (got {rc})")
except h.HarnessError as e:
    check(False, f"manual: {e}; {p.tail()}")
    p.kill()

# 5. startup.enable: manual, and `enable` typed on the console (stdin a terminal).
out_path = os.path.join(work, "console.out")
master_fd, slave_fd = pty.openpty()
with open(out_path, "w") as out_f:
    proc = subprocess.Popen(
        [slave, "--config", os.path.join(src, "config", "sim.yaml"), "--set", "startup.enable=manual",
         "--set", f"net.key_file={key}", "--set", "net.bind_port=0", "--set", "telemetry.enabled=false",
         "--set", "telemetry.live.enabled=false"], stdin=slave_fd, stdout=out_f, stderr=subprocess.STDOUT)
os.close(slave_fd)


def wait_output(pattern, timeout_s):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        with open(out_path) as f:
            if re.search(pattern, f.read(), re.M):
                return True
        time.sleep(0.05)
    return False


try:
    check(wait_output(r"READY: waiting for the operator's enable", 20), "console: the wait announced")
    os.write(master_fd, b"status\n")
    check(wait_output(r"unknown console command 'status'", 5), "console: another word is refused, said so")
    time.sleep(0.5)
    with open(out_path) as f:
        check("READY -> " not in f.read(), "console: still READY after another word")
    os.write(master_fd, b"enable\n")
    check(wait_output(r"^rtms-slave: t=[0-9.]+ s READY -> [A-Z]+: ", 10), "console: enable starts it")
finally:
    proc.send_signal(signal.SIGTERM)
    try:
        rc = proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        rc = proc.wait()
    os.close(master_fd)
check(rc == 0, f"console: SIGTERM ends it with exit 0 (got {rc})")

# 6. Nothing on the bus.
empty = os.path.join(work, "empty.log")
open(empty, "w").close()
sets = []
for d in ("servo", "encoder"):
    sets += ["--set", f"drivers.{d}.params.transport=replay", "--set",
             f"drivers.{d}.params.replay_log={empty}", "--set", f"drivers.{d}.params.boot_timeout_ms=200"]
p = subprocess.run([slave, "--bringup", "--config", os.path.join(src, "config", "hp3j-canopen-2ch.yaml")] + sets,
                   cwd=src, capture_output=True, text=True, timeout=60)
check(p.returncode == 1, f"a silent bus: exit 1 (got {p.returncode})")
check(p.stdout.count("no boot-up within 200 ms, NMT reset again (retry 2 of 2)") == 12,
      "a silent bus: each node reset again, each retry a line")
check("bring-up: 12 node(s) did not boot: node 1 (cia402 axis 1, can0), " in p.stderr and
      "node 16 (cia406 encoder 6, can1)" in p.stderr, f"a silent bus: the nodes named: {p.stderr.strip()[-200:]}")

# 7. The 1 kHz template (the drives two a bus on can0…can2, no encoders): the bring-up
# lists the six drives, each on its own bus; the jog refuses (no encoder of its own).
rc, out, err = run_with(os.path.join(src, "config", "rig-sim.yaml"), ["--bringup"])
check(rc == 0, f"1 kHz layout: --bringup exit 0 (got {rc}: {err.strip()[-300:]})")
for node, iface in [(1, "can0"), (2, "can0"), (3, "can1"), (4, "can1"), (5, "can2"), (6, "can2")]:
    check(f"node {node} (cia402 axis {node}, {iface})" in out, f"1 kHz layout: node {node} on {iface}")
check("all 6 nodes answered; nothing enabled" in out, "1 kHz layout: the closing line")
rc, out, err = run_with(os.path.join(src, "config", "rig-sim.yaml"), ["--jog", "1"])
check(rc == 2 and "a joint encoder of their own" in err, f"1 kHz layout: --jog refused, exit 2 (got {rc}: {err.strip()[-300:]})")

if failures:
    print(f"{len(failures)} failure(s)")
    sys.exit(1)
print("all passed")
