#!/usr/bin/python3
"""A Foxglove-like client for checking a live server (the rtms slave, master or the demo).

It connects as Foxglove does (subprotocol foxglove.websocket.v1), subscribes to every
channel the server advertises, validates EVERY received message against its channel's
advertised JSON Schema (Draft 2020-12), counts messages and rates per channel, and at the
end prints one JSON report on stdout:

    foxglove_client.py --url ws://127.0.0.1:8765/ --seconds 10 \\
        --min-rate /rtms/slave/cycle=950 [--min-rate TOPIC=HZ ...] \\
        [--token T] [--expect-topics /rtms/slave/cycle,/rtms/slave/status]

Exit status: 0 all checks passed; 1 a check failed (a message broke its schema or was not
JSON, a schema is not a valid JSON Schema, a --min-rate channel was slower than asked, an
expected topic was not advertised); 2 it could not connect or the server broke the
protocol. Why a check failed goes to stderr, one line each, and into the report's
"problems".

The rate is messages received / seconds subscribed (the wall clock of this client), so it
measures what reaches a client, not what the server stamps; "rate_by_timestamp_hz" is the
same from the messages' own timestamps. Needs Debian's python3-websockets (10.4) and
python3-jsonschema (4.10).
"""

import argparse
import asyncio
import json
import struct
import sys
import time
import urllib.parse

import jsonschema
import websockets

SUBPROTOCOL = "foxglove.websocket.v1"
MESSAGE_DATA = 0x01
HEADER = struct.Struct("<BIQ")  # opcode, subscription id, timestamp ns (little-endian)
FAILURES_KEPT = 5  # per channel, in the report
CONNECT_TIMEOUT_S = 5.0
FIRST_ADVERTISE_TIMEOUT_S = 5.0


class ProtocolError(Exception):
    pass


class Channel:
    def __init__(self, spec):
        self.id = spec["id"]
        self.topic = spec.get("topic", "")
        self.schema_name = spec.get("schemaName", "")
        self.encoding = spec.get("encoding", "")
        self.schema_encoding = spec.get("schemaEncoding")
        self.validator = None
        self.schema_problem = None
        self.messages = 0
        self.validated = 0
        self.failures = 0
        self.first_failures = []
        self.subscribed_at = None
        self.first_ts = None
        self.last_ts = None
        self._load_schema(spec.get("schema", ""))

    def _load_schema(self, text):
        if self.encoding != "json":
            self.schema_problem = f"encoding {self.encoding!r}, not 'json'"
            return
        if self.schema_encoding not in (None, "jsonschema"):
            self.schema_problem = f"schemaEncoding {self.schema_encoding!r}, not 'jsonschema'"
            return
        try:
            schema = json.loads(text)
            jsonschema.Draft202012Validator.check_schema(schema)
        except (ValueError, jsonschema.exceptions.SchemaError) as e:
            self.schema_problem = f"its schema is not a valid JSON Schema: {str(e).splitlines()[0]}"
            return
        self.validator = jsonschema.Draft202012Validator(schema)

    def take(self, t_ns, payload, check_every=1):
        self.messages += 1
        if self.first_ts is None:
            self.first_ts = t_ns
        self.last_ts = t_ns
        if self.validator is None or (self.messages - 1) % check_every:
            return
        self.validated += 1
        try:
            message = json.loads(payload)
        except (ValueError, UnicodeDecodeError) as e:
            return self._fail(f"not JSON: {e}")
        # is_valid first: the common case stays cheap; only a failure is explained.
        if not self.validator.is_valid(message):
            error = jsonschema.exceptions.best_match(self.validator.iter_errors(message))
            where = "/".join(str(p) for p in error.absolute_path) or "(the message)"
            self._fail(f"{where}: {error.message}")

    def _fail(self, why):
        self.failures += 1
        if len(self.first_failures) < FAILURES_KEPT:
            self.first_failures.append(why)

    def report(self, now):
        seconds = now - self.subscribed_at if self.subscribed_at else 0.0
        by_ts = None
        if self.messages > 1 and self.last_ts > self.first_ts:
            by_ts = (self.messages - 1) / ((self.last_ts - self.first_ts) * 1e-9)
        return {
            "id": self.id,
            "schemaName": self.schema_name,
            "messages": self.messages,
            "validated": self.validated,
            "seconds": round(seconds, 3),
            "rate_hz": round(self.messages / seconds, 2) if seconds > 0 else 0.0,
            "rate_by_timestamp_hz": round(by_ts, 2) if by_ts is not None else None,
            "schema_ok": self.schema_problem is None and self.failures == 0,
            "schema_problem": self.schema_problem,
            "schema_failures": self.failures,
            "first_failures": self.first_failures,
        }


def with_token(url, token):
    if not token:
        return url
    parts = urllib.parse.urlsplit(url)
    query = urllib.parse.parse_qsl(parts.query) + [("token", token)]
    return urllib.parse.urlunsplit(parts._replace(query=urllib.parse.urlencode(query)))


