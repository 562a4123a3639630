"""Per-negotiation latency over Zenoh between two processes, beside Zenoh's own latency.

    python benchmarks/bench_zenoh.py [--repeat N] [--pings N] [--insecure] [--low-latency] [--json]

A responder process (``python benchmarks/_bench_peer.py``) listens
on a free loopback port; this process connects, and for each scenario runs one
``ZenohTransport.negotiate`` (handshake, every turn, the end), timed from the
call to its return. Scenarios:

* ``EQ1 airport`` / ``EQ1 hospital``: the paper's ten personas, all 45 pairs,
  each ``--repeat`` times (the handshake draws the starter);
* ``n=100 p=100%``: the scalability users at n = 100 with every condition true
  (no agreement after 2n + 2 = 202 turns), all 100 ordered pairs;
* ``EQ1 airport, flood``: the airport pairs again while a third Zenoh peer
  without keys floods the responder with HELLOs from made-up names as fast as
  it can (the rate is printed).

Sessions are authenticated, as agents run them (throwaway identities that
trust each other; ``--insecure`` measures the unauthenticated protocol for
comparison). ``--low-latency`` runs every Zenoh session of the benchmark (both
agents, the pinger, the flooder) in Zenoh's low-latency unicast mode without
QoS (``LOW_LATENCY`` below): the put is written to the link by the calling
thread instead of being handed to Zenoh's transmit thread, which saves one
thread wake-up per message. Both ends of a link must agree on it, so it is an
operator's choice (an agent's ``zenoh_config`` file can set the same two keys),
not the default. The authentication's own cost is measured apart, in this process:
an Ed25519 signature and its check on a HELLO, an X25519 exchange with HKDF,
and an HMAC-SHA256 tag and its check on a typical turn (its binary body, the
names absorbed into the keyed state once per session, as the session does);
per message that is one MAC and one check, per handshake two signatures, two
checks and one exchange on each side.

Graded sets come from the test data through ``robethichor.ontology`` (the
paper's JSON, SHACL and SPARQL), derived before the clock starts, as a robot
does at a context change; the responder gets them as JSON. Every result is
checked against the in-memory ``negotiate()`` with the starter the handshake
drew (outcome and rounds).

Printed per scenario: median and p99 latency; the one-way hops on the
critical path (3 handshake messages, the turns, the accept) and latency per
hop; the CPU time this (initiator) process spent per negotiation, all threads
(a figure that other load on the machine disturbs less than wall time); and,
measured in the same run between the same two processes, Zenoh's own one-way
latency (ping-pong round trip / 2, ``--pings`` samples right after each
negotiation, so that both figures of the ratio see the same machine load) and
the ratio of the two. The paper
measured 6.25 s for n = 100, p = 100 % off-robot; the targets here are a
median under 50 ms and at most 2.5 x Zenoh's one-way latency per hop.

Where a hop goes beyond Zenoh's one-way latency (traced in both processes on
the shared 2-vCPU development machine, whose speed varies by run: Zenoh's
one-way latency is 0.07-0.09 ms in its fast phases, 0.14-0.17 ms in its slow
ones, and this benchmark's median follows it, about 38 ms and 58 ms): the
Python callback before the reply's put (payload and key, the lock, then
``Multiplexer.receive``: MAC check, turn decode, the engine, encode and MAC of
the reply, bookkeeping) takes 50-80 us of a cold-cache thread, against 15-20
us when the same code runs warm in a loop; the put itself 15-20 us of CPU,
but 30-85 us of wall time, and longer the longer the callback ran before it
(most likely the wake-up of an idle vCPU: the same put in a bare Zenoh ping-pong
takes 20 us, 55 us after 40 us of Python work). The HMAC tag and check are
1.5-3 us of it. The thread wake-ups of a hop (Zenoh's transmit task, its
receive task, zenoh-python's callback thread) are Zenoh's own and happen in
its ping-pong too; ``--low-latency`` removes the first.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from itertools import combinations
from pathlib import Path
from typing import Any

import zenoh
from _bench_peer import PING, PONG, party_to_json

from robethichor.negotiation import Party, negotiate
from robethichor.transport import ZenohTransport

DATA = Path(__file__).resolve().parent.parent / "tests" / "data" / "replication"
ARRIVAL_ME, ARRIVAL_PEER = 1.0, 2.0
#: Zenoh's low-latency unicast transport (no transmit pipeline; it requires QoS off).
LOW_LATENCY = {"transport/unicast/lowlatency": True, "transport/unicast/qos/enabled": False}


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _eq1() -> dict[str, dict[str, Party]]:
    from robethichor.experiments import find_simulation
    from robethichor.experiments._replicate import _context_parties
    from robethichor.ontology import load_domain, load_profiles

    layout = find_simulation(DATA / "simulation")
    domain = load_domain(list(layout.domain) if layout.domain is not None else None)
    profiles = dict(zip(layout.persona_names(),
                        load_profiles([p.profile for p in layout.personas], domain=domain),
                        strict=True))
    return {name: _context_parties(layout, name, domain, profiles)[0]
            for name in sorted(layout.contexts)}


def _scalability(n: int, p: int) -> dict[int, Party]:
    from robethichor.experiments import find_scalability
    from robethichor.ontology import (
        Situation,
        load_context,
        load_domain,
        load_profiles,
        load_statuses,
    )

    layout = find_scalability(DATA / "scalability", dispositions=[n], percents=[p])
    (config,) = layout.configs
    domain = load_domain(list(layout.domain) if layout.domain is not None else None)
    context = load_context(layout.context, domain=domain)
    users = sorted(config.users)
    profiles = load_profiles([config.profiles[i] for i in users], domain=domain)
    statuses = load_statuses([config.statuses[i] for i in users], domain=domain)
    parties = {}
    for i, profile, status in zip(users, profiles, statuses, strict=True):
        situation = Situation(domain, profile=profile, status=status, context=context)
        parties[i] = Party(str(i), situation.graded_set(), situation.conditions)
    return parties


def _json_party(root: Path, name: str, profile: Path, status: Path, context: str,
                prefix: str) -> Party:
    """The fallback when the ontology path is unavailable: the paper's JSON, read directly.

    Same semantics (every activation counts, all tasks implicate positively,
    N/A weighs 0, declared order), without RDF.
    """
    from robethichor._model import GradedSet, StatusCondition

    activation = json.loads((root / "disposition_activation.json").read_text())
    implied = {d for ds in json.loads((root / "ethical_implications.json").read_text()).values()
               for d in ds}
    grades = json.loads(profile.read_text())[context]
    weights = {prefix + key: sum(grades.get(d, 0) for d in ds if d in implied)
               for key, ds in activation.items()}
    true = [key for key, value in json.loads(status.read_text()).items() if value]
    return Party(name, GradedSet(weights),
                 tuple(StatusCondition(prefix + k, i) for i, k in enumerate(true, 1)))


def _eq1_json() -> dict[str, dict[str, Party]]:
    root = DATA / "simulation"
    out: dict[str, dict[str, Party]] = {}
    for context in ("airport", "hospital"):
        out[context] = {
            folder.name: _json_party(root, folder.name, folder / "ethic_profiles.json",
                                     folder / f"user_status_{context}.json", context,
                                     "https://w3id.org/robethichor/paper#")
            for folder in sorted((root / "personas").iterdir())
        }
    return out


def _scalability_json(n: int, p: int) -> dict[int, Party]:
    root = DATA / "scalability"
    parties = {}
    for i in range(1, 11):
        parties[i] = _json_party(
            root, str(i), root / str(n) / "profiles" / f"ethic_profiles_{n}-{i}.json",
            root / str(n) / "statuses" / str(p) / f"user_status_{n}_{p}-{i}.json", "sim",
            "https://w3id.org/robethichor/scalability#",
        )
    return parties


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    index = min(len(ordered) - 1, max(0, round(q * (len(ordered) - 1))))
    return ordered[index]


class _Pinger:
    """Zenoh's own one-way latency (round trip / 2) between this process and the peer.

    Sampled between negotiations, not in one burst after them: on a shared
    machine the load changes by the second, and a ratio is only fair when both
    of its figures were taken under the same load.
    """

    def __init__(self, z: zenoh.Session) -> None:
        self._got = threading.Event()
        self._sub = z.declare_subscriber(PONG, lambda s: self._got.set())
        self._pub = z.declare_publisher(PING, priority=zenoh.Priority.INTERACTIVE_HIGH,
                                        express=True)
        self.sample(20)  # warm-up

    def sample(self, count: int) -> list[float]:
        samples = []
        for _ in range(count):
            self._got.clear()
            began = time.perf_counter()
            self._pub.put(b"x" * 64)
            if not self._got.wait(2.0):
                raise RuntimeError("no pong from the responder")
            samples.append((time.perf_counter() - began) / 2)
        return samples

    def close(self) -> None:
        self._pub.undeclare()
        self._sub.undeclare()


def _auth_costs(samples: int = 2000) -> dict[str, float]:
    """Microseconds per primitive, median of ``samples`` timed calls each."""
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

    from robethichor.transport import WireKind
    from robethichor.transport._auth import (
        MacKey,
        derive_keys,
        ephemeral_key,
        ephemeral_public,
    )
    from robethichor.transport._wire import encode_turn, turn_prefix

    body = json.dumps({"v": 1, "s": "0" * 32, "f": "bench-me", "t": "bench-peer", "n": 0,
                       "k": "hello", "p": {"a": 1.0, "c": "00" * 32, "T": [], "q": "",
                                           "w": 0.0, "e": "11" * 32}}).encode()
    # A typical turn as the session MACs it: the binary body, the names absorbed once.
    turn = encode_turn(17, WireKind.OFFER, 17, ("https://w3id.org/robethichor/s#c17",))
    key = Ed25519PrivateKey.generate()
    public = key.public_key()
    signature = key.sign(body)
    tag_key = MacKey(os.urandom(32), turn_prefix("0" * 32, "bench-me", "bench-peer"))
    tag = tag_key.tag(turn)
    mine, theirs = ephemeral_key(), ephemeral_public(ephemeral_key())

    def timed(call: Any) -> float:
        values = []
        for _ in range(samples):
            began = time.perf_counter()
            call()
            values.append(time.perf_counter() - began)
        return statistics.median(values) * 1e6

    return {
        "sign_us": timed(lambda: key.sign(body)),
        "verify_us": timed(lambda: public.verify(signature, body)),
        "x25519_hkdf_us": timed(lambda: derive_keys(mine, theirs, b"t" * 32)),
        "mac_us": timed(lambda: tag_key.tag(turn)),
        "mac_check_us": timed(lambda: tag_key.check(turn, tag)),
    }


def _identities(folder: Path) -> dict[str, Path]:
    from robethichor.transport import new_identity

    trust = folder / "trust"
    trust.mkdir()
    keys = {}
    for name in ("bench-me", "bench-peer"):
        key, public = new_identity(name, folder / name)
        (trust / public.name).write_bytes(public.read_bytes())
        keys[name] = key
    keys["trust"] = trust
    return keys


def _arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2, help="runs per EQ1 pair")
    parser.add_argument("--pings", type=int, default=5,
                        help="Zenoh ping-pongs after each negotiation")
    parser.add_argument("--insecure", action="store_true",
                        help="unauthenticated sessions (for comparison)")
    parser.add_argument("--low-latency", action="store_true",
                        help="Zenoh's low-latency unicast mode on every session (see above)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    return parser.parse_args()


def _scenarios(eq1: dict[str, dict[str, Party]], big: dict[int, Party], repeat: int,
               ) -> tuple[list[tuple[str, Party, Party]], list[tuple[str, Party, Party]]]:
    """Every run (warm-up, EQ1 pairs, the n = 100 pairs), and the flooded airport pairs."""
    runs: list[tuple[str, Party, Party]] = []
    warm_x, warm_y = next(iter(eq1.values()))["A"], next(iter(eq1.values()))["B"]
    runs += [("warm-up", warm_x, warm_y)] * 10
    for context, parties in eq1.items():
        for x, y in combinations(sorted(parties), 2):
            runs += [(f"EQ1 {context}", parties[x], parties[y])] * repeat
    for i in sorted(big):
        for j in sorted(big):
            runs.append(("n=100 p=100%", big[i], big[j]))
    # The same airport pairs again while a third peer floods the responder with
    # HELLOs from made-up names (the attack that used to raise latency to ~1 s).
    airport = eq1.get("airport") or next(iter(eq1.values()))
    flooded = [("EQ1 airport, flood", airport[x], airport[y])
               for x, y in combinations(sorted(airport), 2)]
    return runs + flooded, flooded


def _against_peer(args: argparse.Namespace, runs: list[tuple[str, Party, Party]],
                  flooded: list[tuple[str, Party, Party]]) -> tuple[dict[str, list], float]:
    """Run every scenario against a responder process; the figures and the flood's rate."""
    from robethichor.transport import Identity, TrustStore

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "scenarios.json"
        spec.write_text(json.dumps({"scenarios": [
            {"party": party_to_json(y), "arrival": ARRIVAL_PEER} for _, _, y in runs
        ]}))
        if args.insecure:
            security = ["--insecure"]
            identity = trust = None
        else:
            keys = _identities(Path(tmp))
            security = ["--identity", str(keys["bench-peer"]), "--trust", str(keys["trust"])]
            identity = Identity.load(keys["bench-me"], name="bench-me")
            trust = TrustStore.load(keys["trust"])
        options = LOW_LATENCY if args.low_latency else {}
        security += [f"--zenoh-option={k}={json.dumps(v)}" for k, v in options.items()]
        child = subprocess.Popen(
            [sys.executable, str(Path(__file__).with_name("_bench_peer.py")),
             "--name", "bench-peer", "--listen", endpoint, "--scenarios", str(spec), *security],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        try:
            assert child.stdout is not None
            if child.stdout.readline().strip() != "ready":
                raise RuntimeError("the responder did not start")
            transport = ZenohTransport.open(name="bench-me", connect=[endpoint],
                                            identity=identity, trust=trust,
                                            insecure=args.insecure,
                                            zenoh_options=options or None)
            try:
                return _measure_all(transport, runs, flooded, endpoint, options, args.pings)
            finally:
                transport.close()
        finally:
            if child.stdin is not None:
                child.stdin.close()
            try:
                child.wait(timeout=10)
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()


def _measure_all(transport: ZenohTransport, runs: list[tuple[str, Party, Party]],
                 flooded: list[tuple[str, Party, Party]], endpoint: str,
                 options: dict[str, Any], pings: int) -> tuple[dict[str, list], float]:
    if not transport.wait_for_peer("bench-peer", timeout=10.0):
        raise RuntimeError("the responder is not reachable")
    pinger = _Pinger(transport._z)
    try:
        figures = _measure(transport, runs[:-len(flooded)], pinger, pings)
        flood = _Flood(endpoint, options)
        try:
            figures.update(_measure(transport, flooded, pinger, pings))
        finally:
            flood_rate = flood.stop()
    finally:
        pinger.close()
    return figures, flood_rate


def _report(args: argparse.Namespace, figures: dict[str, list], flood_rate: float,
            loaded: float, source: str) -> dict[str, Any]:
    # Zenoh's latency beside each scenario, and over the whole run (the flood's
    # pings excepted: they measure a loaded peer, not Zenoh).
    pings = [p for name, rows in figures.items() if "flood" not in name
             for r in rows for p in r["pings"]]
    one_way = statistics.median(pings)
    costs = _auth_costs()
    report: dict[str, Any] = {
        "setup_seconds": round(loaded, 2),
        "graded_sets_from": source,
        "authenticated": not args.insecure,
        "zenoh_low_latency": args.low_latency,
        "flood": {"hellos_per_second": round(flood_rate)},
        "auth_cost_us": {
            **costs,
            "per_message": costs["mac_us"] + costs["mac_check_us"],
            "per_handshake_per_side": 2 * costs["sign_us"] + 2 * costs["verify_us"]
            + costs["x25519_hkdf_us"],
        },
        "zenoh_one_way_ms": {"median": one_way * 1000, "p99": _percentile(pings, 0.99) * 1000,
                             "samples": len(pings)},
        "scenarios": {},
    }
    for name, rows in figures.items():
        latencies = [r["seconds"] for r in rows]
        per_hop = [r["seconds"] / r["hops"] for r in rows]
        beside = statistics.median(p for r in rows for p in r["pings"])
        report["scenarios"][name] = {
            "runs": len(rows),
            "median_ms": statistics.median(latencies) * 1000,
            "p99_ms": _percentile(latencies, 0.99) * 1000,
            "max_ms": max(latencies) * 1000,
            "median_rounds": statistics.median(r["rounds"] for r in rows),
            "median_hops": statistics.median(r["hops"] for r in rows),
            "per_hop_median_ms": statistics.median(per_hop) * 1000,
            "zenoh_one_way_beside_ms": beside * 1000,
            "per_hop_over_zenoh": statistics.median(per_hop) / beside,
            "initiator_cpu_median_ms": statistics.median(r["cpu"] for r in rows) * 1000,
            "mismatches": sum(not r["matches"] for r in rows),
        }
    return report


def _print_report(report: dict[str, Any], args: argparse.Namespace) -> None:
    source, loaded = report["graded_sets_from"], report["setup_seconds"]
    print(f"graded sets from {source} in {loaded:.1f} s; "
          f"responder in a separate process on loopback; sessions "
          f"{'NOT authenticated (--insecure)' if args.insecure else 'authenticated'}; Zenoh "
          f"{'low-latency unicast, no QoS (--low-latency)' if args.low_latency else 'defaults'}")
    cost = report["auth_cost_us"]
    print(f"authentication cost (this process, median): Ed25519 sign {cost['sign_us']:.1f} us, "
          f"verify {cost['verify_us']:.1f} us, X25519+HKDF {cost['x25519_hkdf_us']:.1f} us, "
          f"HMAC tag {cost['mac_us']:.2f} us, check {cost['mac_check_us']:.2f} us")
    print(f"  per message {cost['per_message']:.2f} us (tag + check); per handshake and side "
          f"{cost['per_handshake_per_side']:.0f} us (2 signatures, 2 checks, 1 exchange)")
    print(f"flood during 'EQ1 airport, flood': {report['flood']['hellos_per_second']} HELLOs/s "
          "from made-up names at the responder")
    zenoh_ms = report["zenoh_one_way_ms"]
    print(f"Zenoh one-way latency (ping-pong / 2, {zenoh_ms['samples']} samples taken between "
          f"the negotiations): median {zenoh_ms['median']:.3f} ms, "
          f"p99 {zenoh_ms['p99']:.3f} ms")
    print(f"{'scenario':16} {'runs':>5} {'median ms':>9} {'p99 ms':>8} {'max ms':>8} "
          f"{'rounds':>6} {'hops':>5} {'ms/hop':>7} {'zenoh ms':>8} {'hop/zenoh':>9} "
          f"{'cpu ms':>6} {'mismatch':>8}")
    for name, s in report["scenarios"].items():
        print(f"{name:16} {s['runs']:5d} {s['median_ms']:9.2f} {s['p99_ms']:8.2f} "
              f"{s['max_ms']:8.2f} {s['median_rounds']:6.0f} {s['median_hops']:5.0f} "
              f"{s['per_hop_median_ms']:7.3f} {s['zenoh_one_way_beside_ms']:8.3f} "
              f"{s['per_hop_over_zenoh']:9.2f} "
              f"{s['initiator_cpu_median_ms']:6.2f} {s['mismatches']:8d}")
    big_run = report["scenarios"].get("n=100 p=100%", {})
    if big_run:
        print(f"n=100 p=100%: median {big_run['median_ms']:.1f} ms (target <= 50 ms; the paper: "
              f"6250 ms); per hop {big_run['per_hop_over_zenoh']:.2f} x Zenoh one-way "
              f"(target <= 2.5)")


def main() -> int:
    args = _arguments()
    began = time.perf_counter()
    try:
        eq1, big = _eq1(), _scalability(100, 100)
        source = "robethichor.ontology (SHACL, SPARQL)"
    except Exception as error:  # the ontology path is optional for this benchmark
        eq1, big = _eq1_json(), _scalability_json(100, 100)
        source = f"local JSON reader (ontology path failed: {type(error).__name__})"
    loaded = time.perf_counter() - began
    runs, flooded = _scenarios(eq1, big, args.repeat)
    figures, flood_rate = _against_peer(args, runs, flooded)
    report = _report(args, figures, flood_rate, loaded, source)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print_report(report, args)
    return 0 if all(s["mismatches"] == 0 for s in report["scenarios"].values()) else 1


class _Flood:
    """A third Zenoh peer, without keys, publishing HELLOs from made-up names nonstop."""

    def __init__(self, endpoint: str, options: dict[str, Any]) -> None:
        from robethichor.transport import zenoh_config

        self._z = zenoh.open(zenoh_config(connect=[endpoint], zenoh_options=options or None))
        self._stop = threading.Event()
        self._sent = 0
        self._began = time.perf_counter()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        key = "robethichor/agents/bench-peer/hello"
        while not self._stop.is_set():
            i = self._sent
            body = json.dumps({"v": 1, "s": f"flood{i}", "f": f"ghost-{i}", "t": "bench-peer",
                               "n": 0, "k": "hello", "p": {"a": -1e18, "c": "22" * 32,
                                                            "T": [], "q": "", "w": 0.0}})
            self._z.put(key, b"S" + os.urandom(64) + body.encode(),
                        congestion_control=zenoh.CongestionControl.BLOCK)
            self._sent += 1

    def stop(self) -> float:
        """Stop; the rate it kept up, HELLOs per second."""
        self._stop.set()
        self._thread.join(10)
        rate = self._sent / (time.perf_counter() - self._began)
        self._z.close()
        return rate


def _measure(transport: ZenohTransport, runs: list[tuple[str, Party, Party]],
             pinger: _Pinger, pings: int) -> dict[str, list]:
    figures: dict[str, list[dict[str, Any]]] = {}
    for name, x, y in runs:
        began, cpu = time.perf_counter(), time.process_time()
        result = transport.negotiate("bench-peer", party=x, arrival_time=ARRIVAL_ME, timeout=10.0)
        seconds, cpu = time.perf_counter() - began, time.process_time() - cpu
        if result.starter_is_me is None:
            raise RuntimeError(f"{name}: the handshake did not complete ({result.reason})")
        reference = negotiate(x, y, starter=1 if result.starter_is_me else 2)
        matches = (result.outcome is reference.outcomes[0]
                   and result.rounds == reference.rounds)
        # Critical path: HELLO, HELLO, REVEAL (carrying the first offer when we
        # start), the turns, and the accept when there is one.
        hops = 2 + reference.rounds + (0 if result.starter_is_me else 1) + (
            1 if reference.winner is not None else 0)
        beside = pinger.sample(pings)  # Zenoh alone, under the same load, right after
        if name != "warm-up":
            figures.setdefault(name, []).append(
                {"seconds": seconds, "cpu": cpu, "rounds": result.rounds, "hops": hops,
                 "matches": matches, "pings": beside}
            )
    return figures


if __name__ == "__main__":
    raise SystemExit(main())
