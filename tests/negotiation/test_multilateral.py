"""k-party negotiation: reduction to the bilateral protocol, one order for all, bound, privacy."""

from __future__ import annotations

import json
import random
from itertools import combinations
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robethichor import GradedSet, StatusCondition
from robethichor.cli import main
from robethichor.negotiation import (
    Basis,
    Kind,
    PairOutcome,
    Party,
    negotiate,
    negotiate_multilateral,
    pair_bound,
    rank,
)

# Terms that cannot occur by accident in names or prose, so a leak is visible.
POOL = [f"urn:cond:secret{i:02d}" for i in range(10)]


@st.composite
def parties(draw, name: str) -> Party:
    known = draw(st.lists(st.sampled_from(POOL), unique=True, max_size=len(POOL)))
    weights = {t: draw(st.integers(-3, 6)) for t in known}
    terms = draw(st.lists(st.sampled_from(POOL), unique=True, max_size=6))
    private = draw(st.sets(st.sampled_from(terms))) if terms else set()
    conditions = [StatusCondition(t, i, disclosable=t not in private)
                  for i, t in enumerate(terms, start=1)]
    return Party(name, GradedSet(weights), conditions)


@st.composite
def groups(draw, low: int = 3, high: int = 6) -> list[Party]:
    k = draw(st.integers(low, high))
    return [draw(parties(f"R{i}")) for i in range(k)]


@pytest.mark.slow  # seconds
@settings(max_examples=150, deadline=None)
@given(parties("A"), parties("B"), st.sampled_from([0, 1]), st.booleans())
def test_two_parties_give_exactly_the_bilateral_outcome(p1, p2, starter, late_first):
    arrivals = (5.0, 1.0) if late_first else (1.0, 5.0)
    multi = negotiate_multilateral([p1, p2], arrivals=arrivals, starters={(0, 1): starter})
    bilateral = negotiate(p1, p2, starter=starter + 1)
    ((pair, result),) = multi.pairs
    assert pair == (0, 1)
    assert (result.winner, result.rounds, result.starter) == \
        (bilateral.winner, bilateral.rounds, bilateral.starter)
    assert result.transcript == bilateral.transcript
    assert result.explanation == bilateral.explanation
    assert multi.rounds == bilateral.rounds
    if bilateral.winner is not None:
        winner = ("A", "B")[bilateral.winner - 1]
        assert multi.order[0] == winner and multi.outcomes[0].basis is Basis.AGREEMENT
    else:  # the hard-ethics fallback: first come, first served
        assert multi.order == (("B", "A") if late_first else ("A", "B"))
        assert multi.outcomes[0].basis is Basis.FIRST_COME
    assert not multi.cyclic


def _check_order(result, group) -> None:
    names = [p.name for p in group]
    assert sorted(result.order) == sorted(names), "a total order of every robot"
    assert [p.position for p in result.places] == list(range(1, len(group) + 1))
    position = {name: i for i, name in enumerate(result.order)}
    overruled = {(e.first, e.second) for e, _ in result.overruled}
    assert len(result.outcomes) == len(list(combinations(names, 2)))
    for outcome in result.outcomes:
        respected = position[outcome.first] < position[outcome.second]
        assert respected == ((outcome.first, outcome.second) not in overruled)
    for edge, path in result.overruled:
        # the overruling chain runs from the edge's loser back to its winner through locked
        # edges, each at least as strong (agreement before first come)
        assert path[0] == edge.second and path[-1] == edge.first
        for a, b in zip(path, path[1:], strict=False):
            assert position[a] < position[b]
            step = next(o for o in result.outcomes if {o.first, o.second} == {a, b})
            assert (step.first, step.second) == (a, b)
            if edge.basis is Basis.AGREEMENT:
                assert step.basis is Basis.AGREEMENT


@pytest.mark.slow  # seconds
@settings(max_examples=120, deadline=None)
@given(groups(), st.sampled_from(["first", "last", "random"]), st.integers(0, 99))
def test_order_is_total_and_respects_every_edge_not_overruled(group, rule, seed):
    result = negotiate_multilateral(group, starters=rule, rng=random.Random(seed))
    _check_order(result, group)
    assert result.cyclic == bool(result.overruled)


