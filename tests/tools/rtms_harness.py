"""What the program tests share: start the real programs, wait for what they say instead
of sleeping, judge time on their own clocks, and count checks.

    sys.path.insert(0, "<src>/tests/tools"); import rtms_harness as h

- `Program(cmd)`: a process whose stdout and stderr are read line by line by two reader
  threads (and copied to a log file). `wait_for_line(regex, timeout_s)` returns the first
  matching line from a given index on, or raises `WaitTimeout` with the last lines of
  output when the time runs out or the process ends first. `stop()` / `wait_exit()` wait
  with a timeout; every program still running is killed on teardown.
- `summary()` parses the final `rtms-summary {json}` line; `wait_for_transition()` waits
  for the slave's log line `rtms-slave: t=1.234567 s A -> B: reason (detail N)`.
- `Telemetry(path)`: a CSV the program is still writing, read by column name (never by
  index: columns get added). `wait_for_row(pred, timeout_s)` waits for a row the
  predicate accepts; `time_after(dt_s)` for a row `dt_s` later on the program's clock
  (`t_s`) — a duration measured by the program, not by the test.
- `check(cond, what)` counts and prints; any failure makes `finish()` exit 1.
  `require(cond, what)` and `gate(what, wait)` are gates: a condition or a wait that,
  failing, is a failed check and stops the test (or the scenario) there; a wait that
  runs out outside a gate is a failed check too (`main` counts it).
- `skip(reason)` exits with `SKIP_RETURN_CODE` (the tests' SKIP_RETURN_CODE in CMake)
  and prints why; `skip_scenario(reason)` skips one scenario of a suite.
  `not_root_reason(need)` is the reason to skip what needs root (SCHED_FIFO, locked
  memory, a CPU hog), or None as root.
"""
import atexit
import csv
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

SKIP_RETURN_CODE = 77
SUMMARY_PREFIX = "rtms-summary "
LINK_UP = r"^rtms-slave: link on UDP port (\d+)$"
TRANSITION = re.compile(r"^rtms-slave: t=(?P<t_s>[0-9.]+) s (?P<from>[A-Z]+) -> (?P<to>[A-Z]+): "
                        r"(?P<reason>.*) \(detail (?P<detail>-?\d+)\)$")


class HarnessError(Exception):
    """A gate failed or a wait ran out: the test (or scenario) cannot go on. `counted`:
    the failure is already a failed check."""

    def __init__(self, what, counted=False):
        super().__init__(what)
        self.counted = counted


class WaitTimeout(HarnessError):
    pass


class Skipped(Exception):
    """A scenario that cannot run here (raised by `skip_scenario`)."""


# ---------------------------------------------------------------------------------
# Checks
_state = {"checks": 0, "failures": 0, "indent": ""}


def set_indent(indent):
    _state["indent"] = indent


def check(cond, what):
    """Counts one check; a false one makes the run fail. Returns bool(cond)."""
    cond = bool(cond)
    _state["checks"] += 1
    _state["failures"] += 0 if cond else 1
    print(f"{_state['indent']}{'ok' if cond else 'FAIL'}: {what}", flush=True)
    return cond


def require(cond, what):
    """A gate: a check that, when false, also stops the test or scenario here."""
    if not check(cond, what):
        raise HarnessError(f"gate failed: {what}", counted=True)
    return True


def gate(what, wait):
    """A wait as a check: runs wait() (a wait_for_… call); its result when it comes, a
    failed check naming `what` and the reason (then the test or scenario stops) when not."""
    try:
        result = wait()
    except HarnessError as e:
        check(False, f"{what}: {e}")
        raise HarnessError(f"gate failed: {what}", counted=True) from e
    check(True, what)
    return result


def counts():
    return _state["checks"] - _state["failures"], _state["failures"]


def skip(reason):
    """The whole test cannot run here: say why and exit with the skip code."""
    print(f"SKIP: {reason}", flush=True)
    teardown()
    sys.exit(SKIP_RETURN_CODE)


def skip_scenario(reason):
    raise Skipped(reason)


def not_root_reason(need):
    """None as root; otherwise the sentence a skip prints: `need` says what needs root."""
    if os.geteuid() == 0:
        return None
    return f"not root (uid {os.geteuid()}): {need}"


# Why the program sessions need root: measured as uid 65534 on the shared 2-core VM, the
# slave's loop on the normal scheduler with unlocked memory overran 20 times in its first
# 145 ms and the supervisor latched FAULT (overruns per second) before the master came.
RT_LOOP_NEEDS_ROOT = ("the slave's 1 kHz loop needs SCHED_FIFO and locked memory "
                      "(without them a shared machine's overruns fault it at start-up)")


