"""The k-party queue over a hostile network: one holder at most, one order for all live robots.

``QueueMember`` is pure, so k of them run on ``simulate_queue``'s simulated
network: drops, duplicates, reordering, network cuts shorter than the lease,
crashes with liveliness after a lease (also of robots that have just been
served while others still finish: the order a robot reports when it is done
must be the one the others end with), late arrivals in a second round, and
an adversary that replays recorded messages (also from the earlier round),
sends as an intruder and sends malformed messages.
"""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robethichor import GradedSet, StatusCondition
from robethichor.negotiation import (
    BROADCAST,
    Party,
    QueueFaultPlan,
    QueueKind,
    QueueMember,
    QueueMessage,
    negotiate_multilateral,
    simulate_queue,
)

POOL = [f"urn:cond:q{i}" for i in range(8)]


def _party(rng: random.Random, name: str) -> Party:
    weights = {t: rng.randint(-2, 5) for t in POOL}
    terms = rng.sample(POOL, rng.randint(0, 4))
    return Party(name, GradedSet(weights),
                 [StatusCondition(t, i, disclosable=rng.random() > 0.2)
                  for i, t in enumerate(terms, start=1)])


def _in_memory_order(parties: list[Party], arrivals: dict[str, float]) -> tuple[str, ...]:
    group = [p for p in parties if p.name in arrivals]
    return negotiate_multilateral(group, arrivals=[arrivals[p.name] for p in group],
                                  starters="first").order


@pytest.mark.slow
def test_ten_thousand_hostile_runs_never_two_holders_and_one_order_for_the_living() -> None:
    runs = crashes = fallbacks = late_rounds = compared = ranked_crashes = 0
    for seed in range(10_000):
        rng = random.Random(seed)
        k = rng.randint(3, 6)
        parties = [_party(rng, f"R{i}") for i in range(k)]
        plan = QueueFaultPlan.random(rng, k)
        report = simulate_queue(parties, plan, rng)
        runs += 1
        assert report.max_holders <= 1, f"two holders at once (seed {seed}, {plan})"
        assert not report.stalled, f"the round did not end (seed {seed}, {plan})"
        for round_ in report.rounds:
            assert round_["same_order"], f"live robots disagree (seed {seed}): {round_}"
            (view,) = round_["views"]
            live = [n for n in round_["members"] if n not in round_["crashed"]]
            assert sorted(view) == sorted(live), "crashed robots are dropped, the rest go on"
            late_rounds += round_["round"] == "round-2"
            if round_["crashed"]:
                crashes += 1
                arrivals = round_["arrivals"]
                if round_["fallback"]:
                    fallbacks += 1
                    # the fallback every robot computes the same way: first come first served
                    assert list(view) == sorted(live, key=lambda n: (arrivals[n], n))
                else:
                    # the ranked order of the whole roster, the dead left out, and the
                    # living were served in it: a death never reordered them
                    ranked_crashes += 1
                    assert tuple(n for n in round_["served"] if n in live) == view
                    if plan.drop == 0.0:
                        full = _in_memory_order(parties, arrivals)
                        assert view == tuple(n for n in full if n in live)
            else:
                # no crash: robots held in exactly the agreed order ...
                assert tuple(round_["served"]) == view
                # ... which is the in-memory k-party order (no pair timed out here)
                if plan.drop == 0.0:
                    compared += 1
                    assert view == _in_memory_order(parties, round_["arrivals"])
    assert runs == 10_000 and crashes > 1000 and late_rounds > 1000 and compared > 1000
    # both ways out of a crash occur: the ranked order kept, and the fallback
    assert ranked_crashes > 500 and fallbacks > 100, (ranked_crashes, fallbacks)


