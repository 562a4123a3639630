"""Properties of every negotiation, on random graded sets and statuses (hypothesis).

Random parties mix private conditions, terms the other side's ontologies do not
know, conditions their own ontologies do not know, and negative weights.
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from robethichor import GradedSet, StatusCondition
from robethichor.negotiation import Kind, Outcome, Party, negotiate, plan_for, strategy_from_name

POOL = [f"c{i}" for i in range(12)]
STRATEGIES = st.one_of(
    st.sampled_from(["declared", "minimal", "maximal", "batch:2", "batch:3"]),
    st.integers(1, 30).map(lambda r: f"deadline:{r}"),
)


@st.composite
def parties(draw, name: str) -> Party:
    known = draw(st.lists(st.sampled_from(POOL), unique=True, max_size=len(POOL)))
    weights = {t: draw(st.integers(-5, 5)) for t in known}
    terms = draw(st.lists(st.sampled_from(POOL), unique=True, max_size=8))
    orders = draw(st.permutations(list(range(1, len(terms) + 1))))
    private = draw(st.sets(st.sampled_from(terms))) if terms else set()
    conditions = [StatusCondition(t, o, disclosable=t not in private)
                  for t, o in zip(terms, orders, strict=True)]
    return Party(name, GradedSet(weights), conditions)


def reference(p1: Party, p2: Party, starter: int) -> tuple[int | None, int]:
    """SEMANTICS.md transcribed directly (declared order, re-summing each offer)."""
    def offers(p):
        terms = [c.term for c in sorted(p.conditions, key=lambda c: c.order) if c.disclosable]
        return [terms[: i + 1] for i in range(len(terms))]

    def full(p):
        return sum(p.graded.weight(c.term) for c in p.conditions)

    ps = {1: p1, 2: p2}
    offer_sets = {1: offers(p1), 2: offers(p2)}
    index = {1: 0, 2: 0}
    sender, received, rounds = starter, None, 0  # received None = empty (or nothing yet)
    while True:
        if index[sender] < len(offer_sets[sender]):
            sent = offer_sets[sender][index[sender]]
            index[sender] += 1
        elif received is not None or rounds == 0:
            sent = None  # the empty offer
        else:
            return None, rounds + 1  # quit
        rounds += 1
        receiver = 3 - sender
        if sent is not None:
            r = ps[receiver]
            if sum(r.graded.weight(t) for t in sent) - full(r) > 0:
                return sender, rounds
        received, sender = sent, receiver


def check_common(result, p1: Party, p2: Party) -> None:
    parties_ = (p1, p2)
    names = result.names
    # complementary outcomes
    if result.agreement:
        assert sorted(result.outcomes) == sorted([Outcome.WINNER, Outcome.LOSER])
        assert result.outcomes[result.winner - 1] is Outcome.WINNER
    else:
        assert result.outcomes == (Outcome.NO_AGREEMENT, Outcome.NO_AGREEMENT)
    assert len(result.transcript) == result.rounds
    assert [e.turn for e in result.transcript] == list(range(1, result.rounds + 1))
    for i, (party, name) in enumerate(zip(parties_, names, strict=True)):
        allowed = {c.term for c in party.conditions if c.disclosable}
        disclosed: list[str] = []
        last_size = 0
        receiver = parties_[1 - i]
        for entry in result.transcript:
            if entry.sender != name:
                continue
            if entry.kind is Kind.OFFER:
                assert entry.disclosed, "an offer adds at least one condition"
                disclosed.extend(entry.disclosed)
                assert entry.offer_size == len(disclosed) > last_size  # strict superset
                last_size = entry.offer_size
                assert entry.unknown == tuple(t for t in entry.disclosed
                                              if not receiver.graded.knows(t))
                assert entry.utility == (sum(receiver.graded.weight(t) for t in disclosed)
                                         - sum(receiver.graded.weight(c.term)
                                               for c in receiver.conditions))
            else:
                assert entry.disclosed == () and entry.utility is None
        assert set(disclosed) <= allowed, "never a false or private condition"
        assert len(disclosed) == len(set(disclosed))


@settings(max_examples=150, deadline=None)
@given(parties("A"), parties("B"), st.sampled_from([1, 2]), STRATEGIES, STRATEGIES)
def test_every_strategy_terminates_with_complementary_outcomes_and_honest_offers(
    p1, p2, starter, s1, s2
):
    result = negotiate(p1, p2, starter=starter, strategies=(s1, s2))
    o1 = len(plan_for(strategy_from_name(s1), p1))
    o2 = len(plan_for(strategy_from_name(s2), p2))
    assert result.rounds <= 2 * max(o1, o2) + 2
    check_common(result, p1, p2)


@settings(max_examples=200, deadline=None)
@given(parties("A"), parties("B"), st.sampled_from([1, 2]))
def test_declared_matches_the_reference_semantics(p1, p2, starter):
    result = negotiate(p1, p2, starter=starter)
    assert (result.winner, result.rounds) == reference(p1, p2, starter)
    check_common(result, p1, p2)
    if not result.agreement:
        mine = sum(c.disclosable for c in (p1, p2)[starter - 1].conditions)
        theirs = sum(c.disclosable for c in (p1, p2)[2 - starter].conditions)
        assert result.rounds == 2 * max(mine, theirs) + (1 if mine > theirs else 2)


@settings(max_examples=100, deadline=None)
@given(parties("A"), parties("B"), st.sampled_from([1, 2]), STRATEGIES)
def test_own_records_never_hold_the_peers_terms(p1, p2, starter, strategy):
    result = negotiate(p1, p2, starter=starter, strategy=strategy)
    for i, machine in enumerate(result._machines):
        own = result.names[i]
        for entry in machine.transcript:
            if entry.sender != own:
                assert entry.disclosed == () and entry.unknown == ()
        assert machine._seen is None
