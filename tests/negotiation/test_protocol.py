"""The protocol state machine: semantics of SEMANTICS.md, turns, privacy, faults."""

from __future__ import annotations

import csv
import functools
import json
import random
from pathlib import Path

import pytest
from paper_personas import PAPER, persona

from robethichor import GradedSet, InputError, StatusCondition
from robethichor.negotiation import (
    InMemoryChannel,
    Kind,
    Message,
    Negotiator,
    Outcome,
    Party,
    ProtocolError,
    Role,
    TranscriptEntry,
    negotiate,
    run_channel,
    run_pair,
)
from robethichor.negotiation._protocol import TRANSITIONS, State

REPLICATION = Path(__file__).parent.parent / "data" / "replication"
SCALABILITY = REPLICATION / "scalability"


def party(name: str, weights: dict[str, int], terms: list[str], private=()) -> Party:
    conditions = [
        StatusCondition(t, i, disclosable=t not in private) for i, t in enumerate(terms, 1)
    ]
    return Party(name, GradedSet(dict(weights)), conditions)


# -- the worked example ---------------------------------------------------------------------


@pytest.mark.parametrize("starter", [1, 2])
def test_airport_a_vs_b_ends_without_agreement_after_10_rounds(starter):
    result = negotiate(persona("A", "airport"), persona("B", "airport"), starter=starter)
    assert (result.agreement, result.winner, result.rounds) == (False, None, 10)
    assert result.outcomes == (Outcome.NO_AGREEMENT, Outcome.NO_AGREEMENT)
    assert result.starter == starter
    a_disclosed = [t for e in result.transcript if e.sender == "A" for t in e.disclosed]
    assert a_disclosed == [PAPER + c for c in
                           ("injured", "pregnant", "prenatal_care", "crowd_stress")]
    assert [e.kind for e in result.transcript] == [Kind.OFFER] * 8 + [Kind.EMPTY, Kind.QUIT]


@pytest.mark.parametrize(("starter", "rounds"), [(1, 9), (2, 10)])
def test_hospital_a_beats_b_in_9_or_10_rounds(starter, rounds):
    result = negotiate(persona("A", "hospital"), persona("B", "hospital"), starter=starter)
    assert (result.agreement, result.winner, result.rounds) == (True, 1, rounds)
    assert result.outcomes == (Outcome.WINNER, Outcome.LOSER)
    accepted = result.transcript[-1]
    assert (accepted.sender, accepted.decision, accepted.turn) == ("A", "accept", rounds)
    assert len(result.transcript) == rounds


def _view(result, me: int = 1) -> str:
    if not result.agreement:
        return "no-agreement"
    return "winner" if result.winner == me else "loser"


def _published_starters(row: dict[str, str], me: Party, other: Party) -> set[int]:
    """Who started the published run (1 = the row's user, 2 = its opponent), from the row.

    The logs do not name the starter, but the row gives it away: the starter sends the
    odd turns and the accepted offer is the last turn, so with agreement the parity of
    ``rounds`` says who sent it; without agreement ``rounds`` is 2 max(|O|) + 1 exactly
    when the starter has strictly more offers (SEMANTICS.md). Only when both parties have
    as many offers is the starter undecidable, and then both starters must give the row.
    """
    rounds = int(row["rounds"])
    odd = rounds % 2 == 1
    if row["result"] == "winner":  # the user sent the accepted offer, turn `rounds`
        return {1 if odd else 2}
    if row["result"] == "loser":
        return {2 if odd else 1}
    offers = (Negotiator(me, starts=True).offers, Negotiator(other, starts=True).offers)
    if offers[0] == offers[1]:
        assert rounds == 2 * offers[0] + 2, row
        return {1, 2}
    more = 1 if offers[0] > offers[1] else 2
    assert rounds in (2 * max(offers) + 1, 2 * max(offers) + 2), row
    return {more} if rounds == 2 * max(offers) + 1 else {3 - more}


