"""k-party rounds over Zenoh through a router: k = 3, 5, 10 at n = 100, p = 100 %.

Prints, in one run on this machine:

* Zenoh's own one-way latency through the router (ping-pong between two
  client sessions, round trip / 2);
* the bilateral figure (k = 2) through the same path;
* k = 3, 5 and 10 robots at one resource: time from the round's start to the
  last robot's agreed order, and to the last robot served (hold 0); beside,
  the same k-party negotiation in memory. Frames are Ed25519-signed end to
  end; k = 10 runs once more unsigned to show what the signatures cost.

Every robot has its own Zenoh client session, all in this process, all
connected to one ``robethichor router`` subprocess on loopback; every message
goes client -> router -> client. The users are the replication package's
scalability users at n = 100, p = 100 % (every pair ends without agreement
after 202 turns, so each pair is the protocol's longest case). Orders are
checked against the in-memory order.

    python benchmarks/bench_multilateral.py [--rounds 10]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import zenoh

from robethichor import GradedSet, StatusCondition
from robethichor.fleet import FleetHost, RobotSpec, client_config, fleet_identities
from robethichor.negotiation import Party, negotiate, negotiate_multilateral

DATA = Path(__file__).resolve().parent.parent / "tests" / "data" / "replication" / "scalability"
IRI = "https://w3id.org/robethichor/scalability#"


def _user(n: int, user: int, percent: int) -> Party:
    activation = json.loads((DATA / "disposition_activation.json").read_text())
    grades = json.loads((DATA / str(n) / "profiles" / f"ethic_profiles_{n}-{user}.json")
                        .read_text())["sim"]
    status = json.loads((DATA / str(n) / "statuses" / str(percent)
                         / f"user_status_{n}_{percent}-{user}.json").read_text())
    weights = {IRI + c: sum(grades.get(d, 0) for d in ds) for c, ds in activation.items()}
    conditions = [StatusCondition(IRI + c, i) for i, (c, v) in enumerate(status.items(), 1) if v]
    return Party(f"u{user}", GradedSet(weights), conditions)


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def _pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def _pingpong(endpoint: str, count: int) -> list[float]:
    a = zenoh.open(client_config([endpoint]))
    b = zenoh.open(client_config([endpoint]))
    got = threading.Event()
    samples: list[float] = []
    try:
        echo = b.declare_publisher("bench/pong", express=True)
        b.declare_subscriber("bench/ping", lambda s: echo.put(b"y"))
        a.declare_subscriber("bench/pong", lambda s: got.set())
        ping = a.declare_publisher("bench/ping", express=True)
        time.sleep(0.3)
        for i in range(count + 20):
            got.clear()
            began = time.perf_counter()
            ping.put(b"x" * 64)
            if not got.wait(2.0):
                raise RuntimeError("no pong through the router")
            if i >= 20:
                samples.append((time.perf_counter() - began) / 2)
    finally:
        a.close()
        b.close()
    return samples


def _rounds(parties: list[Party], k: int, rounds: int, endpoint: str,
            signed: bool = True) -> dict[str, list[float]]:
    agreed, served = [], []
    for r in range(rounds):
        group = parties[:k]
        names = [f"k{k}-r{r}-{p.name}" for p in group]
        roster = {name: float(i) for i, name in enumerate(names)}
        renamed = [Party(name, p.graded, p.conditions) for name, p in zip(names, group,
                                                                          strict=True)]
        expected = negotiate_multilateral(renamed, arrivals=list(roster.values()),
                                          starters="first").order
        signers = fleet_identities(names)
        specs = [RobotSpec(name, p, f"bench-{k}", f"round-{r}", roster, hold=0.0,
                           signer=signers[name] if signed else None)
                 for name, p in zip(names, renamed, strict=True)]
        host = FleetHost(specs, [endpoint])
        try:
            results = host.run(timeout=120)
        finally:
            host.close()
        start = min(x["started"] for x in results)
        views = {tuple(x["view"]) for x in results}
        if views != {expected} or not all(x["served"] for x in results):
            raise SystemExit(f"k = {k}, round {r}: views {views} != in-memory {expected}")
        agreed.append(max(x["view_at"] for x in results) - start)
        served.append(max(x["exited"] for x in results) - start)
    return {"agreed": agreed, "served": served}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--pings", type=int, default=300)
    args = parser.parse_args()
    parties = [_user(100, i, 100) for i in range(1, 11)]
    load = os.getloadavg()[0]
    print(f"python {platform.python_version()}, {os.cpu_count()} cpus, load {load:.2f}; "
          f"n = 100, p = 100 %, {args.rounds} rounds per k, one router on loopback")
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    router = subprocess.Popen([sys.executable, "-m", "robethichor", "router", "--listen",
                               endpoint], stdout=subprocess.PIPE, text=True)
    try:
        assert router.stdout is not None and "listening" in router.stdout.readline()
        one_way = _pingpong(endpoint, args.pings)
        print(f"zenoh one-way through the router: median {statistics.median(one_way) * 1e3:.3f}"
              f" ms, p99 {_pct(one_way, 0.99) * 1e3:.3f} ms")
        bilateral = []
        for _ in range(50):
            t0 = time.perf_counter()
            negotiate(parties[0], parties[1], starter=1)
            bilateral.append(time.perf_counter() - t0)
        print(f"bilateral in memory (202 turns): median {statistics.median(bilateral) * 1e3:.3f}"
              " ms")
        print(f"{'k':>3} {'pairs':>5} {'memory ms':>10} {'agreed p50':>11} {'agreed p99':>11}"
              f" {'served p50':>11} {'served p99':>11}")
        for k, signed in ((2, True), (3, True), (5, True), (10, True), (10, False)):
            memory = []
            for _ in range(5):
                t0 = time.perf_counter()
                negotiate_multilateral(parties[:k], starters="first")
                memory.append(time.perf_counter() - t0)
            figures = _rounds(parties, k, args.rounds, endpoint, signed)
            mark = "" if signed else "*"
            print(f"{k:>3}{mark} {k * (k - 1) // 2:>4} {statistics.median(memory) * 1e3:>10.2f}"
                  f" {statistics.median(figures['agreed']) * 1e3:>9.1f}ms"
                  f" {_pct(figures['agreed'], 0.99) * 1e3:>9.1f}ms"
                  f" {statistics.median(figures['served']) * 1e3:>9.1f}ms"
                  f" {_pct(figures['served'], 0.99) * 1e3:>9.1f}ms")
        print("* unsigned (insecure) frames, for the cost of the Ed25519 signatures")
    finally:
        router.terminate()
        router.wait(10)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
