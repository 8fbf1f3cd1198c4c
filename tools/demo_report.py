#!/usr/bin/env python3
"""Plots and report of tools/demo's sessions (out/demo by default).

tracking.png  six panels: the slave's target θ (after map, limit and engagement, solid) and slave q (dashed),
              like the seed's Fig. 6, beside the master mapped (m + offset); session 1's clutch and deadman shaded
reaction.png  slave q1–q3 and the force sent to the master (Fx, Fy, Fz) for both laws, like Fig. 7
timing.png    wake-latency histogram and compute time of the slave's rt loop
report.md     what ran and what was measured; the virtual rig's CAN buses (bus_section)
"""
import json
import math
import os
import re
import sys

# numpy and matplotlib are imported by main(), so the report's text sections can be imported
# and tested on a python3 that has neither (ctest's may not be Debian's).
np = None

L1 = L2 = 0.13335  # the Touch's links (kinematics/touch.hpp)
# Limits whose margins decide "active" in the leak ratio (control/reaction_law.cpp defaults).
LIMITS = [(-170.0, 170.0), (-80.0, 80.0), (-85.0, 65.0)]
MARGIN = 10.0
# What the checks accept (checks()): G_S's 2T = 2 s lag, within what the sines allow (the
# best-aligning shift of a sine is near 2T: 1.81–2.04 s measured), judged on a stretch of
# at least LAG_MIN_STRETCH_S following, settled (SETTLE_S below);
# the force the barrier law must reach inside its margin; the 80° target limit plus what
# the PID's overshoot may add; the leak of a law that pushes only the limited joint.
LAG_RANGE_S = (1.5, 2.5)
LAG_MIN_STRETCH_S = 8.0
FORCE_MIN_N = 1.0
Q2_MAX_DEG = 81.0
LEAK_MAX = 0.05
# Session 1's operator (tools/demo: deadman on button 1, clutch on button 2). Disengaged, θ
# and θ_d do not move: the CSV prints 6 decimals, so a held value reads back the same, and
# HELD_TOL_DEG allows its last digit. Re-engaging, θ moves per cycle by at most the master's
# own motion (× joint_map.scale) plus the approach's rate × the cycle's period; JUMP_TOL_DEG
# is the CSV's rounding of the values that bound takes, and of a row a busy host dropped.
# A clutch re-captures the offsets so that θ_held = sign·scale·m + offset at its release
# (RECAPTURE_TOL_DEG: the rounding of three values); config/sim.yaml's joint_map.sign is +1.
# The lag is judged SETTLE_S after the latest entry into following: re-engaging, the shaping
# starts again from rest where θ_d was frozen, and that transient is not the lag.
HELD_TOL_DEG = 1e-6
JUMP_TOL_DEG = 1e-4
RECAPTURE_TOL_DEG = 1e-5
JOINT_SIGN = (1, 1, 1, 1, 1, 1)
SETTLE_S = 5.0
REENGAGE_WINDOW_S = 1.0  # judged from the re-engagement until this long after the approach ends
FLAG_APPROACHING = 1 << 13  # bit 13 of the slave's flags (control::kControlFlags)


def load(path):
    with open(path) as f:
        head = f.readline().strip().split(",")
        cols = {h: [] for h in head}
        for line in f:
            parts = line.rstrip("\n").split(",")
            if len(parts) != len(head):
                continue
            for h, v in zip(head, parts):
                cols[h].append(v)
    data = {}
    for h, v in cols.items():
        try:
            data[h] = np.array([float(x) for x in v])
        except ValueError:
            data[h] = np.array(v)
    return data


def summary(log):
    with open(log) as f:
        for line in f:
            if line.startswith("rtms-summary "):
                return json.loads(line[len("rtms-summary "):])
    return {}


def touch_jacobian(m1, m2, m3):
    s1, c1, s2, c2, s3, c3 = map(math.sin, (m1,)), None, None, None, None, None
    s1, c1 = math.sin(m1), math.cos(m1)
    s2, c2 = math.sin(m2), math.cos(m2)
    s3, c3 = math.sin(m3), math.cos(m3)
    r = L1 * c2 + L2 * s3
    return np.array([[-c1 * r, s1 * L1 * s2, -s1 * L2 * c3],
                     [0.0, L1 * c2, L2 * s3],
                     [-s1 * r, -c1 * L1 * s2, c1 * L2 * c3]])


def leak(d, mask):
    vals = []
    for k in np.nonzero(mask)[0]:
        fd = np.array([d["Fd_x"][k], d["Fd_y"][k], d["Fd_z"][k]])
        if np.linalg.norm(fd) <= 0.05:
            continue
        m = [math.radians(d[f"m{i}_deg"][k]) for i in (1, 2, 3)]
        tau = touch_jacobian(*m).T @ fd
        off = 0.0
        for i in range(3):
            q = d[f"q{i + 1}_deg"][k]
            lo, hi = LIMITS[i]
            if not (q > hi - MARGIN or q < lo + MARGIN):
                off += tau[i] ** 2
        n = np.linalg.norm(tau)
        vals.append(math.sqrt(off) / n if n > 0 else 0.0)
    return (float(np.mean(vals)) if vals else float("nan")), len(vals)


def sweep_start(d):
    """Slave time at which the master's axis 2 starts its final climb past 50.5°."""
    m2 = d["m2_deg"]
    idx = np.nonzero((m2[1:] > 50.5) & (m2[:-1] <= 50.5))[0]
    return d["t_s"][idx[-1] + 1] if len(idx) else d["t_s"][0]


# The budget line `rtms-slave --check-config` prints on stderr per CAN interface.
BUDGET_LINE = re.compile(r"^rtms-slave: (?P<interface>\S+): (?P<bits>\d+) bits per (?P<period_us>\d+) us cycle "
                         r"\((?P<worst_bits>\d+) worst case\), (?P<percent>\d+) % of (?P<kbit_s>\d+) kbit/s "
                         r"\(limit (?P<limit_percent>\d+) %\)$")


def budget(text):
    """The CAN budget of one `rtms-slave --check-config` run from its stderr, to which tools/demo
    appends `exit N`: {"exit": N or None, "buses": [{interface, bits, worst_bits, period_us, kbit_s,
    limit_percent, nominal_pct, worst_pct}]}; the percentages are computed from the bits, so they
    carry the decimal the printed line rounds away."""
    out = {"exit": None, "buses": []}
    for line in text.splitlines():
        m = BUDGET_LINE.match(line.strip())
        if m:
            b = {k: (v if k == "interface" else int(v)) for k, v in m.groupdict().items()}
            bits_per_cycle = b["period_us"] * b["kbit_s"] / 1000.0
            b["nominal_pct"] = 100.0 * b["bits"] / bits_per_cycle
            b["worst_pct"] = 100.0 * b["worst_bits"] / bits_per_cycle
            out["buses"].append(b)
        elif re.match(r"^exit \d+$", line.strip()):
            out["exit"] = int(line.split()[1])
    return out