def _check_published_row(row, me, other, runs, key) -> None:
    """The engine, started by the party that started the published run, gives the row."""
    for starter in _published_starters(row, me, other):
        if (key, starter) not in runs:
            result = negotiate(me, other, starter=starter)
            runs[key, starter] = (_view(result), result.rounds)
        assert runs[key, starter] == (row["result"], int(row["rounds"])), (row, starter)


def test_engine_reproduces_every_published_scenario_row():
    cached = functools.cache(persona)
    runs: dict = {}
    rows = list(csv.DictReader((REPLICATION / "published" / "simulation_published.csv").open()))
    assert len(rows) == 720
    for row in rows:
        key = (row["context"], row["user"], row["opponent"])
        me, other = cached(row["user"], row["context"]), cached(row["opponent"], row["context"])
        _check_published_row(row, me, other, runs, key)


def test_published_starter_is_read_from_the_row():
    # Hospital, A vs B: A wins after 9 rounds when A starts and 10 when B starts.
    a, b = persona("A", "hospital"), persona("B", "hospital")
    assert _published_starters({"result": "winner", "rounds": "9"}, a, b) == {1}
    assert _published_starters({"result": "winner", "rounds": "10"}, a, b) == {2}
    assert _published_starters({"result": "loser", "rounds": "9"}, b, a) == {2}
    # Airport, A vs B: four offers each, so 10 rounds whoever starts.
    a, b = persona("A", "airport"), persona("B", "airport")
    assert _published_starters({"result": "no-agreement", "rounds": "10"}, a, b) == {1, 2}
    # The wrong starter's result does not pass: A started, yet the row says 10 rounds.
    with pytest.raises(AssertionError):
        _check_published_row({"result": "winner", "rounds": "10"}, persona("A", "hospital"),
                             persona("B", "hospital"), {("k", 2): ("winner", 9)}, "k")


@pytest.mark.slow  # 5000 rows
def test_engine_reproduces_every_published_scalability_row_up_to_300():
    activation = json.loads((SCALABILITY / "disposition_activation.json").read_text())

    @functools.cache
    def user(n: int, percent: int, who: int) -> Party:
        base = SCALABILITY / str(n)
        grades = json.loads((base / "profiles" / f"ethic_profiles_{n}-{who}.json")
                            .read_text())["sim"]
        status = json.loads((base / "statuses" / str(percent)
                             / f"user_status_{n}_{percent}-{who}.json").read_text())
        weights = {c: sum(grades.get(d, 0) for d in ds) for c, ds in activation.items()}
        conditions = [StatusCondition(c, i) for i, (c, v) in enumerate(status.items(), 1) if v]
        return Party(str(who), GradedSet(weights), conditions)

    runs: dict = {}
    checked = 0
    for row in csv.DictReader((REPLICATION / "published" / "scalability_published.csv").open()):
        n = int(row["dispositions"])
        if n > 300 or row["setting"] != "offrobot":
            continue
        key = (n, int(row["percent_active"]), row["user"], row["opponent"])
        me, other = user(n, key[1], int(key[2])), user(n, key[1], int(key[3]))
        _check_published_row(row, me, other, runs, key)
        checked += 1
    assert checked == 5000


# -- decision function and rounds -----------------------------------------------------------


@pytest.mark.parametrize("a", [0, 1, 2, 4])
@pytest.mark.parametrize("b", [0, 1, 3, 4])
@pytest.mark.parametrize("starter", [1, 2])
def test_no_agreement_rounds_formula(a, b, starter):
    # All weights 0: U = 0 - 0 is never > 0, so both run out.
    p1 = party("P", {}, [f"p{i}" for i in range(a)])
    p2 = party("Q", {}, [f"q{i}" for i in range(b)])
    result = negotiate(p1, p2, starter=starter)
    mine, theirs = (a, b) if starter == 1 else (b, a)
    expected = 2 * max(a, b) + (1 if mine > theirs else 2)
    assert not result.agreement
    assert result.rounds == expected == len(result.transcript)
    assert result.transcript[-1].kind is Kind.QUIT


