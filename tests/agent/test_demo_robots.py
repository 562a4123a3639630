"""``robethichor demo --robots K``: K agents and a lift on loopback, as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from agent_support import REPLICATION, persona_file

CLI = (sys.executable, "-m", "robethichor")


def run(*args: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout,
                          check=False)


def negotiate_order(letters: str) -> list[str]:
    """``robethichor negotiate``'s multilateral order for these airport personas, as letters."""
    users = [part for x in letters for part in (
        "--user", str(persona_file(x, "ethic_profiles.ttl")),
        str(persona_file(x, "user_status_airport.ttl")))]
    done = run("negotiate", "--context", str(REPLICATION / "airport" / "context.ttl"),
               *users, "--json")
    assert done.returncode == 0, done.stderr
    return [name.split()[1] for name in json.loads(done.stdout)["order"]]  # "persona A (...)"


@pytest.mark.slow  # robethichor demo --robots 4 starts its hosts and a router
def test_demo_robots_json_is_the_negotiate_order_one_holder_at_a_time():
    done = run("demo", "--robots", "4", "--json")
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert set(report) == {"order", "holds", "rounds_per_pair"}
    assert report["order"] == negotiate_order("ABCD")
    holds = report["holds"]
    assert sorted(h["robot"] for h in holds) == ["A", "B", "C", "D"]
    assert [h["robot"] for h in holds] == report["order"]  # served in the order, once each
    assert all(a["end_ms"] <= b["start_ms"] for a, b in zip(holds, holds[1:], strict=False))
    assert [h["fencing"] for h in holds] == sorted({h["fencing"] for h in holds})
    assert set(report["rounds_per_pair"]) == {"A-B", "A-C", "A-D", "B-C", "B-D", "C-D"}


@pytest.mark.slow
def test_demo_robots_prints_the_order_with_a_reason_per_place_and_the_holds():
    done = run("demo", "--robots", "2")
    assert done.returncode == 0, done.stderr
    assert "order of access to the lift" in done.stdout
    assert "who held the lift" in done.stdout
    assert "first come" in done.stdout or "agreement" in done.stdout
    assert "overlapping holds: 0" in done.stdout


@pytest.mark.parametrize("k", ["1", "11"])
def test_demo_robots_out_of_range_is_a_usage_error(k):
    done = run("demo", "--robots", k, timeout=60)
    assert done.returncode == 2
    assert "--robots takes 2 to 10" in done.stderr
    assert "Traceback" not in done.stderr