def _pct(v):
    return f"{100.0 * v:.1f} %" if isinstance(v, (int, float)) else "not measured"


def _num(v, f="%g"):
    return f % v if isinstance(v, (int, float)) else "—"


def rig_state(s):
    """(reached RUNNING, the transitions into FAULT) of a slave's summary."""
    tr = s.get("transitions", [])
    return any(t["to"] == "RUNNING" for t in tr), [t for t in tr if t["to"] == "FAULT"]


def episodes(s, t_s=(), wake_us=()):
    """Every HOLD and FAULT episode of a slave's summary, as dicts: state, reason, detail,
    start_s, end_s (None: it lasted to the end), next (the state it left for), and
    wake_max_us: the host's worst wake latency in the second before it began, from the
    session's telemetry (t_s and wake_us columns, plain sequences; None without them)."""
    tr = s.get("transitions", [])
    out = []
    for i, t in enumerate(tr):
        if t["to"] not in ("HOLD", "FAULT"):
            continue
        nxt = tr[i + 1] if i + 1 < len(tr) else None
        start = t["t_s"]
        near = [w for tt, w in zip(t_s, wake_us) if start - 1.0 <= tt <= start]
        out.append({"state": t["to"], "reason": t["reason"], "detail": t.get("detail"), "start_s": start,
                    "end_s": nxt["t_s"] if nxt else None, "next": nxt["to"] if nxt else None,
                    "wake_max_us": max(near) if near else None})
    return out


def episode_lines(sessions):
    """Markdown lines of the report's episode list. sessions: (name, summary, t_s, wake_us)."""
    lines = ["## HOLD and FAULT episodes", "",
             "Every time a slave left RUNNING (or waited for its master), why, for how long, and what the host's",
             "wake latency was in the second before — a stall of this shared, non-PREEMPT_RT machine shows there.",
             "A simulated session holds on an overrun storm (`supervisor.overrun_action: hold`) and returns by",
             "itself; the rig keeps `fault`.", "",
             "| session | state | reason (detail) | from (s) | to (s) | then | host wake max in the second before (µs) | session wake p99 / max (µs) |",
             "|---|---|---|---|---|---|---|---|"]
    n = 0
    for name, s, t_s, wake in sessions:
        for e in episodes(s, t_s, wake):
            n += 1
            end = "end" if e["end_s"] is None else f"{e['end_s']:.3f}"
            lines.append(f"| {name} | {e['state']} | {e['reason']} ({e['detail']}) | {e['start_s']:.3f} | {end} | "
                         f"{e['next'] or '—'} | {_num(e['wake_max_us'], '%.0f')} | "
                         f"{_num(s.get('wake_p99_us'), '%.0f')} / {_num(s.get('wake_max_us'), '%.0f')} |")
    if n == 0:
        lines.append("| — | none | | | | | | |")
    return lines + [""]


def longest_run(mask):
    """The longest stretch of True in a boolean array, as a mask of the same length."""
    best, start, out = (0, 0), None, np.zeros(len(mask), dtype=bool)
    for i, m in enumerate(list(mask) + [False]):
        if m and start is None:
            start = i
        elif not m and start is not None:
            if i - start > best[1] - best[0]:
                best = (start, i)
            start = None
    out[best[0]:best[1]] = True
    return out


def checks(sessions, lags=None, reaction=None, lag_stretch_s=None, operator=None):
    """The results a correct build must give, as (ok, what) pairs; any False fails the demo.

    sessions  name → the slave's summary, for every session that ran (a missing one is a
              failed check); the masters' under "master <name>"
    lags      session 1's (lag_s, rms_deg) per axis, or None when it could not be measured
              (RUNNING for less than LAG_MIN_STRETCH_S in a row: lag_stretch_s says how long):
              a failed check, as is every check that has no data to judge — the demo did not
              show what it is for
    reaction  {"rtms": (max_force_n, max_q2_deg, leak), "seed": (...)} of the sweeps
    operator  session 1's (operator_figures(), the summary's operator object), or None
    """
    out = []
    for name, s in sessions.items():
        if not s:
            out.append((False, f"{name}: no summary (the session did not complete)"))
            continue
        tr = s.get("transitions", [])
        faults = [t for t in tr if t["to"] == "FAULT"]
        out.append((not faults, f"{name}: no FAULT" + ("" if not faults else ": " + "; ".join(
            f"t = {t['t_s']:.3f} s {t['reason']} ({t.get('detail')})" for t in faults))))
        if not name.startswith("master"):
            out.append((any(t["to"] == "RUNNING" for t in tr), f"{name}: reached RUNNING"))
        out.append((s.get("heap_calls", s.get("allocations")) == 0,
                    f"{name}: no heap call on the rt thread ({_num(s.get('heap_calls', s.get('allocations')))})"))
    if operator is not None:
        out += operator_checks(*operator)
    if lags is None:
        out.append((False, "tracking lag not judged: " + (
            "no stretch of session 1 measured" if lag_stretch_s is None else
            f"session 1 followed, settled, {lag_stretch_s:.1f} s in a row at most while the axes moved (its "
            f"operator's clutch and deadman, or a busy host's HOLD, broke it up), under the {LAG_MIN_STRETCH_S:g} s "
            f"the lag needs")))
    if lags is not None:
        for i, (lag, rms) in enumerate(lags, start=1):
            out.append((LAG_RANGE_S[0] <= lag <= LAG_RANGE_S[1],
                        f"axis {i} follows with the shaping's lag: {lag:.2f} s in {LAG_RANGE_S[0]}–{LAG_RANGE_S[1]} s"))
    if reaction is not None:
        f_rt, q2_rt, leak_rt = reaction["rtms"]
        leak_seed = reaction["seed"][2]
        out.append((f_rt >= FORCE_MIN_N, f"rtms renders the axis-2 limit: max ‖F_d‖ {f_rt:.2f} N ≥ {FORCE_MIN_N} N"))
        out.append((q2_rt <= Q2_MAX_DEG, f"rtms holds axis 2 at its target limit: max q2 {q2_rt:.2f}° ≤ {Q2_MAX_DEG}°"))
        out.append((leak_rt <= LEAK_MAX and leak_seed > leak_rt,
                    f"rtms's force stays on the limited joint: leak {leak_rt:.4f} ≤ {LEAK_MAX}, below the seed's {leak_seed:.4f}"))
    return out


def button_bit(b):
    """The `flags`-style bit of a summary's operator.deadman_button / clutch_button ("1", "2",
    "none"), or None."""
    return {"1": 1, "2": 2}.get(str(b))


