"""Offer strategies: what each discloses, in which order, and the deadline rule."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from robethichor import GradedSet, InputError, StatusCondition
from robethichor.negotiation import (
    STRATEGY_NAMES,
    BatchStrategy,
    DeadlineStrategy,
    DeclaredStrategy,
    Kind,
    MaximalStrategy,
    MinimalStrategy,
    Negotiator,
    Party,
    Strategy,
    negotiate,
    plan_for,
    strategy_from_name,
)


def make_party(weights, declared, private=(), name="P"):
    """``declared`` lists (term, order); list position is deliberately not the order."""
    conditions = [StatusCondition(t, order, disclosable=t not in private)
                  for t, order in declared]
    return Party(name, GradedSet(dict(weights)), conditions)


W = {"a": 1, "b": 5, "c": 3, "d": 5, "e": 0, "secret": 9}
P = make_party(W, [("c", 3), ("a", 1), ("secret", 2), ("e", 5), ("b", 2), ("d", 4)],
               private={"secret"})


def offers(strategy, party=P):
    return plan_for(strategy, party)


def test_names_round_trip():
    for name, cls in [("declared", DeclaredStrategy), ("minimal", MinimalStrategy),
                      ("maximal", MaximalStrategy), ("batch:3", BatchStrategy),
                      ("deadline:7", DeadlineStrategy)]:
        strategy = strategy_from_name(name)
        assert isinstance(strategy, cls)
        assert strategy.name == name == str(strategy)
        assert strategy_from_name(strategy.name) == strategy
    assert strategy_from_name(" Batch:2 ") == BatchStrategy(2)


@pytest.mark.parametrize("bad", ["", "greedy", "batch", "batch:0", "batch:x", "deadline:",
                                 "deadline:-3", "maximal:2"])
def test_bad_names_name_the_value_and_the_choices(bad):
    with pytest.raises(InputError) as info:
        strategy_from_name(bad)
    assert repr(bad) in str(info.value)
    for choice in STRATEGY_NAMES:
        assert choice in str(info.value)


def test_declared_follows_the_declared_order_and_skips_private():
    assert offers(DeclaredStrategy()) == (("a",), ("b",), ("c",), ("d",), ("e",))


def test_minimal_discloses_the_heaviest_own_conditions_first_ties_in_declared_order():
    # b and d both weigh 5: b (order 2) before d (order 4); then c 3, a 1, e 0.
    assert offers(MinimalStrategy()) == (("b",), ("d",), ("c",), ("a",), ("e",))


def test_maximal_is_one_offer_and_none_without_disclosable_conditions():
    assert offers(MaximalStrategy()) == (("a", "b", "c", "d", "e"),)
    only_private = make_party(W, [("secret", 1)], private={"secret"})
    assert offers(MaximalStrategy(), only_private) == ()


def test_batch_discloses_k_more_per_offer():
    assert offers(BatchStrategy(2)) == (("a", "b"), ("c", "d"), ("e",))
    assert offers(BatchStrategy(1)) == offers(DeclaredStrategy())
    assert offers(BatchStrategy(10)) == offers(MaximalStrategy())
    with pytest.raises(InputError):
        BatchStrategy(0)


def test_batch_cuts_rounds():
    zero = {f"t{i}": 0 for i in range(12)}
    p1 = make_party(zero, [(f"t{i}", i) for i in range(6)], name="1")
    p2 = make_party(zero, [(f"t{i}", i) for i in range(6, 12)], name="2")
    assert negotiate(p1, p2, starter=1, strategy="declared").rounds == 2 * 6 + 2
    assert negotiate(p1, p2, starter=1, strategy="batch:3").rounds == 2 * 2 + 2
    assert negotiate(p1, p2, starter=1, strategy="maximal").rounds == 2 * 1 + 2


def _deadline_run(deadline, n=6):
    zero = {f"t{i}": 0 for i in range(2 * n)}
    p1 = make_party(zero, [(f"t{i}", i) for i in range(n)], name="1")
    p2 = make_party(zero, [(f"t{i}", i) for i in range(n, 2 * n)], name="2")
    return negotiate(p1, p2, starter=1, strategy=f"deadline:{deadline}")


def test_deadline_concedes_on_each_partys_last_turn_then_quits():
    result = _deadline_run(5)
    kinds_sizes = [(e.kind, e.offer_size) for e in result.transcript]
    # Turns 1-3 one by one; turn 4 (party 2's last before R = 5) and turn 5 (party 1's)
    # disclose everything left; turn 6 > R quits.
    assert kinds_sizes == [(Kind.OFFER, 1), (Kind.OFFER, 1), (Kind.OFFER, 2),
                           (Kind.OFFER, 6), (Kind.OFFER, 6), (Kind.QUIT, 0)]
    assert result.rounds == 5 + 1 and not result.agreement
    assert result.transcript[3].disclosed == tuple(f"t{i}" for i in range(7, 12))


def test_a_far_deadline_changes_nothing():
    assert _deadline_run(100).rounds == 2 * 6 + 2
    assert [e.offer_size for e in _deadline_run(100).transcript][:4] == [1, 1, 2, 2]


def test_an_offer_made_before_the_deadline_can_still_be_accepted():
    # Party 1's concession at turn R = 3 beats party 2's own status; party 2 accepts at
    # the slot of turn 4 > R instead of quitting.
    w = {"a": 1, "b": 1, "c": 1, "x": 2}
    p1 = make_party(w, [("a", 1), ("b", 2), ("c", 3)], name="1")
    p2 = make_party(w, [("x", 1)], name="2")
    result = negotiate(p1, p2, starter=1, strategy="deadline:3")
    assert (result.winner, result.rounds) == (1, 3)
    assert result.transcript[2].offer_size == 3 and result.transcript[2].decision == "accept"


def test_deadline_one_means_one_maximal_offer():
    result = _deadline_run(1)
    assert [(e.kind, e.offer_size) for e in result.transcript] == [(Kind.OFFER, 6),
                                                                    (Kind.QUIT, 0)]


@dataclass(frozen=True)
class Leaky(Strategy):
    leak: str

    @property
    def name(self):
        return f"leaky:{self.leak}"

    def increments(self, party):
        return ((self.leak,),)


@pytest.mark.parametrize("leak", ["secret", "not-a-condition"])
def test_plan_check_stops_a_strategy_that_discloses_private_or_false_conditions(leak):
    with pytest.raises(ValueError, match=leak):
        Negotiator(P, strategy=Leaky(leak), starts=True)


@dataclass(frozen=True)
class Repeats(Strategy):
    @property
    def name(self):
        return "repeats"

    def increments(self, party):
        return (("a",), ("a", "b"))


@dataclass(frozen=True)
class EmptyStep(Strategy):
    @property
    def name(self):
        return "empty-step"

    def increments(self, party):
        return (("a",), ())


def test_plan_check_requires_strict_supersets():
    with pytest.raises(ValueError, match="twice"):
        plan_for(Repeats(), P)
    with pytest.raises(ValueError, match="empty"):
        plan_for(EmptyStep(), P)


def test_per_party_strategies():
    w = {"a": 0, "b": 0, "x": 0, "y": 0}
    p1 = make_party(w, [("a", 1), ("b", 2)], name="1")
    p2 = make_party(w, [("x", 1), ("y", 2)], name="2")
    result = negotiate(p1, p2, starter=1, strategies=("maximal", DeclaredStrategy()))
    assert result.strategies == ("maximal", "declared")
    assert [e.offer_size for e in result.transcript if e.kind is Kind.OFFER] == [2, 1, 2]


class EveryOther(Strategy):
    """A custom, unhashable strategy (a plain class with a list attribute)."""

    def __init__(self):
        self.seen = []

    __hash__ = None  # type: ignore[assignment]

    @property
    def name(self):
        return "every-other"

    def increments(self, party):
        self.seen.append(party.name)
        terms = [c.term for c in party.disclosable]
        return tuple(tuple(terms[i : i + 2]) for i in range(0, len(terms), 2))


def test_custom_unhashable_strategies_work_uncached():
    strategy = EveryOther()
    assert strategy_from_name(strategy) is strategy
    assert plan_for(strategy, P) == (("a", "b"), ("c", "d"), ("e",))
    plan_for(strategy, P)
    assert strategy.seen == ["P", "P"]  # derived each time, never cached
    result = negotiate(P, make_party({}, [("z", 1)], name="Z"), starter=1, strategy=strategy)
    assert [e.offer_size for e in result.transcript if e.sender == "P"][:3] == [2, 4, 5]