def test_a_crash_after_a_robot_is_done_does_not_change_the_order_it_reported() -> None:
    """Seed 50: R0 is served second and dies; R2, served first, was done with the
    ranked order. Before the fix the others fell back to first come (R1, R2, R3)
    while R2 had reported (R2, R1, R3)."""
    rng = random.Random(50)
    k = rng.randint(3, 6)
    parties = [_party(rng, f"R{i}") for i in range(k)]
    plan = QueueFaultPlan.random(rng, k)
    assert plan.crashes == 0 and plan.crashes_after_release == 1
    first = simulate_queue(parties, plan, rng).rounds[0]
    assert first["crashed"] == ["R0"] and first["served"][:2] == ["R2", "R0"]
    assert first["views"] == {("R2", "R1", "R3")} and not first["fallback"]


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 6), st.integers(0, 10**6))
def test_fault_free_every_robot_computes_the_in_memory_order(k, seed) -> None:
    rng = random.Random(seed)
    parties = [_party(rng, f"R{i}") for i in range(k)]
    report = simulate_queue(parties, QueueFaultPlan(), rng)
    ((round_),) = report.rounds
    (view,) = round_["views"]
    assert view == _in_memory_order(parties, round_["arrivals"])
    assert tuple(round_["served"]) == view and report.max_holders == 1
    # re-sent messages may arrive twice; nothing else is ever dropped on a clean network
    assert set(report.dropped) <= {"duplicate", "out-of-turn"}


def _member(name: str = "A", round_id: str = "r1") -> QueueMember:
    rng = random.Random(1)
    roster = {"A": 0.0, "B": 1.0, "C": 2.0}
    return QueueMember(_party(rng, name), me=name, roster=roster, round_id=round_id)


def test_intruders_other_rounds_and_malformed_messages_are_dropped_and_counted() -> None:
    member = _member("B")
    member.start(0.0)
    before = (member.grants_from.copy(), dict(member.reports), member.holding)
    junk = [
        QueueMessage(QueueKind.GRANT, "r1", "mallory", "B"),       # not in the roster
        QueueMessage(QueueKind.GRANT, "r0", "A", "B"),             # an earlier round
        QueueMessage(QueueKind.GRANT, "r1", "A", "C"),             # someone else's grant
        QueueMessage(QueueKind.GRANT, "r1", "A", BROADCAST),       # a grant is addressed
        QueueMessage(QueueKind.GRANT, "r1", "A", "B", ("x",)),     # unexpected body
        QueueMessage(QueueKind.PAIR, "r1", "A", "B", ("offer", "1", ("t",), 1)),
        QueueMessage(QueueKind.REPORT, "r1", "A", "B", (("C", "Z", "agreement", 1, "A"),)),
        ("grant", "r1", "A", "B"),
        None,
    ]
    for message in junk:
        assert member.receive(message, 0.1) == []
    assert (member.grants_from, member.reports, member.holding) == before
    assert member.dropped == {"third-party": 3, "wrong-round": 1, "malformed": 5}


def test_reports_carry_outcome_bits_only_and_the_negotiators_are_dropped() -> None:
    rng = random.Random(3)
    parties = [_party(rng, n) for n in "ABC"]
    seen: list[QueueMessage] = []
    import robethichor.negotiation._queue as queue

    original = queue.QueueMember._report_message

    def spy(self, receiver=BROADCAST):
        message = original(self, receiver)
        seen.append(message)
        return message

    queue.QueueMember._report_message = spy  # type: ignore[method-assign]
    try:
        report = simulate_queue(parties, QueueFaultPlan(), rng)
    finally:
        queue.QueueMember._report_message = original  # type: ignore[method-assign]
    assert report.rounds[0]["same_order"] and seen
    for message in seen:
        assert not any(term in repr(message.body) for term in POOL)


