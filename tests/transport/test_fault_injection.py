"""10,000+ randomized negotiations between two agents on a hostile simulated network.

Each run draws two random parties, a random fault mix (drop, duplicate,
corrupt, delay, reorder, junk, crash at a random point, hang, network cut,
liveliness on or off), who starts (one robot, or both at once: crossed
HELLOs) and a keyless adversary that replays captured frames (from this run
and from earlier runs, i.e. after a "restart"), flips bytes, forges ACCEPTs,
OFFERs, QUITs and HELLOs in either robot's name and floods HELLOs. Both
agents' real multiplexers, sessions and signatures run; only the network and
the clock are simulated. In every single run:

* safety: at most one robot is told PROCEED, and only by an authenticated session;
* liveness: every ``negotiate`` call gets its result within its bounds (a
  crashed robot excepted);
* whenever no message was lost and nobody stalled: each robot is told
  exactly one decision, the two are complementary, and outcome and rounds
  equal the in-memory ``negotiate()`` with the starter the handshake drew.
"""

from __future__ import annotations

import itertools
import random
from collections import Counter

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from robethichor._model import GradedSet, StatusCondition
from robethichor.negotiation import Outcome, Party, negotiate
from robethichor.transport import (
    Answer,
    Decision,
    EndReason,
    Identity,
    Multiplexer,
    Request,
    SessionAuth,
    SessionConfig,
    TrustStore,
)
from tests.fault_sim import FaultInjectionTransport, FaultPlan, Side

RUNS = 10_000
POOL = [f"https://w3id.org/robethichor/paper#c{i}" for i in range(14)]
CONFIG = SessionConfig(turn_timeout=2.0, overall_timeout=20.0, retransmit=0.25)
TASKS = ("https://w3id.org/robethichor/paper#t1",)
KEYS = {name: Ed25519PrivateKey.generate() for name in ("alpha", "bravo")}
TRUST = TrustStore({name: [key.public_key()] for name, key in KEYS.items()})


def _party(rng: random.Random, name: str) -> Party:
    weights = {term: rng.randint(-2, 9) for term in POOL}
    terms = rng.sample(POOL, rng.randint(0, 7))
    conditions = tuple(
        StatusCondition(term, order, disclosable=rng.random() > 0.1)
        for order, term in enumerate(terms, start=1)
    )
    return Party(name, GradedSet(weights), conditions)


def _agent(name: str, rng: random.Random, seed: int, party: Party, arrival: float) -> Multiplexer:
    ids = itertools.count()
    mux = Multiplexer(
        name=name, auth=SessionAuth(Identity(name, KEYS[name]), TRUST), config=CONFIG,
        random=rng.randbytes, new_id=lambda: f"s{seed}-{name}-{next(ids)}",
        # One run in four shares the previous run's clock: a capture of that run
        # replayed now is within the HELLO freshness window, as after a quick restart.
        wall_offset=1000.0 + 200.0 * (seed - (seed % 4 == 1)),
    )
    mux.serve(lambda peer, tasks: Answer(party, None, arrival))
    return mux


def _run(seed: int, capture: dict | None = None):
    rng = random.Random(seed)
    plan = FaultPlan.random(rng, horizon=CONFIG.overall_timeout)
    alpha, bravo = _party(rng, "alpha"), _party(rng, "bravo")
    arrivals = rng.choice([(1.0, 2.0), (2.0, 1.0), (3.5, 3.5)])
    agents = {Side.INITIATOR: _agent("alpha", rng, seed, alpha, arrivals[0]),
              Side.RESPONDER: _agent("bravo", rng, seed, bravo, arrivals[1])}
    requests = {Side.INITIATOR: Request("bravo", alpha, None, arrivals[0], TASKS, CONFIG, "a")}
    if plan.both_at is not None:
        requests[Side.RESPONDER] = Request("alpha", bravo, None, arrivals[1], TASKS, CONFIG, "b")
    report = FaultInjectionTransport(plan=plan, rng=rng, capture=capture).run(
        agents, requests, horizon=CONFIG.overall_timeout * 3)
    return plan, alpha, bravo, arrivals, report