def operator_intervals(d, deadman_bit, clutch_bit):
    """The operator's clutch presses and deadman releases in a slave's telemetry (columns by
    name: state, buttons), from its first RUNNING row on, in time order: [{"kind": "clutch" or
    "deadman", "i0": first row, "i1": last row}]. The buttons are the newest sample's in every
    state, so a HOLD does not cut one in two. A master's telemetry (no state): from its first row."""
    buttons = [int(float(b)) for b in d.get("buttons", [])]
    state = list(d.get("state", ["RUNNING"] * len(buttons)))  # the master's CSV has none: every row
    first = next((k for k, st in enumerate(state) if st == "RUNNING"), None)
    out = []
    if first is None or len(buttons) != len(state):
        return out
    for kind, bit, pressed in (("clutch", clutch_bit, True), ("deadman", deadman_bit, False)):
        if bit is None:
            continue
        start = None
        for k in range(first, len(state) + 1):
            on = k < len(state) and bool(buttons[k] & bit) == pressed
            if on and start is None:
                start = k
            elif not on and start is not None:
                out.append({"kind": kind, "i0": start, "i1": k - 1})
                start = None
    return sorted(out, key=lambda iv: iv["i0"])


def operator_figures(d, op):
    """What session 1's telemetry shows of each clutch press and deadman release: the
    operator_intervals() with, added, t_from (its first row) and t_to (the first row after it),
    engaged_max (1: the slave followed in it), th_held_deg / thd_held_deg (the largest change of θ
    and θ_d from the row before it to its last row, over the six axes), fd_start_n / fd_end_n
    (‖F_d‖ the row before it and at its last row), off_before / off_after (the offsets before it
    and on re-engaging), t_engaged (the first row engaged again, None: never), approach_s (from
    there to the first row following, not approaching: 0 at once), and, from the interval's end
    until REENGAGE_WINDOW_S after that first row following: step_max_deg (the largest |Δθ| of one row), step_axis, step_t, step_excess_deg (the
    largest |Δθ| − (scale·|Δm| + rate·Δt) of any row and axis: > 0 is a jump); for a clutch,
    recapture_err_deg: the largest |off − (θ_held − sign·scale·m)| at its release.
    d: columns by name (sequences); op: the summary's operator object."""
    n = len(d.get("t_s", []))
    t = [float(x) for x in d.get("t_s", [])]
    state = list(d.get("state", []))
    engaged = [int(float(x)) for x in d.get("engaged", [0] * n)]
    flags = [int(float(x)) for x in d.get("flags", [0] * n)]
    col = lambda p: [[float(x) for x in d[f"{p}{i}_deg"]] for i in range(1, 7)]
    th, thd, m = col("th"), col("thd"), col("m")
    off = col("off") if "off1_deg" in d else [[0.0] * n for _ in range(6)]
    fd = [math.sqrt(sum(float(d[f"Fd_{a}"][k]) ** 2 for a in "xyz")) for k in range(n)] if "Fd_x" in d else [0.0] * n
    scale = [float(x) for x in op.get("scale", [1] * 6)]
    rate = float(op.get("approach_deg_per_s", 20.0))
    out = []
    for iv in operator_intervals(d, button_bit(op.get("deadman_button")), button_bit(op.get("clutch_button"))):
        i0, i1 = iv["i0"], iv["i1"]
        b = max(i0 - 1, 0)
        f = dict(iv, t_from=t[i0], t_to=t[i1 + 1] if i1 + 1 < n else None,
                 engaged_max=max(engaged[i0:i1 + 1]),
                 th_held_deg=max(abs(th[a][k] - th[a][b]) for a in range(6) for k in range(b, i1 + 1)),
                 thd_held_deg=max(abs(thd[a][k] - thd[a][b]) for a in range(6) for k in range(b, i1 + 1)),
                 fd_start_n=fd[b], fd_end_n=fd[i1], off_before=[off[a][b] for a in range(6)],
                 off_after=None, t_engaged=None, approach_s=None, step_max_deg=None, step_axis=None,
                 step_t=None, step_excess_deg=None, recapture_err_deg=None)
        e = next((k for k in range(i1 + 1, n) if engaged[k] and state[k] == "RUNNING"), None)
        if iv["kind"] == "clutch" and i1 + 1 < n:
            r = i1 + 1  # the row whose sample released it: the offsets re-captured against its m
            f["recapture_err_deg"] = max(abs(off[a][r] - (th[a][i1] - JOINT_SIGN[a] * scale[a] * m[a][r]))
                                         for a in range(6))
        if e is not None:
            # Following again: the approach over (a busy host's HOLD may interrupt it).
            a_end = next((k for k in range(e, n) if engaged[k] and state[k] == "RUNNING"
                          and not flags[k] & FLAG_APPROACHING), n - 1)
            f.update(t_engaged=t[e], approach_s=t[a_end] - t[e], off_after=[off[a][e] for a in range(6)])
            last = next((k for k in range(a_end, n) if t[k] > t[a_end] + REENGAGE_WINDOW_S), n)
            best = (-1.0, None, None)
            excess = -math.inf
            for k in range(i1 + 1, last):
                dt = t[k] - t[k - 1]
                for a in range(6):
                    step = abs(th[a][k] - th[a][k - 1])
                    excess = max(excess, step - (scale[a] * abs(m[a][k] - m[a][k - 1]) + rate * dt))
                    if step > best[0]:
                        best = (step, a + 1, t[k])
            if best[1] is not None:  # no row there: nothing judged, the fields stay None
                f.update(step_max_deg=best[0], step_axis=best[1], step_t=best[2], step_excess_deg=excess)
        out.append(f)
    return out


def steady_following(d, t_lo, t_hi, settle_s=SETTLE_S):
    """Rows of a slave's telemetry in t_lo < t_s < t_hi in which it followed the master (RUNNING,
    engaged, not approaching) at least settle_s after it last began to: a list of bools."""
    t = [float(x) for x in d["t_s"]]
    state = list(d["state"])
    engaged = [int(float(x)) for x in d.get("engaged", [1] * len(t))]
    flags = [int(float(x)) for x in d.get("flags", [0] * len(t))]
    out, since = [], None
    for k in range(len(t)):
        follows = state[k] == "RUNNING" and engaged[k] == 1
        if follows and since is None:
            since = t[k]
        elif not follows:
            since = None
        out.append(follows and not flags[k] & FLAG_APPROACHING and t[k] - since >= settle_s
                   and t_lo < t[k] < t_hi)
    return out


