"""The records file and its third-party check, in process: chain, checkpoints, erasure, tampering.

Real SQLite files in tmp_path, real Ed25519 keys (``robethichor identity
new``'s), and two ``Cosigner`` exchanges wired to each other through an
in-memory put/subscribe (the agents' Zenoh session in ``test_audit_agents``).
The ``audit`` commands run as the CLI runs them (typer's runner), with
their exit codes.
"""

from __future__ import annotations

import shutil
import sqlite3
import threading
from collections.abc import Callable
from pathlib import Path

import pytest

from robethichor.audit import (
    Cosigner,
    Half,
    Mismatch,
    Proof,
    RecordStore,
    build,
    own_disclosures,
    salted,
    skeleton_digest,
    verify,
)
from robethichor.cli import main
from robethichor.transport import Identity, TrustStore, new_identity

COLUMNS = ("seq", "kind", "session", "recorded_at", "body", "prev", "hash", "signature")


class Clock:
    def __init__(self, start: float = 1_800_000_000.0) -> None:
        self.now = start

    def __call__(self) -> float:
        return self.now


@pytest.fixture()
def keys(tmp_path: Path) -> tuple[dict[str, Identity], Path]:
    trust = tmp_path / "trust"
    trust.mkdir()
    found = {}
    for name in ("alice", "bob"):
        key, public = new_identity(name, tmp_path / "keys" / name)
        shutil.copy(public, trust / public.name)
        found[name] = Identity.load(key, name=name)
    return found, trust


class Bus:
    """Put/subscribe between the two cosigners, as their Zenoh sessions would."""

    def __init__(self) -> None:
        self.subscribers: dict[str, Callable[[bytes], None]] = {}
        self.lost: set[bytes] = set()

    def put(self, key: str, data: bytes) -> None:
        if data[:1] in self.lost:
            return
        robot = key.split("/")[2]
        threading.Thread(target=self.subscribers[robot], args=(data,)).start()

    def subscribe(self, key: str, callback: Callable[[bytes], None]) -> None:
        self.subscribers[key.split("/")[2]] = callback


#: Alice's record of a negotiation: her offer at turn 1, Bob's at turn 2 (terms stripped).
TRANSCRIPT = [
    {"turn": 1, "sender": "alice", "from": "me", "kind": "offer", "offer_size": 1,
     "disclosed": ["urn:c:alice-only"]},
    {"turn": 2, "sender": "bob", "from": "peer", "kind": "offer", "offer_size": 1,
     "disclosed": []},
]
SALTS = {"alice": "0a" * 16, "bob": "0b" * 16}
DISCLOSED = {"alice": own_disclosures(TRANSCRIPT), "bob": [[2, ["urn:c:bob-only"]]]}


def audit_part() -> dict:
    return {"salt": SALTS["alice"], "skeleton": skeleton_digest(TRANSCRIPT),
            "disclosures": salted(SALTS["alice"], DISCLOSED["alice"])}


def halves(session: str = "s1", *, winner: str = "alice") -> tuple[Half, Half]:
    outcome = {"alice": "winner" if winner == "alice" else "loser"}
    outcome["bob"] = "loser" if winner == "alice" else "winner"
    common = dict(session=session, rounds=3, tasks=("urn:t1",),
                  skeleton=skeleton_digest(TRANSCRIPT))
    a = Half(robot="alice", peer="bob", role="initiator", outcome=outcome["alice"],
             decision="proceed" if winner == "alice" else "wait", ontologies=("urn:core/1",),
             disclosures=salted(SALTS["alice"], DISCLOSED["alice"]), **common)
    b = Half(robot="bob", peer="alice", role="responder", outcome=outcome["bob"],
             decision="wait" if winner == "alice" else "proceed", ontologies=("urn:core/2",),
             disclosures=salted(SALTS["bob"], DISCLOSED["bob"]), **common)
    return a, b


