#!/usr/bin/env python3
"""tools/demo_report.py's episode list and checks (what fails the demo), and its "Virtual rig: the CAN buses" section, fed a made-up rig summary and
budget lines: the table carries every figure of the summary's "can" array and of the budget,
the state line says RUNNING and FAULT, and the budget parser reads what rtms-slave
--check-config prints today (the real program, on config/rig-sim.yaml).

    demo_report_test.py RTMS_SLAVE SOURCE_DIR
"""
import math
import os
import subprocess
import sys
import unittest

SLAVE, SOURCE = sys.argv[1], sys.argv[2]
sys.path.insert(0, os.path.join(SOURCE, "tools"))
import demo_report as report  # noqa: E402

RIG = {
    "cycles": 6799, "overruns": 7, "allocations": 0, "compute_p99_us": 188.7, "wake_p99_us": 530, "wake_max_us": 812.4,
    "transitions": [
        {"t_s": 0.12, "from": "BOOT", "to": "READY", "reason": "set-up complete", "detail": 0},
        {"t_s": 0.12, "from": "READY", "to": "HOLD", "reason": "started without fresh master input", "detail": 0},
        {"t_s": 0.36, "from": "HOLD", "to": "RUNNING", "reason": "master input fresh", "detail": 0},
        {"t_s": 17.0, "from": "RUNNING", "to": "STOPPING", "reason": "stop requested", "detail": 0},
    ],
    # can1 first, as the slave lists them: the table orders the interfaces by name.
    "can": [
        {"interface": "can1", "bitrate": 1000000, "load_mean": 0.314613, "load_max": 0.512, "cycles": 6751,
         "frames": 48673, "tpdo_missing": 3, "tpdo_late": 11, "rpdo_deadline_faults": 0, "rpdo_gap_max_ms": None, "tx_queue_full": 0,
         "tpdo_after_sync_p50_us": 546, "tpdo_after_sync_p99_us": 832, "tpdo_after_sync_max_us": 1027.43,
         "recording_dropped": 0},
        {"interface": "can0", "bitrate": 1000000, "load_mean": 0.47221, "load_max": 0.5204, "cycles": 6727,
         "frames": 89098, "tpdo_missing": 37, "tpdo_late": 52, "rpdo_deadline_faults": 4, "rpdo_gap_max_ms": 2.75, "tx_queue_full": 5,
         "tpdo_after_sync_p50_us": 1036, "tpdo_after_sync_p99_us": 1339, "tpdo_after_sync_max_us": 2001.75,
         "recording_dropped": 6},
    ],
}
BUDGETS = {
    "rig": "rtms-slave: can0: 434 bits per 1000 us cycle (523 worst case), 52 % of 1000 kbit/s (limit 70 %)\n"
           "rtms-slave: can1: 433 bits per 1000 us cycle (522 worst case), 52 % of 1000 kbit/s (limit 70 %)\n"
           "rtms-slave: can2: 434 bits per 1000 us cycle (523 worst case), 52 % of 1000 kbit/s (limit 70 %)\n"
           "rtms-slave: config/rig-sim.yaml is valid\nexit 0\n",
    "onebus_1000us": "rtms-slave: can0: 1196 bits per 1000 us cycle (1445 worst case), 144 % of 1000 kbit/s (limit 70 %)\n"
                     "config/rig-sim.yaml: can0: the worst case, 144 % of the bitrate, is over max_bus_load 70 %\n"
                     "rtms-slave: 1 error(s) in config/rig-sim.yaml\nexit 2\n",
    "twobus_1000us": "rtms-slave: can0: 624 bits per 1000 us cycle (753 worst case), 75 % of 1000 kbit/s (limit 70 %)\n"
                     "rtms-slave: can1: 624 bits per 1000 us cycle (753 worst case), 75 % of 1000 kbit/s (limit 70 %)\n"
                     "exit 2\n",
}


def section(rig=RIG, budgets=BUDGETS, recorded="137,771 frames, 0 dropped"):
    return report.bus_section(rig, {k: report.budget(v) for k, v in budgets.items()}, recorded)


