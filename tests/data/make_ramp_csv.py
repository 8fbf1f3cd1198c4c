#!/usr/bin/env python3
"""A master CSV whose axis 1 ramps 0 → 30° at 1.5 °/s after 1 s at rest and then holds
(the other axes at the slave's start pose): the lag of a ramp through G_S is 2T."""
import sys

with open(sys.argv[1], "w") as f:
    f.write("t_s,m1_deg,m2_deg,m3_deg,m4_deg,m5_deg,m6_deg\n")
    for k in range(0, 2501):
        t = k / 100.0
        m1 = min(max(t - 1.0, 0.0) * 1.5, 30.0)
        f.write(f"{t:.2f},{m1:.4f},30,20,0,-50,0\n")
