#!/usr/bin/env python3
"""Writes a master-angle CSV (t_s, m1_deg … m6_deg) for rtms-replay: sines on all six
axes, then a smooth ramp and a sweep of axis 2 into its limit — the scripted Touch's
`demo` mode in miniature. Used to make the recorded sessions under tests/data/.

    tests/data/make_master_csv.py OUT.csv [--sines-s 4] [--sweep-s 6] [--rate-hz 250]
"""
import argparse
import math

p = argparse.ArgumentParser()
p.add_argument("out")
p.add_argument("--sines-s", type=float, default=4.0)
p.add_argument("--ramp-s", type=float, default=1.0)
p.add_argument("--sweep-s", type=float, default=6.0)
p.add_argument("--rate-hz", type=float, default=250.0)
a = p.parse_args()

offset = [0, 30, 20, 0, -50, 0]
amp = [30, 20, 20, 40, 30, 60]
freq = [0.25, 0.35, 0.3, 0.4, 0.45, 0.5]
sweep_from, sweep_to, speed = 50.0, 89.0, 6.5


def sines(t):
    return [offset[i] + amp[i] * math.sin(2 * math.pi * freq[i] * t) for i in range(6)]


def blend(x):
    x = min(max(x, 0.0), 1.0)
    return 0.5 - 0.5 * math.cos(math.pi * x)


start = list(offset)
start[1] = sweep_from
total = a.sines_s + a.ramp_s + a.sweep_s
n = int(round(total * a.rate_hz))
with open(a.out, "w") as f:
    f.write("t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n")
    for k in range(n + 1):
        t = k / a.rate_hz
        if t < a.sines_s:
            m = sines(t)
        elif t < a.sines_s + a.ramp_s:
            w = blend((t - a.sines_s) / a.ramp_s)
            s = sines(a.sines_s)
            m = [(1 - w) * s[i] + w * start[i] for i in range(6)]
        else:
            m = list(start)
            m[1] = min(sweep_from + speed * (t - a.sines_s - a.ramp_s), sweep_to)
        f.write("%.4f," % t + ",".join("%.4f" % v for v in m) + "\n")
