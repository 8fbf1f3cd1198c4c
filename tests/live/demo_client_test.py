#!/usr/bin/python3
"""foxglove_client.py against live_demo_server: the real server code, a Foxglove-like client.

    demo_client_test.py <live_demo_server> <foxglove_client.py>

The client must pass on the demo's 1 kHz channel (every message valid against its
advertised schema, >= 900 Hz) and must FAIL each twin: a rate asked above what is sent, a
topic that is not there, messages that break their schema, a token not given. Prints the
client's report for the passing run (its rates) and exits non-zero on the first surprise.
"""

import json
import re
import subprocess
import sys

SECONDS = 3.0
MIN_RATE_HZ = 900  # the demo publishes at 1 kHz; headroom for a shared 2-core machine


class DemoServer:
    def __init__(self, binary, *extra):
        self.proc = subprocess.Popen([binary, "--port", "0", "--seconds", "60", *extra],
                                     stdout=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()  # printed once it listens: no guessing with sleeps
        m = re.search(r"listening on (ws://\S+)", line)
        if not m:
            self.proc.kill()
            sys.exit(f"demo_client_test: live_demo_server said {line!r}, not where it listens")
        self.url = m.group(1)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.proc.terminate()
        self.stats = json.loads(self.proc.stdout.readline() or "{}")
        self.proc.wait(timeout=10)


def run_client(client, url, *args):
    p = subprocess.run([sys.executable, client, "--url", url, *args],
                       capture_output=True, text=True, timeout=60)
    try:
        report = json.loads(p.stdout)
    except ValueError:
        sys.exit(f"demo_client_test: the client printed no JSON report:\n{p.stdout}\n{p.stderr}")
    return p.returncode, report, p.stderr


def expect(cond, what, stderr=""):
    if not cond:
        sys.exit(f"demo_client_test: FAILED: {what}\n{stderr}")
    print(f"demo_client_test: ok: {what}")


def main(binary, client):
    cycle = "/rtms/demo/cycle"
    with DemoServer(binary) as server:
        rc, report, err = run_client(client, server.url, "--seconds", str(SECONDS),
                                     "--min-rate", f"{cycle}={MIN_RATE_HZ}",
                                     "--expect-topics", f"{cycle},/rtms/demo/status")
        print(json.dumps(report["channels"], indent=2))
        expect(rc == 0, f"the client passes on {cycle} at >= {MIN_RATE_HZ} Hz", err)
        channels = report["channels"]
        expect(set(channels) == {cycle, "/rtms/demo/cycle_50hz", "/rtms/demo/status"},
               "every advertised channel is reported")
        expect(all(c["schema_ok"] and c["messages"] > 0 for c in channels.values()),
               "every channel delivered messages, all valid against their schema")
        expect(report["server"]["name"] == "rtms live demo", "serverInfo's name is read")

        rc, report, err = run_client(client, server.url, "--seconds", "1",
                                     "--min-rate", f"{cycle}=5000")
        expect(rc == 1 and any("below" in p for p in report["problems"]),
               "twin: a rate above what is sent fails", err)
        rc, report, err = run_client(client, server.url, "--seconds", "0.5",
                                     "--expect-topics", "/rtms/demo/missing")
        expect(rc == 1 and any("not advertised" in p for p in report["problems"]),
               "twin: a missing topic fails", err)
    expect(server.stats.get("messages_dropped") == 0 and server.stats.get("clients_disconnected_slow") == 0,
           f"the server dropped nothing ({server.stats})")

    with DemoServer(binary, "--invalid-every", "100") as server:
        rc, report, err = run_client(client, server.url, "--seconds", "1")
        failures = report["channels"][cycle]["schema_failures"]
        expect(rc == 1 and failures > 0 and "wake_us" in report["channels"][cycle]["first_failures"][0],
               f"twin: messages that break the schema fail ({failures} found)", err)

    with DemoServer(binary, "--token", "demo-token") as server:
        rc, report, err = run_client(client, server.url, "--seconds", "0.5")
        expect(rc == 2 and "401" in report["problems"][0], "twin: no token is refused (401)", err)
        rc, report, err = run_client(client, server.url, "--seconds", "0.5", "--token", "demo-token")
        expect(rc == 0, "with the token it connects", err)
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