def row(lines, name):
    """The cells after the name of the table row NAME."""
    hits = [l for l in lines if l.startswith(f"| {name} |")]
    if len(hits) != 1:
        raise AssertionError(f"{len(hits)} rows named {name!r} in:\n" + "\n".join(lines))
    return [c.strip() for c in hits[0].strip("|").split("|")][1:]


class BusSection(unittest.TestCase):
    def test_has_its_heading(self):
        self.assertIn("## Virtual rig: the CAN buses", section())

    def test_one_column_per_interface_in_name_order(self):
        self.assertIn("| | can0 | can1 |", section())

    def test_every_figure_of_the_can_array(self):
        s = section()
        self.assertEqual(row(s, "bitrate (kbit/s)"), ["1000", "1000"])
        self.assertEqual(row(s, "load measured: mean / max"), ["47.2 % / 52.0 %", "31.5 % / 51.2 %"])
        self.assertEqual(row(s, "cycles measured"), ["6727", "6751"])
        self.assertEqual(row(s, "frames"), ["89098", "48673"])
        self.assertEqual(row(s, "TPDO after SYNC p50 / p99 / max (µs)"), ["1036 / 1339 / 2002", "546 / 832 / 1027"])
        self.assertEqual(row(s, "missing TPDOs (never came)"), ["37", "3"])
        self.assertEqual(row(s, "late TPDOs (value held a cycle)"), ["52", "11"])
        self.assertEqual(row(s, "RPDO deadline faults (EMCY 0x8250)"), ["4", "0"])
        self.assertEqual(row(s, "longest RPDO gap to one drive (ms)"), ["2.75", "—"])
        self.assertEqual(row(s, "tx queue full"), ["5", "0"])
        self.assertEqual(row(s, "frames the recording dropped"), ["6", "0"])

    def test_an_unmeasured_load_says_so(self):
        rig = dict(RIG, can=[dict(RIG["can"][1], load_mean=None, load_max=None)])
        self.assertEqual(row(section(rig), "load measured: mean / max"), ["not measured / not measured"])

    def test_the_budget_beside_the_measurement(self):
        s = section()
        self.assertEqual(row(s, "load computed (budget): nominal / worst case"),
                         ["43.4 % / 52.3 % (limit 70 %)", "43.3 % / 52.2 % (limit 70 %)"])
        self.assertEqual(row(s, "bits per cycle computed: nominal / worst case"), ["434 / 523", "433 / 522"])

    def test_a_max_above_the_worst_case_is_explained(self):
        self.assertNotIn("is above the worst case", "\n".join(section()))
        rig = dict(RIG, wake_max_us=7066.6, can=[RIG["can"][0] | {"load_max": 0.528}, RIG["can"][1]])
        self.assertIn("Here the max of can1 is above the worst case", "\n".join(section(rig)))
        self.assertIn("7 overruns, wake max 7067 µs", "\n".join(section(rig)))

    def test_the_layouts_on_fewer_buses_and_their_exit_codes(self):
        s = section()
        self.assertEqual([l for l in s if l.startswith("| one bus, six drives: ")],
                         ["| one bus, six drives: can0 | 1000 µs | 1196 (1445) | 144.5 % | 70 % | exit 2 |"])
        self.assertEqual([l for l in s if l.startswith("| two buses, three drives each: ")],
                         ["| two buses, three drives each: can0 | 1000 µs | 624 (753) | 75.3 % | 70 % | exit 2 |",
                          "| two buses, three drives each: can1 | 1000 µs | 624 (753) | 75.3 % | 70 % | exit 2 |"])
        self.assertEqual(len([l for l in s if l.startswith("| three buses, two drives each (the template): ")]), 3)
        text = "\n".join(s)
        self.assertIn("neither layout can carry the cycle", text)
        self.assertIn("need 52 % in the worst case (measured at most 52.0 %, the held stop's brake commands included): "
                      "three buses can", text)

    def test_a_budget_that_did_not_refuse_fewer_buses_is_flagged(self):
        budgets = dict(BUDGETS, twobus_1000us=BUDGETS["twobus_1000us"].replace("exit 2", "exit 0"))
        text = "\n".join(section(budgets=budgets))
        self.assertNotIn("neither layout can carry the cycle", text)
        self.assertIn("did not come out as the template expects", text)

    def test_state_allocations_and_compute(self):
        text = "\n".join(section())
        self.assertIn("state: reached RUNNING, no FAULT", text)
        self.assertIn("allocations on the rt thread: 0", text)
        self.assertIn("compute p99 188.7 µs", text)

    def test_a_fault_and_a_session_that_never_ran_are_shown(self):
        tr = RIG["transitions"][:3] + [{"t_s": 0.98, "from": "RUNNING", "to": "FAULT", "reason": "limit violation",
                                        "detail": 6}]
        self.assertIn("**FAULT**: t = 0.980 s RUNNING → FAULT (limit violation, detail 6)",
                      "\n".join(section(dict(RIG, transitions=tr))))
        self.assertIn("**never reached RUNNING**", "\n".join(section(dict(RIG, transitions=tr[:2]))))
        self.assertEqual(report.rig_state(dict(RIG, transitions=tr)), (True, [tr[3]]))

    def test_the_missing_tpdo_note_and_the_recording(self):
        text = "\n".join(section())
        self.assertIn("do not fail the demo", text)
        self.assertIn("rig-can.log (137,771 frames, 0 dropped)", text)
        self.assertNotIn("rig-can.log", "\n".join(section(recorded=None)))