def test_a_member_forgets_its_party_and_peers_terms_once_it_has_reported() -> None:
    rng = random.Random(5)
    roster = {"A": 0.0, "B": 1.0}
    a = QueueMember(_party(rng, "A"), me="A", roster=roster, round_id="r")
    b = QueueMember(_party(rng, "B"), me="B", roster=roster, round_id="r")
    inbox = [(b, m) for m in a.start(0.0)] + [(a, m) for m in b.start(0.0)]
    while inbox:
        target, message = inbox.pop(0)
        other = a if target is b else b
        inbox += [(other, m) for m in target.receive(message, 0.0)]
    for member in (a, b):
        assert member.report is not None and member._party is None
        assert all(pair.machine is None for pair in member._pairs.values())
    assert a.view == b.view and (a.holding or b.holding) and not (a.holding and b.holding)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=300))
def test_the_queue_codec_never_raises_on_junk_bytes(junk) -> None:
    from robethichor.negotiation import decode_queue

    message = decode_queue(junk)
    assert message is None or isinstance(message, QueueMessage)


@settings(max_examples=100, deadline=None)
@given(st.sampled_from(list(QueueKind)), st.text(min_size=1, max_size=8),
       st.lists(st.text(max_size=8), max_size=4))
def test_the_queue_codec_round_trips(kind, name, terms) -> None:
    from robethichor.negotiation import decode_queue, encode_queue

    body = ("offer", 3, tuple(terms), len(terms)) if kind is QueueKind.PAIR else ()
    message = QueueMessage(kind, "r1", name, BROADCAST, body)
    assert decode_queue(encode_queue(message)) == message
    assert decode_queue(b"x" * (64 * 1024 + 1)) is None  # oversized is refused unread


def _settled_pair(seed: int) -> tuple[QueueMember, QueueMember]:
    rng = random.Random(seed)
    roster = {"A": 1.0, "B": 0.0}  # B came first
    a = QueueMember(_party(rng, "A"), me="A", roster=roster, round_id="r")
    b = QueueMember(_party(rng, "B"), me="B", roster=roster, round_id="r")
    inbox = [(b, m) for m in a.start(0.0)] + [(a, m) for m in b.start(0.0)]
    while inbox:
        target, message = inbox.pop(0)
        other = a if target is b else b
        inbox += [(other, m) for m in target.receive(message, 0.0)]
    return a, b


def test_a_first_come_tag_is_adopted_until_served_and_never_after() -> None:
    """The fallback spreads by the tag on requests and grants; a robot that holds or
    was served keeps the order it is served in (it may report it and leave)."""
    seed = next(s for s in range(200) if _settled_pair(s)[0].view == ("A", "B"))
    a, b = _settled_pair(seed)  # A won by agreement although B came first
    assert not a.fallback and a.view == ("A", "B")
    assert a.holding and not b.holding
    tagged = QueueMessage(QueueKind.GRANT, "r", "A", "B", ("first-come",))
    # not yet served: B adopts first come
    b.receive(tagged, 0.1)
    assert b.fallback and b.view == ("B", "A")
    # a tag with any other body is malformed, not a fallback
    c, d = _settled_pair(seed)
    assert d.receive(QueueMessage(QueueKind.GRANT, "r", "A", "B", ("last-come",)), 0.1) == []
    assert not d.fallback and d.dropped.get("malformed") == 1
    # "ranked" (someone was served in the ranked order) undoes an adopted first come,
    # and no first-come tag is adopted after it
    d.receive(QueueMessage(QueueKind.REQUEST, "r", "A", "B", ("first-come",)), 0.1)
    assert d.fallback and d.view == ("B", "A") and not d.holding
    d.receive(QueueMessage(QueueKind.RELEASE, "r", "A", BROADCAST, ("ranked",)), 0.2)
    assert not d.fallback and d.view == ("A", "B") and d.holding
    d.receive(QueueMessage(QueueKind.REQUEST, "r", "A", "B", ("first-come",)), 0.3)
    assert not d.fallback and d.view == ("A", "B")
    # holding or served: the order stays
    c.receive(QueueMessage(QueueKind.REQUEST, "r", "B", "A", ("first-come",)), 0.1)
    assert c.holding and not c.fallback and c.view == ("A", "B")
    c.release(0.2)
    c.receive(QueueMessage(QueueKind.REQUEST, "r", "B", "A", ("first-come",)), 0.3)
    assert c.served and not c.fallback and c.view == ("A", "B")