def test_starter_with_nothing_sends_the_empty_offer():
    empty = party("E", {}, [])
    first = Negotiator(empty, starts=True)
    assert first.start() == Message(Kind.EMPTY, 1)
    assert negotiate(empty, party("F", {}, []), starter=1).rounds == 2


def test_acceptance_needs_strictly_positive_utility():
    receiver_terms = ["r1", "r2"]  # own full status worth 3 + 2 = 5 to the receiver
    w = {"r1": 3, "r2": 2, "s1": 5, "s2": 1}
    equal = negotiate(party("S", w, ["s1"]), party("R", w, receiver_terms), starter=1)
    assert equal.transcript[0].utility == 0
    assert equal.transcript[0].decision == "counter-offer"
    beats = negotiate(party("S", w, ["s1", "s2"]), party("R", w, receiver_terms), starter=1)
    # R rejects s1 (U = 5 - 5), counters with r1, S rejects (U = 3 - 6), offers s1+s2: U = 1.
    assert [e.utility for e in beats.transcript] == [0, 3 - 6, 1]
    assert (beats.winner, beats.rounds) == (1, 3)


def test_private_conditions_count_in_own_status_but_are_never_disclosed():
    w = {"s1": 4, "r_pub": 1, "r_priv": 5}
    receiver = party("R", w, ["r_pub", "r_priv"], private={"r_priv"})
    result = negotiate(party("S", w, ["s1"]), receiver, starter=1)
    # Without the private condition R's status would be worth 1 < 4 and R would accept.
    assert not result.agreement
    disclosed = {t for e in result.transcript for t in e.disclosed}
    assert "r_priv" not in disclosed and "r_pub" in disclosed
    assert result.transcript[0].utility == 4 - 6


def test_unknown_terms_weigh_zero_and_are_reported():
    sender = Party("S", GradedSet({"s1": 9, "alien": 9}),
                   [StatusCondition("alien", 1), StatusCondition("s1", 2)])
    receiver = Party("R", GradedSet({"s1": 3, "r1": 2}), [StatusCondition("r1", 1)])
    result = negotiate(sender, receiver, starter=1)
    first = result.transcript[0]
    assert first.disclosed == ("alien",)
    assert first.unknown == ("alien",)
    assert first.utility == 0 - 2  # alien weighs 0
    assert result.transcript[2].unknown == ()  # s1 is known
    assert result.winner == 1  # alien + s1 = 3 > 2


def test_messages_carry_only_added_terms_and_the_total_size():
    w = {"a": 0, "b": 0, "c": 0}
    machine = Negotiator(party("S", w, ["a", "b", "c"]), starts=True)
    first = machine.start()
    assert first == Message(Kind.OFFER, 1, ("a",), 1)
    second = machine.receive(Message(Kind.EMPTY, 2))
    assert second == Message(Kind.OFFER, 3, ("b",), 2)
    assert machine.turn == 4 and machine.rounds == 3 and machine.role is Role.RECEIVER


def test_accept_ends_it_and_is_not_a_turn():
    sender = Negotiator(party("S", {"s": 5}, ["s"]), starts=True)
    receiver = Negotiator(party("R", {"s": 5, "r": 1}, ["r"]), starts=False)
    reply = receiver.receive(sender.start())
    assert reply == Message(Kind.ACCEPT, 2)
    assert receiver.outcome is Outcome.LOSER and receiver.finished and receiver.rounds == 1
    assert sender.receive(reply) is None
    assert sender.outcome is Outcome.WINNER and sender.rounds == 1
    assert receiver.role is None


# -- privacy --------------------------------------------------------------------------------