def finish():
    """Prints 'N passed, N failed' and exits 1 on any failure (0 with no checks is a failure too)."""
    teardown()
    passed, failed = counts()
    if passed + failed == 0:
        print("FAIL: no check ran", flush=True)
        failed = 1
    print(f"{passed} passed, {failed} failed", flush=True)
    sys.exit(1 if failed else 0)


def main(body):
    """Runs body(); an exception is a failed check (with its message), then finish()."""
    try:
        body()
    except Skipped as e:
        skip(str(e))
    except HarnessError as e:
        if not e.counted:
            check(False, str(e))
    except Exception as e:  # a crashed test is a failed test, not a silent one
        check(False, f"test raised {type(e).__name__}: {e}")
    finish()


# ---------------------------------------------------------------------------------
# Programs
_programs = []
_cleanups = []


def on_teardown(fn):
    _cleanups.append(fn)


def teardown():
    """Kills every program still running and runs the registered clean-ups."""
    while _cleanups:
        try:
            _cleanups.pop()()
        except Exception as e:
            print(f"teardown: {type(e).__name__}: {e}", flush=True)
    for p in list(_programs):
        p.close()


atexit.register(teardown)


class Line:
    def __init__(self, index, stream, text, t_mono, match):
        self.index, self.stream, self.text, self.t_mono, self.match = index, stream, text, t_mono, match

    def group(self, *a):
        return self.match.group(*a)


class Program:
    def __init__(self, cmd, name=None, log_path=None, env=None, stdin=False):
        self.cmd = list(cmd)
        self.name = name or os.path.basename(self.cmd[0])
        self.lines = []  # (stream, text, arrival on the test's monotonic clock)
        self.cond = threading.Condition()
        self.log = open(log_path, "w") if log_path else None
        self.log_path = log_path
        self.rc = None
        self.p = subprocess.Popen(self.cmd, stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                                  text=True, bufsize=1, errors="replace")
        self.readers = [threading.Thread(target=self._read, args=(s, n), daemon=True)
                        for s, n in ((self.p.stdout, "out"), (self.p.stderr, "err"))]
        self.open_streams = 2
        for t in self.readers:
            t.start()
        _programs.append(self)

    def _read(self, stream, which):
        for text in iter(stream.readline, ""):
            text = text.rstrip("\n")
            with self.cond:
                self.lines.append((which, text, time.monotonic()))
                if self.log:
                    self.log.write(text + "\n")
                    self.log.flush()
                self.cond.notify_all()
        with self.cond:
            self.open_streams -= 1
            self.cond.notify_all()

    def send(self, line):
        """Writes one line to the program's stdin (started with stdin=True)."""
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()

    def alive(self):
        return self.p.poll() is None

    def tail(self, n=15):
        with self.cond:
            last = self.lines[-n:]
        exited = self.p.poll()
        head = f"{self.name} (pid {self.p.pid}, {'running' if exited is None else f'exit {exited}'})"
        return head + ", last lines:\n" + "\n".join(f"    {w}| {t}" for w, t, _ in last)

    def stdout_lines(self):
        with self.cond:
            return [t for w, t, _ in self.lines if w == "out"]

    def _find(self, rx, start, stream):
        for i in range(start, len(self.lines)):
            w, t, tm = self.lines[i]
            if stream and w != stream:
                continue
            m = rx.search(t)
            if m:
                return Line(i, w, t, tm, m)
        return None

    def mark(self):
        """The index the next line will have: wait from here for what comes after now."""
        with self.cond:
            return len(self.lines)

    def wait_for_line(self, pattern, timeout_s, start=0, stream=None):
        """Waits for a line at index ≥ start that matches; raises WaitTimeout with the last
        lines if the time runs out or the program's output ends first."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout_s
        with self.cond:
            while True:
                hit = self._find(rx, start, stream)
                if hit:
                    return hit
                if self.open_streams == 0:
                    why = "its output ended"
                    break
                left = end - time.monotonic()
                if left <= 0:
                    why = f"{timeout_s:g} s passed"
                    break
                self.cond.wait(min(left, 0.5))
        raise WaitTimeout(f"no line /{pattern}/ from {self.name}: {why}; {self.tail()}")

    def wait_for_transition(self, to, timeout_s, start=0, from_=None):
        """Waits for the slave's log line of a transition to `to` (from `from_`); returns
        {t_s, from, to, reason, detail, index} with t_s on the slave's clock."""
        pat = rf"^rtms-slave: t=[0-9.]+ s {from_ or '[A-Z]+'} -> {to}: "
        hit = self.wait_for_line(pat, timeout_s, start=start, stream="out")
        return _transition(hit)

    def send_signal(self, sig):
        if self.alive():
            self.p.send_signal(sig)

    def kill(self):
        if self.alive():
            self.p.kill()
        self.rc = self.p.wait()
        return self.rc

    def wait_exit(self, timeout_s):
        """Waits for the program to end; raises (after killing it) if it does not in time."""
        try:
            self.rc = self.p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            msg = f"{self.name} did not exit within {timeout_s:g} s; {self.tail()}"
            self.kill()
            raise WaitTimeout(msg)
        self._join()
        return self.rc

    def stop(self, sig=signal.SIGTERM, timeout_s=20):
        self.send_signal(sig)
        return self.wait_exit(timeout_s)

    def _join(self):
        for t in self.readers:
            t.join(timeout=5)

    def summary(self):
        """The JSON of the final `rtms-summary` line ({} when there is none)."""
        lines = [t for t in self.stdout_lines() if t.startswith(SUMMARY_PREFIX)]
        return json.loads(lines[-1][len(SUMMARY_PREFIX):]) if lines else {}

    def summary_is_last(self):
        out = [t for t in self.stdout_lines() if t.strip()]
        return sum(1 for t in out if t.startswith(SUMMARY_PREFIX)) == 1 and bool(out) and out[-1].startswith(SUMMARY_PREFIX)

    def close(self):
        if self.p.poll() is None:
            self.p.kill()  # SIGKILL ends a stopped (SIGSTOP) process too
        self.p.wait()
        self._join()
        if self.log and not self.log.closed:
            with self.cond:
                self.log.close()
        if self in _programs:
            _programs.remove(self)


