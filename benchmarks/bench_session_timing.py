"""How long the session layer takes over real Zenoh on loopback, in one process.

    python benchmarks/bench_session_timing.py [--runs N]

The wall-clock bounds that used to sit in tests/transport/test_zenoh_transport.py live
here, printed as figures beside the bound the test used to assert (timing
depends on the machine's load; tests check only what happened):

* ``negotiation``: one authenticated negotiation, two parties with four
  disclosable conditions each that weigh nothing (no agreement after 10
  rounds, the shape of the paper's airport A vs B), timed from ``negotiate``
  to its return, ``--runs`` times back to back (bounds: the first under 3 s,
  the median under 0.1 s: no HELLO waits for a retransmission);
* ``nobody answers``: ``negotiate`` with a peer that does not exist and a
  1 s timeout (bound: back within 2.5 s, with WAIT).

Two ``ZenohTransport``\\ s in this process, one listening on a kernel-chosen
free port on 127.0.0.1, the other connecting to it; throwaway identities that
trust each other. Not measured here: how soon a lost peer is noticed and the
HELLO retransmission period (they need a raw Zenoh peer; see the tests) and
latency between two processes (benchmarks/bench_zenoh.py).
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import time

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from robethichor import GradedSet, StatusCondition
from robethichor.negotiation import Decision, Party
from robethichor.transport import Answer, Identity, SessionConfig, TrustStore, ZenohTransport


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _party(name: str) -> Party:
    terms = [f"urn:bench:{name}{i}" for i in range(4)]
    return Party(name, GradedSet(dict.fromkeys(terms, 0)),
                 [StatusCondition(t, i) for i, t in enumerate(terms, 1)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=100)
    args = parser.parse_args()
    keys = {name: Ed25519PrivateKey.generate() for name in ("alice", "bob")}
    trust = TrustStore({name: [key.public_key()] for name, key in keys.items()})
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    alice = ZenohTransport.open(
        name="alice", listen=[endpoint],
        config=SessionConfig(turn_timeout=3.0, overall_timeout=8.0, retransmit=0.2),
        identity=Identity("alice", keys["alice"]), trust=trust)
    bob = None
    try:
        bob = ZenohTransport.open(name="bob", connect=[endpoint],
                                  identity=Identity("bob", keys["bob"]), trust=trust)
        if not (alice.wait_for_peer("bob", timeout=5.0) and bob.wait_for_peer("alice",
                                                                             timeout=5.0)):
            raise SystemExit("the two transports did not see each other within 5 s")
        mine, theirs = _party("a"), _party("b")
        bob.serve(lambda peer, tasks: Answer(theirs, None, 2.0))
        times = []
        for _ in range(args.runs):
            began = time.monotonic()
            result = alice.negotiate("bob", party=mine, arrival_time=1.0, timeout=8.0)
            times.append(time.monotonic() - began)
            if result.rounds != 10:
                raise SystemExit(f"expected 10 rounds, got {result.rounds} ({result.reason})")
        began = time.monotonic()
        lone = alice.negotiate("nobody", party=mine, arrival_time=0.0, timeout=1.0)
        nobody = time.monotonic() - began
        if lone.decision is not Decision.WAIT:
            raise SystemExit(f"nobody answered, yet the decision was {lone.decision}")
    finally:
        if bob is not None:
            bob.close()
        alice.close()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    ordered = sorted(times)
    print(f"{os.cpu_count()} cpus, load {load:.2f}, {args.runs} negotiations")
    print(f"{'case':<16} {'figure':>12}  former test bound")
    print(f"{'negotiation':<16} {times[0] * 1000:>9.1f} ms  first < 3000 ms")
    print(f"{'negotiation':<16} {statistics.median(times) * 1000:>9.1f} ms  median < 100 ms")
    print(f"{'negotiation':<16} {ordered[int(0.95 * (len(ordered) - 1))] * 1000:>9.1f} ms  "
          "p95 (no bound)")
    print(f"{'nobody answers':<16} {nobody * 1000:>9.1f} ms  < 2500 ms with a 1 s timeout")


if __name__ == "__main__":
    main()