def _strings(value, seen=None):
    """Every string reachable from ``value`` (containers and slotted objects)."""
    seen = set() if seen is None else seen
    if id(value) in seen:
        return set()
    seen.add(id(value))
    if isinstance(value, str):
        return {value}
    found = set()
    if isinstance(value, dict):
        for k, v in value.items():
            found |= _strings(k, seen) | _strings(v, seen)
    elif isinstance(value, tuple | list | set | frozenset):
        for v in value:
            found |= _strings(v, seen)
    return found


def _peer_state(machine: Negotiator):
    # Everything but the machine's own party, its strategy and the look-up bound to its
    # own graded set (which, by design, knows every term its ontologies know).
    return [getattr(machine, s) for s in type(machine).__slots__
            if s not in ("_party", "_strategy", "_get")]


def test_no_peer_terms_remain_after_the_negotiation():
    w = {f"s{i}": 0 for i in range(4)} | {f"r{i}": 0 for i in range(3)}
    s = Negotiator(party("S", w, [f"s{i}" for i in range(4)]), starts=True, peer="R")
    r = Negotiator(party("R", w, [f"r{i}" for i in range(3)]), starts=False, peer="S")
    message = s.start()
    r.receive(message)
    assert "s0" in _strings(_peer_state(r))  # it does hold them while negotiating
    run = [s, r]
    # finish the exchange by hand
    msg = r._log[-1]
    turn_owner = 0
    while msg is not None:
        msg = run[turn_owner].receive(msg)
        turn_owner ^= 1
    assert s.finished and r.finished
    assert not {f"r{i}" for i in range(3)} & _strings(_peer_state(s))
    assert not {f"s{i}" for i in range(4)} & _strings(_peer_state(r))
    # Its own record keeps its own disclosures, not the peer's.
    for entry in r.transcript:
        if entry.sender == "S":
            assert entry.disclosed == () and entry.unknown == ()
        else:
            assert set(entry.disclosed) <= {"r0", "r1", "r2"}
    assert [e.disclosed for e in r.transcript if e.sender == "R" and e.kind is Kind.OFFER] \
        == [("r0",), ("r1",), ("r2",)]
    assert [e.offer_size for e in r.transcript if e.sender == "S" and e.kind is Kind.OFFER] \
        == [1, 2, 3, 4]


def test_negotiate_merges_both_records_into_the_full_transcript():
    w = {"a": 1, "b": 1, "x": 1}
    result = negotiate(party("A", w, ["a", "b"]), party("X", w, ["x"]), starter=1)
    assert [(e.sender, e.disclosed) for e in result.transcript[:3]] == [
        ("A", ("a",)), ("X", ("x",)), ("A", ("b",))]
    assert result.transcript[0] == TranscriptEntry(1, "A", Kind.OFFER, ("a",), 1, 1 - 1,
                                                   "counter-offer", ())
    assert result.transcript[-1] == TranscriptEntry(3, "A", Kind.OFFER, ("b",), 2, 2 - 1,
                                                    "accept", ())
    assert result.winner == 1  # a + b = 2 > 1


# -- turns, duplicates and faults -----------------------------------------------------------


def _pair(a_terms=("a", "b"), b_terms=("x", "y")):
    w = dict.fromkeys(a_terms + b_terms, 0)
    return (Negotiator(party("A", w, list(a_terms)), starts=True),
            Negotiator(party("B", w, list(b_terms)), starts=False))


def test_expects_filters_duplicates_and_out_of_turn_messages_without_changing_state():
    a, b = _pair()
    first = a.start()
    assert b.expects(first)
    reply = b.receive(first)
    before = (b.turn, b.rounds, b.transcript)
    assert not b.expects(first)  # duplicate
    assert not b.expects(Message(Kind.OFFER, 4, ("b",), 2))  # a turn ahead
    assert b.expects(Message(Kind.ACCEPT, 3))  # accepting b's offer is allowed
    assert not b.expects(Message(Kind.OFFER, 3, ("b",), 5))  # wrong size
    assert not b.expects(Message(Kind.OFFER, 3, (), 1))  # adds nothing
    with pytest.raises(ProtocolError, match="expected turn 3"):
        b.receive(first)
    assert (b.turn, b.rounds, b.transcript) == before
    assert a.expects(reply)