def cosigned(keys: tuple[dict[str, Identity], Path], sessions: list[str]) -> dict[str, list]:
    """Run the exchange for ``sessions`` between alice and bob; each side's proofs."""
    identities, trust_dir = keys
    trust = TrustStore.load(trust_dir)
    bus = Bus()
    proofs: dict[str, list] = {"alice": [], "bob": []}
    done = threading.Semaphore(0)

    def keeper(name: str) -> Callable[[str, Proof, dict], None]:
        def keep(session: str, proof: Proof, parts: dict) -> None:
            proofs[name].append((proof, parts))
            done.release()
        return keep

    signers = {name: Cosigner(bus, identities[name], trust, on_proof=keeper(name),
                              on_failure=lambda s, r: None) for name in identities}
    for cosigner in signers.values():
        cosigner.start()
    try:
        for session in sessions:
            a, b = halves(session)
            signers["bob"].offer(b)  # the responder's session may end first
            signers["alice"].offer(a)
        for _ in range(2 * len(sessions)):
            assert done.acquire(timeout=10), "the exchange did not finish"
    finally:
        for cosigner in signers.values():
            cosigner.close()
    return proofs


def test_the_exchange_gives_both_robots_the_same_signed_statement(keys) -> None:
    proofs = cosigned(keys, ["s1", "s2", "s3"])
    trust = TrustStore.load(keys[1])
    by_session = {p.statement["session"]: (p, parts) for p, parts in proofs["alice"]}
    for proof, parts in proofs["bob"]:
        twin, same = by_session[proof.statement["session"]]
        assert twin.text() == proof.text() and same == parts  # byte-identical
        assert proof.problems(trust) == []
        assert proof.statement["winner"] == "alice"
        assert proof.statement["decision"] == {"alice": "proceed", "bob": "wait"}
        assert proof.statement["ontologies"] == {"alice": ["urn:core/1"], "bob": ["urn:core/2"]}


def test_halves_that_disagree_build_no_statement() -> None:
    a, b = halves()
    for change, word in ((dict(rounds=4), "rounds"), (dict(skeleton="cd" * 32), "skeleton"),
                         (dict(outcome="winner"), "outcome"), (dict(tasks=("urn:t2",)), "tasks")):
        other = Half(**{**b.to_json(), "tasks": tuple(b.tasks),
                        "ontologies": tuple(b.ontologies), **change})
        with pytest.raises(Mismatch, match=word):
            build(a, other)
    assert build(a, b) == build(b, a)  # the same statement from either side


def test_a_forged_cosignature_is_dropped(keys) -> None:
    identities, trust_dir = keys
    trust = TrustStore.load(trust_dir)
    bus = Bus()
    bus.lost = {b"C"}  # bob's genuine signature never arrives
    got: list[Proof] = []
    alice = Cosigner(bus, identities["alice"], trust, on_proof=lambda s, p, parts: got.append(p),
                     on_failure=lambda s, r: None, resend=60)
    bus.subscribe("robethichor/audit/bob/*", lambda data: None)
    alice.start()
    try:
        a, b = halves()
        alice.offer(a)
        alice.receive(b"H" + b.sign(identities["bob"]) + b.body())
        alice.receive(b"C" + b"\x00" * 64 + b'{"session":"s1","robot":"bob"}')
        alice.receive(b"H" + b"\x00" * 64 + b.body())  # a half bob did not sign
    finally:
        alice.close()
    assert got == []
    assert alice.dropped == {"unauthenticated": 2}


def filled(path: Path, keys, clock: Clock) -> RecordStore:
    """A file of negotiations, an action, co-signed outcomes, then a checkpoint after two
    negotiations expired: records 6 (s2), 7 (its outcome), 8 (the checkpoint), 9 (s3)."""
    identities, _ = keys
    store = RecordStore(path, robot="alice", sign=identities["alice"].sign, keep_days=1,
                        clock=clock)
    proofs = cosigned(keys, ["s0", "s1", "s2"])["alice"]
    for i, (proof, parts) in enumerate(sorted(proofs, key=lambda p: p[0].statement["session"])):
        store.append("negotiation", {"record": {"id": f"s{i}", "peer": "bob",
                                                "transcript": TRANSCRIPT},
                                     "audit": audit_part()}, session=f"s{i}")
        if i == 1:
            store.append("action", {"action": "proceed"}, session="s1")
        store.append("outcome", {"proof": proof.to_json(), "parts": parts}, session=f"s{i}")
        clock.now += 86400 * 0.4
    clock.now += 86400 * 0.5
    assert store.expire() == 5  # s0's and s1's records (the action too): from the old end
    store.append("negotiation", {"record": {"id": "s3", "peer": "bob"}}, session="s3")
    return store


