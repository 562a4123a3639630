"""Plain-language explanations of negotiation outcomes."""

from __future__ import annotations

import pytest
from paper_personas import PAPER, persona

from robethichor import Contribution, GradedSet, StatusCondition
from robethichor._model import local_name
from robethichor.negotiation import (
    Decision,
    Party,
    explain,
    explain_one_side,
    negotiate,
    ordinal,
)


def test_agreement_names_the_offer_and_adds_up_the_receivers_weights():
    a, b = persona("A", "hospital"), persona("B", "hospital")
    result = negotiate(a, b, starter=1)
    accepted = [t for e in result.transcript if e.sender == "A" for t in e.disclosed]
    terms = " + ".join(f"{local_name(t)} ({b.graded.weight(t)})" for t in accepted)
    total = sum(b.graded.weight(t) for t in accepted)
    own = sum(b.graded.weight(c.term) for c in b.conditions)
    assert total > own
    text = result.explanation
    assert f"B accepted A's {ordinal(len(accepted))} offer" in text
    assert f"in B's profile for hospital, {terms} = {total} exceeds B's own {own}" in text
    assert "A wins" in text
    assert explain(result, a, b) == text
    assert result.parties == (a, b)


@pytest.mark.parametrize("starter", [1, 2])
def test_no_agreement_says_no_offer_beat_the_receivers_status_and_names_the_fallback(starter):
    a, b = persona("A", "airport"), persona("B", "airport")
    result = negotiate(a, b, starter=starter)
    text = result.explanation
    assert "No agreement after 10 rounds" in text
    assert "first come, first served" in text
    a_offer = [c.term for c in a.conditions]
    worth = sum(b.graded.weight(t) for t in a_offer)
    b_own = sum(b.graded.weight(c.term) for c in b.conditions)
    assert f"A's fullest offer ({len(a_offer)} conditions, its fourth) was worth {worth} in " \
           f"B's profile for airport, not more than B's own {b_own}" in text
    assert f"{'AB'[starter - 1]} started." in text


def test_private_conditions_are_counted_never_named():
    w = {"s": 2, "pub": 1, "hidden_thing": 5}
    sender = Party("S", GradedSet(w), [StatusCondition("s", 1)])
    receiver = Party("R", GradedSet(w), [StatusCondition("pub", 1),
                                         StatusCondition("hidden_thing", 2, disclosable=False)])
    text = negotiate(sender, receiver, starter=1).explanation
    assert "hidden_thing" not in text
    assert "1 private condition" in text


def test_unknown_terms_and_labels_and_contributions():
    graded = GradedSet(
        {"iri:inj": 3, "iri:r": 1},
        context_class="iri:Airport",
        contributions={"iri:inj": (Contribution("iri:t1", "iri:d1", 3, 1),
                                   Contribution("iri:t1", "iri:d9", None, 1))},
        labels={"iri:inj": "injured", "iri:d1": "mobility", "iri:Airport": "airport"},
    )
    receiver = Party("R", graded, [StatusCondition("iri:r", 1)])
    sender = Party("S", GradedSet({"iri:inj": 1, "iri:alien": 1}),
                   [StatusCondition("iri:alien", 1), StatusCondition("iri:inj", 2)])
    result = negotiate(sender, receiver, starter=1)
    text = result.explanation
    assert "R accepted S's second offer" in text
    assert "in R's profile for airport, alien (0) + injured (3) = 3 exceeds R's own 1" in text
    assert "do not know alien" in text
    assert "injured activates mobility (grade 3), d9 (not graded: 0)" in text


def test_long_offers_are_summarised():
    terms = [f"t{i}" for i in range(20)]
    sender = Party("S", GradedSet({}), [StatusCondition(t, i) for i, t in enumerate(terms)])
    receiver = Party("R", GradedSet(dict.fromkeys(terms, 1)), [StatusCondition("own", 1)])
    text = negotiate(sender, receiver, starter=1, strategy="maximal").explanation
    assert "t0 (1)" in text and "t19" not in text
    assert "13 more (13) = 20 exceeds R's own 0" in text


def test_deadline_quit_and_empty_handed_party_are_explained():
    zero = {f"t{i}": 0 for i in range(8)}
    p1 = Party("1", GradedSet(zero), [StatusCondition(f"t{i}", i) for i in range(4)])
    p2 = Party("2", GradedSet(zero), [StatusCondition(f"t{i}", i) for i in range(4, 8)])
    text = negotiate(p1, p2, starter=1, strategy="deadline:3").explanation
    assert "quit at turn 4: its deadline (deadline:3) had passed" in text
    nothing = Party("N", GradedSet({}), [])
    assert "N had nothing it may disclose" in negotiate(nothing, p1, starter=1).explanation


@pytest.mark.parametrize(("n", "word"), [(1, "first"), (3, "third"), (10, "tenth"),
                                         (11, "11th"), (12, "12th"), (21, "21st"),
                                         (22, "22nd"), (23, "23rd"), (111, "111th")])
def test_ordinal(n, word):
    assert ordinal(n) == word


def test_one_sided_explanations_use_only_the_partys_own_record():
    # The one one-sided explanation (what a robot over the network says) is written from
    # the machine's own transcript: its own disclosures in full, only sizes of the peer's.
    a, b = persona("A", "hospital"), persona("B", "hospital")
    result = negotiate(a, b, starter=2)
    m_a, m_b = result._machines
    common = {"reason": "agreement", "rounds": result.rounds, "first_come": None}
    winner_text = explain_one_side(me="A", peer="B", outcome="winner",
                                   decision=Decision.PROCEED, transcript=m_a.transcript,
                                   labels=a.graded.label, **common)
    loser_text = explain_one_side(me="B", peer="A", outcome="loser",
                                  decision=Decision.WAIT, transcript=m_b.transcript,
                                  labels=b.graded.label, **common)
    accepted = result.transcript[-1]
    assert f"B accepted our offer at turn {accepted.turn}" in winner_text
    assert a.graded.label(PAPER + "injured") in winner_text  # its own disclosures
    assert f"At turn {accepted.turn} A's offer of {accepted.offer_size} condition" in loser_text
    for term in accepted.disclosed:  # the peer's terms never reach the loser's explanation
        assert b.graded.label(term) not in loser_text and term not in loser_text
