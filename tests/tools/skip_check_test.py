#!/usr/bin/env python3
"""tools/skip-check on made-up ctest JUnit files (the format of ctest 3.25's --output-junit):
no skip passes; a skipped script, a GTEST_SKIP case, a disabled test fail unless the allowed
list names them, each with the reason its output gives; --accept reports and passes; an
allowed entry without a reason, a missing or empty JUnit file are errors (exit 2).

Usage: skip_check_test.py SOURCE_DIR"""
import os
import subprocess
import sys
import tempfile
import unittest

SRC = sys.argv.pop(1) if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "..")
TOOL = os.path.join(SRC, "tools", "skip-check")


def case(name, status, out="", skipped=None):
    skip = f'\n\t\t<skipped message="{skipped}"/>' if skipped else ""
    return (f'\t<testcase name="{name}" classname="{name}" time="0.01" status="{status}">{skip}\n'
            f'\t\t<system-out>{out}</system-out>\n\t</testcase>\n')


def junit(*cases):
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<testsuite name="(empty)" tests="%d">\n' % len(cases)
            + "".join(cases) + "</testsuite>\n")


PASSED = case("A.Runs", "run", "[       OK ] A.Runs (0 ms)\n")
FAILED = case("A.Fails", "fail", "[  FAILED  ] A.Fails\n")
GTEST_SKIP = case("SocketCan.Real", "notrun", "[ RUN      ] SocketCan.Real\n/src/socketcan_test.cpp:233: Skipped\n"
                  "this machine has a can0\n[  SKIPPED ] SocketCan.Real (0 ms)\n",
                  skipped="SKIP_REGULAR_EXPRESSION_MATCHED")
SCRIPT_SKIP = case("rtms_link_thread_rt", "notrun", "ok: rtms-slave: warning\nSKIP: SCHED_FIFO is not allowed here\n"
                   "1 passed, 0 failed, 1 skipped\n", skipped="SKIP_RETURN_CODE=77")
DISABLED = case("dis", "disabled")


class SkipCheck(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory()
        self.allowed = self.write("allowed.txt", "# nothing allowed\n")

    def tearDown(self):
        self.dir.cleanup()

    def write(self, name, text):
        path = os.path.join(self.dir.name, name)
        with open(path, "w") as f:
            f.write(text)
        return path

    def run_tool(self, xml, *args, allowed=None):
        path = self.write("junit.xml", xml) if xml is not None else os.path.join(self.dir.name, "none.xml")
        r = subprocess.run([sys.executable, TOOL, path, "--allowed", allowed or self.allowed, *args],
                           capture_output=True, text=True)
        return r.returncode, r.stdout + r.stderr

    def test_no_skip_passes_and_says_so(self):
        rc, out = self.run_tool(junit(PASSED, FAILED))
        self.assertEqual(rc, 0, out)
        self.assertIn("0 of 2 tests skipped", out)

    def test_a_skipped_script_fails_with_its_reason(self):
        rc, out = self.run_tool(junit(PASSED, SCRIPT_SKIP))
        self.assertEqual(rc, 1, out)
        self.assertIn("skipped: rtms_link_thread_rt: SCHED_FIFO is not allowed here", out)
        self.assertIn("FAILED: 1 skipped that", out)

    def test_a_gtest_skip_fails_with_its_message(self):
        rc, out = self.run_tool(junit(PASSED, GTEST_SKIP))
        self.assertEqual(rc, 1, out)
        self.assertIn("skipped: SocketCan.Real: this machine has a can0", out)

    def test_a_disabled_test_counts_as_not_run(self):
        rc, out = self.run_tool(junit(PASSED, DISABLED))
        self.assertEqual(rc, 1, out)
        self.assertIn("disabled: dis", out)

    def test_the_allowed_list_names_a_test_by_regex_with_its_reason(self):
        allowed = self.write("ok.txt", "# comment\n\n(.*\\.)?SocketCan\\.Real  no CAN controller on CI\n")
        rc, out = self.run_tool(junit(PASSED, GTEST_SKIP), allowed=allowed)
        self.assertEqual(rc, 0, out)
        self.assertIn("allowed by", out)
        self.assertIn("no CAN controller on CI", out)
        # The whole name: a prefix of one is not the other.
        rc, out = self.run_tool(junit(case("SocketCan.RealToo", "notrun", skipped="x")), allowed=allowed)
        self.assertEqual(rc, 1, out)
        # One allowed, one not: fails, naming the one.
        rc, out = self.run_tool(junit(GTEST_SKIP, SCRIPT_SKIP), allowed=allowed)
        self.assertEqual(rc, 1, out)
        self.assertIn("does not allow: rtms_link_thread_rt", out)

    def test_accept_reports_and_passes(self):
        rc, out = self.run_tool(junit(SCRIPT_SKIP, GTEST_SKIP), "--accept")
        self.assertEqual(rc, 0, out)
        self.assertIn("2 of 2 tests did not run", out)
        self.assertIn("accepted", out)

    def test_errors(self):
        rc, out = self.run_tool(junit(SCRIPT_SKIP), allowed=self.write("bad.txt", "rtms_link_thread_rt\n"))
        self.assertEqual(rc, 2, out)
        self.assertIn("has no reason", out)
        rc, out = self.run_tool(None)
        self.assertEqual(rc, 2, out)
        rc, out = self.run_tool(junit())
        self.assertEqual(rc, 2, out)
        self.assertIn("ctest ran nothing", out)
        rc, out = self.run_tool("<testsuite")
        self.assertEqual(rc, 2, out)

    def test_the_shipped_list_parses(self):
        rc, out = self.run_tool(junit(PASSED), allowed=os.path.join(SRC, "tests", "allowed-skips.txt"))
        self.assertEqual(rc, 0, out)


if __name__ == "__main__":
    unittest.main(verbosity=2)