def test_retention_deletes_from_the_old_end_and_leaves_a_checkpoint(tmp_path, keys) -> None:
    clock = Clock()
    store = filled(tmp_path / "r.sqlite", keys, clock)
    kinds = [(link.seq, link.kind) for link in store.links()]
    assert kinds == [(6, "negotiation"), (7, "outcome"), (8, "checkpoint"), (9, "negotiation")]
    checkpoint = next(link for link in store.links() if link.kind == "checkpoint").data()
    assert checkpoint["through"] == 5 and checkpoint["deleted"] == 5
    verdict = verify(tmp_path / "r.sqlite", TrustStore.load(keys[1]))
    assert verdict.ok, verdict.problems
    assert (verdict.outcomes, verdict.checkpoints) == (1, 1)
    assert oct((tmp_path / "r.sqlite").stat().st_mode & 0o777) == "0o600"


def tampered(source: Path, target: Path, sql: str, args: tuple = ()) -> Path:
    shutil.copy(source, target)
    db = sqlite3.connect(target)
    if args:
        db.execute(sql, args)
    else:
        db.executescript(sql)
    db.commit()
    db.close()
    return target


def test_changing_any_field_of_any_record_fails_verify_naming_it(tmp_path, keys) -> None:
    store = filled(tmp_path / "r.sqlite", keys, Clock())
    store.close()
    trust = TrustStore.load(keys[1])
    links = RecordStore(tmp_path / "r.sqlite", robot="alice").links()
    tried = 0
    for link in links:
        for column in COLUMNS:
            value = getattr(link, column)
            if column == "seq":
                changed: object = value + 1000
            elif column == "recorded_at":
                changed = value + 1
            elif column in ("hash", "prev"):
                changed = ("f" if value[0] != "f" else "e") + value[1:]
            elif column == "signature":
                changed = ("f" if value[0] != "f" else "e") + value[1:]
            elif column == "body":
                changed = value.replace('"bob"', '"eve"', 1) if '"bob"' in value \
                    else value.replace("}", ',"x":1}', 1)
            elif column == "session":
                changed = "forged"
            else:
                changed = "negotiation" if value != "negotiation" else "action"
            target = tampered(tmp_path / "r.sqlite", tmp_path / f"t-{link.seq}-{column}.sqlite",
                              f"UPDATE records SET {column} = ? WHERE seq = ?",
                              (changed, link.seq))
            verdict = verify(target, trust)
            named = {p.seq for p in verdict.problems}
            expected = link.seq + 1000 if column == "seq" else link.seq
            assert not verdict.ok and expected in named, (link.seq, column, verdict.problems)
            tried += 1
    assert tried == len(links) * len(COLUMNS)


def test_deleting_reordering_or_swapping_signatures_fails_verify(tmp_path, keys) -> None:
    filled(tmp_path / "r.sqlite", keys, Clock()).close()
    trust = TrustStore.load(keys[1])
    links = RecordStore(tmp_path / "r.sqlite", robot="alice").links()
    middle, after = links[2], links[3]
    cases = {
        "delete a middle record": ("DELETE FROM records WHERE seq = ?", (middle.seq,),
                                   after.seq),
        "delete the checkpoint": ("DELETE FROM records WHERE kind = 'checkpoint'", (),
                                  None),
        "delete the oldest": ("DELETE FROM records WHERE seq = ?", (links[0].seq,),
                              links[1].seq),
        "swap two records' places": (
            f"UPDATE records SET seq = -1 WHERE seq = {middle.seq};"
            f"UPDATE records SET seq = {middle.seq} WHERE seq = {after.seq};"
            f"UPDATE records SET seq = {after.seq} WHERE seq = -1;", (), middle.seq),
        "swap two signatures": (
            "UPDATE records SET signature = CASE seq WHEN ? THEN ? ELSE ? END "
            "WHERE seq IN (?, ?)",
            (middle.seq, after.signature, middle.signature, middle.seq, after.seq),
            middle.seq),
    }
    for i, (what, (sql, args, named)) in enumerate(cases.items()):
        verdict = verify(tampered(tmp_path / "r.sqlite", tmp_path / f"c{i}.sqlite", sql, args),
                         trust)
        assert not verdict.ok, what
        if named is not None:
            assert named in {p.seq for p in verdict.problems}, (what, verdict.problems)