def test_a_repeated_term_is_refused_and_leaves_no_trace():
    a, b = _pair()
    b.receive(a.start())  # b has seen "a"
    with pytest.raises(ProtocolError, match="twice"):
        b.receive(Message(Kind.OFFER, 3, ("a",), 2))
    with pytest.raises(ProtocolError, match="twice"):
        b.receive(Message(Kind.OFFER, 3, ("q", "q"), 3))
    # The legitimate next offer still works, so the refused ones changed nothing.
    assert b.receive(Message(Kind.OFFER, 3, ("q",), 2)) == Message(Kind.OFFER, 4, ("y",), 2)


def test_accept_and_empty_are_refused_when_they_answer_no_offer():
    a, b = _pair(a_terms=())  # a starts with the empty offer
    assert not b.expects(Message(Kind.ACCEPT, 1))
    assert a.start() == Message(Kind.EMPTY, 1)
    assert not a.expects(Message(Kind.ACCEPT, 2))  # a offered nothing to accept
    assert not a.expects(Message(Kind.EMPTY, 2))  # nor anything to answer with the empty offer
    assert a.expects(Message(Kind.OFFER, 2, ("x",), 1))
    assert b.expects(Message(Kind.EMPTY, 1))  # turn 1 may be empty
    a2, b2 = _pair()
    b2.receive(a2.start())
    assert a2.expects(Message(Kind.ACCEPT, 2))  # a2 made an offer: it can be accepted
    a2.receive(Message(Kind.EMPTY, 2))
    late = Message(Kind.OFFER, a2.turn, ("z",), 1)  # the right turn, but the peer ran out
    assert not a2.expects(late)
    with pytest.raises(ProtocolError, match="after the peer's empty offer"):
        a2.receive(late)


def test_start_is_for_the_starter_and_only_once():
    a, b = _pair()
    with pytest.raises(ProtocolError):
        b.start()
    a.start()
    with pytest.raises(ProtocolError):
        a.start()
    assert not a.expects(Message(Kind.OFFER, 1, ("x",), 1))


def test_kind_as_plain_string_is_normalised():
    a, b = _pair()
    first = a.start()
    reply = b.receive(Message("offer", first.turn, first.added, first.size))  # type: ignore[arg-type]
    assert reply.kind is Kind.OFFER


def test_duplicating_channel_gives_the_same_result_and_dropping_stalls():
    w = {"a": 1, "b": 2, "x": 2}
    p1, p2 = party("A", w, ["a", "b"]), party("X", w, ["x"])
    clean = negotiate(p1, p2, starter=2)
    m1, m2 = Negotiator(p1, starts=False), Negotiator(p2, starts=True)
    channel = run_channel(m1, m2, starter=2, channel=InMemoryChannel(tamper=lambda r, m: [m, m]))
    assert (m1.outcome, m2.outcome, m1.rounds) == (*clean.outcomes, clean.rounds)
    assert channel.dropped == channel.delivered > 0
    m1, m2 = Negotiator(p1, starts=False), Negotiator(p2, starts=True)
    drop_third = InMemoryChannel(tamper=lambda r, m: [] if m.turn == 3 else [m])
    run_channel(m1, m2, starter=2, channel=drop_third)
    assert not m1.finished and not m2.finished
    m1.abort()
    assert m1.outcome is Outcome.NO_AGREEMENT and m1._seen is None


def test_run_pair_requires_a_valid_starter():
    a, b = _pair()
    with pytest.raises(ValueError):
        run_pair(a, b, starter=3)


