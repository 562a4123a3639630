"""``robethichor demo``: two agent subprocesses play the paper's airport and hospital scenarios.

Expected with the bundled replication personas (SEMANTICS, worked example):
at the airport Alice and Bob reach no agreement, so first-come-first-served
decides (Alice's robot asked first); at the hospital Alice wins and Bob's
robot replans through the service corridor. Never do both robots proceed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from agent_support import READY_S
from paper_personas import persona

from robethichor._errors import InputError
from robethichor.audit import read_file
from robethichor.negotiation import negotiate

ROBOTS = {"robot-a": "A", "robot-b": "B"}  # Alice's robot and Bob's, as the demo pairs them


def _expected(context: str, starter: str) -> dict[str, dict]:
    """Each robot's outcome and rounds from the in-memory engine and the paper's JSON.

    Independent of the demo: the personas are graded straight from the published JSON
    (paper_personas), not through the agents' ontologies, SHACL and SPARQL, and the
    negotiation runs in this process with the starter the agents' handshake drew.
    """
    result = negotiate(persona("A", context), persona("B", context),
                       starter=1 if starter == "robot-a" else 2)
    views = {}
    for index, name in enumerate(ROBOTS, 1):
        outcome = ("no-agreement" if result.winner is None
                   else "winner" if result.winner == index else "loser")
        views[name] = {"outcome": outcome, "rounds": result.rounds}
    accepted = result.transcript[-1] if result.agreement else None
    return {"robots": views, "accepted": accepted}


@pytest.mark.network
@pytest.mark.slow
def test_demo_plays_both_scenarios_end_to_end():
    done = subprocess.run(
        [sys.executable, "-m", "robethichor", "demo", "--json", "--timeout", "100"],
        capture_output=True, text=True, timeout=130, check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    scenarios = {s["scenario"]: s for s in json.loads(done.stdout)["scenarios"]}
    assert set(scenarios) == {"airport", "hospital"}
    # Outcomes and rounds as the engine computes them here, for the starter drawn there.
    for context, scenario in scenarios.items():
        robots = scenario["robots"]
        starters = {robot["starter"] for robot in robots.values()}
        assert len(starters) == 1 and starters <= set(ROBOTS), starters
        expected = _expected(context, starters.pop())
        for name, robot in robots.items():
            assert (robot["outcome"], robot["rounds"]) == (
                expected["robots"][name]["outcome"], expected["robots"][name]["rounds"]), (
                context, name)
        accepted = expected["accepted"]
        if accepted is not None:  # the loser names the accepted offer's turn, size and U
            loser = next(r for r in robots.values() if r["outcome"] == "loser")
            assert (f"At turn {accepted.turn} " in loser["explanation"]
                    and f"{accepted.offer_size} condition" in loser["explanation"]
                    and f"utility {accepted.utility} > 0" in loser["explanation"]), (
                loser["explanation"], accepted)

    airport = scenarios["airport"]["robots"]
    for robot in airport.values():
        assert robot["outcome"] == "no-agreement" and robot["fallback"] is True
        assert robot["rounds"] == 10
        assert "first come first served" in robot["explanation"]
    assert airport["robot-a"]["decision"] == "proceed"
    assert airport["robot-b"]["decision"] == "wait" and airport["robot-b"]["action"] == "wait"

    hospital = scenarios["hospital"]["robots"]
    assert hospital["robot-a"]["user"] == "Alice" and hospital["robot-a"]["outcome"] == "winner"
    assert hospital["robot-b"]["outcome"] == "loser" and hospital["robot-b"]["fallback"] is False
    assert hospital["robot-b"]["action"] == "replan"
    assert hospital["robot-a"]["rounds"] == hospital["robot-b"]["rounds"] in {9, 10}

    for scenario in scenarios.values():
        assert scenario["safe"] is True and len(scenario["proceeding"]) == 1


def _children(pid: int) -> set[int]:
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text()
        found |= {int(c) for c in text.split()}
    return found


def _gone(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return True
    return stat.rsplit(")", 1)[1].split()[0] == "Z"  # a zombie has exited


def _negotiated(scratch: Path) -> bool:
    """Whether a demo robot's records file (beside its throwaway key) holds a negotiation."""
    for path in scratch.glob("robethichor-keys-*/**/*.records.sqlite"):
        try:
            _, links = read_file(path)
        except InputError:  # being created, or already removed as the demo ends
            continue
        if any(link.kind == "negotiation" for link in links):
            return True
    return False