def test_a_robot_that_rewrites_its_outcome_and_resigns_its_chain_is_caught(tmp_path,
                                                                          keys) -> None:
    """With its own key a robot can rebuild its chain, but not the peer's signature."""
    identities, trust_dir = keys
    clock = Clock()
    original = filled(tmp_path / "r.sqlite", keys, clock)
    rebuilt = RecordStore(tmp_path / "rebuilt.sqlite", robot="alice",
                          sign=identities["alice"].sign, clock=clock)
    for link in original.links():
        data = link.data()
        if link.kind == "outcome":
            statement = data["proof"]["statement"]
            statement["winner"] = "bob"
            data["proof"]["signatures"]["alice"] = Proof.signature(
                statement, identities["alice"]).hex()  # its own half re-signed
        rebuilt.append(link.kind, data, session=link.session)
    verdict = verify(tmp_path / "rebuilt.sqlite", TrustStore.load(trust_dir))
    assert not verdict.ok
    assert all("bob's signature on the outcome does not verify" in p.what
               for p in verdict.problems)


def test_the_robots_own_record_checks_against_the_cosigned_digest(tmp_path, keys) -> None:
    """The robot's view: its salt and disclosures give its part of what both signed."""
    identities, trust_dir = keys
    clock = Clock()
    original = filled(tmp_path / "r.sqlite", keys, clock)
    forged = RecordStore(tmp_path / "forged.sqlite", robot="alice",
                         sign=identities["alice"].sign, clock=clock)
    for link in original.links():
        data = link.data()
        if link.kind == "negotiation" and link.session == "s2":
            data["record"]["transcript"][0]["disclosed"] = ["urn:c:never-disclosed"]
        forged.append(link.kind, data, session=link.session)
    verdict = verify(tmp_path / "forged.sqlite", TrustStore.load(trust_dir))
    assert [str(p) for p in verdict.problems] == [
        "record 2: alice's own record of the negotiation does not give its part of the "
        "co-signed transcript digest"]


def test_purge_erases_rows_wal_and_free_pages(tmp_path, keys) -> None:
    path = tmp_path / "r.sqlite"
    store = RecordStore(path, robot="alice", sign=keys[0]["alice"].sign)
    secret = "urn:secret:condition-that-must-go"
    for i in range(200):
        store.append("negotiation", {"record": {"id": f"session-{i}", "disclosed": [secret]}},
                     session=f"session-{i}")
    assert secret.encode() in b"".join(p.read_bytes() for p in tmp_path.glob("r.sqlite*"))
    store.purge()
    assert len(store) == 0
    leftover = b"".join(p.read_bytes() for p in tmp_path.glob("r.sqlite*"))
    assert secret.encode() not in leftover and b"session-1" not in leftover
    wal = tmp_path / "r.sqlite-wal"
    assert not wal.exists() or wal.stat().st_size == 0
    store.append("negotiation", {"record": {"id": "after"}}, session="after")
    assert [link.seq for link in store.links()] == [1]  # a new chain
    store.close()
    assert verify(path, TrustStore.load(keys[1])).ok