@pytest.mark.slow
def test_randomized_negotiations_under_attack_never_let_both_proceed() -> None:
    tally: Counter[str] = Counter()
    capture: dict[str, list] = {}
    for seed in range(RUNS):
        for frames in capture.values():
            if len(frames) > 400:
                del frames[:-200]  # the last runs' frames, for replays across "restarts"
        plan, alpha, bravo, arrivals, report = _run(seed, capture)
        where = f"seed {seed}: {plan}"
        told = {side: report.results(side) for side in Side}
        proceeding = [r for rs in told.values() for r in rs if r.decision is Decision.PROCEED]
        assert len(proceeding) <= 1, where
        assert all(r.authenticated for r in proceeding), where
        for r in proceeding:
            if r.fallback:
                assert r.first_come == r.me, where

        # Every negotiate() call is answered, in time.
        for side, calls in report.requests.items():
            for token, started in calls:
                mine = [e for e in report.ended[side] if token in e.tokens]
                if report.crashed is side:
                    assert len(mine) <= 1, where
                    continue
                assert len(mine) == 1, f"{where}: {side}'s call got {len(mine)} results"
                bound = started + CONFIG.turn_timeout + CONFIG.overall_timeout
                if plan.hang is side:
                    bound = max(bound, plan.hang_at + plan.hang_for + CONFIG.overall_timeout)
                assert mine[0].result.ended_at <= bound + 1e-9, where

        tally["attacked"] += plan.adversary.active
        tally["both-start"] += plan.both_at is not None
        turns = 2 * max(len(alpha.conditions), len(bravo.conditions)) + 2
        if plan.fault_free_for(turn_timeout=CONFIG.turn_timeout,
                               overall_timeout=CONFIG.overall_timeout, turns=turns):
            tally["fault-free"] += 1
            assert len(told[Side.INITIATOR]) == len(told[Side.RESPONDER]) == 1, (
                f"{where}: {told}")
            (a,), (b,) = told[Side.INITIATOR], told[Side.RESPONDER]
            assert a.session_id == b.session_id and a.authenticated and b.authenticated, where
            assert {a.outcome, b.outcome} in (
                {Outcome.WINNER, Outcome.LOSER}, {Outcome.NO_AGREEMENT}
            ), where
            assert len(proceeding) == 1, where
            reference = negotiate(alpha, bravo, starter=1 if a.starter_is_me else 2)
            assert b.starter_is_me is (not a.starter_is_me), where
            assert a.rounds == b.rounds == reference.rounds, where
            expected = {1: Outcome.WINNER, 2: Outcome.LOSER, None: Outcome.NO_AGREEMENT}
            assert a.outcome is expected[reference.winner], where
            assert a.tasks == b.tasks == TASKS, where
            if a.outcome is Outcome.NO_AGREEMENT:
                first = "alpha" if (arrivals[0], "alpha") < (arrivals[1], "bravo") else "bravo"
                assert {a.me: a.decision, b.me: b.decision}[first] is Decision.PROCEED, where
        else:
            tally["faulty"] += 1
            for rs in told.values():
                for r in rs:
                    tally[str(r.reason)] += 1
        tally["injected"] += report.injected
    # The mix must really exercise every path, not only the happy one.
    assert tally["fault-free"] > RUNS // 10 and tally["faulty"] > RUNS // 2, tally
    assert tally["attacked"] > RUNS // 2 and tally["both-start"] > RUNS // 3, tally
    for reason in (EndReason.AGREEMENT, EndReason.NO_AGREEMENT, EndReason.TIMEOUT,
                   EndReason.PEER_LOST, EndReason.DEADLINE):
        assert tally[str(reason)] > 0, (reason, tally)


def test_a_lost_message_is_recovered_by_retransmission() -> None:
    """With only drops (no crash, cut or hang), most runs still reach the engine's end."""
    agreed = lossy = 0
    runs = 300
    for seed in range(runs):
        rng = random.Random(10_000_000 + seed)
        alpha, bravo = _party(rng, "alpha"), _party(rng, "bravo")
        plan = FaultPlan(drop=0.2, lease=None)
        agents = {Side.INITIATOR: _agent("alpha", rng, seed, alpha, 1.0),
                  Side.RESPONDER: _agent("bravo", rng, seed, bravo, 2.0)}
        report = FaultInjectionTransport(plan=plan, rng=rng).run(
            agents, {Side.INITIATOR: Request("bravo", alpha, None, 1.0, TASKS, CONFIG, "a")},
            horizon=100.0)
        if report.lost == 0:
            continue
        lossy += 1
        a, b = report.results(Side.INITIATOR), report.results(Side.RESPONDER)
        if len(a) == len(b) == 1 and {a[0].reason, b[0].reason} <= {
            EndReason.AGREEMENT, EndReason.NO_AGREEMENT
        }:
            agreed += 1
            assert {a[0].outcome, b[0].outcome} in (
                {Outcome.WINNER, Outcome.LOSER}, {Outcome.NO_AGREEMENT}
            )
    assert lossy > runs // 2, lossy
    assert agreed > lossy * 0.9, (agreed, lossy)


def test_the_same_seed_replays_the_same_run() -> None:
    first = _run(4242)[4]
    second = _run(4242)[4]
    assert (first.sent, first.lost, first.delivered, first.end_time, first.injected) == (
        second.sent, second.lost, second.delivered, second.end_time, second.injected
    )
    assert first.results(Side.INITIATOR) == second.results(Side.INITIATOR)