@pytest.mark.parametrize("moment", ["starting", "agents-up", "negotiating"])
@pytest.mark.network
@pytest.mark.slow
def test_ctrl_c_stops_the_demo_and_its_agents(tmp_path, moment):
    """Whatever the moment of the interrupt, no agent and no temporary folder survive."""
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    # A shell that starts jobs in the background makes them ignore SIGINT, and Python
    # keeps an inherited "ignore": give the demo the default, as a terminal would.
    demo = subprocess.Popen([sys.executable, "-m", "robethichor", "demo", "--timeout", "100"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "TMPDIR": str(scratch)},
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    agents: set[int] = set()
    try:
        deadline = time.monotonic() + READY_S
        while time.monotonic() < deadline and demo.poll() is None:
            agents |= _children(demo.pid)
            if moment == "starting" and agents:
                break  # the first agent exists, the second may not yet
            if len(agents) >= 2:
                break
            time.sleep(0.02)
        assert agents, f"the demo did not start its agents in {READY_S:g} s"
        if moment == "negotiating":
            # The first scenario's negotiation is in a robot's records file: the demo is
            # playing its scenarios (the second still to come), not starting its agents.
            deadline = time.monotonic() + READY_S
            while not _negotiated(scratch):
                assert demo.poll() is None, "the demo ended before it could be interrupted"
                assert time.monotonic() < deadline, f"no negotiation in {READY_S:g} s"
                time.sleep(0.05)
        demo.send_signal(signal.SIGINT)
        demo.wait(timeout=30)
        assert demo.returncode == 130
        deadline = time.monotonic() + 10
        while not all(_gone(pid) for pid in agents) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert all(_gone(pid) for pid in agents)
        assert list(scratch.iterdir()) == []  # no token, key or log folder left
    finally:
        if demo.poll() is None:
            demo.kill()
            demo.wait(timeout=10)
        for pid in agents:
            if not _gone(pid):
                os.kill(pid, signal.SIGKILL)


def test_human_output_puts_each_robots_figures_in_its_own_row(capsys):
    from robethichor.cli._demo import print_human

    # A report shaped as play_demo builds it, with the engine's own hospital figures.
    expected = _expected("hospital", "robot-a")
    rounds = expected["robots"]["robot-a"]["rounds"]
    robots = {
        "robot-a": {"user": "Alice", "outcome": expected["robots"]["robot-a"]["outcome"],
                    "decision": "proceed", "action": "proceed", "fallback": False,
                    "rounds": rounds, "explanation": "robot-b accepted our offer."},
        "robot-b": {"user": "Bob", "outcome": expected["robots"]["robot-b"]["outcome"],
                    "decision": "wait", "action": None, "fallback": True,
                    "rounds": rounds, "explanation": "we wait."},
    }
    print_human([{"scenario": "hospital", "resource": "corridor", "robots": robots}])
    out = capsys.readouterr().out
    assert "who takes the corridor?" in out
    rows = {line.split()[1]: line.split()[1:] for line in out.splitlines()
            if line.startswith("│ robot-")}
    cells = {name: [c for c in row if c != "│"] for name, row in rows.items()}
    # One row per robot, its own figures in the table's column order; no action is "-".
    assert cells["robot-a"] == ["robot-a", "Alice", "winner", "proceed", "proceed", "no",
                                str(rounds)]
    assert cells["robot-b"] == ["robot-b", "Bob", "loser", "wait", "-", "yes", str(rounds)]
    assert "robot-a (Alice): robot-b accepted our offer." in out
    assert "robot-b (Bob): we wait." in out