@pytest.mark.slow  # seconds
@settings(max_examples=120, deadline=None)
@given(groups(), st.randoms(use_true_random=False))
def test_every_robot_computes_the_same_order_from_the_shared_outcome_bits(group, rnd):
    result = negotiate_multilateral(group, starters="first")
    arrivals = dict(zip(result.names, result.arrivals, strict=True))
    # Each robot receives the others' reports in its own order and lists the members in
    # its own order; the order it computes must not depend on either.
    views = set()
    for _ in range(len(group)):
        outcomes = list(result.outcomes)
        members = list(result.names)
        rnd.shuffle(outcomes)
        rnd.shuffle(members)
        views.add(rank(members, arrivals, outcomes))
    assert views == {(result.order, result.overruled)}


@pytest.mark.slow  # seconds
@settings(max_examples=120, deadline=None)
@given(groups(2, 6), st.sampled_from(["declared", "minimal", "maximal", "batch:2"]))
def test_terminates_within_the_stated_bound(group, strategy):
    result = negotiate_multilateral(group, strategy=strategy)
    bound = 0
    for (i, j), pair in result.pairs:
        one = pair_bound(group[i], group[j], strategy)
        assert pair.rounds <= one
        bound += one
    assert result.rounds <= bound
    assert len(result.pairs) == len(group) * (len(group) - 1) // 2


@pytest.mark.slow  # seconds
@settings(max_examples=120, deadline=None)
@given(groups(2, 5), st.sampled_from(["first", "last"]))
def test_nothing_false_or_private_is_disclosed_and_the_reasons_name_no_condition(group, rule):
    result = negotiate_multilateral(group, starters=rule)
    allowed = {p.name: {c.term for c in p.conditions if c.disclosable} for p in group}
    counted = dict.fromkeys(result.names, 0)
    for (i, j), pair in result.pairs:
        names = {pair.names[0]: group[i].name, pair.names[1]: group[j].name}
        biggest: dict[str, int] = {}
        for entry in pair.transcript:
            who = names[entry.sender]
            assert set(entry.disclosed) <= allowed[who], "never false or private"
            if entry.kind is Kind.OFFER:
                biggest[who] = entry.offer_size
        for who, size in biggest.items():
            counted[who] += size
        for machine in pair._machines:
            assert machine._seen is None, "the peer's terms are dropped at the end"
    assert result.disclosures == counted
    order_text = json.dumps([p.as_json() for p in result.places]
                            + [o.as_json() for o in result.outcomes])
    assert not any(term in order_text for term in POOL)


def _edge(a: str, b: str, basis: Basis = Basis.AGREEMENT) -> PairOutcome:
    return PairOutcome(a, b, basis, 4, a)


def test_a_cycle_of_agreements_is_broken_at_its_last_ranked_edge() -> None:
    arrivals = {"A": 0.0, "B": 1.0, "C": 2.0}
    order, overruled = rank("ABC", arrivals, [_edge("A", "B"), _edge("B", "C"),
                                               _edge("C", "A")])
    # Edges are ranked by the winner's arrival: A>B, B>C locked, C>A closes the cycle.
    assert order == ("A", "B", "C")
    assert [(e.first, e.second) for e, _ in overruled] == [("C", "A")]
    assert overruled[0][1] == ("A", "B", "C")


def test_an_agreement_chain_overrules_first_come() -> None:
    arrivals = {"A": 0.0, "B": 1.0, "C": 2.0}
    # C > B and B > A by agreement; A before C only by first come: the agreements win.
    order, overruled = rank("ABC", arrivals, [_edge("A", "C", Basis.FIRST_COME),
                                               _edge("C", "B"), _edge("B", "A")])
    assert order == ("C", "B", "A")
    assert [(e.first, e.second, e.basis) for e, _ in overruled] == \
        [("A", "C", Basis.FIRST_COME)]


