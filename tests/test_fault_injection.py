"""10,000+ randomized negotiations through the fault-injection transport.

Each run draws two random parties and a random fault mix (drop, duplicate,
corrupt, delay, reorder, junk, crash at a random point, hang, network cut,
liveliness on or off) and checks, in every single run:

* safety: at most one party decides PROCEED;
* liveness: every party that is not crashed ends, within ``overall_timeout``
  of its start (a frozen party: as soon as it thaws, if that is later);
* whenever no message was lost and nobody stalled: complementary outcomes
  with exactly one party proceeding, and the same winner and rounds as the
  in-memory ``negotiate()`` with the starter the handshake drew.
"""

from __future__ import annotations

import random
from collections import Counter

from robethichor._model import GradedSet, StatusCondition
from robethichor.negotiation import Outcome, Party, negotiate
from robethichor.transport import (
    Decision,
    EndReason,
    FaultInjectionTransport,
    FaultPlan,
    Session,
    SessionConfig,
    Side,
)

RUNS = 10_000
POOL = [f"https://w3id.org/robethichor/paper#c{i}" for i in range(14)]
CONFIG = SessionConfig(turn_timeout=2.0, overall_timeout=20.0, retransmit=0.25)


def _party(rng: random.Random, name: str) -> Party:
    weights = {term: rng.randint(-2, 9) for term in POOL}
    terms = rng.sample(POOL, rng.randint(0, 7))
    conditions = tuple(
        StatusCondition(term, order, disclosable=rng.random() > 0.1)
        for order, term in enumerate(terms, start=1)
    )
    return Party(name, GradedSet(weights), conditions)


def _run(seed: int):
    rng = random.Random(seed)
    plan = FaultPlan.random(rng, horizon=CONFIG.overall_timeout)
    alice, bob = _party(rng, "alpha"), _party(rng, "bravo")
    arrivals = rng.choice([(1.0, 2.0), (2.0, 1.0), (3.5, 3.5)])
    sid = f"s{seed}"
    initiator = Session.initiator(
        me="alpha", peer="bravo", session_id=sid, party=alice,
        arrival_time=arrivals[0], nonce=rng.randbytes(32), config=CONFIG,
    )

    def responder() -> Session:
        return Session.responder(
            me="bravo", peer="alpha", session_id=sid, party=bob,
            arrival_time=arrivals[1], nonce=rng.randbytes(32), config=CONFIG,
        )

    report = FaultInjectionTransport(plan=plan, rng=rng).run(
        initiator, responder, horizon=CONFIG.overall_timeout * 3
    )
    return plan, alice, bob, arrivals, report


def test_randomized_negotiations_never_let_both_proceed() -> None:
    tally: Counter[str] = Counter()
    for seed in range(RUNS):
        plan, alice, bob, arrivals, report = _run(seed)
        where = f"seed {seed}: {plan}"
        sessions = {Side.INITIATOR: report.initiator, Side.RESPONDER: report.responder}
        results = {side: s.result for side, s in sessions.items() if s is not None}
        decisions = [r.decision for r in results.values() if r is not None]
        assert decisions.count(Decision.PROCEED) <= 1, where

        for side, session in sessions.items():
            if session is None:
                # No HELLO ever reached the responder: it never negotiated.
                assert side is Side.RESPONDER and plan.loses_messages, where
                continue
            result = session.result
            if report.crashed is side and result is None:
                continue
            assert result is not None, f"{where}: {side} never ended"
            bound = result.started_at + CONFIG.overall_timeout
            if plan.hang is side:
                bound = max(bound, plan.hang_at + plan.hang_for)
            assert result.ended_at <= bound + 1e-9, where
            if result.decision is Decision.PROCEED and result.fallback:
                assert result.first_come == result.me, where

        turns = 2 * max(len(alice.conditions), len(bob.conditions)) + 2
        if plan.fault_free_for(turn_timeout=CONFIG.turn_timeout,
                               overall_timeout=CONFIG.overall_timeout, turns=turns):
            tally["fault-free"] += 1
            a, b = results[Side.INITIATOR], results[Side.RESPONDER]
            assert a is not None and b is not None, where
            assert {a.outcome, b.outcome} in (
                {Outcome.WINNER, Outcome.LOSER}, {Outcome.NO_AGREEMENT}
            ), where
            assert decisions.count(Decision.PROCEED) == 1, where
            reference = negotiate(alice, bob, starter=1 if a.starter_is_me else 2)
            assert b.starter_is_me is (not a.starter_is_me), where
            assert a.rounds == b.rounds == reference.rounds, where
            expected = {1: Outcome.WINNER, 2: Outcome.LOSER, None: Outcome.NO_AGREEMENT}
            assert a.outcome is expected[reference.winner], where
            if a.outcome is Outcome.NO_AGREEMENT:
                # Hard ethics: the first to arrive (then the smaller name) proceeds.
                first = "alpha" if (arrivals[0], "alpha") < (arrivals[1], "bravo") else "bravo"
                assert {a.me: a.decision, b.me: b.decision}[first] is Decision.PROCEED, where
        else:
            tally["faulty"] += 1
            for r in results.values():
                if r is not None:
                    tally[str(r.reason)] += 1
    # The mix must really exercise every path, not only the happy one.
    assert tally["fault-free"] > RUNS // 10 and tally["faulty"] > RUNS // 2
    for reason in (EndReason.AGREEMENT, EndReason.NO_AGREEMENT, EndReason.TIMEOUT,
                   EndReason.PEER_LOST, EndReason.DEADLINE):
        assert tally[str(reason)] > 0, (reason, tally)


def test_a_lost_message_is_recovered_by_retransmission() -> None:
    """With only drops (no crash, cut or hang), most runs still reach the engine's end."""
    agreed = lossy = 0
    runs = 300
    for seed in range(runs):
        rng = random.Random(10_000_000 + seed)
        alice, bob = _party(rng, "alpha"), _party(rng, "bravo")
        plan = FaultPlan(drop=0.2, lease=None)
        initiator = Session.initiator(
            me="alpha", peer="bravo", session_id="s", party=alice, arrival_time=1.0,
            nonce=rng.randbytes(32), config=CONFIG,
        )
        responder = Session.responder(
            me="bravo", peer="alpha", session_id="s", party=bob, arrival_time=2.0,
            nonce=rng.randbytes(32), config=CONFIG,
        )
        report = FaultInjectionTransport(plan=plan, rng=rng).run(
            initiator, lambda r=responder: r, horizon=100.0
        )
        if report.lost == 0:
            continue
        lossy += 1
        a = report.initiator.result if report.initiator else None
        b = report.responder.result if report.responder else None
        if a is not None and b is not None and a.reason in (
            EndReason.AGREEMENT, EndReason.NO_AGREEMENT
        ) and b.reason in (EndReason.AGREEMENT, EndReason.NO_AGREEMENT):
            agreed += 1
            assert {a.outcome, b.outcome} in (
                {Outcome.WINNER, Outcome.LOSER}, {Outcome.NO_AGREEMENT}
            )
    assert lossy > runs // 2, lossy
    assert agreed > lossy * 0.9, (agreed, lossy)


def test_the_same_seed_replays_the_same_run() -> None:
    first = _run(4242)[4]
    second = _run(4242)[4]
    assert (first.sent, first.lost, first.delivered, first.end_time) == (
        second.sent, second.lost, second.delivered, second.end_time
    )
    assert first.initiator.result == second.initiator.result