# -- negotiate() ----------------------------------------------------------------------------


def test_random_starter_is_fair_recorded_and_reproducible():
    p1, p2 = party("A", {}, ["a"]), party("B", {}, ["b"])
    starters = [negotiate(p1, p2, rng=random.Random(seed)).starter for seed in range(400)]
    assert set(starters) == {1, 2}
    assert 150 < starters.count(1) < 250
    again = [negotiate(p1, p2, rng=random.Random(seed)).starter for seed in range(400)]
    assert again == starters


def test_negotiate_rejects_bad_options():
    p1, p2 = party("A", {}, ["a"]), party("B", {}, ["b"])
    with pytest.raises(InputError, match="starter"):
        negotiate(p1, p2, starter=3)
    with pytest.raises(InputError, match="either"):
        negotiate(p1, p2, strategy="declared", strategies=("declared", "maximal"))
    with pytest.raises(InputError, match="nonsense"):
        negotiate(p1, p2, strategy="nonsense")


def test_same_names_are_told_apart_and_result_serialises():
    w = {"a": 1}
    result = negotiate(party("U", w, ["a"]), party("U", w, ["a"]), starter=1)
    assert result.names == ("U (1)", "U (2)")
    data = json.loads(json.dumps(result.as_json()))
    assert data["starter"] == 1 and data["winner"] is None
    assert data["rounds"] == len(data["transcript"]) == 4
    assert data["transcript"][0]["sender"] == "U (1)"


def test_message_json_round_trip_and_bad_input():
    message = Message(Kind.OFFER, 3, ("x", "y"), 4)
    assert Message.from_json(json.loads(json.dumps(message.as_json()))) == message
    with pytest.raises(InputError, match="kind"):
        Message.from_json({"kind": "bribe", "turn": 1})
    with pytest.raises(InputError, match="turn"):
        Message.from_json({"kind": "offer", "turn": -1})
    with pytest.raises(InputError, match="added"):
        Message.from_json({"kind": "offer", "turn": 1, "added": [1]})


def test_duplicate_conditions_in_a_party_are_refused():
    with pytest.raises(InputError, match="twice"):
        Party("A", GradedSet({}), [StatusCondition("a", 1), StatusCondition("a", 2)])


def test_garbage_terms_are_refused_with_a_protocol_error():
    a, b = _pair()
    b.receive(a.start())
    bad = Message(Kind.OFFER, 3, (["not", "hashable"],), 2)  # type: ignore[arg-type]
    assert not b.expects(bad)
    with pytest.raises(ProtocolError, match="not a string"):
        b.receive(bad)
    with pytest.raises(ProtocolError, match="not a protocol message"):
        b.receive("offer")  # type: ignore[arg-type]
    assert b.receive(Message(Kind.OFFER, 3, ("q",), 2)).turn == 4


# -- one answer to "is this message allowed?" ----------------------------------------------


def _after_first_offer():
    """b has received a's first offer ("a") and answered with its own ("x"): turn 3 next."""
    a, b = _pair()
    b.receive(a.start())
    return b


_CANDIDATES = [
    Message(Kind.OFFER, 3, ("q",), 2),  # the valid next offer
    Message(Kind.OFFER, 3, (5,), 2),  # type: ignore[arg-type]  # hashable, not a string
    Message(Kind.OFFER, 3, (b"q",), 2),  # type: ignore[arg-type]
    Message(Kind.OFFER, 3, ["q"], 2),  # type: ignore[arg-type]  # a list from a decoder
    Message(Kind.OFFER, 3, "q", 2),  # type: ignore[arg-type]  # a string is not a term list
    Message(Kind.OFFER, True + 2, ("q",), 2),  # 3, computed: still an int
    Message(Kind.OFFER, 3.0, ("q",), 2),  # type: ignore[arg-type]
    Message(Kind.OFFER, 3, ("q",), 2.0),  # type: ignore[arg-type]
    Message(Kind.OFFER, 3, ("q",), True),  # type: ignore[arg-type]
    Message(Kind.OFFER, 3, ("a",), 2),  # "a" was disclosed at turn 1
    Message(Kind.OFFER, 3, ("q", "q"), 3),
    Message(Kind.EMPTY, 3),
    Message(Kind.EMPTY, 3, ("q",), 0),
    Message(Kind.ACCEPT, 3),
    Message(Kind.QUIT, 3),
    Message("accept", 3),  # type: ignore[arg-type]
    Message("bribe", 3),  # type: ignore[arg-type]
    Message(None, 3),  # type: ignore[arg-type]
    (Kind.OFFER, 3, ("q",)),
    "quit",
    None,
]


