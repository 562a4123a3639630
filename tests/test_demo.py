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


def test_demo_plays_both_scenarios_end_to_end():
    done = subprocess.run(
        [sys.executable, "-m", "robethichor", "demo", "--json", "--timeout", "100"],
        capture_output=True, text=True, timeout=130, check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    scenarios = {s["scenario"]: s for s in json.loads(done.stdout)["scenarios"]}
    assert set(scenarios) == {"airport", "hospital"}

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


@pytest.mark.parametrize("moment", ["starting", "agents-up", "negotiating"])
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
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and demo.poll() is None:
            agents |= _children(demo.pid)
            if moment == "starting" and agents:
                break  # the first agent exists, the second may not yet
            if len(agents) >= 2:
                break
            time.sleep(0.02)
        assert agents, "the demo did not start its agents"
        if moment == "negotiating":
            time.sleep(1.5)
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


def test_human_output_shows_both_robots_and_the_explanations(capsys):
    from robethichor.agent._demo import print_human

    robots = {
        "robot-a": {"user": "Alice", "outcome": "winner", "decision": "proceed",
                    "action": "proceed", "fallback": False, "rounds": 9,
                    "explanation": "robot-b accepted our offer at turn 9."},
        "robot-b": {"user": "Bob", "outcome": "loser", "decision": "wait",
                    "action": "replan", "fallback": False, "rounds": 9,
                    "explanation": "At turn 9 robot-a's offer had utility 2 > 0."},
    }
    print_human([{"scenario": "hospital", "resource": "corridor", "robots": robots}])
    out = capsys.readouterr().out
    assert "who takes the corridor?" in out and "replan" in out
    assert "robot-a (Alice): robot-b accepted our offer at turn 9." in out
    assert "robot-b (Bob):" in out and "utility 2 > 0" in out