def operator_checks(figs, op):
    """Checks of session 1's operator controls (tools/demo presses one clutch and releases the
    deadman once): figs from operator_figures(), op the slave summary's operator object."""
    out = []
    names = {"clutch": "the clutch (button %s)" % op.get("clutch_button"),
             "deadman": "the deadman's release (button %s)" % op.get("deadman_button")}
    for kind in ("clutch", "deadman"):
        fs = [f for f in figs if f["kind"] == kind]
        what = names[kind]
        if len(fs) != 1:
            out.append((False, f"session 1: {what} in the telemetry once: {len(fs)} times"))
            continue
        f = fs[0]
        out.append((f["engaged_max"] == 0 and f["t_engaged"] is not None,
                    f"session 1: {what} in the telemetry, t = {f['t_from']:.3f} → {_num(f['t_to'], '%.3f')} s: "
                    + ("disengaged throughout" if f["engaged_max"] == 0 else "**the slave followed in it**")
                    + ("" if f["t_engaged"] is not None else ", **never following again**")))
        out.append((f["thd_held_deg"] <= HELD_TOL_DEG + 1e-9 and f["th_held_deg"] <= HELD_TOL_DEG + 1e-9,
                    f"session 1: θ_d and θ held during {what}: largest change {f['thd_held_deg']:.6f}° and "
                    f"{f['th_held_deg']:.6f}° ≤ {HELD_TOL_DEG:g}°"))
        if f["step_excess_deg"] is None:
            out.append((False, f"session 1: no jump of θ re-engaging after {what}: not judged, the telemetry has "
                               "no row of the slave following again"))
        else:
            out.append((f["step_excess_deg"] <= JUMP_TOL_DEG,
                        f"session 1: no jump of θ re-engaging after {what}: largest |Δθ| of a cycle "
                        f"{f['step_max_deg']:.4f}° (axis {f['step_axis']}, t = {f['step_t']:.3f} s); every cycle's "
                        f"within the master's own motion + the approach's {_num(op.get('approach_deg_per_s'))} °/s × dt "
                        f"(over it by {max(f['step_excess_deg'], 0.0):.6f}° at most; {JUMP_TOL_DEG:g}° allowed: the "
                        f"CSV's rounding)"))
        if kind == "clutch" and f["recapture_err_deg"] is None:
            out.append((False, f"session 1: the clutch's re-capture of the offsets: not judged, the telemetry ends "
                               "before its release"))
        elif kind == "clutch":
            out.append((f["recapture_err_deg"] <= RECAPTURE_TOL_DEG,
                        f"session 1: the clutch re-captured the offsets so θ continues from where it was held: "
                        f"|offset − (θ_held − m)| {f['recapture_err_deg']:.6f}° ≤ {RECAPTURE_TOL_DEG:g}° at its release"))
    for key in ("clutches", "deadman_releases"):
        out.append((op.get(key) == 1, f"session 1: summary operator.{key} {_num(op.get(key))} = 1"))
    return out


def _degs(v):
    return "—" if v is None else "[" + ", ".join(f"{x:.2f}" for x in v) + "]"


def operator_lines(figs, op, master_figs=()):
    """Markdown lines of the report's "Operator controls" section (session 1). figs: its
    operator_figures(); op: the slave summary's operator object; master_figs: operator_intervals()
    of the master's telemetry with t_from / t_to (its own clock)."""
    lines = ["## Operator controls (session 1)", "",
             f"Session 1's slave runs with `operator.deadman_button={op.get('deadman_button')}`, "
             f"`operator.clutch_button={op.get('clutch_button')}` (engage: {op.get('engage')}, "
             f"{_num(op.get('approach_deg_per_s'))} °/s). The scripted Touch holds button 1 from the start, presses",
             "button 2 as well for 2 s while its axis 2 moves down, and lets button 1 go for 1.5 s later in the sines.",
             "Disengaged, the slave holds θ and θ_d, the arm holds under the PID and the force fades; the supervisor",
             "stays RUNNING. On the clutch's release the offsets are re-captured so θ continues from where it was held",
             "(following at once); after the deadman θ approaches the master's mapped angle at the approach rate.",
             "Shaded on tracking.png.", ""]
    if not figs:
        return lines + ["**No clutch press or deadman release in the telemetry.**", ""]
    heads = {"clutch": f"clutch (button {op.get('clutch_button')} held)",
             "deadman": f"deadman (button {op.get('deadman_button')}) released"}
    lines += ["| | " + " | ".join(heads[f["kind"]] for f in figs) + " |", "|---" * (len(figs) + 1) + "|"]

    def row(name, cell):
        lines.append(f"| {name} | " + " | ".join(cell(f) for f in figs) + " |")

    def pressed(f):
        same = [g for g in master_figs if g["kind"] == f["kind"]]
        return "; ".join(f"{g['t_from']:.3f} → {_num(g.get('t_to'), '%.3f')}" for g in same) or "—"

    row("on the master (its clock, s)", pressed)
    row("in the slave's telemetry: from → to (s)", lambda f: f"{f['t_from']:.3f} → {_num(f['t_to'], '%.3f')}")
    row("the slave followed in it", lambda f: "no" if f["engaged_max"] == 0 else "**yes**")
    row("largest change of θ_d while held (°)", lambda f: f"{f['thd_held_deg']:.6f}")
    row("largest change of θ while held (°)", lambda f: f"{f['th_held_deg']:.6f}")
    row("‖F_d‖ as it began → at its end (N)", lambda f: f"{f['fd_start_n']:.3f} → {f['fd_end_n']:.3f}")
    row("engaged again at (s)", lambda f: _num(f["t_engaged"], "%.3f") + (
        "" if f["approach_s"] is None else ", following at once" if f["approach_s"] == 0 else
        f", following the master {f['approach_s']:.2f} s later (approaching, and any HOLD between)"))
    row("largest step of θ in a cycle, re-engaging (°)", lambda f: "—" if f["step_max_deg"] is None else
        f"{f['step_max_deg']:.4f} (axis {f['step_axis']}, t = {f['step_t']:.3f} s)")
    row("offsets before (°)", lambda f: _degs(f["off_before"]))
    row("offsets following again (°)", lambda f: _degs(f["off_after"]))
    lines += ["",
              f"The summary's `operator`: engagements {_num(op.get('engagements'))} (the start, and one after each "
              "press; a busy host's HOLD adds one), "
              f"clutches {_num(op.get('clutches'))}, deadman_releases {_num(op.get('deadman_releases'))}, "
              f"engage_step_max_deg {_num(op.get('engage_step_max_deg'))} (the largest step of θ in one cycle while "
              f"engaging: the approach's {_num(op.get('approach_deg_per_s'))} °/s × that cycle's period, longer than "
              f"1 ms after a late wake), offsets_deg at the end {_degs(op.get('offsets_deg'))}, phase at the end "
              f"{op.get('phase')} (the master stopped first).",
              "",
              "θ_d's largest change is over the held rows (and the one before: it freezes at once); a jump would "
              "be a |Δθ| of one cycle above the master's own motion in it (× joint_map.scale) plus the approach's "
              "rate × the cycle's period — the Checks say by how much every cycle stayed under that."]
    if all(f["fd_start_n"] < 0.005 for f in figs):
        lines.append("No limit is near during the sines, so there was no force to fade: ‖F_d‖ was already 0 as each began "
                     "(tests/control/operator_test.cpp measures the fade).")
    return lines + [""]