def _two_death_round(seed: int) -> tuple[QueueMember, QueueMember]:
    """The residual of docs/fleet.md, scripted: two deaths at the wrong moments.

    Roster Q (first), D, B, X (last). D's report reaches Q and X, never B; D dies,
    so B goes by first come and tags its requests, which the network holds back.
    B dies; X learns it at once, Q only later. X, first in the ranked order, holds
    with Q's grant and is served; only then do B's held-back tagged messages reach
    Q (which has not yet learnt that B is dead), and after them X's RELEASE.
    Returns (X, Q) once both are done.
    """
    rng = random.Random(seed)
    roster = {"Q": 0.0, "D": 1.0, "B": 2.0, "X": 3.0}
    members = {n: QueueMember(_party(rng, n), me=n, roster=roster, round_id="r")
               for n in roster}
    dead: set[str] = set()
    held_back: list[tuple[str, QueueMessage]] = []
    wire: list[tuple[str, QueueMessage]] = []

    def send(out: list[QueueMessage]) -> None:
        for m in out:
            for target in (members if m.receiver == BROADCAST else [m.receiver]):
                if target == m.sender or target in dead:
                    continue
                if m.sender == "D" and m.kind is QueueKind.REPORT and target == "B":
                    continue  # D's report never reaches B
                if m.sender == "B" and m.kind in (QueueKind.REQUEST, QueueKind.GRANT):
                    held_back.append((target, m))  # B's tagged requests wait
                    continue
                wire.append((target, m))

    def run(now: float) -> None:
        while wire:
            target, m = wire.pop(0)
            if target not in dead:
                send(members[target].receive(m, now))

    for member in members.values():
        send(member.start(0.0))
    run(0.0)
    assert all(members[n].report is not None for n in roster)
    dead.add("D")
    for n in "BQX":
        send(members[n].peer_lost("D", 0.1))
    assert members["B"].fallback and not members["X"].fallback
    dead.add("B")
    send(members["X"].peer_lost("B", 0.2))  # X learns of B's death before Q does
    run(0.2)
    x, q = members["X"], members["Q"]
    assert x.holding, "X (first in the ranked order) should hold"
    release = x.release(0.3)
    # B's held-back messages reach Q first, then X's release
    for target, m in held_back:
        if target == "Q":
            send(q.receive(m, 0.4))
    send(q.peer_lost("B", 0.5))
    send(release)
    for step in range(50):
        run(0.6 + step)
        if q.holding:
            send(q.release(0.6 + step))
        for n in "QX":
            send(members[n].tick(0.7 + step))
    assert x.served and q.served
    return x, q


def test_two_deaths_at_the_wrong_moments_leave_every_robot_on_one_order() -> None:
    """The residual of docs/fleet.md, closed: the robot served in the ranked order says
    so in its RELEASE (and grants), and a robot that hears it goes back to the ranked
    order it had before a dead robot's late first-come tag reached it."""
    def ranked_puts_x_first(seed: int) -> bool:
        rng = random.Random(seed)
        parties = [_party(rng, n) for n in ("Q", "D", "B", "X")]
        order = _in_memory_order(parties, {"Q": 0.0, "D": 1.0, "B": 2.0, "X": 3.0})
        return order.index("X") < order.index("Q") and order[0] == "X"

    seed = next(s for s in range(500) if ranked_puts_x_first(s))
    x, q = _two_death_round(seed)
    assert not x.fallback and x.view == ("X", "Q")
    assert q.view == x.view, f"Q ended on {q.view}, X was served in {x.view}"