def _transition(hit):
    m = TRANSITION.match(hit.text)
    if not m:
        raise HarnessError(f"not a transition line: {hit.text!r}")
    return {"t_s": float(m["t_s"]), "from": m["from"], "to": m["to"], "reason": m["reason"],
            "detail": int(m["detail"]), "index": hit.index}


def slave_wait_bound(slave, timeout_s=20):
    """Waits for `rtms-slave: link on UDP port N` (printed once its socket is bound and
    the link is up: a datagram sent earlier would be lost in the kernel); returns N."""
    return int(slave.wait_for_line(LINK_UP, timeout_s, stream="out").group(1))


def check_clean_session(rc_master, rc_slave, slave):
    """The checks every session that must run clean shares: both programs exited 0, the
    slave printed its summary, reached RUNNING and never latched a FAULT. Returns the
    summary and its transitions."""
    check(rc_master == 0, f"master exited {rc_master}")
    check(rc_slave == 0, f"slave exited {rc_slave} (4: stopped with a FAULT latched)")
    s = slave.summary()
    require(bool(s), "the slave printed its summary")
    tr = s.get("transitions", [])
    check(any(t["to"] == "RUNNING" for t in tr), "the slave reached RUNNING")
    faults = [t for t in tr if t["to"] == "FAULT"]
    check(not faults, "no FAULT: " + "; ".join(
        f"t={t['t_s']:.3f} s {t['reason']} ({t['detail']})" for t in faults))
    return s, tr


# ---------------------------------------------------------------------------------
# Telemetry
def read_csv(path, need=()):
    """Rows of a CSV as dicts keyed by column name; fails naming any column in `need`
    that is absent."""
    with open(path, newline="") as fh:
        r = csv.DictReader(fh)
        rows = list(r)
        missing = [c for c in need if c not in (r.fieldnames or [])]
    if missing:
        raise HarnessError(f"{path}: no column(s) {missing}; columns are {r.fieldnames}")
    return rows


def fnum(row, key):
    return float(row[key])


def fd_norm(row):
    return (fnum(row, "Fd_x") ** 2 + fnum(row, "Fd_y") ** 2 + fnum(row, "Fd_z") ** 2) ** 0.5


