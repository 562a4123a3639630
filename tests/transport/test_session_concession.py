"""A round's pair: the loser's ACCEPT carries its signed concession, checkable by anyone.

Pure sessions with real Ed25519 identities (no network): the initiator names
the resource's round in its signed HELLO, the loser signs
``Accept(resource, round, winner, loser, rounds, starter)`` into its ACCEPT,
and the winner takes the acceptance only with that signature. The frame the
winner then seals for the resource opens with the trust folder alone.
"""

from __future__ import annotations

import random

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from robethichor._model import GradedSet, StatusCondition
from robethichor.negotiation import Accept, Outcome, Party
from robethichor.transport import (
    DropReason,
    Identity,
    Session,
    SessionAuth,
    SessionConfig,
    TrustStore,
    WireKind,
    open_frame,
    seal,
)
from robethichor.transport._wire import decode_turn, encode_turn, turn_proof

P = "https://w3id.org/robethichor/paper#"
WEIGHTS = {"injured": 5, "pregnant": 4, "elderly": 6, "lost": 1}
KEYS = {n: Identity(n, Ed25519PrivateKey.generate()) for n in ("alice", "bob")}
TRUST = TrustStore({n: [k.public] for n, k in KEYS.items()})
ROUND = ("lift", "3.1.9f3a0c2e")
CONFIG = SessionConfig(turn_timeout=2.0, overall_timeout=10.0, retransmit=0.5)


def _party(name: str, true: list[str]) -> Party:
    return Party(name, GradedSet({P + k: v for k, v in WEIGHTS.items()}),
                 tuple(StatusCondition(P + k, i) for i, k in enumerate(true, 1)))


ALICE = _party("alice", ["injured", "pregnant"])  # her second offer (9) beats bob's status (7)
BOB = _party("bob", ["lost", "elderly"])


def _pair(seed: int, *, round: tuple[str, str] | None = ROUND,
          secure: bool = True) -> tuple[Session, Session]:
    rng = random.Random(seed)
    common = {"session_id": "s1", "config": CONFIG, "tasks": (P + "t1",), "wall_offset": 100.0}
    auth = {n: SessionAuth(KEYS[n], TRUST) if secure else None for n in KEYS}
    ini = Session.initiator(me="alice", peer="bob", party=ALICE, arrival_time=1.0,
                            nonce=rng.randbytes(32), auth=auth["alice"],
                            ephemeral=rng.randbytes(32), round=round, **common)
    res = Session.responder(me="bob", peer="alice", party=BOB, arrival_time=2.0,
                            nonce=rng.randbytes(32), auth=auth["bob"],
                            ephemeral=rng.randbytes(32), **common)
    return ini, res


def _pump(ini: Session, res: Session, now: float = 0.0) -> float:
    queue = [(res, e) for e in ini.start(now)]
    res.start(now)
    while queue:
        target, env = queue.pop(0)
        now += 0.001
        other = ini if target is res else res
        queue.extend((other, e) for e in target.receive(env, now))
    return now


def _run_until_end(ini: Session, res: Session) -> None:
    now = _pump(ini, res)
    while not (ini.finished and res.finished):
        now += 0.5
        ini.tick(now)
        res.tick(now)


@pytest.mark.parametrize("seed", range(6))
def test_the_winner_holds_the_losers_signed_concession_that_anyone_can_check(seed: int) -> None:
    ini, res = _pair(seed)
    _pump(ini, res)
    a, b = ini.result, res.result
    assert a is not None and b is not None
    assert a.round == b.round == ROUND  # the responder learned the round from the HELLO
    winner, loser = (a, b) if a.outcome is Outcome.WINNER else (b, a)
    assert (winner.outcome, loser.outcome) == (Outcome.WINNER, Outcome.LOSER)
    assert winner.concession == loser.concession and len(winner.concession or b"") == 64
    starter = winner.me if winner.starter_is_me else winner.peer
    accept = Accept(*ROUND, winner=winner.me, loser=winner.peer, rounds=winner.rounds,
                    starter=starter)
    assert open_frame(seal(accept, winner.concession), TRUST) == accept
    # the same bits claimed the other way round are not what the loser signed
    claim = Accept(*ROUND, winner=winner.peer, loser=winner.me, rounds=winner.rounds,
                   starter=starter)
    assert open_frame(seal(claim, winner.concession), TRUST) is DropReason.UNAUTHENTICATED


@pytest.mark.parametrize("forged", ["zeros", "another round"])
def test_an_accept_without_the_losers_real_signature_is_not_taken(
        forged: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The loser cannot accept and keep its concession back: the winner drops it."""
    real = Session._concede

    def concede(self: Session, rounds: int) -> bytes:
        if forged == "zeros":
            return bytes(64)
        self._round = ("lift", "9.9.00000000")  # signs a concession for another round
        return real(self, rounds)

    monkeypatch.setattr(Session, "_concede", concede)
    for seed in range(6):
        ini, res = _pair(seed)
        _run_until_end(ini, res)
        a, b = ini.result, res.result
        assert a is not None and b is not None
        loser, winner = (a, b) if a.outcome is Outcome.LOSER else (b, a)
        assert loser.outcome is Outcome.LOSER, "no engine outcome: nobody accepted?"
        assert winner.outcome is not Outcome.WINNER and winner.fallback
        assert winner.dropped[DropReason.INVALID.value] >= 1


def test_outside_a_round_or_unauthenticated_an_accept_carries_nothing() -> None:
    for kwargs in ({"round": None}, {"secure": False}):
        ini, res = _pair(1, **kwargs)
        _pump(ini, res)
        assert ini.result is not None and res.result is not None
        assert ini.result.concession is res.result.concession is None
        assert ini.result.round is res.result.round is None
        assert {ini.result.outcome, res.result.outcome} == {Outcome.WINNER, Outcome.LOSER}


def test_the_binary_accept_carries_exactly_one_signature() -> None:
    proof = bytes(range(64))
    body = encode_turn(7, WireKind.ACCEPT, 3, (), proof)
    assert decode_turn(body) == (WireKind.ACCEPT, 7, (), 3)
    assert turn_proof(body) == proof
    assert turn_proof(encode_turn(7, WireKind.ACCEPT, 3, ())) is None
    assert decode_turn(body + b"x") is DropReason.MALFORMED
    assert turn_proof(encode_turn(7, WireKind.EMPTY, 3, ())) is None
    with pytest.raises(ValueError, match="only an ACCEPT"):
        encode_turn(7, WireKind.EMPTY, 3, (), proof)
