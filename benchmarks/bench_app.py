"""Render time of every RobEthiApp screen, served by a real agent process.

    python benchmarks/bench_app.py [--repeat N] [--json]

Two agents start on loopback (as ``robethichor demo`` starts them); Alice's
robot gets persona A's profile and airport status and Bob's robot persona B's,
both the airport context, and Alice's robot negotiates the elevator once, so
every screen has content (the negotiation history has one entry, the
knowledge screen weighs Alice's airport conditions). A client pairs with
Alice's robot through ``GET /pairing`` and the pairing form, then fetches
each screen ``--repeat`` times over HTTP with its session cookie.

Printed per screen: median, p95 and worst time from request to the last byte
(server rendering plus loopback HTTP), the page size, and whether the median
is under the 300 ms target. The figures are wall time on whatever else the
machine is doing; run it on a quiet machine for numbers to compare.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import httpx

from robethichor._resources import data_dir
from robethichor.agent import spawn_pair

SCREENS = ("", "profile", "status", "trip", "knows", "negotiations", "negotiations/live",
           "privacy")
TARGET_MS = 300.0


def _configure(agent, persona: str) -> None:
    base = data_dir("examples") / "replication"
    folder = base / "personas" / persona
    agent.expect(agent.put_file("/profile", folder / "ethic_profiles.ttl"))
    agent.expect(agent.put_file("/status", folder / "user_status_airport.ttl"))
    agent.expect(agent.put_file("/context", base / "airport" / "context.ttl"))


def _paired_client(agent) -> httpx.Client:
    url = agent.expect(agent.http().get("/pairing"))["url"]
    client = httpx.Client(base_url=agent.url, timeout=30)
    code = url.split("code=", 1)[1]
    response = client.post("/app/pair", data={"code": code})
    if response.status_code != 303:
        raise SystemExit(f"pairing failed: {response.status_code}")
    return client


def measure(repeat: int) -> list[dict[str, object]]:
    alice, bob = spawn_pair(("robot-a", "robot-b"), args=["--log-level", "warning"],
                            ready_timeout=60)
    try:
        _configure(alice, "A")
        _configure(bob, "B")
        alice.expect(alice.http().post("/negotiations",
                                       json={"peer": "robot-b", "resource": "elevator"}))
        client = _paired_client(alice)
        rows = []
        for screen in SCREENS:
            path = f"/app/{screen}"
            client.get(path).raise_for_status()  # warm: templates compiled, caches filled
            times, size = [], 0
            for _ in range(repeat):
                began = time.perf_counter()
                response = client.get(path)
                times.append((time.perf_counter() - began) * 1000)
                response.raise_for_status()
                size = len(response.content)
            times.sort()
            rows.append({
                "screen": path,
                "median_ms": round(statistics.median(times), 1),
                "p95_ms": round(times[min(len(times) - 1, int(0.95 * len(times)))], 1),
                "max_ms": round(times[-1], 1),
                "bytes": size,
                "under_target": statistics.median(times) < TARGET_MS,
            })
        client.close()
        return rows
    finally:
        alice.stop()
        bob.stop()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=30)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    rows = measure(max(1, args.repeat))
    if args.json:
        print(json.dumps({"target_ms": TARGET_MS, "screens": rows}))
        return 0
    print(f"{'screen':<24}{'median':>9}{'p95':>9}{'max':>9}{'bytes':>9}  < {TARGET_MS:.0f} ms")
    for row in rows:
        print(f"{row['screen']:<24}{row['median_ms']:>9}{row['p95_ms']:>9}{row['max_ms']:>9}"
              f"{row['bytes']:>9}  {'yes' if row['under_target'] else 'NO'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