GOOD = {"heap_calls": 0, "wake_p99_us": 120, "wake_max_us": 9000,
        "transitions": [
            {"t_s": 0.0, "from": "BOOT", "to": "READY", "reason": "set-up complete", "detail": 0},
            {"t_s": 0.0, "from": "READY", "to": "HOLD", "reason": "started without fresh master input", "detail": 0},
            {"t_s": 0.4, "from": "HOLD", "to": "RUNNING", "reason": "master input fresh", "detail": 0},
            {"t_s": 12.5, "from": "RUNNING", "to": "HOLD", "reason": "overrun storm", "detail": 20},
            {"t_s": 14.5, "from": "HOLD", "to": "RUNNING", "reason": "overruns quiet", "detail": 0},
            {"t_s": 30.0, "from": "RUNNING", "to": "STOPPING", "reason": "stop requested", "detail": 0}]}
LAGS = [(1.9, 0.1)] * 6
REACTION = {"rtms": (3.3, 80.1, 0.0), "seed": (3.3, 80.0, 0.94)}


class Episodes(unittest.TestCase):
    def test_every_hold_and_fault_with_its_reason_length_and_the_host_before_it(self):
        t = [12.0, 12.2, 12.4, 12.5, 13.0]
        w = [50.0, 8000.0, 60.0, 70.0, 99999.0]  # the stall 0.3 s before; the last row is after
        e = report.episodes(GOOD, t, w)
        self.assertEqual([(x["state"], x["reason"], x["start_s"], x["end_s"], x["next"]) for x in e],
                         [("HOLD", "started without fresh master input", 0.0, 0.4, "RUNNING"),
                          ("HOLD", "overrun storm", 12.5, 14.5, "RUNNING")])
        self.assertEqual(e[1]["wake_max_us"], 8000.0)
        self.assertIsNone(e[0]["wake_max_us"])
        text = "\n".join(report.episode_lines([("1 rtms", GOOD, t, w)]))
        self.assertIn("| 1 rtms | HOLD | overrun storm (20) | 12.500 | 14.500 | RUNNING | 8000 | 120 / 9000 |", text)

    def test_an_episode_to_the_end_and_none_at_all(self):
        s = {"transitions": GOOD["transitions"][:4]}
        self.assertEqual(report.episodes(s)[-1]["end_s"], None)
        self.assertIn("| — | none |", "\n".join(report.episode_lines([("x", {"transitions": []}, [], [])])))


