"""Helpers for the agent tests: real agent subprocesses on 127.0.0.1, and what to upload.

Every agent is a ``python -m robethichor agent`` subprocess with free ports
(picked by the kernel), waited for with a bound, and stopped in ``finally``
(SIGCONT, SIGTERM, SIGKILL after a grace period), so a failing test never
leaves one running.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from robethichor._model import GradedSet, StatusCondition
from robethichor._resources import data_dir
from robethichor.agent import PROGRAM, AgentProcess, party_to_json, spawn_pair
from robethichor.negotiation import Party

REPLICATION = data_dir("examples") / "replication"
PERSONAS = REPLICATION / "personas"
PAPER = "https://w3id.org/robethichor/paper#"
SLOW_AGENT = Path(__file__).with_name("slow_agent.py")

#: The suite's one bound on waiting for a started process to become ready (an agent's
#: readiness line and its peers, a router, a fleet, the demo's agents). Generous on
#: purpose: it fails only when something is stuck, never because the machine is busy
#: (an agent took ~39 s to start on 2 cores at load 20-25). The failure names the
#: process and ends with its stderr. ``ROBETHICHOR_TEST_READY_S`` overrides it.
READY_S = float(os.environ.get("ROBETHICHOR_TEST_READY_S", "120"))

OBSERVED_AT_GATE = b"""
@prefix re:  <https://w3id.org/robethichor/core#> .
@prefix air: <https://w3id.org/robethichor/airport#> .
<urn:test:here> re:locatedAt <urn:test:gate-b12> .
<urn:test:gate-b12> a air:Gate .
"""

OBSERVED_IN_WARD = b"""
@prefix re:  <https://w3id.org/robethichor/core#> .
@prefix hos: <https://w3id.org/robethichor/hospital#> .
<urn:test:here> re:locatedAt <urn:test:ward-7> .
<urn:test:ward-7> a hos:Ward .
"""


def free_port() -> int:
    """A TCP port that was free on 127.0.0.1 a moment ago (the kernel's pick)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def persona_file(persona: str, name: str) -> Path:
    return PERSONAS / persona / name


@contextlib.contextmanager
def agent_pair(
    names: tuple[str, str] = ("robot-a", "robot-b"), *, args: tuple[str, ...] = (),
    turn_delay: float = 0.0,
) -> Iterator[tuple[AgentProcess, AgentProcess]]:
    """Two connected agents for the duration of the ``with`` block.

    With ``turn_delay`` both run ``slow_agent.py``: their engines take that
    long over every message received (see that file).
    """
    program = PROGRAM if not turn_delay else (sys.executable, str(SLOW_AGENT), str(turn_delay))
    first, second = spawn_pair(names, args=["--log-level", "warning", *args], ready_timeout=READY_S,
                               program=program)
    try:
        yield first, second
    finally:
        first.stop()
        second.stop()


@contextlib.contextmanager
def single_agent(name: str = "solo", *, args: tuple[str, ...] = ()) -> Iterator[AgentProcess]:
    agent = AgentProcess(name, args=["--log-level", "warning", *args], ready_timeout=READY_S)
    try:
        yield agent
    finally:
        agent.stop()


def configure(agent: AgentProcess, persona: str, context: str) -> None:
    """Upload a bundled persona's profile and status and a bundled context over HTTP."""
    agent.expect(agent.put_file("/profile", persona_file(persona, "ethic_profiles.ttl")))
    agent.expect(agent.put_file("/status", persona_file(persona, f"user_status_{context}.ttl")))
    agent.expect(agent.put_file("/context", REPLICATION / context / "context.ttl"))


def post_observations(agent: AgentProcess, body: bytes) -> Any:
    return agent.http().post("/observations", content=body,
                             headers={"Content-Type": "text/turtle"})


def wait_for(predicate: Callable[[], Any], *, timeout: float, what: str,
             every: float = 0.05) -> Any:
    """Poll ``predicate`` every ``every`` seconds until it is truthy; fail after ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(every)


def first_line(process: subprocess.Popen, *, what: str, timeout: float = READY_S) -> str:
    """The first line ``process`` prints on stdout (its readiness line), within ``timeout``.

    When none comes (stuck, or it exited), the process is killed and the error
    ends with its stderr, when that is a pipe, so the failure says why instead
    of a bare timeout (or a ``readline`` that never returns).
    """
    assert process.stdout is not None
    lines: list[Any] = []
    reader = threading.Thread(target=lambda: lines.append(process.stdout.readline()),
                              daemon=True)
    reader.start()
    reader.join(timeout)
    if lines and lines[0]:
        return lines[0]
    state = "exited without a line" if lines else f"printed nothing in {timeout:g} s"
    process.kill()
    process.wait(10)
    errors: list[Any] = []
    if process.stderr is not None:
        tail = threading.Thread(target=lambda: errors.append(process.stderr.read()), daemon=True)
        tail.start()
        tail.join(5)
    text = errors[0] if errors else ""
    text = text.decode("utf-8", "replace") if isinstance(text, bytes) else text
    raise AssertionError(f"{what} {state} (exit code {process.returncode}); "
                         f"its stderr ends with:\n{text[-2000:]}")


class NoNetwork:
    """An agent's transport for in-process tests that never negotiate (no socket opened)."""

    authenticated = True
    protocol = "robethichor"
    dropped: dict[str, int] = {}

    def alive_peers(self) -> set[str]:
        return set()

    def negotiate(self, peer: str, **kwargs: Any) -> Any:
        raise AssertionError("these tests do not negotiate")


def peer_record(agent: AgentProcess, negotiation_id: str, *, timeout: float = READY_S,
                ) -> dict:
    """The record ``agent`` keeps of ``negotiation_id`` (it appears when its session ends)."""

    def found() -> dict | None:
        response = agent.http().get(f"/negotiations/{negotiation_id}")
        return response.json() if response.status_code == 200 else None

    return wait_for(found, timeout=timeout, what=f"{agent.name}'s record of {negotiation_id}")


#: The scalability grid's domain (400 status conditions, paper:s1 to paper:s400): agents
#: started with it accept parties of ``synthetic_party`` over ``PUT /party``.
GRID = Path(__file__).parent / "data" / "replication" / "scalability"
GRID_DOMAIN_ARGS = ("--domain", str(GRID / "disposition_activation.json"),
                    "--domain", str(GRID / "ethical_implications.json"))


def synthetic_party(name: str, count: int, *, first: int = 1, weight: int = 0) -> Party:
    """A party with ``count`` grid conditions (``paper:s<first>`` on) of equal weight.

    With weight 0 no offer is ever accepted, so the negotiation runs
    ``2 * count + 2`` turns or so before ending without agreement: long enough
    to interrupt with ``agent_pair(..., turn_delay=...)``. The terms are the
    grid domain's (``GRID_DOMAIN_ARGS``), which the agents check parties against.
    """
    terms = [f"{PAPER}s{i}" for i in range(first, first + count)]
    graded = GradedSet(weights={t: weight for t in terms})
    conditions = [StatusCondition(term=t, order=i + 1) for i, t in enumerate(terms)]
    return Party(name=name, graded=graded, conditions=conditions)


def install_party(agent: AgentProcess, party: Party) -> None:
    agent.expect(agent.http().put("/party", content=party_to_json(party),
                                  headers={"Content-Type": "application/json"}))