def test_rank_refuses_a_missing_or_doubled_pair() -> None:
    arrivals = {"A": 0.0, "B": 1.0, "C": 2.0}
    with pytest.raises(Exception, match="no outcome for the pair"):
        rank("ABC", arrivals, [_edge("A", "B"), _edge("B", "C")])
    with pytest.raises(Exception, match="two outcomes"):
        rank("AB", arrivals, [_edge("A", "B"), _edge("B", "A")])


def test_fewer_than_two_parties_is_an_input_error() -> None:
    with pytest.raises(Exception, match="at least 2 parties"):
        negotiate_multilateral([Party("A", GradedSet({}), [])])


# -- command line --------------------------------------------------------------------------

SIMULATION = Path(__file__).parent.parent / "data" / "replication" / "simulation"
DOMAIN = ["--domain", str(SIMULATION / "disposition_activation.json"),
          "--domain", str(SIMULATION / "ethical_implications.json")]


def _user(persona: str, context: str) -> list[str]:
    folder = SIMULATION / "personas" / persona
    return ["--user", str(folder / "ethic_profiles.json"),
            str(folder / f"user_status_{context}.json")]


@pytest.mark.slow  # seconds
def test_negotiate_with_three_users_prints_the_order_and_why(capsys) -> None:
    argv = ["negotiate", *DOMAIN, "--context", str(SIMULATION / "hospital" / "context.json"),
            *_user("A", "hospital"), *_user("B", "hospital"), *_user("C", "hospital"),
            "--first", "first"]
    assert main([*argv, "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    # Hospital: C beats A and B, A beats B (the bilateral replication's results).
    assert payload["order"] == ["C", "A", "B"]
    assert [p["name"] for p in payload["places"]] == ["C", "A", "B"]
    assert payload["cyclic"] is False
    assert len(payload["pairs"]) == 3
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "order:" in out and "C > A > B" in out


def test_negotiate_with_three_users_refuses_a_bilateral_first(capsys) -> None:
    argv = ["negotiate", *DOMAIN, "--context", str(SIMULATION / "hospital" / "context.json"),
            *_user("A", "hospital"), *_user("B", "hospital"), *_user("C", "hospital"),
            "--first", "2"]
    assert main(argv) == 2
    assert "--first must be one of first, last, random" in capsys.readouterr().err


@pytest.mark.slow  # seconds
def test_experiment_multilateral_reports_stability_cycles_disclosures_and_time(
        capsys, tmp_path) -> None:
    plot = tmp_path / "multi.png"
    argv = ["experiment", "multilateral", str(SIMULATION), "--parties", "3", "--parties", "4",
            "--context", "hospital", "--sample", "12", "--seed", "7", "--plot", str(plot),
            "--json"]
    assert main(argv) == 0
    payload = json.loads(capsys.readouterr().out)
    rows = {row["k"]: row for row in payload["summary"]}
    assert set(rows) == {3, 4} and all(row["subsets"] == 12 for row in rows.values())
    for run in payload["runs"]:
        assert len(run["orders"]) == len(payload["assignments"]) == 4
        assert run["stable"] == (len({tuple(o) for o in run["orders"]}) == 1)
        # only the starter-dependent pair A-I can move a place at the hospital
        if not run["stable"]:
            assert {"A", "I"} <= set(run["members"])
    assert plot.stat().st_size > 0
    # the same run again, as a table (no plot: drawn above): seeded, so the same figures
    assert main([a for a in argv[:-1] if a not in ("--plot", str(plot))]) == 0
    table = {int(cells[1]): cells for line in capsys.readouterr().out.splitlines()
             if (cells := [c.strip() for c in line.split("│")[1:-1]]) and cells[0] == "hospital"}
    assert set(table) == {3, 4}
    for k, row in rows.items():
        assert table[k][3:8] == [f"{row['stable_rate']:.1%}", f"{row['cyclic_rate']:.1%}",
                                 f"{row['mean_disclosures_per_party']:.1f}",
                                 str(row["max_disclosures_per_party"]),
                                 f"{row['mean_rounds']:.1f}"], (k, table[k], row)


def test_experiment_multilateral_rejects_an_impossible_k(capsys) -> None:
    assert main(["experiment", "multilateral", str(SIMULATION), "--parties", "11"]) == 2
    assert "--parties must be between 2 and 10" in capsys.readouterr().err