class Checks(unittest.TestCase):
    def failed(self, sessions, lags=LAGS, reaction=REACTION):
        return [what for ok, what in report.checks(sessions, lags, reaction) if not ok]

    def test_a_good_run_passes_holds_and_all(self):
        self.assertEqual(self.failed({"session 1": GOOD, "master 1": {"heap_calls": 0}}), [])

    def test_a_fault_a_missing_session_no_running_and_a_heap_call_fail(self):
        fault = dict(GOOD, transitions=GOOD["transitions"][:3] + [
            {"t_s": 5.0, "from": "RUNNING", "to": "FAULT", "reason": "limit violation", "detail": 2}])
        self.assertEqual(self.failed({"s": fault}), ["s: no FAULT: t = 5.000 s limit violation (2)"])
        self.assertEqual(self.failed({"s": {}}), ["s: no summary (the session did not complete)"])
        never = dict(GOOD, transitions=GOOD["transitions"][:2])
        self.assertEqual(self.failed({"s": never}), ["s: reached RUNNING"])
        self.assertEqual(len(self.failed({"s": dict(GOOD, heap_calls=3)})), 1)

    def test_a_lag_that_could_not_be_measured_fails_and_says_why(self):
        # A check with no data to judge is a failed check: the demo did not show the lag.
        self.assertEqual(self.failed({}, lags=None),
                         ["tracking lag not judged: no stretch of session 1 measured"])
        r = report.checks({}, None, REACTION, lag_stretch_s=3.2)
        self.assertEqual([what for ok, what in r if not ok], [r[0][1]])
        self.assertIn("tracking lag not judged: session 1 followed, settled, 3.2 s in a row at most", r[0][1])

    def test_wrong_results_fail(self):
        self.assertEqual(len(self.failed({}, lags=[(0.2, 0.1)] + LAGS[1:])), 1)
        self.assertEqual(len(self.failed({}, reaction={"rtms": (0.1, 80.0, 0.0), "seed": REACTION["seed"]})), 1)
        self.assertEqual(len(self.failed({}, reaction={"rtms": (3.3, 85.0, 0.0), "seed": REACTION["seed"]})), 1)
        self.assertEqual(len(self.failed({}, reaction={"rtms": (3.3, 80.0, 0.5), "seed": REACTION["seed"]})), 1)


OP = {"deadman_button": "1", "clutch_button": "2", "engage": "approach", "approach_deg_per_s": 20, "phase": "following",
      "engagements": 3, "clutches": 1, "deadman_releases": 1, "engage_step_max_deg": 0.02,
      "offsets_deg": [0, 0, 0, 0, 0, 0], "scale": [1, 1, 1, 1, 1, 1]}


def operator_session(schedule=((0.0, 1), (1.0, 3), (1.5, 1), (3.0, 0), (3.4, 1)), n=6000, dt=0.001, rate=20.0,
                     hold=(), defect=None):
    """Made-up telemetry of a slave with the deadman on button 1 and the clutch on button 2, as
    the control step does it: following θ = m + offset, disengaged θ and θ_d held, the clutch's
    release re-captures the offsets, every entry approaches at `rate` °/s. hold: (from, to) of a
    supervisor HOLD. defect: "thd_moves" (θ_d drifts while disengaged), "jump" (re-engaging
    snaps θ to the master), "no_recapture" (the clutch's release keeps the old offsets)."""
    d = {k: [] for k in ["t_s", "state", "buttons", "engaged", "flags", "Fd_x", "Fd_y", "Fd_z"]
         + [f"{p}{i}_deg" for p in ("m", "th", "thd", "off") for i in range(1, 7)]}
    th, thd, off = [0.0] * 6, [0.0] * 6, [0.0] * 6
    phase, clutch_held = "disengaged", False
    for k in range(n):
        t = k * dt
        buttons = next(mask for t0, mask in reversed(schedule) if t0 <= t + 1e-12)
        m = [10.0 * math.sin(2 * math.pi * (0.3 + 0.05 * a) * t) + a for a in range(6)]
        held = any(a <= t < b for a, b in hold)
        clutch, deadman = bool(buttons & 2), bool(buttons & 1)
        released = clutch_held and not clutch
        clutch_held = clutch
        if released and defect != "no_recapture":
            off = [th[a] - m[a] for a in range(6)]
        want = not held and deadman and not clutch and k > 0
        flags = 0
        if not want:
            phase = "disengaged"
            flags |= 4096 if not held and k > 0 else 0
        else:
            target = [m[a] + off[a] for a in range(6)]
            if phase == "disengaged":
                phase = "approaching" if defect != "jump" else "following"
            if phase == "approaching":
                step = rate * dt
                th = [th[a] + max(-step, min(step, target[a] - th[a])) for a in range(6)]
                if all(abs(target[a] - th[a]) < 1e-12 for a in range(6)):
                    phase = "following"
                else:
                    flags |= 8192
            else:
                th = target
            thd = [x + 0.5 * (y - x) * dt for x, y in zip(thd, th)]
        if phase == "disengaged" and defect == "thd_moves":
            thd = [x + 1e-4 for x in thd]
        row = {"t_s": t, "state": "HOLD" if held or k == 0 else "RUNNING", "buttons": buttons,
               "engaged": int(phase != "disengaged"), "flags": flags, "Fd_x": 0.0, "Fd_y": 0.0, "Fd_z": 0.0}
        for a in range(6):
            row[f"m{a + 1}_deg"], row[f"th{a + 1}_deg"] = round(m[a], 6), round(th[a], 6)
            row[f"thd{a + 1}_deg"], row[f"off{a + 1}_deg"] = round(thd[a], 6), round(off[a], 6)
        for key, v in row.items():
            d[key].append(v)
    return d


