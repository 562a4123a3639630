"""Every published run of the paper's evaluation, reproduced from the ontology path.

The published CSVs (tests/data/replication/published/) log each run once per
robot: ``user`` is the user that robot served, ``opponent`` the other one,
``result`` the outcome from that robot's view (winner / loser / no-agreement).
They do not say who started, so a row is reproduced when one of our two runs
of that pair (one per starter) gives that robot's user the same outcome after
the same number of rounds.

The files are the paper's JSON, loaded through ``robethichor.ontology``
(converted to RDF, validated with SHACL, graded sets by SPARQL) by the
experiment functions themselves, so these tests cover the whole path the
``experiment`` commands take.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path

import pytest

from robethichor.experiments import (
    ReplicationResult,
    ScalabilityResult,
    ScalabilityRun,
    replicate,
    scalability,
)

DATA = Path(__file__).parent.parent / "data" / "replication"
PUBLISHED = DATA / "published"
#: The scalability rows the reference semantics cover (500 has no published cases).
MAX_DISPOSITIONS = 300


def _rows(name: str) -> list[dict[str, str]]:
    with (PUBLISHED / name).open(newline="") as handle:
        return list(csv.DictReader(handle))


def _view(winner: object, me: object) -> str:
    """A run's outcome from the side of ``me``, one of two different users."""
    if winner is None:
        return "no-agreement"
    return "winner" if winner == me else "loser"


@pytest.fixture(scope="module")
def simulation() -> dict[str, ReplicationResult]:
    results = replicate(DATA / "simulation")
    return {result.context: result for result in results}


@pytest.fixture(scope="module")
def grid() -> ScalabilityResult:
    sizes = sorted({int(r["dispositions"]) for r in _rows("scalability_published.csv")
                    if int(r["dispositions"]) <= MAX_DISPOSITIONS})
    return scalability(DATA / "scalability", dispositions=sizes)


SIMULATION_GROUPS = sorted({(r["setting"], r["context"])
                            for r in _rows("simulation_published.csv")})


@pytest.mark.parametrize(("setting", "context"), SIMULATION_GROUPS)
def test_every_published_scenario_row_is_one_of_our_two_runs(
    simulation: dict[str, ReplicationResult], setting: str, context: str
) -> None:
    result = simulation[context]
    rows = [r for r in _rows("simulation_published.csv")
            if (r["setting"], r["context"]) == (setting, context)]
    mismatches = []
    for row in rows:
        me, other = row["user"], row["opponent"]
        ours = {(_view(run.winner, me), run.rounds)
                for run in result.runs if set(run.users) == {me, other}}
        assert len(ours) >= 1, f"no run of {me} vs {other}"
        if (row["result"], int(row["rounds"])) not in ours:
            mismatches.append((me, other, row["result"], row["rounds"], sorted(ours)))
    assert rows and not mismatches, mismatches


def test_scenarios_run_every_pair_with_each_starter(
    simulation: dict[str, ReplicationResult],
) -> None:
    published = _rows("simulation_published.csv")
    for context, result in simulation.items():
        personas = {r["user"] for r in published if r["context"] == context}
        assert set(result.personas) == personas
        pairs = len(personas) * (len(personas) - 1) // 2
        assert len(result.runs) == 2 * pairs
        for x, y in result.pairs():
            starters = sorted(run.starter for run in result.runs if run.users == (x, y))
            assert starters == sorted([x, y])


def _published_agreement_pairs(context: str) -> tuple[int, int]:
    """(pairs that always agreed, pairs) in the published logs of ``context``."""
    outcomes: dict[frozenset[str], set[str]] = defaultdict(set)
    for row in _rows("simulation_published.csv"):
        if row["context"] == context:
            outcomes[frozenset((row["user"], row["opponent"]))].add(row["result"])
    agreed = sum("no-agreement" not in seen for seen in outcomes.values())
    return agreed, len(outcomes)


@pytest.mark.parametrize(("context", "paper"), [("airport", (35, 45)), ("hospital", (33, 45))])
def test_agreement_rates_match_the_published_runs_and_the_paper(
    simulation: dict[str, ReplicationResult], context: str, paper: tuple[int, int]
) -> None:
    summary = simulation[context].summary()
    ours = (summary["agreements"], summary["pairs"])
    assert ours == _published_agreement_pairs(context)
    assert ours == paper  # the paper: 140/180 runs at the airport, 132/180 at the hospital
    published_runs = [r for r in _rows("simulation_published.csv") if r["context"] == context]
    agreed_rows = sum(r["result"] != "no-agreement" for r in published_runs)
    assert summary["agreement_runs"] / summary["runs"] == agreed_rows / len(published_runs)