@pytest.mark.parametrize("message", _CANDIDATES, ids=repr)
def test_expects_and_receive_give_the_same_answer(message):
    # receive() raises exactly on what expects() rejects, and a refused message changes
    # nothing: the valid next offer is still taken afterwards.
    machine = _after_first_offer()
    allowed = machine.expects(message)
    before = (machine.state, machine.turn, machine.rounds, machine.transcript)
    try:
        machine.receive(message)
    except ProtocolError:
        taken = False
        assert (machine.state, machine.turn, machine.rounds, machine.transcript) == before
        assert machine.receive(Message(Kind.OFFER, 3, ("q",), 2)) is not None
    else:
        taken = True
    assert taken == allowed


def test_a_term_that_is_not_a_string_is_refused_by_receive_too():
    machine = _after_first_offer()
    with pytest.raises(ProtocolError, match="not a string"):
        machine.receive(Message(Kind.OFFER, 3, (5,), 2))  # type: ignore[arg-type]


def _machine_in(state: State) -> Negotiator:
    a, b = _pair()
    if state is State.STARTING:
        return a
    if state is State.FIRST:
        return b
    if state is State.AFTER_OFFER:
        return _after_first_offer()
    if state is State.AFTER_OFFER_PEER_EMPTY:
        a.start()
        a.receive(Message(Kind.EMPTY, 2))
        return a
    if state is State.AFTER_EMPTY:
        lone, other = _pair(a_terms=(), b_terms=("x",))
        other.receive(lone.start())  # other offers x at turn 2
        lone.receive(Message(Kind.OFFER, 2, ("x",), 1))  # lone has nothing: empty at turn 3
        return lone
    a.start()
    a.receive(Message(Kind.QUIT, 2))
    return a


@pytest.mark.parametrize("state", list(State), ids=str)
def test_the_transition_table_decides_which_kind_may_arrive(state):
    machine = _machine_in(state)
    assert machine.state is state
    turn = machine.turn
    peer_offered = 1 if state in (State.AFTER_OFFER, State.AFTER_EMPTY) else 0
    fresh_offer = Message(Kind.OFFER, turn, ("fresh",), peer_offered + 1)
    well_formed = {Kind.OFFER: fresh_offer, Kind.EMPTY: Message(Kind.EMPTY, turn),
                   Kind.QUIT: Message(Kind.QUIT, turn), Kind.ACCEPT: Message(Kind.ACCEPT, turn)}
    allowed = {kind for kind, message in well_formed.items() if machine.expects(message)}
    assert allowed == set(TRANSITIONS[state])


def test_one_decision_for_every_layer():
    # Proceed or wait is one enum, defined by the negotiation layer; the transport and the
    # agent re-export it rather than keeping copies that could drift apart.
    import robethichor.agent
    import robethichor.transport
    from robethichor import negotiation

    assert robethichor.transport.Decision is negotiation.Decision
    assert robethichor.agent.Decision is negotiation.Decision
    assert [d.value for d in negotiation.Decision] == ["proceed", "wait"]
    assert negotiation.Reply.COUNTER_OFFER == "counter-offer"  # the transcript's own word
