"""Agents' k-party rounds at a resource, through a router: k = 3, 5, 10 at n = 100, p = 100 %.

Prints, in one run on this machine:

* the bilateral figure: two agents negotiate one contention (n = 100,
  p = 100 %: 202 turns, no agreement, the protocol's longest case) over
  their authenticated sessions through the router, as ``POST /negotiations``
  with a peer does;
* for k = 3, 5 and 10 agents at one resource (``robethichor resource``'s
  controller, ``ResourceNode``): **order agreed**, from the moment the first
  robot got the round's roster (the resource fixed it) to the moment the last
  robot got the signed order, p50 and p99 over the rounds; beside it the same
  k-party order computed in memory (``negotiate_multilateral``).

Everything is the product path: every robot is an ordinary ``Agent`` with its
own identity and its own Zenoh client session (``AgentHost``), statements are
Ed25519-signed and checked, every pair negotiates on the MAC'd bilateral
session, every message goes client -> router -> client. The robots are spread
over ``--hosts`` processes (``robethichor fleet``-like hosts started by this
script) so that one interpreter lock does not serialise them all. Orders are
checked against the in-memory order for the roster's arrival order. Under
load a host's robots can reach the resource after its roster window closed;
the resource then rightly makes two rounds of them: both orders are checked,
the round is run again and the line says how many were split.

    python benchmarks/bench_fleet.py [--rounds 20] [--hosts 2]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from _scalability_data import scalability_party

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data" / "replication" / "scalability"
DOMAIN = [DATA / "disposition_activation.json", DATA / "ethical_implications.json"]
RESOURCE = "bench-lift"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def _pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


# -- one host process: agents with the scalability users, driven over stdin ---------------


def host(args: argparse.Namespace) -> int:
    """``--host``: this process hosts ``--names`` and answers commands on stdin, one a line.

    ``join K R``: the first K of its robots join round R at the resource, each
    answer one JSON line; ``bilateral A B COUNT``: A negotiates with B COUNT
    times, the seconds as one JSON line; ``quit``.
    """
    from robethichor.agent import AgentHost, HostedRobot, party_to_json
    from robethichor.negotiation import Party
    from robethichor.ontology import load_domain
    from robethichor.transport import Identity, TrustStore

    keys = Path(args.keys)
    names = args.names.split(",")
    robots = [HostedRobot(name=n, identity=Identity.load(keys / f"{n}.key", name=n),
                          documents=()) for n in names]
    host = AgentHost(robots, domain=load_domain([str(p) for p in DOMAIN]),
                     trust=TrustStore.load(keys / "trust"), connect=[args.connect], timeout=30.0)
    try:
        for name in names:
            user = scalability_party(100, int(name.split("-")[1]), 100)
            party = Party(name, user.graded, user.conditions)
            host.agents[name].set_party_json(party_to_json(party))
        print(json.dumps({"ready": names}), flush=True)
        for line in sys.stdin:
            words = line.split()
            if not words or words[0] == "quit":
                break
            if words[0] == "join":
                count = int(words[1])
                answers: list[dict] = []
                lock = threading.Lock()

                def join(name: str, answers: list[dict] = answers,
                         lock: threading.Lock = lock) -> None:
                    agent = host.agents[name]
                    answer = agent.join(RESOURCE, timeout=60.0, use_for=0.001)
                    record = agent.rounds.record(answer["id"]) if agent.rounds else None
                    if record is not None:
                        agent.rounds.wait(record, lambda r: r.state.value in ("done", "left"),
                                          timeout=60.0)
                        answer = record.to_json(name)
                    with lock:
                        answers.append(answer)

                threads = [threading.Thread(target=join, args=(n,)) for n in names[:count]]
                for thread in threads:
                    thread.start()
                for thread in threads:
                    thread.join()
                print(json.dumps(answers), flush=True)
            elif words[0] == "bilateral":
                agent, peer, count = host.agents[words[1]], words[2], int(words[3])
                seconds = []
                for _ in range(count):
                    began = time.perf_counter()
                    agent.negotiation_manager.negotiate(peer, timeout=30.0)
                    seconds.append(time.perf_counter() - began)
                print(json.dumps(seconds), flush=True)
    finally:
        host.close()
    return 0


# -- the driver ------------------------------------------------------------------------------


class _Host:
    def __init__(self, names: list[str], keys: Path, endpoint: str) -> None:
        self.names = names
        self.process = subprocess.Popen(
            [sys.executable, __file__, "--host", "--names", ",".join(names), "--keys",
             str(keys), "--connect", endpoint], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
        self.ask = self.process.stdin
        self.read()

    def send(self, line: str) -> None:
        assert self.ask is not None
        self.ask.write(line + "\n")
        self.ask.flush()

    def read(self):
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        if not line:
            raise SystemExit(f"a host process ended (exit {self.process.wait()})")
        return json.loads(line)

    def close(self) -> None:
        if self.process.poll() is None:
            self.send("quit")
            try:
                self.process.wait(20)
            except subprocess.TimeoutExpired:
                self.process.kill()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=20)
    parser.add_argument("--hosts", type=int, default=2)
    parser.add_argument("--ks", default="3,5,10", help="the k to measure, comma-separated")
    parser.add_argument("--host", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--names", help=argparse.SUPPRESS)
    parser.add_argument("--keys", help=argparse.SUPPRESS)
    parser.add_argument("--connect", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.host:
        return host(args)
    sys.path.insert(0, str(ROOT))
    from robethichor.fleet import ResourceNode
    from robethichor.negotiation import GrantConfig, negotiate_multilateral
    from robethichor.transport import Identity, TrustStore, new_identity

    names = [f"u-{i}" for i in range(1, 11)]
    parties = {n: scalability_party(100, int(n.split("-")[1]), 100) for n in names}
    keys = Path(tempfile.mkdtemp(prefix="bench-fleet-"))
    (keys / "trust").mkdir()
    for name in [*names, RESOURCE]:
        _, public = new_identity(name, keys)
        shutil.copy(public, keys / "trust" / public.name)
    print(f"python {platform.python_version()}, {os.cpu_count()} cpus, load "
          f"{os.getloadavg()[0]:.2f}; n = 100, p = 100 %, {args.rounds} rounds per k, "
          f"one router on loopback, {args.hosts} host processes")
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    router = subprocess.Popen([sys.executable, "-m", "robethichor", "router", "--listen",
                               endpoint], stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    hosts: list[_Host] = []
    node = None
    try:
        assert router.stdout is not None and "listening" in router.stdout.readline()
        node = ResourceNode(RESOURCE, Identity.load(keys / f"{RESOURCE}.key", name=RESOURCE),
                            TrustStore.load(keys / "trust"), [endpoint],
                            config=GrantConfig(window=0.3, lease=2.0),
                            state=keys / "state.sqlite").start()
        # robot i goes to host i % hosts, so every round spans every host
        hosts = [_Host(names[i::args.hosts], keys, endpoint) for i in range(args.hosts)]
        first, second = hosts[0].names[0], hosts[-1].names[0]
        hosts[0].send(f"bilateral {first} {second} {max(10, args.rounds)}")
        bilateral = hosts[0].read()[3:]  # the first sessions warm up
        print(f"bilateral, two agents through the router (202 turns): p50 "
              f"{statistics.median(bilateral) * 1e3:.1f} ms, p99 "
              f"{_pct(bilateral, 0.99) * 1e3:.1f} ms")
        print(f"{'k':>3} {'pairs':>5} {'in memory':>10} {'agreed p50':>11} {'agreed p99':>11}")
        for k in [int(k) for k in args.ks.split(",") if k]:
            members = [n for i, n in enumerate(names) if i < k]
            memory = []
            for _ in range(5):
                began = time.perf_counter()
                negotiate_multilateral([parties[n] for n in members], starters="first")
                memory.append(time.perf_counter() - began)
            subset = {n: parties[n] for n in members}
            agreed: list[float] = []
            split = 0
            while len(agreed) < args.rounds:
                try:
                    seconds = _round_subset(hosts, subset)
                except SystemExit:
                    controller = node.controller
                    print(f"the resource: dropped {node.dropped}, "
                          f"{controller.dropped if controller else None}; last grants "
                          f"{node.grants[-12:]}", file=sys.stderr)
                    raise
                if seconds is None:
                    split += 1
                    if split > args.rounds:
                        raise SystemExit(f"k = {k}: {split} rounds split by the window")
                    continue
                agreed.append(seconds)
            note = f"  ({split} split by the window, run again)" if split else ""
            print(f"{k:>3} {k * (k - 1) // 2:>5} {statistics.median(memory) * 1e3:>8.1f}ms"
                  f" {statistics.median(agreed) * 1e3:>9.1f}ms {_pct(agreed, 0.99) * 1e3:>9.1f}ms"
                  f"{note}")
    finally:
        for h in hosts:
            h.close()
        if node is not None:
            node.close()
        router.terminate()
        router.wait(10)
        shutil.rmtree(keys, ignore_errors=True)
    return 0


def _round_subset(hosts: list[_Host], subset: dict) -> float | None:
    """One round of exactly the robots in ``subset`` (each host brings its own of them).

    The seconds from the first roster to the last robot's order, or ``None`` when
    the robots' requests did not all reach the resource within its window: the
    resource then rightly made more than one round of them (seen under load, when
    a host's threads start late). Every round's order is checked either way.
    """
    from robethichor.negotiation import Party, negotiate_multilateral

    counts = [sum(1 for n in h.names if n in subset) for h in hosts]
    for h, c in zip(hosts, counts, strict=True):
        if c:
            h.send(f"join {c}")
    answers = [a for h, c in zip(hosts, counts, strict=True) if c for a in h.read()]
    k = len(subset)
    if len(answers) != k or any(a["state"] != "done" for a in answers):
        unserved = [{key: a.get(key) for key in ("state", "error", "round", "roster",
                                                  "order", "timing", "holds")}
                    for a in answers if a["state"] != "done"]
        raise SystemExit(f"k = {k}: not every robot was served: {unserved}; rounds of the "
                         f"others: {sorted({a['round'] for a in answers if a['state'] == 'done'})}")
    rounds: dict[str, list[dict]] = {}
    for answer in answers:
        rounds.setdefault(answer["round"], []).append(answer)
    for members in rounds.values():
        roster = members[0]["roster"]
        expected = negotiate_multilateral(
            [Party(m["name"], subset[m["name"]].graded, subset[m["name"]].conditions)
             for m in roster], arrivals=[m["arrival"] for m in roster], starters="first").order
        orders = {tuple(a["order"]) for a in members}
        if orders != {tuple(expected)} or {a["name"] for a in roster} != {
                m["order"][m["place"] - 1] for m in members}:
            raise SystemExit(f"k = {k}: orders {orders} != in memory {expected}")
    if len(rounds) > 1:
        return None
    start = min(a["timing"]["roster"] for a in answers)
    return max(a["timing"]["ordered"] for a in answers) - start


if __name__ == "__main__":
    raise SystemExit(main())