class OperatorControls(unittest.TestCase):
    def failed(self, d, op=OP):
        return [what for ok, what in report.operator_checks(report.operator_figures(d, op), op) if not ok]

    def test_the_clutch_and_the_deadman_found_by_their_buttons(self):
        d = operator_session()
        f = report.operator_figures(d, OP)
        self.assertEqual([(x["kind"], round(x["t_from"], 3), round(x["t_to"], 3)) for x in f],
                         [("clutch", 1.0, 1.5), ("deadman", 3.0, 3.4)])
        self.assertEqual(f[0]["approach_s"], 0.0, "after the clutch: following at once")
        self.assertGreater(f[1]["approach_s"], 0.1, "after the deadman: an approach")
        self.assertEqual(f[0]["off_before"], [0.0] * 6)
        self.assertEqual(f[0]["off_after"], f[1]["off_before"])
        self.assertNotEqual(f[0]["off_after"], [0.0] * 6)

    def test_a_good_session_passes(self):
        self.assertEqual(self.failed(operator_session()), [])

    def test_a_hold_in_a_press_does_not_cut_it_or_fail_it(self):
        d = operator_session(hold=((1.2, 1.3),))
        self.assertEqual([x["kind"] for x in report.operator_figures(d, OP)], ["clutch", "deadman"])
        self.assertEqual(self.failed(d), [])

    def test_defects_fail(self):
        self.assertTrue(any("θ_d and θ held during the clutch" in w for w in self.failed(operator_session(defect="thd_moves"))))
        jumps = self.failed(operator_session(defect="jump"))
        self.assertTrue(any("no jump of θ re-engaging after the deadman" in w for w in jumps), jumps)
        self.assertTrue(any("re-captured the offsets" in w for w in self.failed(operator_session(defect="no_recapture"))))

    def test_a_missing_or_second_press_and_wrong_counts_fail(self):
        none = self.failed(operator_session(schedule=((0.0, 1),)))
        self.assertIn("session 1: the clutch (button 2) in the telemetry once: 0 times", none)
        self.assertIn("session 1: the deadman's release (button 1) in the telemetry once: 0 times", none)
        twice = operator_session(schedule=((0.0, 1), (1.0, 3), (1.5, 1), (2.0, 3), (2.5, 1), (3.0, 0), (3.4, 1)))
        self.assertIn("session 1: the clutch (button 2) in the telemetry once: 2 times", self.failed(twice))
        self.assertEqual(self.failed(operator_session(), dict(OP, clutches=2)),
                         ["session 1: summary operator.clutches 2 = 1"])

    def test_a_check_with_no_data_fails(self):
        # The clutch held to the end of the telemetry: its re-capture and the step re-engaging
        # cannot be judged, and each is a failed check, not a silent pass.
        d = operator_session(schedule=((0.0, 1), (1.0, 3)), n=2000)
        f = self.failed(d)
        self.assertIn("session 1: the clutch's re-capture of the offsets: not judged, the telemetry ends before "
                      "its release", f)
        self.assertIn("session 1: no jump of θ re-engaging after the clutch (button 2): not judged, the telemetry "
                      "has no row of the slave following again", f)

    def test_checks_include_them(self):
        d = operator_session(defect="jump")
        r = report.checks({}, LAGS, REACTION, operator=(report.operator_figures(d, OP), OP))
        self.assertFalse(all(ok for ok, _ in r))

    def test_the_lag_is_judged_settled_after_each_engagement(self):
        d = operator_session(n=12000)
        mask = report.steady_following(d, 0.0, 12.0, settle_s=5.0)
        t = [x for x, ok in zip(d["t_s"], mask) if ok]
        # Engaged again at 3.4 s: judged from 5 s after that once the approach is over, and
        # nothing of the stretch before the clutch (0–1 s) is 5 s after the start.
        approach_end = max(x for x, f in zip(d["t_s"], d["flags"]) if f & 8192) + 0.001
        self.assertGreater(approach_end, 3.5)
        self.assertAlmostEqual(t[0], max(8.4, approach_end), delta=0.0015)
        self.assertEqual(len(t), round((12.0 - t[0]) / 0.001), "from there to the end")

    def test_the_section(self):
        d = operator_session()
        text = "\n".join(report.operator_lines(report.operator_figures(d, OP), OP))
        self.assertIn("## Operator controls (session 1)", text)
        self.assertIn("| in the slave's telemetry: from → to (s) | 1.000 → 1.500 | 3.000 → 3.400 |", text)
        self.assertIn("engagements 3", text)