def test_records_survive_reopening_and_belong_to_one_robot(tmp_path, keys) -> None:
    path = tmp_path / "r.sqlite"
    first = RecordStore(path, robot="alice", sign=keys[0]["alice"].sign)
    first.append("negotiation", {"n": 1}, session="a")
    first.close()
    again = RecordStore(path, robot="alice", sign=keys[0]["alice"].sign)
    again.append("negotiation", {"n": 2}, session="b")
    assert [link.session for link in again.links()] == ["a", "b"]
    again.close()
    from robethichor._errors import InputError

    with pytest.raises(InputError, match="belongs to robot 'alice'"):
        RecordStore(path, robot="bob")
    newer = tampered(path, tmp_path / "newer.sqlite", "PRAGMA user_version = 99")
    with pytest.raises(InputError, match="schema version 99"):
        RecordStore(newer, robot="alice")


def audit(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = main(["audit", *argv])
    captured = capsys.readouterr()
    return code, captured.out + captured.err


def test_audit_commands_exit_codes_and_messages(tmp_path, keys, capsys) -> None:
    filled(tmp_path / "r.sqlite", keys, Clock()).close()
    trust = str(keys[1])
    code, out = audit(capsys, "verify", str(tmp_path / "r.sqlite"), "--trust", trust)
    assert code == 0 and "verify" in out, out
    target = tampered(tmp_path / "r.sqlite", tmp_path / "bad.sqlite",
                      "UPDATE records SET body = '{}' WHERE seq = 6")
    code, out = audit(capsys, "verify", str(target), "--trust", trust)
    assert code == 1 and "record 6: its content does not match its hash" in out, out
    (tmp_path / "junk.sqlite").write_text("not a database at all, just text" * 100)
    code, out = audit(capsys, "verify", str(tmp_path / "junk.sqlite"), "--trust", trust)
    assert code == 2 and "junk.sqlite: not a records file" in out and "Traceback" not in out
    code, out = audit(capsys, "verify", str(tmp_path / "none.sqlite"), "--trust", trust)
    assert code == 2 and "none.sqlite: no such records file" in out
    code, out = audit(capsys, "show", str(tmp_path / "r.sqlite"), "--session", "s2")
    assert code == 0 and "co-signed by alice, bob" in out, out
    code, out = audit(capsys, "show", str(tmp_path / "r.sqlite"), "--session", "zz")
    assert code == 2 and "no record of session 'zz'" in out
    code, out = audit(capsys, "export", str(tmp_path / "r.sqlite"), "--as", "csv")
    assert code == 2 and "unknown export 'csv'" in out


def test_the_prov_shape_refuses_an_outcome_missing_a_signature(tmp_path, keys) -> None:
    from pyshacl import validate
    from rdflib import Graph

    from robethichor._resources import data_dir
    from robethichor.audit import AUD, prov_graph

    store = filled(tmp_path / "r.sqlite", keys, Clock())
    shape = Graph().parse(data_dir("shapes") / "audit" / "prov.ttl")
    graph = prov_graph("alice", store.links())
    assert validate(graph, shacl_graph=shape)[0]
    signature = next(graph.triples((None, AUD.signature, None)))
    graph.remove(signature)
    conforms, _, text = validate(graph, shacl_graph=shape)
    assert not conforms and "both robots' signatures" in text


def test_the_apps_delete_everything_erases_the_records_file(tmp_path, keys) -> None:
    """The app's button (``purge``) and a restart: the agent's own records file, in process."""
    from agent_support import NoNetwork

    from robethichor.agent import Agent
    from robethichor.agent._negotiation_manager import NegotiationRecord
    from robethichor.agent._records import AgentRecords
    from robethichor.app._pairing import PairingStore
    from robethichor.app._routes import purge
    from robethichor.ontology import load_domain

    path = tmp_path / "alice.records.sqlite"
    domain = load_domain()

    def agent() -> Agent:
        store = RecordStore(path, robot="alice", sign=keys[0]["alice"].sign)
        return Agent(name="alice", domain=domain, transport=NoNetwork(),
                     records=AgentRecords(store, name="alice"))

    first = agent()
    record = NegotiationRecord.from_json({
        "id": "session-to-forget", "peer": "bob", "role": "initiator", "outcome": "winner",
        "decision": "proceed", "fallback": False, "reason": "agreement", "rounds": 1,
        "starter": "alice", "first_come": "alice", "tasks": ["urn:t"], "strategy": "declared",
        "seconds": 0.1, "recorded_at": 1.0, "explanation": "x", "dropped": {},
        "resource": None, "action": None, "refusal": None, "authenticated": True,
        "protocol": "robethichor",
        "transcript": [{"turn": 1, "sender": "alice", "from": "me", "kind": "offer",
                        "offer_size": 1, "disclosed": ["urn:c:private-condition"]}]})
    first.records.stored(record, None)
    first.close()
    second = agent()  # a restart: the record is back
    assert second.negotiation("session-to-forget")["peer"] == "bob"
    purge(second, PairingStore())
    assert second.negotiations()["negotiations"] == []
    raw = b"".join(p.read_bytes() for p in tmp_path.glob("alice.records.sqlite*"))
    assert b"session-to-forget" not in raw and b"private-condition" not in raw
    second.close()


def test_every_field_of_the_outcome_statement_is_bound_by_the_peers_signature(tmp_path,
                                                                             keys) -> None:
    """Change any one field of a co-signed statement and re-sign everything a robot can:
    its chain, its own signature on the statement. The peer's signature still fails."""
    identities, trust_dir = keys
    trust = TrustStore.load(trust_dir)
    original = filled(tmp_path / "r.sqlite", keys, Clock())
    links = original.links()
    statement = next(link for link in links if link.kind == "outcome").data()["proof"][
        "statement"]
    for field in sorted(statement):
        rebuilt = RecordStore(tmp_path / f"{field}.sqlite", robot="alice",
                              sign=identities["alice"].sign, clock=Clock())
        for link in links:
            data = link.data()
            if link.kind == "outcome":
                changed = data["proof"]["statement"]
                value = changed[field]
                changed[field] = ({**value, "x": 1} if isinstance(value, dict) else
                                  [*value, "x"] if isinstance(value, list) else
                                  value + 1 if isinstance(value, int) else
                                  "bob" if value is None else value + "x")
                data["proof"]["signatures"]["alice"] = Proof.signature(
                    changed, identities["alice"]).hex()
                seq = len(rebuilt) + 1
            rebuilt.append(link.kind, data, session=link.session)
        verdict = verify(tmp_path / f"{field}.sqlite", trust)
        named = [p.what for p in verdict.problems if p.seq == seq]
        assert named and ("bob's signature on the outcome does not verify" in named
                          or field in ("initiator", "responder")), (field, verdict.problems)


def test_another_trusted_robot_cannot_preempt_the_peers_half(tmp_path, keys) -> None:
    """Carol, trusted, saw the session id go by and sends her half first: it is not used."""
    identities, trust_dir = keys
    key, public = new_identity("carol", tmp_path / "keys" / "carol")
    shutil.copy(public, trust_dir / public.name)
    carol = Identity.load(key, name="carol")
    trust = TrustStore.load(trust_dir)
    bus = Bus()
    bus.subscribe("robethichor/audit/bob/*", lambda data: None)
    bus.subscribe("robethichor/audit/carol/*", lambda data: None)
    got: list[Proof] = []
    alice = Cosigner(bus, identities["alice"], trust, on_proof=lambda s, p, parts: got.append(p),
                     on_failure=lambda s, r: None, resend=60)
    alice.start()
    try:
        a, b = halves()
        forged = Half(**{**b.to_json(), "robot": "carol", "tasks": tuple(b.tasks),
                         "ontologies": tuple(b.ontologies)})
        alice.receive(b"H" + forged.sign(carol) + forged.body())  # before alice's own half
        alice.offer(a)
        alice.receive(b"H" + forged.sign(carol) + forged.body())  # and after it
        alice.receive(b"H" + b.sign(identities["bob"]) + b.body())
        bobs = Proof.signature(build(a, b), identities["bob"])
        alice.receive(b"C" + bobs + b'{"session":"s1","robot":"bob"}')
    finally:
        alice.close()
    assert len(got) == 1 and set(got[0].signatures) == {"alice", "bob"}
    assert alice.dropped == {"not-the-peer": 1}
