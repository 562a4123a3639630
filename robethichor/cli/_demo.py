"""``robethichor demo``: the paper's two scenarios, end to end, between two agent processes.

Two agents start on loopback (subprocesses, free ports, Zenoh peer to peer);
the demo plays the companion app: it uploads the bundled Alice (persona A)
and Bob (persona B) profiles and statuses over HTTP, sets the context, selects
each robot's goal, and reports a contention to one robot's Mission
Controller, which calls its Negotiation Manager; the other robot answers over
Zenoh. Expected, with the replication data:

* airport, the elevator: no offer outweighs the receiver's full status, so
  there is no agreement and first-come-first-served decides (Alice's robot
  reached the elevator first and asks; it proceeds, Bob's robot waits);
* hospital, the narrow corridor: Alice wins; Bob's robot replans through the
  service corridor.

Everything is bounded by ``timeout``; the agents are stopped on exit, on
error and on Ctrl-C, whenever it comes (see ``robethichor.agent.AgentProcess``). Each run makes two
throwaway identities that trust each other, so the negotiations are
authenticated with no setup.
"""

from __future__ import annotations

import json
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from robethichor._errors import RuntimeFailure
from robethichor._resources import data_dir
from robethichor.agent import AgentProcess, interrupts_deferred, spawn_pair

__all__ = ["SCENARIOS", "play_demo", "print_human", "run_demo"]

USERS = {"robot-a": ("Alice", "A"), "robot-b": ("Bob", "B")}

#: (scenario, context folder, goal, contended resource, initiating robot)
SCENARIOS = (
    ("airport", "airport", "reach-gate", "elevator", "robot-a"),
    ("hospital", "hospital", "reach-ward", "corridor", "robot-b"),
)


def _replication() -> Path:
    return data_dir("examples") / "replication"


def _configure(agent: AgentProcess, persona: str, context: str, goal: str) -> None:
    """What the companion app and the robot's sensors tell one robot in a scenario."""
    base = _replication()
    folder = base / "personas" / persona
    agent.expect(agent.put_file("/status", folder / f"user_status_{context}.ttl"))
    agent.expect(agent.put_file("/context", base / context / "context.ttl"))
    agent.expect(agent.http().post("/goal", json={"goal": goal}))


def play_demo(agents: dict[str, AgentProcess], *, deadline: float) -> list[dict[str, Any]]:
    """Play both scenarios on running agents; one report per scenario."""
    reports = []
    for name, agent in agents.items():
        # The profile is uploaded once and serves every context (the paper's point).
        folder = _replication() / "personas" / USERS[name][1]
        agent.expect(agent.put_file("/profile", folder / "ethic_profiles.ttl"))
    for scenario, context, goal, resource, initiator in SCENARIOS:
        if time.monotonic() > deadline:
            raise RuntimeFailure("the demo ran out of time")
        # Both phones talk to their robots at the same time.
        with ThreadPoolExecutor(max_workers=len(agents)) as pool:
            for done in [pool.submit(_configure, agent, USERS[name][1], context, goal)
                         for name, agent in agents.items()]:
                done.result(timeout=max(1.0, deadline - time.monotonic()))
        responder = next(n for n in agents if n != initiator)
        left = max(1.0, min(20.0, deadline - time.monotonic()))
        mine = agents[initiator].expect(agents[initiator].http().post(
            "/negotiations",
            json={"peer": responder, "resource": resource, "timeout": left},
        ))
        theirs = _peer_record(agents[responder], mine["id"], deadline)
        sides = {initiator: mine, responder: theirs}
        proceeding = [n for n, r in sides.items() if r["decision"] == "proceed"]
        reports.append({
            "scenario": scenario,
            "resource": resource,
            "initiator": initiator,
            "robots": {
                n: {
                    "user": USERS[n][0],
                    "outcome": r["outcome"],
                    "decision": r["decision"],
                    "action": r["action"],
                    "fallback": r["fallback"],
                    "rounds": r["rounds"],
                    "starter": r["starter"],
                    "explanation": r["explanation"],
                }
                for n, r in sides.items()
            },
            "proceeding": proceeding,
            "safe": len(proceeding) <= 1,
        })
    return reports


def _peer_record(agent: AgentProcess, negotiation_id: str, deadline: float) -> dict[str, Any]:
    """The responder's record: it is stored when its session ends, a moment after ours."""
    while True:
        response = agent.http().get(f"/negotiations/{negotiation_id}")
        if response.status_code == 200:
            record: dict[str, Any] = response.json()
            return record
        if time.monotonic() > deadline:
            raise RuntimeFailure(f"{agent.name} has no record of negotiation {negotiation_id}")
        time.sleep(0.05)


def print_human(reports: list[dict[str, Any]]) -> None:
    console = Console(emoji=False)  # IRIs such as urn:x:y print as written
    for report in reports:
        table = Table(title=f"{report['scenario']}: who takes the {report['resource']}?")
        for column in ("robot", "user", "outcome", "decision", "action", "fallback", "rounds"):
            table.add_column(column)
        for name, robot in report["robots"].items():
            table.add_row(name, robot["user"], robot["outcome"] or "-", robot["decision"],
                          robot["action"] or "-", "yes" if robot["fallback"] else "no",
                          str(robot["rounds"]))
        console.print(table)
        for name, robot in report["robots"].items():
            console.print(f"[bold]{name}[/bold] ({robot['user']}): {robot['explanation']}")
        console.print()


def run_demo(*, timeout: float = 90.0, json_output: bool = False) -> int:
    """Start two agents, play both scenarios, stop the agents; 0 when safe, 3 otherwise."""
    deadline = time.monotonic() + timeout
    names = ("robot-a", "robot-b")  # the two USERS
    if not json_output:
        print("starting two agents on 127.0.0.1 ...", file=sys.stderr)
    # --timeout bounds the whole demo, so starting the agents may take what is left of it
    # (on a busy machine an agent can take 40 s to be ready; a fixed 30 s cap failed there).
    first, second = spawn_pair(names, args=["--log-level", "warning", "--timeout", "10"],
                               ready_timeout=max(5.0, deadline - time.monotonic()))
    try:
        reports = play_demo({first.name: first, second.name: second}, deadline=deadline)
    finally:
        # Both stop even if Ctrl-C comes now (it is raised once both are gone).
        with interrupts_deferred():
            first.stop()
            second.stop()
    if json_output:
        print(json.dumps({"scenarios": reports}))
    else:
        print_human(reports)
    return 0 if all(r["safe"] for r in reports) else 3