class LinkTable(unittest.TestCase):
    def test_both_sides_of_every_session_and_a_missing_summary(self):
        slave = {"rx_success_rate": 0.981943, "rx_consecutive_misses_max": 99, "rx_missed_cycles": 866,
                 "rx_counted_cycles": 47960, "rx_counted_age_p99_ms": 0.1894}
        master = {"rx_success_rate": 0.99029, "rx_consecutive_misses_max": 19, "rx_missed_cycles": 466,
                  "rx_counted_cycles": 47992}
        link = report.link_lines([("1 rtms", slave, master), ("3 rig", dict(slave, rx_success_rate=None), {})])
        self.assertIn("| 1 rtms | 0.9819 | 99 | 866 / 47960 | 0.189 | 0.9903 | 19 | 466 / 47992 |", link)
        self.assertIn("| 3 rig | — | 99 | 866 / 47960 | 0.189 | — | — | — / — |", link)
        self.assertIn("Reported, not checked", "\n".join(link))


class BudgetParser(unittest.TestCase):
    def test_reads_what_rtms_slave_prints(self):
        """The parser against the real --check-config, so a change of its line shows here."""
        r = subprocess.run([SLAVE, "--check-config", os.path.join(SOURCE, "config", "rig-sim.yaml")],
                           capture_output=True, text=True, timeout=60)
        self.assertEqual(r.returncode, 0, r.stderr)
        b = report.budget(r.stderr + f"exit {r.returncode}\n")
        self.assertEqual(b["exit"], 0)
        self.assertEqual([x["interface"] for x in b["buses"]], ["can0", "can1", "can2"], r.stderr)
        for x in b["buses"]:
            self.assertEqual((x["period_us"], x["kbit_s"], x["limit_percent"]), (1000, 1000, 70))
            self.assertLess(x["bits"], x["worst_bits"])
            self.assertEqual(round(x["worst_pct"]), x["percent"], "the computed share rounds to the printed one")

    def test_an_over_budget_layout(self):
        r = subprocess.run([SLAVE, "--check-config", os.path.join(SOURCE, "config", "rig-sim.yaml"),
                            "--set", "drivers.servo.params.interface=can0"],
                           capture_output=True, text=True, timeout=60)
        self.assertEqual(r.returncode, 2, r.stderr)
        b = report.budget(r.stderr + f"exit {r.returncode}\n")
        self.assertEqual([x["interface"] for x in b["buses"]], ["can0"], r.stderr)
        self.assertGreater(b["buses"][0]["worst_pct"], 100.0)


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1])