def link_lines(sessions):
    """Markdown lines of the report's link table: sessions is [(name, slave summary, master summary)]."""
    lines = ["## The link, both sides (every session)", "",
             "Each side's count of the cycles in which it should have consumed a new datagram from the other (the",
             "slave: its RUNNING cycles; the master: its cycles while the slave says RUNNING): the success rate is",
             "the share that did, and the slave's the age of the new samples those cycles consumed (the phase lock",
             "keeps it near its guard). The misses are this shared host's stalls (`sudo bench/phase-trace` shows",
             "each one); a slave still",
             "RUNNING when its master stops counts misses until its input timeout holds it (100 ms: 99 cycles at",
             "1 kHz, 39 at the rig's 400 Hz). On the virtual rig the slave sends feedback at 400 Hz to a 1 kHz",
             "master, which can find a new one in 40 % of its cycles at most. Reported, not checked: a busy host",
             "lowers them without a defect.", "",
             "| session | slave: success rate | slave: longest miss run (cycles) | slave: missed / counted cycles | "
             "slave: sample age p99 (ms) | "
             "master: success rate | master: longest miss run (cycles) | master: missed / counted cycles |",
             "|---|---|---|---|---|---|---|---|"]
    for name, s, m in sessions:
        def side(x):
            return [_num(x.get("rx_success_rate"), "%.4f"), _num(x.get("rx_consecutive_misses_max")),
                    f"{_num(x.get('rx_missed_cycles'))} / {_num(x.get('rx_counted_cycles'))}"]
        cells = side(s) + [_num(s.get("rx_counted_age_p99_ms"), "%.3f")] + side(m)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines + [""]


def check_lines(results):
    lines = ["## Checks", "", "What a correct build must show; tools/demo exits 1 when one fails.", ""]
    lines += [f"- {'ok' if ok else '**FAILED**'}: {what}" for ok, what in results]
    return lines + [""]


def bus_section(rig, budgets, recorded=None):
    """Markdown lines of the report's "Virtual rig: the CAN buses" section.

    rig      the rig session's rtms-summary (its "can" array, one entry per interface)
    budgets  budget() of three --check-config runs at 1 ms: "rig" (config/rig-sim.yaml as it is:
             two drives on each of three buses), "onebus_1000us" (all six drives on can0) and
             "twobus_1000us" (three drives on each of two buses)
    recorded the slave's `recorded N CAN frames to PATH (D dropped)` line, if it recorded
    """
    can = sorted(rig.get("can", []), key=lambda e: e["interface"])
    planned = {b["interface"]: b for b in budgets.get("rig", {}).get("buses", [])}
    running, faults = rig_state(rig)
    lines = ["", "## Virtual rig: the CAN buses", "",
             "Session 3: `rtms-slave --config config/rig-sim.yaml` — the real rig's template (config/hp3j-canopen.yaml:",
             "six CiA 402 drives, two on each of can0, can1, can2, their own positions (0x6064) the joint feedback, a",
             "1000 µs = 1 kHz loop) with rtms-slave's real CANopen drivers, over co-simulated bit-timed CAN buses against",
             "simulated drives on the MuJoCo arm —",
             "and session 1's scripted master (config/sim-master.yaml, its sines). config/rig-sim.yaml holds on an",
             "overrun storm instead of faulting, and the demo relaxes the drives' RPDO deadline (1 s), as the fault",
             "suite does: this session shows the buses, and a shared host's stalls are not the rig's.", ""]
    state = "reached RUNNING" if running else "**never reached RUNNING**"
    state += ", no FAULT" if not faults else ", **FAULT**: " + "; ".join(
        f"t = {t['t_s']:.3f} s {t['from']} → FAULT ({t['reason']}, detail {t.get('detail', '—')})" for t in faults)
    lines += [f"- state: {state}; "
              + ", ".join(f"{t['from']} → {t['to']} at {t['t_s']:.2f} s" for t in rig.get("transitions", [])),
              f"- {_num(rig.get('cycles'))} cycles, {_num(rig.get('overruns'))} overruns; allocations on the rt thread: "
              f"{_num(rig.get('allocations'))}; compute p99 {_num(rig.get('compute_p99_us'))} µs "
              f"(drivers and both buses' simulated nodes + MuJoCo + control + link); wake p99 {_num(rig.get('wake_p99_us'))} µs",
              ""]
    head = "| | " + " | ".join(e["interface"] for e in can) + " |"
    lines += [head, "|---" * (len(can) + 1) + "|"]

    def row(name, cell):
        lines.append(f"| {name} | " + " | ".join(cell(e) for e in can) + " |")

    def plan(e, f):
        b = planned.get(e["interface"])
        return f(b) if b else "—"

    row("bitrate (kbit/s)", lambda e: _num(e.get("bitrate") / 1000.0 if e.get("bitrate") else None))
    row("load measured: mean / max", lambda e: f"{_pct(e.get('load_mean'))} / {_pct(e.get('load_max'))}")
    row("load computed (budget): nominal / worst case",
        lambda e: plan(e, lambda b: f"{b['nominal_pct']:.1f} % / {b['worst_pct']:.1f} % (limit {b['limit_percent']} %)"))
    row("bits per cycle computed: nominal / worst case", lambda e: plan(e, lambda b: f"{b['bits']} / {b['worst_bits']}"))
    row("cycles measured", lambda e: _num(e.get("cycles")))
    row("frames", lambda e: _num(e.get("frames")))
    row("TPDO after SYNC p50 / p99 / max (µs)",
        lambda e: " / ".join(_num(e.get(k), "%.0f") for k in
                             ("tpdo_after_sync_p50_us", "tpdo_after_sync_p99_us", "tpdo_after_sync_max_us")))
    row("missing TPDOs (never came)", lambda e: _num(e.get("tpdo_missing")))
    row("late TPDOs (value held a cycle)", lambda e: _num(e.get("tpdo_late")))
    row("RPDO deadline faults (EMCY 0x8250)", lambda e: _num(e.get("rpdo_deadline_faults")))
    row("longest RPDO gap to one drive (ms)", lambda e: _num(e.get("rpdo_gap_max_ms"), "%.2f"))
    row("tx queue full", lambda e: _num(e.get("tx_queue_full")))
    row("frames the recording dropped", lambda e: _num(e.get("recording_dropped")))
    lines += ["",
              "Measured load: the busy time of one cycle's frames (its RPDOs and SYNC, the TPDOs answering that SYNC,",
              "what else came in the interval) over the loop period. The budget's nominal count leaves out stuff bits",
              "and spreads the heartbeats over the cycles; its worst case stuffs every frame fully, so the measured",
              "load lies between the two — but for a cycle with heartbeats in it, busier than the spread-out average.",
              ""]
    over = [e["interface"] for e in can if isinstance(e.get("load_max"), (int, float))
            and e["interface"] in planned and 100.0 * e["load_max"] > planned[e["interface"]]["worst_pct"]]
    if over:
        lines += [f"Here the max of {', '.join(over)} is above the worst case: a cycle with heartbeats in it (the",
                  "budget spreads them over every cycle; on a bus with little cyclic traffic two of them weigh), the",
                  "held stop's brake commands at the session's end (an SDO write of 0x60FE:1 and its answer beside a",
                  "cycle's PDOs: acyclic traffic, what the room above the worst case is for), or the host's stalls",
                  f"(this run: {_num(rig.get('overruns'))} overruns, wake max {_num(rig.get('wake_max_us'), '%.0f')} µs).", ""]
    lines += [
              "A late TPDO is a cycle in which an axis read no new TPDO from its node and held the last value; a",
              "missing one never came (not within two SYNCs). On this host (shared, not PREEMPT_RT) a late wake of the",
              "loop shortens the next cycle and makes some late; they are reported here and do not fail the demo: one",
              "or two in a row hold the last value, three in a row on one axis latch a FAULT — and a FAULT fails it.",
              ""]
    if recorded:
        lines += [f"Every frame of every bus, from the start-up on, as a candump log: rig-can.log ({recorded}).", ""]

    lines += ["The same six drives on fewer buses at 1 ms (`--check-config config/rig-sim.yaml --set "
              "drivers.servo.params.interface=…`):", "",
              "| layout | loop period | bits per cycle: nominal (worst case) | load computed: worst case | max_bus_load | `--check-config` |",
              "|---|---|---|---|---|---|"]
    layouts = [("rig", "three buses, two drives each (the template)"), ("onebus_1000us", "one bus, six drives"),
               ("twobus_1000us", "two buses, three drives each")]
    for key, name in layouts:
        bud = budgets.get(key, {"exit": None, "buses": []})
        for b in bud["buses"]:
            lines.append(f"| {name}: {b['interface']} | {b['period_us']} µs | {b['bits']} ({b['worst_bits']}) | "
                         f"{b['worst_pct']:.1f} % | {b['limit_percent']} % | exit {_num(bud['exit'])} |")
        if not bud["buses"]:
            lines.append(f"| {name} | — | — | — | — | not run |")
    fewer = [budgets.get(k, {"exit": None, "buses": []}) for k in ("onebus_1000us", "twobus_1000us")]
    drives = planned.get("can0")
    drives_max = next((e.get("load_max") for e in can if e["interface"] == "can0"), None)
    lines.append("")
    if all(o["buses"] and o["exit"] == 2 for o in fewer) and drives and budgets["rig"].get("exit") == 0:
        lines += [f"On {fewer[0]['buses'][0]['kbit_s']} kbit/s buses at 1 ms the six drives need "
                  f"{fewer[0]['buses'][0]['worst_pct']:.0f} % of one bus, and three of them still "
                  f"{fewer[1]['buses'][0]['worst_pct']:.0f} % of theirs, over max_bus_load both times: neither layout "
                  "can carry the cycle, and rtms-slave refuses them (exit 2). Two drives a bus, each bus with its own",
                  f"SYNC, need {drives['worst_pct']:.0f} % in the worst case (measured at most {_pct(drives_max)}, "
                  "the held stop's brake commands included): three buses can."]
    else:
        lines.append("**The budget did not come out as the template expects** (the layouts on fewer buses refused, "
                     "the template accepted): see budget-*.txt.")
    lines.append("")
    return lines


