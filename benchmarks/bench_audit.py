"""What the records cost: time per negotiation with and without them, and the file's size.

    python benchmarks/bench_audit.py [--repeat N] [--agreement N]

Two pairs of real agents (``robethichor agent`` processes, authenticated,
Zenoh on 127.0.0.1, the scalability grid's domain, ``--experiments``): one
pair keeps records as every agent does (the records file beside its
identity, each record hash-chained and signed, every outcome co-signed by
the post-session exchange), the other runs the same CLI with the records
switched off (``--records-off``: this file runs itself as the agent with
``open_records`` replaced, so the agents are otherwise the same). Both pairs
get the scalability users at n = 100, p = 100 % (``PUT /party``), and
negotiations alternate between the pairs, one at a time, so both see the
same machine load. Printed per pair: the median, mean and p90 of
``POST /negotiations`` timed by the client; the CPU time (user + system,
all threads) both agent processes spent per negotiation; and the ratio of
records to no records (target: at most 1.05 of the median). Then the
records file's size per 1,000 negotiations (the initiator's file after the
run: its negotiation, action and co-signed outcome records; WAL folded in).

``--agreement N`` runs N more negotiations between the recording pair with
seeded random parties and checks, for each, that both robots' proofs are the
same bytes and that the winner they state is the in-memory engine's with the
starter the handshake drew.
"""

from __future__ import annotations

import argparse
import os
import random
import sqlite3
import statistics
import sys
import time
from pathlib import Path

from _scalability_data import scalability_party

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data" / "replication" / "scalability"
IRI = "https://w3id.org/robethichor/paper#"
DOMAIN_ARGS = ("--domain", str(DATA / "disposition_activation.json"),
               "--domain", str(DATA / "ethical_implications.json"))


def _records_off_agent() -> None:
    """Run the CLI (``sys.argv[2:]``) as an agent that keeps no records file."""
    sys.path.insert(0, str(ROOT))
    from robethichor.agent import _process
    from robethichor.cli import run

    _process.open_records = lambda *args, **kwargs: None  # type: ignore[assignment]
    sys.argv = ["robethichor", *sys.argv[2:]]
    run()


def _cpu(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _install(agent, party) -> None:
    from robethichor.agent import party_to_json

    agent.expect(agent.http().put("/party", content=party_to_json(party),
                                  headers={"Content-Type": "application/json"}))


def _pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def _random_parties(rng: random.Random):
    from robethichor import GradedSet, StatusCondition
    from robethichor.negotiation import Party

    terms = [f"{IRI}s{i}" for i in range(1, 41)]
    found = []
    for name, own in (("alice", terms[:20]), ("bob", terms[20:])):
        held = rng.sample(own, rng.randint(1, 20))
        weights = {t: rng.randint(-3, 3) for t in terms}
        found.append(Party(name, GradedSet(weights),
                           [StatusCondition(t, i + 1) for i, t in enumerate(held)]))
    return found


def _proof(agent, session: str) -> dict:
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        answer = agent.http().get(f"/negotiations/{session}/proof").json()
        if "statement" in answer or "unconfirmed" in answer:
            return answer
        time.sleep(0.01)
    raise RuntimeError(f"no proof of {session} from {agent.name}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=100, help="negotiations per pair")
    parser.add_argument("--agreement", type=int, default=100,
                        help="random negotiations checked for agreement (0: none)")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from robethichor.agent import spawn_pair
    from robethichor.audit import Proof, canonical, read_file
    from robethichor.negotiation import negotiate
    from robethichor.transport import TrustStore

    common = ["--log-level", "warning", "--experiments", *DOMAIN_ARGS]
    off_program = (sys.executable, str(Path(__file__).resolve()), "--records-off")
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cpus, load "
          f"{os.getloadavg()[0]:.2f}; n = 100, p = 100 %, {args.repeat} negotiations per pair")
    on = spawn_pair(("alice", "bob"), args=common, ready_timeout=90)
    off = spawn_pair(("carol", "dave"), args=common, ready_timeout=90, program=off_program)
    try:
        for first, second in (on, off):
            _install(first, scalability_party(100, 1, 100))
            _install(second, scalability_party(100, 2, 100))
        times: dict[str, list[float]] = {"records": [], "no records": []}
        last: dict[str, str] = {}
        cpu_before = {name: sum(_cpu(a.pid) for a in pair)
                      for name, pair in (("records", on), ("no records", off))}
        for _ in range(args.repeat):
            for name, (first, second) in (("records", on), ("no records", off)):
                began = time.perf_counter()
                record = first.expect(first.http().post(
                    "/negotiations", json={"peer": second.name, "timeout": 30}))
                times[name].append(time.perf_counter() - began)
                last[name] = record["id"]
                if record["rounds"] != 202:
                    raise RuntimeError(f"expected 202 rounds at n = 100, p = 100 %: {record}")
        if _proof(on[0], last["records"]).get("statement") is None:
            raise RuntimeError("the last negotiation was not co-signed")
        cpu = {name: (sum(_cpu(a.pid) for a in pair) - cpu_before[name]) / args.repeat
               for name, pair in (("records", on), ("no records", off))}
        for name, values in times.items():
            print(f"{name:>10}: median {statistics.median(values) * 1e3:7.2f} ms, mean "
                  f"{statistics.fmean(values) * 1e3:7.2f} ms, p90 {_pct(values, 0.9) * 1e3:7.2f} "
                  f"ms; CPU of both agents {cpu[name] * 1e3:6.2f} ms per negotiation")
        ratio = statistics.median(times["records"]) / statistics.median(times["no records"])
        print(f"records / no records: median x {ratio:.3f} (target <= 1.05), CPU x "
              f"{cpu['records'] / cpu['no records']:.3f}")
        if args.agreement:
            trust = TrustStore.load(on[0].trust)
            rng = random.Random(23)
            same = engine = 0
            for _ in range(args.agreement):
                party_a, party_b = _random_parties(rng)
                _install(on[0], party_a)
                _install(on[1], party_b)
                record = on[0].expect(on[0].http().post("/negotiations", json={"peer": "bob"}))
                mine, theirs = _proof(on[0], record["id"]), _proof(on[1], record["id"])
                proof = Proof.from_json(mine)
                same += canonical(mine) == canonical(theirs) and not proof.problems(trust)
                memory = negotiate(party_a, party_b,
                                   starter=1 if record["starter"] == "alice" else 2)
                expected = None if memory.winner is None else ("alice", "bob")[memory.winner - 1]
                engine += proof.statement["winner"] == expected
            print(f"agreement: {same}/{args.agreement} proofs byte-identical on both robots "
                  f"with both signatures valid; {engine}/{args.agreement} winners equal to the "
                  "in-memory engine's")
        path = on[0].identity.parent / "alice.records.sqlite"
        negotiations = sum(1 for link in read_file(path)[1] if link.kind == "negotiation")
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
            pages, page = (db.execute(f"PRAGMA {p}").fetchone()[0]
                           for p in ("page_count", "page_size"))
        print(f"records file: {pages * page / 1024:.0f} KiB (WAL included) for {negotiations} "
              f"negotiations = {pages * page / negotiations * 1000 / 2**20:.2f} MiB per 1,000 "
              "negotiations")
    finally:
        for agent in (*on, *off):
            agent.stop()
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["--records-off"]:
        _records_off_agent()
    else:
        sys.exit(main())