def test_hospital_pair_a_i_is_the_only_starter_dependent_pair(
    simulation: dict[str, ReplicationResult],
) -> None:
    # SEMANTICS.md: each side's last offer beats the other's full status, so the
    # one who discloses everything first wins; no other pair depends on the starter.
    assert simulation["hospital"].summary()["starter_dependent_pairs"] == [["A", "I"]]
    assert set(simulation["hospital"].winners("A", "I")) == {"A", "I"}
    assert simulation["airport"].summary()["starter_dependent_pairs"] == []


def _our_views(runs: dict[tuple[int, ...], ScalabilityRun],
               row: dict[str, str]) -> set[tuple[str, int]]:
    """(outcome for the row's user, rounds) of our two runs of that pair, one per starter."""
    n, p = int(row["dispositions"]), int(row["percent_active"])
    me, other = int(row["user"]), int(row["opponent"])
    i_start = runs[n, p, me, other]  # me is party 1 and starts
    other_starts = runs[n, p, other, me]  # me is party 2, the other starts
    party_view = {1: "winner", 2: "loser", None: "no-agreement"}
    opponent_view = {1: "loser", 2: "winner", None: "no-agreement"}
    return {(party_view[i_start.winner_party], i_start.rounds),
            (opponent_view[other_starts.winner_party], other_starts.rounds)}


@pytest.fixture(scope="module")
def grid_runs(grid: ScalabilityResult) -> dict[tuple[int, ...], ScalabilityRun]:
    return {(r.dispositions, r.percent_active, *r.users): r for r in grid.runs}


def _scalability_rows(setting: str) -> list[dict[str, str]]:
    return [r for r in _rows("scalability_published.csv")
            if r["setting"] == setting and int(r["dispositions"]) <= MAX_DISPOSITIONS]


@pytest.mark.slow
def test_every_published_scalability_row_is_one_of_our_two_runs(grid_runs) -> None:
    """The 5,000 off-robot rows with n <= 300 (the paper's full grid), every one."""
    rows = _scalability_rows("offrobot")
    mismatches = [(row, sorted(_our_views(grid_runs, row))) for row in rows
                  if (row["result"], int(row["rounds"])) not in _our_views(grid_runs, row)]
    assert len(rows) >= 5000
    assert not mismatches, f"{len(mismatches)} of {len(rows)} rows differ: {mismatches[:5]}"


@pytest.mark.slow
def test_on_robot_rows_are_our_runs_except_duplicated_log_lines(grid_runs) -> None:
    """The on-robot logs (n <= 100) repeat some runs; each logged run has a row we reproduce.

    A robot that logged the same pair twice may carry one garbled line (one on
    record: a user against itself at n = 50, p = 100 %, "winner" after 1 round,
    next to the "no-agreement" after 102 rounds it also logged); every row is
    either reproduced, or a duplicate of a reproduced row of the same robot and pair.
    """
    rows = _scalability_rows("onrobot")
    by_key: dict[tuple[str, ...], list[bool]] = defaultdict(list)
    for row in rows:
        key = tuple(row[k] for k in ("robot", "dispositions", "percent_active", "user",
                                     "opponent"))
        by_key[key].append((row["result"], int(row["rounds"])) in _our_views(grid_runs, row))
    unexplained = {k: ok for k, ok in by_key.items() if not all(ok) and
                   (len(ok) < 2 or not any(ok))}
    assert rows and not unexplained, unexplained


@pytest.mark.slow
def test_scalability_grid_is_every_ordered_pair_of_every_configuration(
    grid: ScalabilityResult,
) -> None:
    published = {(int(r["dispositions"]), int(r["percent_active"]))
                 for r in _rows("scalability_published.csv")
                 if int(r["dispositions"]) <= MAX_DISPOSITIONS}
    table = {(c.dispositions, c.percent_active): c for c in grid.table()}
    assert set(table) == published
    for (n, p), cell in table.items():
        users = {u for r in grid.runs if (r.dispositions, r.percent_active) == (n, p)
                 for u in r.users}
        assert cell.runs == len(users) ** 2
        pairs = {r.users for r in grid.runs if (r.dispositions, r.percent_active) == (n, p)}
        assert pairs == {(i, j) for i in users for j in users}
    assert all(run.starter == run.users[0] for run in grid.runs)