def main(out):
    global np
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rt = load(os.path.join(out, "slave-rtms.csv"))
    seed = load(os.path.join(out, "slave-seed.csv"))
    s_rt, s_seed = summary(os.path.join(out, "slave-rtms.log")), summary(os.path.join(out, "slave-seed.log"))
    m_rt, m_seed = summary(os.path.join(out, "master-rtms.log")), summary(os.path.join(out, "master-seed.log"))
    t0_rt, t0_seed = sweep_start(rt), sweep_start(seed)

    # Tracking lag per axis over the part where all six axes move (before the sweep), in
    # its longest stretch following without a break, settled: the operator's clutch and
    # deadman, and a HOLD (a busy host's overrun storm), freeze θ_d, and re-engaging the
    # shaping starts again from rest there — a lag found across that would be theirs, not
    # the shaping's.
    moving = longest_run(np.array(steady_following(rt, 3.0, t0_rt - 4.0)))
    moving_from, moving_to = (float(rt["t_s"][moving][0]), float(rt["t_s"][moving][-1])) if moving.any() else (0, 0)
    lags = []
    dt = float(np.median(np.diff(rt["t_s"])))
    moving_s = float(np.sum(moving)) * dt
    for i in range(1, 7):
        th, q = rt[f"th{i}_deg"][moving], rt[f"q{i}_deg"][moving]
        best = (None, 0)
        for lag in range(0, int(3.0 / dt), max(1, int(0.01 / dt))):
            e = np.mean((th[: len(th) - lag] - q[lag:]) ** 2) if lag < len(th) else np.inf
            if best[0] is None or e < best[0]:
                best = (e, lag)
        rms = math.sqrt(best[0]) if best[0] is not None else float("nan")
        lags.append((best[1] * dt, rms))
    judged_lags = lags if moving_s >= LAG_MIN_STRETCH_S else None

    # Session 1's operator: its clutch press and deadman release, from the telemetry.
    op_rt = s_rt.get("operator", {})
    figs_rt = operator_figures(rt, op_rt)
    m_csv = os.path.join(out, "master-rtms.csv")
    mrt = load(m_csv) if os.path.exists(m_csv) else {}
    master_figs = []
    for iv in operator_intervals(mrt, button_bit(op_rt.get("deadman_button")), button_bit(op_rt.get("clutch_button"))):
        n_m = len(mrt["t_s"])
        master_figs.append(dict(iv, t_from=float(mrt["t_s"][iv["i0"]]),
                                t_to=float(mrt["t_s"][iv["i1"] + 1]) if iv["i1"] + 1 < n_m else None))

    # --- tracking.png
    # θ (the slave's target: map, limit, engagement) against q, as the seed's Fig. 6, and the
    # master mapped (m + the offsets in use, before the limit): θ lies on it while following;
    # the clutch moves it by the offset it re-captures; during the approach θ closes on it.
    span_style = {"clutch": dict(color="tab:orange", alpha=0.2, label="clutch held (disengaged)"),
                  "deadman": dict(color="tab:red", alpha=0.15, label="deadman released (disengaged)")}
    def runs(mask):
        out, start = [], None
        for k, a in enumerate(list(mask) + [False]):
            if a and start is None:
                start = k
            elif not a and start is not None:
                out.append((rt["t_s"][start], rt["t_s"][min(k, len(mask) - 1)]))
                start = None
        return out

    approach_runs = runs([bool(int(f) & FLAG_APPROACHING) for f in rt["flags"]] if "flags" in rt else [])
    # The supervisor's HOLDs after the first RUNNING (a busy host's overrun storms, the end):
    # θ flat there too, for another reason.
    first_run = int(np.argmax(rt["state"] == "RUNNING"))
    hold_runs = runs([k >= first_run and st == "HOLD" for k, st in enumerate(rt["state"])])
    fig, axes = plt.subplots(3, 2, figsize=(12, 9.5), sharex=True)
    for i, ax in enumerate(axes.flat, start=1):
        off = rt[f"off{i}_deg"] if f"off{i}_deg" in rt else np.zeros(len(rt["t_s"]))
        mapped = rt[f"m{i}_deg"] + off
        mapped[1:][np.diff(off) != 0] = np.nan  # no line across a re-captured offset's step
        ax.plot(rt["t_s"], mapped, "-", color="0.6", lw=0.8, label="master m + offset (mapped, before the limit)")
        ax.plot(rt["t_s"], rt[f"th{i}_deg"], "-", color="C0", lw=1.2, label="θ: the slave's target (map, limit, engagement)")
        ax.plot(rt["t_s"], rt[f"q{i}_deg"], "--", color="C1", lw=1.2, label="slave q")
        for f in figs_rt:
            ax.axvspan(f["t_from"], f["t_to"] if f["t_to"] is not None else rt["t_s"][-1], lw=0, **span_style[f["kind"]])
        for a, b in approach_runs:
            ax.axvspan(a, b, color="tab:green", alpha=0.12, lw=0, label="approaching (θ → m + offset at the approach rate)")
        for a, b in hold_runs:
            ax.axvspan(a, b, facecolor="none", edgecolor="0.7", hatch="///", lw=0,
                       label="HOLD (supervisor: a busy host's overrun storm, the master gone)")
        ax.set_title(f"axis {i}  (lag {lags[i - 1][0]:.2f} s)" if judged_lags is not None else
                     f"axis {i}  (lag not judged)")
        ax.set_ylabel("deg")
        ax.grid(alpha=0.3)
        ax.axvline(t0_rt, color="grey", lw=0.8, ls=":", label="the drive into the axis-2 limit begins")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    seen = {}
    for h, l in zip(handles, labels):
        seen.setdefault(l, h)
    fig.legend(list(seen.values()), list(seen.keys()), loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle("Tracking, session 1: target θ (solid) and slave q (dashed); shaded: the operator's clutch and deadman; hatched: HOLD")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(os.path.join(out, "tracking.png"), dpi=110)
    plt.close(fig)

    # --- reaction.png
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), sharex=True)
    for col, (d, t0, title) in enumerate([(rt, t0_rt, "rtms: barrier × master_joint × norm"),
                                          (seed, t0_seed, "seed: paper × jacobian × per-axis")]):
        t = d["t_s"] - t0
        sel = (t > -2) & (t < 14)
        ax = axes[0][col]
        for i in (1, 2, 3):
            ax.plot(t[sel], d[f"q{i}_deg"][sel], label=f"slave q{i}")
        # The master's axis 2 mapped: m2 + the offset in use (session 1's clutch re-captured one).
        m2 = d["m2_deg"] + (d["off2_deg"] if "off2_deg" in d else 0.0)
        ax.plot(t[sel], m2[sel], ":", color="C1", label="master m2 + offset (mapped)")
        ax.axhline(80, color="k", lw=0.8, ls="--", label="axis-2 target limit 80°")
        ax.set_title(title)
        ax.set_ylabel("deg")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax = axes[1][col]
        for a in ("x", "y", "z"):
            ax.plot(t[sel], d[f"Fd_{a}"][sel], label=f"F{a} (master frame)")
        ax.set_ylabel("N")
        ax.set_xlabel("t since the sweep began (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Reaction force while axis 2 is driven into its limit")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "reaction.png"), dpi=110)
    plt.close(fig)

    # --- timing.png
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for d, name in [(rt, "session 1 (rtms)"), (seed, "session 2 (seed)")]:
        w = d["wake_us"]
        axes[0].hist(w, bins=np.arange(0, max(200, np.percentile(w, 99.99)) + 5, 5), histtype="step", log=True, label=name)
        axes[1].hist(d["compute_us"], bins=100, histtype="step", log=True, label=name)
    axes[0].set_xlabel("wake latency (µs)")
    axes[0].set_ylabel("cycles")
    axes[0].set_title("rt loop wake latency (not PREEMPT_RT; shared VM)")
    axes[1].set_xlabel("compute time per cycle (µs): drivers + MuJoCo step + control + link + telemetry")
    axes[1].set_title("compute time")
    for ax in axes:
        ax.legend()
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "timing.png"), dpi=110)
    plt.close(fig)

    # --- report.md
    def fnum(v, f="%.3f"):
        return f % v if isinstance(v, (int, float)) and not (isinstance(v, float) and math.isnan(v)) else str(v)


    sweep_rt = (rt["t_s"] >= t0_rt) & (rt["state"] == "RUNNING")
    sweep_seed = (seed["t_s"] >= t0_seed) & (seed["state"] == "RUNNING")
    leak_rt, n_rt = leak(rt, sweep_rt)
    leak_seed, n_seed = leak(seed, sweep_seed)
    fmax = lambda d, sel: float(np.max(np.sqrt(d["Fd_x"][sel] ** 2 + d["Fd_y"][sel] ** 2 + d["Fd_z"][sel] ** 2)))
    lines = [
        "# rtms demo report",
        "",
        "Two sessions of `rtms-slave` (config/sim.yaml: the simulated HP3J on MuJoCo) and `rtms-master`",
        "(config/sim-master.yaml: the scripted Touch), two processes on authenticated UDP over loopback, and a",
        "third on the virtual rig (its section at the end). The simulated configs hold on an overrun storm",
        "(`supervisor.overrun_action: hold`) and return by themselves once the host is quiet again: a shared",
        "host's stalls show as HOLD episodes (listed below with the host's wake latency), not as a failed demo.",
        "",
        f"1. **rtms** (barrier × master_joint × norm): {rt['t_s'][-1]:.0f} s; all six axes move — with a clutch and a deadman release by the operator — then axis 2 is driven into its limit (sweep from t = {t0_rt:.1f} s).",
        "2. **seed** (paper × jacobian × per-axis): the same drive into the axis-2 limit.",
        "",
        "## Tracking (session 1, while all six axes move)",
        "",
        "The slave follows the shaped target θ_d = G_S θ with G_S = 1/(Ts+1)², T = 1 s; the seed reports about 2 s (= 2T).",
        "Lag = the shift that best aligns q with θ. The residual is mostly G_S's attenuation of the faster sines",
        "(|G_S(jω)| = 1/(1 + (ωT)²): 0.72 at axis 6's 0.1 Hz), not tracking error of the PID. It is judged on the",
        f"longest stretch in which the slave follows (RUNNING, engaged, not approaching) at least {SETTLE_S:g} s after it",
        "last began to: the operator's clutch and deadman freeze θ_d, and re-engaging the shaping starts again from",
        "rest there, a transient that is not the lag. θ and q are the slave's, so the offsets the clutch re-captured",
        "are in both. Here: " + (f"t = {moving_from:.1f}–{moving_to:.1f} s ({moving_s:.1f} s)" + (
            "" if judged_lags is not None else f", under the {LAG_MIN_STRETCH_S:g} s the lag needs: not judged")),
        "",
        "| axis | lag (s) | rms residual after the shift (°) |",
        "|---|---|---|",
    ]
    for i, (lag, rms) in enumerate(lags, start=1):
        lines.append(f"| {i} | {lag:.2f} | {rms:.3f} |")
    lines += [
        "",
        "## Reaction force (drive into the axis-2 limit)",
        "",
        "| | rtms | seed |",
        "|---|---|---|",
        f"| max ‖F_d‖ sent (N) | {fmax(rt, sweep_rt):.2f} | {fmax(seed, sweep_seed):.2f} |",
        f"| max q2 (°) | {float(np.max(rt['q2_deg'][sweep_rt])):.2f} | {float(np.max(seed['q2_deg'][sweep_seed])):.2f} |",
        f"| leak ratio (mean over {n_rt} / {n_seed} cycles with ‖F_d‖ > 0.05 N) | {leak_rt:.4f} | {leak_seed:.4f} |",
        "",
        "Leak = ‖τ_m on master joints whose slave joint is not near a limit‖ / ‖τ_m‖, τ_m = J_mᵀ F_d (docs/control-chain.md, \"leak ratio\").",
        "",
        "The scripted leak benchmark over the full pose grid (`build/bin/rtms-leak`):",
        "",
    ]
    with open(os.path.join(out, "leak.md")) as f:
        table = [l.rstrip("\n") for l in f.readlines()[2:12]]
    lines += table
    lines += ["", "## Real-time loop and link", "", "| | slave 1 | slave 2 | master 1 | master 2 |", "|---|---|---|---|---|"]
    for key in ["cycles", "overruns", "wake_p99_us", "wake_max_us", "compute_p50_us", "compute_max_us", "allocations",
                "minor_faults", "rx_accepted", "rx_rejected", "rx_lost", "rtt_p50_ms", "rtt_p99_ms", "rtt_max_ms",
                "telemetry_rows", "telemetry_dropped"]:
        lines.append(f"| {key} | " + " | ".join(fnum(s.get(key, "—"), "%g") for s in (s_rt, s_seed, m_rt, m_seed)) + " |")
    lines += ["", "Plots: tracking.png, reaction.png, timing.png. Telemetry: slave-*.csv, master-*.csv. Logs: *.log.", ""]
    lines += operator_lines(figs_rt, op_rt, master_figs)
    link = [("1 rtms", s_rt, m_rt), ("2 seed", s_seed, m_seed)]
    if os.path.exists(os.path.join(out, "slave-rig.log")):
        m_rig = os.path.join(out, "master-rig.log")
        link.append(("3 rig", summary(os.path.join(out, "slave-rig.log")), summary(m_rig) if os.path.exists(m_rig) else {}))
    lines += link_lines(link)
    bus = rig_lines(out)

    # The episodes of every session, and the checks a correct build must pass.
    sessions = [("1 rtms", s_rt, rt), ("2 seed", s_seed, seed)]
    s_rig = {}
    if os.path.exists(os.path.join(out, "slave-rig.log")):
        s_rig = summary(os.path.join(out, "slave-rig.log"))
        rig_csv = os.path.join(out, "slave-rig.csv")
        sessions.append(("3 rig", s_rig, load(rig_csv) if os.path.exists(rig_csv) else {}))
    ep = episode_lines([(n, s, list(d.get("t_s", [])), list(d.get("wake_us", []))) for n, s, d in sessions])
    results = checks({"session 1 (rtms)": s_rt, "session 2 (seed)": s_seed, "session 3 (virtual rig)": s_rig,
                      "master 1": m_rt, "master 2": m_seed},
                     lags=judged_lags, lag_stretch_s=moving_s, operator=(figs_rt, op_rt),
                     reaction={"rtms": (fmax(rt, sweep_rt), float(np.max(rt["q2_deg"][sweep_rt])), leak_rt),
                               "seed": (fmax(seed, sweep_seed), float(np.max(seed["q2_deg"][sweep_seed])), leak_seed)})
    head = check_lines(results) + ep
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write("\n".join(lines[:2] + head + lines[2:] + bus))
    print("\n".join(head))
    print("\n".join(lines[:40]))
    print("\n".join(operator_lines(figs_rt, op_rt, master_figs) + link_lines(link)))
    print("\n".join(bus))
    return 0 if all(ok for ok, _ in results) else 1


def rig_lines(out):
    """The bus section from tools/demo's files: slave-rig.log and budget-*.txt."""
    log = os.path.join(out, "slave-rig.log")
    if not os.path.exists(log):
        return ["", "## Virtual rig: the CAN buses", "", "Not run (no slave-rig.log).", ""]
    budgets = {}
    for key in ("rig", "onebus_1000us", "twobus_1000us"):
        path = os.path.join(out, f"budget-{key}.txt")
        if os.path.exists(path):
            with open(path) as f:
                budgets[key] = budget(f.read())
    recorded = None
    with open(log) as f:
        for line in f:
            m = re.match(r"^rtms-slave: recorded (\d+) CAN frames to \S+ \((\d+) dropped\)", line)
            if m:
                recorded = f"{int(m.group(1)):,} frames, {m.group(2)} dropped"
    return bus_section(summary(log), budgets, recorded)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "out/demo"))
