"""Records that last and outcomes both robots sign: real agents, real Zenoh on 127.0.0.1, HTTP.

* Agreement: a stream of negotiations between two agents with seeded random
  parties (``PUT /party``); for each, both robots' ``GET .../proof`` are the
  same bytes, both signatures verify, and the winner they state is the one the
  in-memory engine finds with the starter the handshake drew
  (``benchmarks/bench_audit.py`` runs 100 and more).
* Privacy: a robot's records file names only conditions it disclosed; the
  co-signed statements name none; the PROV export passes the SHACL shape
  ``shapes/audit/prov.ttl`` and carries no condition.
* Restart: an agent killed with SIGKILL during a stream of negotiations comes
  back with every negotiation it had answered, and ``audit verify`` passes.
* Delete everything (``DELETE /negotiations``) leaves no session id in the
  records file, its WAL or its free pages.
* ``--keep-records DAYS`` deletes old records at start, from the old end,
  leaving a signed checkpoint that ``audit verify`` accepts.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
from agent_support import (
    GRID_DOMAIN_ARGS,
    PAPER,
    READY_S,
    install_party,
    peer_record,
    wait_for,
)
from pyshacl import validate
from rdflib import Graph

from robethichor._model import GradedSet, StatusCondition
from robethichor._resources import data_dir
from robethichor.agent import AgentProcess, spawn_pair
from robethichor.agent._pair import throwaway_identities
from robethichor.audit import Proof, RecordStore, canonical, read_file
from robethichor.negotiation import Party, negotiate
from robethichor.transport import Identity, TrustStore

pytestmark = [pytest.mark.network, pytest.mark.slow]  # agent processes, Zenoh, minutes

ARGS = ("--log-level", "warning", "--experiments", *GRID_DOMAIN_ARGS)
PROV_SHAPE = data_dir("shapes") / "audit" / "prov.ttl"


def random_parties(rng: random.Random) -> tuple[Party, Party]:
    """Alice holds conditions s1..s10, Bob s11..s20; each weighs all twenty at random."""
    terms = [f"{PAPER}s{i}" for i in range(1, 21)]
    parties = []
    for name, own in (("alice", terms[:10]), ("bob", terms[10:])):
        held = rng.sample(own, rng.randint(1, 10))
        weights = {t: rng.randint(-3, 3) for t in terms}
        conditions = [StatusCondition(term=t, order=i + 1) for i, t in enumerate(held)]
        parties.append(Party(name=name, graded=GradedSet(weights=weights),
                             conditions=conditions))
    return parties[0], parties[1]


def records_file(agent: AgentProcess) -> Path:
    return agent.identity.parent / f"{agent.name}.records.sqlite"


def proof(agent: AgentProcess, session: str) -> dict:
    def signed() -> dict | None:
        answer = agent.http().get(f"/negotiations/{session}/proof").json()
        return answer if "statement" in answer else None

    return wait_for(signed, timeout=READY_S, what=f"{agent.name}'s proof of {session}")


def audit(capsys: pytest.CaptureFixture[str], *argv: str) -> subprocess.CompletedProcess[str]:
    """``robethichor audit ARGV``, the command's own code in this process (no interpreter
    to start: the agents' files are what is checked, not the command's process)."""
    from robethichor.cli import main  # here: collecting the module need not import the CLI

    capsys.readouterr()
    code = main(["audit", *argv])
    captured = capsys.readouterr()
    return subprocess.CompletedProcess(["audit", *argv], code, captured.out, captured.err)


@pytest.fixture(scope="module")
def pair():
    alice, bob = spawn_pair(("alice", "bob"), args=ARGS, ready_timeout=READY_S)
    try:
        yield alice, bob
    finally:
        alice.stop()
        bob.stop()


def test_both_robots_keep_the_same_cosigned_outcome_and_the_engine_agrees(pair, capsys) -> None:
    alice, bob = pair
    trust = TrustStore.load(alice.trust)
    rng = random.Random(23)
    winners = set()
    for _ in range(12):
        party_a, party_b = random_parties(rng)
        install_party(alice, party_a)
        install_party(bob, party_b)
        record = alice.expect(alice.http().post("/negotiations", json={"peer": "bob"}))
        mine, theirs = proof(alice, record["id"]), proof(bob, record["id"])
        assert canonical(mine) == canonical(theirs)  # the same bytes on both robots
        signed = Proof.from_json(mine)
        assert signed.problems(trust) == []
        memory = negotiate(party_a, party_b, starter=1 if record["starter"] == "alice" else 2)
        expected = None if memory.winner is None else ("alice", "bob")[memory.winner - 1]
        assert signed.statement["winner"] == expected, record
        assert signed.statement["rounds"] == memory.rounds == record["rounds"]
        assert signed.statement["decision"]["alice"] == record["decision"]
        winners.add(expected)
    assert len(winners) >= 2  # the stream had winners and losers (or no agreement) both
    # In both files the outcome records' bodies are byte-identical.
    bodies = [{link.session: link.body for link in read_file(records_file(agent))[1]
               if link.kind == "outcome"} for agent in pair]
    assert bodies[0] == bodies[1] and len(bodies[0]) == 12
    for agent in pair:
        checked = audit(capsys, "verify", str(records_file(agent)), "--trust", str(agent.trust))
        assert checked.returncode == 0, checked.stderr
        assert "12 co-signed outcome(s)" in checked.stdout
        assert records_file(agent).stat().st_mode & 0o777 == 0o600


def test_records_name_only_own_disclosures_and_the_export_passes_the_prov_shape(
        pair, tmp_path, capsys) -> None:
    alice, bob = pair
    # Negotiations of its own (the module's others may have run or not), in which Bob
    # disclosed conditions to Alice: the check below then has something to miss.
    rng = random.Random(5)
    told_alice: set[str] = set()
    for _ in range(3):
        party_a, party_b = random_parties(rng)
        install_party(alice, party_a)
        install_party(bob, party_b)
        record = alice.expect(alice.http().post("/negotiations", json={"peer": "bob"}))
        proof(alice, record["id"])
        theirs = peer_record(bob, record["id"])
        told_alice |= {t for e in theirs["transcript"] if e["from"] == "me"
                       for t in e["disclosed"]}
    assert told_alice, "Bob disclosed nothing in three negotiations: nothing to check"
    robot, links = read_file(records_file(alice))
    text = "".join(link.body for link in links)
    assert not any(f'"{term}"' in text for term in told_alice)  # never a condition Bob told
    for link in links:
        if link.kind == "outcome":
            assert PAPER not in json.dumps(link.data()["proof"]["statement"]).replace(
                f"{PAPER}t", "")  # the statement names tasks, never a condition
    turtle = audit(capsys, "export", str(records_file(alice)), "--as", "prov")
    assert turtle.returncode == 0, turtle.stderr
    assert f"{PAPER}s" not in turtle.stdout
    graph = Graph().parse(data=turtle.stdout, format="turtle")
    conforms, _, report = validate(graph, shacl_graph=Graph().parse(PROV_SHAPE))
    assert conforms, report
    jsonld = audit(capsys, "export", str(records_file(alice)), "--as", "prov",
                   "--format", "json-ld", "--out", str(tmp_path / "prov.jsonld"))
    assert jsonld.returncode == 0, jsonld.stderr
    again = Graph().parse(tmp_path / "prov.jsonld", format="json-ld")
    assert len(again) == len(graph)


def test_delete_everything_erases_the_records_file(pair) -> None:
    alice, _ = pair
    ids = [r["id"] for r in alice.http().get("/negotiations").json()["negotiations"]]
    if not ids:
        ids = [alice.expect(alice.http().post("/negotiations", json={"peer": "bob"}))["id"]]
        proof(alice, ids[0])
    answer = alice.expect(alice.http().delete("/negotiations"))
    assert answer["deleted"] == len(ids)
    assert alice.http().get("/negotiations").json()["negotiations"] == []
    raw = b"".join(p.read_bytes() for p in records_file(alice).parent.glob("alice.records*"))
    assert not any(session.encode() in raw for session in ids)
    assert alice.http().get(f"/negotiations/{ids[0]}/proof").status_code == 404


def test_kill_9_during_a_stream_loses_no_committed_record(tmp_path, capsys) -> None:
    alice, bob = spawn_pair(("alice", "bob"), args=ARGS, ready_timeout=READY_S)
    again = None
    try:
        rng = random.Random(7)
        for agent, party in zip((alice, bob), random_parties(rng), strict=True):
            install_party(agent, party)
        answered: list[str] = []
        stop = threading.Event()

        def stream() -> None:
            client = bob.http()
            while not stop.is_set():
                try:
                    answer = client.post("/negotiations", json={"peer": "alice"})
                except Exception:
                    return
                if answer.status_code == 200 and answer.json().get("reason") != \
                        "peer-unreachable":
                    answered.append(answer.json()["id"])

        runner = threading.Thread(target=stream)
        runner.start()
        try:
            wait_for(lambda: len(answered) >= 6, timeout=60, what="six negotiations")
            os.kill(alice.pid, signal.SIGKILL)  # the responder dies mid-stream
            alice.process.wait(timeout=10)
            stop.set()
        finally:
            stop.set()
            runner.join(timeout=60)
        # Everything Bob heard answered, Alice (the responder) had stored before answering.
        committed = {link.session for link in read_file(records_file(alice))[1]
                     if link.kind == "negotiation"}
        heard = set(answered)
        again = AgentProcess("alice", connect=[bob.endpoint], args=ARGS, ready_timeout=READY_S,
                             identity=alice.identity, trust=alice.trust)
        back = {r["id"] for r in again.http().get("/negotiations").json()["negotiations"]}
        assert committed <= back and len(committed) >= 6
        assert heard - committed <= {answered[-1]}  # at most the one in flight at the kill
        checked = audit(capsys, "verify", str(records_file(alice)), "--trust", str(alice.trust))
        assert checked.returncode == 0, checked.stderr + checked.stdout
        # The restarted robot negotiates on, on the same chain.
        install_party(again, random_parties(rng)[0])
        record = again.expect(again.http().post("/negotiations", json={"peer": "bob"}))
        proof(again, record["id"])
        checked = audit(capsys, "verify", str(records_file(alice)), "--trust", str(alice.trust))
        assert checked.returncode == 0, checked.stderr + checked.stdout
    finally:
        for agent in (again, bob, alice):
            if agent is not None:
                agent.stop()


def test_keep_records_deletes_old_records_at_start_and_leaves_a_checkpoint(tmp_path,
                                                                          capsys) -> None:
    """``--records FILE --keep-records DAYS`` on a file with records 10 days old."""
    trust, keys = throwaway_identities(["alice"])
    try:
        identity = Identity.load(keys["alice"], name="alice")
        path = tmp_path / "kept" / "alice.sqlite"
        old = RecordStore(path, robot="alice", sign=identity.sign,
                          clock=lambda: time.time() - 10 * 86400)
        for i in range(3):
            old.append("action", {"action": "wait"}, session=f"old-{i}")
        old.close()
        RecordStore(path, robot="alice", sign=identity.sign).append(
            "action", {"action": "proceed"}, session="young")
        agent = AgentProcess("alice", identity=keys["alice"], trust=trust,
                             args=["--log-level", "warning", "--records", str(path),
                                   "--keep-records", "7"], ready_timeout=READY_S)
        try:
            links = read_file(path)[1]
            assert [(link.kind, link.session) for link in links] == [
                ("action", "young"), ("checkpoint", None)]
            assert links[1].data()["deleted"] == 3
            checked = audit(capsys, "verify", str(path), "--trust", str(trust))
            assert checked.returncode == 0, checked.stderr
            assert "1 checkpoint(s)" in checked.stdout
        finally:
            agent.stop()
    finally:
        shutil.rmtree(trust.parent, ignore_errors=True)