class Telemetry:
    """A telemetry CSV the program is still writing (its writer flushes every 200 ms),
    read by column name as it grows."""

    def __init__(self, path, program=None):
        self.path, self.program = path, program
        self.header = None
        self.rows = []
        self._buf = ""
        self._pos = 0

    def poll(self):
        """Reads the rows completed since the last call; returns how many."""
        try:
            with open(self.path, newline="") as fh:
                fh.seek(self._pos)
                data = fh.read()
                self._pos = fh.tell()
        except FileNotFoundError:
            return 0
        self._buf += data
        *complete, self._buf = self._buf.split("\n")
        n0 = len(self.rows)
        for line in complete:
            if not line:
                continue
            cells = next(csv.reader([line]))
            if self.header is None:
                self.header = cells
                continue
            self.rows.append(dict(zip(self.header, cells)))
        return len(self.rows) - n0

    def wait_for_row(self, pred, timeout_s, start=0, what="a row"):
        """Index of the first row ≥ start that pred accepts; raises WaitTimeout (with the
        program's last lines) when the time runs out or the program ended first."""
        end = time.monotonic() + timeout_s
        i = start
        while True:
            ended = self.program is not None and not self.program.alive()
            self.poll()
            while i < len(self.rows):
                if pred(self.rows[i]):
                    return i
                i += 1
            if ended:
                why = "the program ended"
                break
            if time.monotonic() >= end:
                why = f"{timeout_s:g} s passed"
                break
            time.sleep(0.02)  # polling a file for a condition, not a wait for a time
        last = self.rows[-1] if self.rows else None
        state = f"{len(self.rows)} rows, last t_s={last.get('t_s')} state={last.get('state')}" if last else "no rows"
        tail = f"; {self.program.tail()}" if self.program else ""
        raise WaitTimeout(f"telemetry {self.path}: no {what}: {why} ({state}){tail}")

    def mark(self):
        """The index the next row will have (every row before it was written before now)."""
        self.poll()
        return len(self.rows)

    def last_t(self):
        self.poll()
        return fnum(self.rows[-1], "t_s") if self.rows else 0.0

    def time_after(self, t_s, timeout_s, what=None):
        """Waits for a row at t_s or later on the program's own clock; returns its index."""
        return self.wait_for_row(lambda r: fnum(r, "t_s") >= t_s, timeout_s, what=what or f"row at t_s ≥ {t_s:.3f}")


def first_entry(rows, state, t_s, before=None):
    """Index of the first row in `state` at or after a transition's t_s (the transition is
    stamped in the cycle whose row comes first in the new state: within a cycle of it),
    coming from `before` when given; None when there is none."""
    for i in range(1, len(rows)):
        if rows[i]["state"] == state and fnum(rows[i], "t_s") >= t_s - 0.0015 and \
                (before is None or rows[i - 1]["state"] == before):
            return i
    return None


def steady_force(window_s=0.2, tol_n=0.01, min_n=0.5):
    """A predicate over telemetry rows: RUNNING, |F_d| ≥ min_n and within tol_n for the
    last window_s of the program's time (the force has built up and settled)."""
    hist = []

    def pred(row):
        if row.get("state") != "RUNNING":
            hist.clear()
            return False
        t, n = fnum(row, "t_s"), fd_norm(row)
        hist.append((t, n))
        while hist and hist[0][0] < t - window_s:
            hist.pop(0)
        ns = [v for _, v in hist]
        return t - hist[0][0] >= window_s * 0.95 and min(ns) >= min_n and max(ns) - min(ns) <= tol_n

    return pred


# ---------------------------------------------------------------------------------
# Sockets
def udp_rx_queue_bytes(port):
    """Bytes waiting in the receive queue of the UDP socket bound to `port` (from
    /proc/net/udp and udp6), or None when there is no such socket."""
    total = None
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            with open(table) as fh:
                next(fh)
                for line in fh:
                    f = line.split()
                    if int(f[1].rsplit(":", 1)[1], 16) == port:
                        total = (total or 0) + int(f[4].split(":")[1], 16)
        except FileNotFoundError:
            continue
    return total


def wait_udp_drained(port, timeout_s):
    """Waits until the receive queue of `port` is empty once: every datagram sent to it
    before this call has then been read by its owner (the queue is first in, first out).
    Returns the seconds it took; raises WaitTimeout."""
    t0 = time.monotonic()
    while True:
        q = udp_rx_queue_bytes(port)
        if q is None:
            raise WaitTimeout(f"no UDP socket on port {port}")
        if q == 0:
            return time.monotonic() - t0
        if time.monotonic() - t0 > timeout_s:
            raise WaitTimeout(f"UDP port {port}: {q} bytes still queued after {timeout_s:g} s")
        time.sleep(0.0005)  # polling the queue for a condition


def new_key(path):
    with open(path, "wb") as fh:
        fh.write(os.urandom(32))
    os.chmod(path, 0o600)
    return path
