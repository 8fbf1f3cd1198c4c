#!/usr/bin/env python3
"""systemd's notify protocol on a fake notify socket: READY=1 once the drivers are
enabled and cycles ran, STATUS= lines, WATCHDOG=1 while the rt loop runs — and no more
WATCHDOG=1 once the rt thread hangs (--inject-rt-hang-after-s), so systemd would kill it.
    notify_test.py BIN_DIR SOURCE_DIR WORK_DIR"""
import os
import random
import socket
import subprocess
import sys
import time

bin_dir, src, work = sys.argv[1:4]
os.makedirs(work, exist_ok=True)
key = os.path.join(work, "n.key")
with open(key, "wb") as f:
    f.write(os.urandom(32))
os.chmod(key, 0o600)
path = os.path.join(work, "notify.sock")
if os.path.exists(path):
    os.unlink(path)
sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
sock.bind(path)
sock.settimeout(0.1)
env = dict(os.environ, NOTIFY_SOCKET=path, WATCHDOG_USEC="400000")
port = random.randint(40001, 50000)
hang_s = 3.0
p = subprocess.Popen([f"{bin_dir}/rtms-slave", "--config", f"{src}/config/sim.yaml", "-q", "--set", f"net.key_file={key}",
                      "--set", f"net.bind_port={port}", "--set", f"net.peer_port={port + 1}", "--set", "status_interval_s=0.5",
                      "--telemetry", os.path.join(work, "t.csv"), "--inject-rt-hang-after-s", str(hang_s)],
                     env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
start = time.monotonic()
msgs = []
while time.monotonic() - start < hang_s + 3.0:
    try:
        data = sock.recv(4096).decode()
        msgs.append((time.monotonic() - start, data))
    except socket.timeout:
        pass
alive = p.poll() is None
p.kill()
p.wait()
failures = checks = 0


def check(cond, what):
    global failures, checks
    checks += 1
    failures += 0 if cond else 1
    print(("ok: " if cond else "FAIL: ") + what)


ready = [t for t, m in msgs if "READY=1" in m]
pings = [t for t, m in msgs if "WATCHDOG=1" in m]
status = [m for t, m in msgs if m.startswith("STATUS=")]
check(len(ready) == 1, f"READY=1 sent once ({len(ready)})")
check(bool(ready) and bool(pings) and ready[0] <= pings[0] + 0.5, "READY=1 comes with the first cycles")
check(len(pings) >= 5, f"{len(pings)} WATCHDOG=1 pings while the loop ran")
gaps = [b - a for a, b in zip(pings, pings[1:])]
check(bool(gaps) and max(gaps) < 0.4, f"pings at least every WatchdogSec/2 + jitter (largest gap {max(gaps) if gaps else 0:.3f} s)")
silent = (time.monotonic() - start) - (pings[-1] if pings else 0)
check(silent >= 2.0, f"no ping for the last {silent:.1f} s: the hung rt loop stops the watchdog")
check(any("state=HOLD" in m for m in status), "STATUS= carries the status line")
check(alive, "the process was still up (hung, not crashed) until killed")
print(f"{checks - failures} passed, {failures} failed")
sys.exit(1 if failures else 0)