async def listen(url, seconds, token, check_every=1):
    """Returns (server_info, channels by id, statuses, end time)."""
    try:
        ws = await asyncio.wait_for(
            websockets.connect(with_token(url, token), subprotocols=[SUBPROTOCOL],
                               max_size=None, open_timeout=None),
            CONNECT_TIMEOUT_S)
    except websockets.exceptions.InvalidStatusCode as e:
        raise ProtocolError(f"the server refused the connection: HTTP {e.status_code}") from e
    except (OSError, asyncio.TimeoutError, websockets.exceptions.WebSocketException) as e:
        raise ProtocolError(f"cannot connect to {url}: {e}") from e

    server_info = None
    channels = {}
    by_subscription = {}
    statuses = []
    next_sub_id = 0
    try:
        if ws.subprotocol != SUBPROTOCOL:
            raise ProtocolError(f"the server chose subprotocol {ws.subprotocol!r}, not {SUBPROTOCOL}")
        end = None
        first_deadline = time.monotonic() + FIRST_ADVERTISE_TIMEOUT_S
        while True:
            now = time.monotonic()
            deadline = end if end is not None else first_deadline
            if now >= deadline:
                if end is None:
                    raise ProtocolError("no advertise within "
                                        f"{FIRST_ADVERTISE_TIMEOUT_S:.0f} s of connecting")
                break
            try:
                frame = await asyncio.wait_for(ws.recv(), deadline - now)
            except asyncio.TimeoutError:
                continue
            except websockets.exceptions.ConnectionClosed as e:
                raise ProtocolError(f"the server closed the connection: {e}") from e

            if isinstance(frame, bytes):
                if len(frame) < HEADER.size or frame[0] != MESSAGE_DATA:
                    raise ProtocolError(f"binary frame that is not Message Data ({len(frame)} B)")
                _, sub_id, t_ns = HEADER.unpack_from(frame)
                channel = by_subscription.get(sub_id)
                if channel is None:
                    raise ProtocolError(f"Message Data for subscription {sub_id}, never made")
                channel.take(t_ns, frame[HEADER.size:], check_every)
                continue

            message = json.loads(frame)
            op = message.get("op")
            if op == "serverInfo":
                server_info = message
            elif op == "advertise":
                new = []
                for spec in message.get("channels", []):
                    channel = Channel(spec)
                    channels[channel.id] = channel
                    new.append(channel)
                subscriptions = []
                for channel in new:
                    by_subscription[next_sub_id] = channel
                    channel.subscribed_at = time.monotonic()
                    subscriptions.append({"id": next_sub_id, "channelId": channel.id})
                    next_sub_id += 1
                if subscriptions:
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
                if end is None:
                    end = time.monotonic() + seconds
            elif op == "unadvertise":
                for channel_id in message.get("channelIds", []):
                    channels.pop(channel_id, None)
            elif op == "status":
                statuses.append(message)
        return server_info, channels, statuses, time.monotonic()
    finally:
        await ws.close()


def parse_rates(items):
    rates = {}
    for item in items:
        topic, sep, hz = item.rpartition("=")
        if not sep or not topic:
            raise SystemExit(f"--min-rate {item!r}: write TOPIC=HZ, e.g. /rtms/slave/cycle=950")
        rates[topic] = float(hz)
    return rates


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--url", default="ws://127.0.0.1:8765/")
    ap.add_argument("--seconds", type=float, default=10.0, help="how long to listen")
    ap.add_argument("--min-rate", action="append", default=[], metavar="TOPIC=HZ",
                    help="fail if TOPIC arrives slower than HZ (repeatable)")
    ap.add_argument("--token", default=None)
    ap.add_argument("--check-every", type=int, default=1, metavar="N",
                    help="check one message in N per channel against its schema (default 1: "
                         "every one); a load generator that must keep up uses more")
    ap.add_argument("--expect-topics", default="", help="comma-separated topics that must be advertised")
    args = ap.parse_args(argv)
    min_rates = parse_rates(args.min_rate)
    expected = [t for t in args.expect_topics.split(",") if t] + list(min_rates)

    try:
        server_info, channels, statuses, now = asyncio.run(listen(args.url, args.seconds, args.token, max(1, args.check_every)))
    except ProtocolError as e:
        print(f"foxglove_client: {e}", file=sys.stderr)
        print(json.dumps({"url": args.url, "ok": False, "problems": [str(e)]}, indent=2))
        return 2

    problems = []
    by_topic = {c.topic: c for c in channels.values()}
    report = {}
    for topic in sorted(by_topic):
        channel = by_topic[topic]
        r = channel.report(now)
        if channel.schema_problem:
            problems.append(f"{topic}: {channel.schema_problem}")
        if channel.failures:
            problems.append(f"{topic}: {channel.failures} of {channel.messages} messages broke the "
                            f"schema {channel.schema_name!r}; first: {channel.first_failures[0]}")
        if topic in min_rates:
            r["min_rate_hz"] = min_rates[topic]
            if r["rate_hz"] < min_rates[topic]:
                problems.append(f"{topic}: {r['rate_hz']} Hz, below the {min_rates[topic]} Hz asked")
        report[topic] = r
    for topic in expected:
        if topic not in by_topic:
            problems.append(f"{topic}: not advertised (advertised: {', '.join(sorted(by_topic)) or 'none'})")

    for p in problems:
        print(f"foxglove_client: {p}", file=sys.stderr)
    print(json.dumps({
        "url": args.url,
        "server": {k: server_info.get(k) for k in ("name", "sessionId")} if server_info else None,
        "seconds": args.seconds,
        "channels": report,
        "statuses": statuses,
        "problems": problems,
        "ok": not problems,
    }, indent=2))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
