"""Alice (persona A) and Bob (persona B), the paper's persona figure, from the command line.

The paper: "in the airport context, no agreement was reached [...]; in the
hospital context, Alice won the negotiation due to Bob's disposition in giving
precedence to injured people or with medical needs." The expected outcome and
rounds come from the published runs of A vs B; the negotiation runs through
``robethichor negotiate --json`` on the bundled Turtle personas and on the
paper's JSON files.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from robethichor._resources import data_dir
from robethichor.cli import main

DATA = Path(__file__).parent.parent / "data" / "replication"
SIMULATION = DATA / "simulation"
TURTLE = data_dir("examples") / "replication"


def _published(context: str) -> tuple[set[str], set[int]]:
    """Alice's results and the rounds of every published run of A vs B in ``context``."""
    with (DATA / "published" / "simulation_published.csv").open(newline="") as handle:
        rows = [r for r in csv.DictReader(handle)
                if r["context"] == context and {r["user"], r["opponent"]} == {"A", "B"}]
    flip = {"winner": "loser", "loser": "winner", "no-agreement": "no-agreement"}
    alice = {r["result"] if r["user"] == "A" else flip[r["result"]] for r in rows}
    return alice, {int(r["rounds"]) for r in rows}


def _argv(source: str, context: str, order: tuple[str, str]) -> list[str]:
    if source == "turtle":
        argv = ["negotiate", "--context", str(TURTLE / context / "context.ttl")]
        files = [(TURTLE / "personas" / p / "ethic_profiles.ttl",
                  TURTLE / "personas" / p / f"user_status_{context}.ttl") for p in order]
    else:
        argv = ["negotiate", "--domain", str(SIMULATION / "disposition_activation.json"),
                "--domain", str(SIMULATION / "ethical_implications.json"),
                "--context", str(SIMULATION / context / "context.json")]
        files = [(SIMULATION / "personas" / p / "ethic_profiles.json",
                  SIMULATION / "personas" / p / f"user_status_{context}.json") for p in order]
    for profile, status in files:
        argv += ["--user", str(profile), str(status)]
    return argv


def _negotiate(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    code = main([*argv, "--json"])
    out = capsys.readouterr().out
    assert code == 0
    return json.loads(out)


@pytest.mark.parametrize("source", ["turtle", "json"])
@pytest.mark.parametrize("order", [("A", "B"), ("B", "A")])
@pytest.mark.parametrize("first", ["1", "2"])
def test_no_agreement_at_the_airport(capsys: pytest.CaptureFixture[str], source: str,
                                     order: tuple[str, str], first: str) -> None:
    alice, rounds = _published("airport")
    assert alice == {"no-agreement"}  # as the paper says
    result = _negotiate(capsys, [*_argv(source, "airport", order), "--first", first])
    assert result["agreement"] is False
    assert result["winner"] is None
    assert result["starter"] == int(first)
    assert result["rounds"] in rounds
    assert result["transcript"][-1]["kind"] == "quit"


@pytest.mark.parametrize("source", ["turtle", "json"])
@pytest.mark.parametrize("order", [("A", "B"), ("B", "A")])
def test_alice_wins_at_the_hospital_whoever_starts(
    capsys: pytest.CaptureFixture[str], source: str, order: tuple[str, str]
) -> None:
    alice, rounds = _published("hospital")
    assert alice == {"winner"}  # as the paper says
    ours = set()
    for first in ("1", "2"):
        result = _negotiate(capsys, [*_argv(source, "hospital", order), "--first", first])
        assert result["agreement"] is True
        assert result["winner"] == order.index("A") + 1
        assert result["explanation"]
        ours.add(result["rounds"])
    assert ours == rounds  # the logs hold both starters' round counts
