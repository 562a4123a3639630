"""``robethichor agent --ros-compat``: a robethichor agent against a RobEthiChor-ROS peer, live.

Through a real Zenoh router on 127.0.0.1. Our side is an ``Agent`` with its
real ros-compat transport (``RosCompatTransport``: rmw_zenoh key expressions,
CDR, attachments, liveliness), configured over its REST connector with the
paper's JSON files and asked to negotiate with ``POST /negotiations``, as a
Mission Controller asks it; records are read back with
``GET /negotiations/{id}``. The ROS robot is the ROS engine re-implemented
from its source (``ros_negotiation_peer``) on zenoh-ros2-sdk endpoints, an
independent implementation of rmw_zenoh's conventions, fed the same JSON files
the way the ROS robot is.

For every ordered pair of the ten personas in both contexts, both sides must
record the outcome and rounds the published EQ1 runs recorded for that pair,
for one of the two starters (the published runs do not say which robot
started; each starter is forced by the dice: ours is injected into the
in-process transport, the peer's is an argument of its engine). One more test
runs the real ``robethichor agent --ros-compat`` process: the warning at start,
``/health`` showing the mode, and one negotiation with its random dice.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import zenoh_ros2_sdk as sdk
from agent_support import READY_S
from fastapi.testclient import TestClient
from ros_negotiation_peer import RosPeer
from ros_support import (
    STRING_DEFINITION,
    GraphTokens,
    close_sdk_session,
    wait_until,
    zenoh_router,
)

from robethichor.agent import Agent, create_app
from robethichor.ontology import load_domain
from robethichor.ros import BridgeConfig, RosCompatTransport

pytestmark = [pytest.mark.network, pytest.mark.slow]

DATA = Path(__file__).parent.parent / "data" / "replication"
SIMULATION = DATA / "simulation"
PERSONAS = sorted(p.name for p in (SIMULATION / "personas").iterdir())
STRING = "std_msgs/msg/String"
TOKEN = "ros-compat-test-token-" + "x" * 20
WAIT = 15.0


def published() -> dict[tuple[str, str, str], set[tuple[str, int]]]:
    rows: dict[tuple[str, str, str], set[tuple[str, int]]] = {}
    with (DATA / "published" / "simulation_published.csv").open() as f:
        for row in csv.DictReader(f):
            rows.setdefault((row["context"], row["user"], row["opponent"]), set()).add(
                (row["result"], int(row["rounds"])))
    return rows


def read(path: Path) -> Any:
    return json.loads(path.read_text())


def node_seen(port: int, namespace: str) -> bool:
    """The SDK's discovery sees a node of ``namespace`` publishing and subscribing the topic."""
    info = sdk.get_topic_info("/negotiation_msgs", router_port=port, timeout=1.0, verbose=True)
    if info is None:
        return False
    return all(any(e.node_namespace == namespace for e in endpoints)
               for endpoints in (info.publishers, info.subscribers))


class RosRobot:
    """The ROS robot's Negotiation Manager on ``/negotiation_msgs`` (zenoh-ros2-sdk endpoints).

    ``engine`` is the ``RosPeer`` of the current negotiation: the
    subscription feeds it every message on the topic, its own included, as
    the ROS node's callback is fed.
    """

    def __init__(self, port: int) -> None:
        common = {"msg_definition": STRING_DEFINITION, "router_port": port}
        self.engine: RosPeer | None = None
        self.subscriber = sdk.ROS2Subscriber(
            "/negotiation_msgs", STRING, lambda m: self.engine and self.engine.receive(m.data),
            node_name="negotiation_manager_node", namespace="/robassistant_2", **common)
        self.publisher = sdk.ROS2Publisher("/negotiation_msgs", STRING,
                                           node_name="negotiation_manager_node",
                                           namespace="/robassistant_2", **common)
        self.implications = read(SIMULATION / "ethical_implications.json")
        self.activations = read(SIMULATION / "disposition_activation.json")
        # The graph's tokens as they reach this robot's own session (the SDK's).
        self.tokens = GraphTokens(self.subscriber.session_mgr.session)

    def wait_hears(self, namespace: str) -> None:
        """Until what this robot publishes on the topic reaches the node of ``namespace``."""
        self.tokens.wait_subscribed(namespace, "/negotiation_msgs")

    def configure(self, persona: str, context: str) -> RosPeer:
        folder = SIMULATION / "personas" / persona
        self.engine = RosPeer(
            publish=lambda text: self.publisher.publish(data=text),
            implications=self.implications, activations=self.activations,
            active_profile=read(folder / "ethic_profiles.json")[context],
            user_status=read(folder / f"user_status_{context}.json"),
        )
        return self.engine

    def negotiate(self, dice: int) -> tuple[threading.Thread, list[tuple[str, int]]]:
        """Run the engine's ``execute_negotiation`` on a thread, as its service callback does."""
        engine, out = self.engine, []
        assert engine is not None
        thread = threading.Thread(target=lambda: out.append(engine.negotiate(["t1"], dice)),
                                  daemon=True)
        thread.start()
        return thread, out

    def close(self) -> None:
        self.tokens.close()
        self.subscriber.close()
        self.publisher.close()


@pytest.fixture(scope="module")
def graph() -> Iterator[tuple[int, RosRobot]]:
    with zenoh_router() as port:
        robot = RosRobot(port)
        try:
            yield port, robot
        finally:
            robot.close()
            close_sdk_session()


class Ours:
    """An in-process agent on its real ros-compat transport, behind its REST connector."""

    def __init__(self, port: int, namespace: str = "/robethichor_1") -> None:
        self.dice = 1
        domain = load_domain()
        config = BridgeConfig(router=(f"tcp/127.0.0.1:{port}",), namespace=namespace,
                              node_name="robethichor_negotiation", distro="jazzy")
        self.transport = RosCompatTransport(config, name="ours", domain=domain,
                                            dice=lambda: self.dice).open()
        self.agent = Agent(name="ours", domain=domain, transport=self.transport, timeout=20)
        manager = self.agent.negotiation_manager
        self.transport.serve(manager.provide, on_result=manager.answered,
                             pending=manager.pending, timeout=20)
        self.client = TestClient(create_app(self.agent, token=TOKEN),
                                 headers={"Authorization": f"Bearer {TOKEN}"})

    def configure(self, persona: str, context: str) -> None:
        folder = SIMULATION / "personas" / persona
        for route, path in (("/profile", folder / "ethic_profiles.json"),
                            ("/status", folder / f"user_status_{context}.json"),
                            ("/context", SIMULATION / context / "context.json")):
            response = self.client.put(route, content=path.read_bytes(),
                                       headers={"Content-Type": "application/json"})
            assert response.status_code == 200, response.text

    def negotiate(self, peer: str = "robassistant_2") -> dict:
        response = self.client.post("/negotiations", json={"peer": peer, "timeout": 20})
        assert response.status_code == 200, response.text
        record = self.client.get(f"/negotiations/{response.json()['id']}").json()
        assert record == {**response.json(), "action": record["action"]}
        return record

    def close(self) -> None:
        self.client.close()
        self.agent.close()
        self.transport.close()


@pytest.fixture(scope="module")
def ours(graph) -> Iterator[Ours]:
    port, robot = graph
    side = Ours(port)
    try:
        # Discovery and routes through the router, before any negotiation counts.
        wait_until(lambda: node_seen(port, "/robethichor_1"), timeout=WAIT,
                   what="our node in the SDK's discovery")
        robot.wait_hears("/robethichor_1")
        yield side
    finally:
        side.close()


def _one(ours: Ours, robot: RosRobot, peer_persona: str, context: str, *, our_dice: int,
         peer_dice: int) -> tuple[dict, tuple[str, int]]:
    robot.configure(peer_persona, context)
    ours.dice = our_dice
    thread, theirs = robot.negotiate(peer_dice)
    record = ours.negotiate()
    thread.join(WAIT)
    assert theirs, "the ROS engine did not finish"
    return record, theirs[0]


@pytest.mark.parametrize("context", ["airport", "hospital"])
def test_agent_and_ros_peer_record_the_published_eq1_runs(graph, ours, context):
    _, robot = graph
    runs = published()
    for mine in PERSONAS:
        ours.configure(mine, context)
        for theirs in PERSONAS:
            if theirs == mine:
                continue
            seen: list[tuple[tuple[str, int], tuple[str, int]]] = []
            for our_dice, peer_dice in ((2, 1), (1, 2)):
                if any(m in runs[context, mine, theirs] and t in runs[context, theirs, mine]
                       for m, t in seen):
                    break  # this starter gave the published run already
                record, peer = _one(ours, robot, theirs, context, our_dice=our_dice,
                                    peer_dice=peer_dice)
                assert record["protocol"] == "ros-compat" and not record["authenticated"]
                assert record["starter"] == ("ours" if our_dice > peer_dice else
                                             "robassistant_2")
                # The operator's waiver: a winner proceeds, anything else waits.
                assert record["decision"] == ("proceed" if record["outcome"] == "winner"
                                              else "wait")
                seen.append(((record["outcome"], record["rounds"]), peer))
            expected_ours = runs[context, mine, theirs]
            expected_peer = runs[context, theirs, mine]
            assert any(m in expected_ours and t in expected_peer for m, t in seen), (
                context, mine, theirs, seen, expected_ours, expected_peer)


def test_a_ros_robot_that_starts_first_is_answered_when_a_contention_is_pending(graph):
    """The ROS robot's dice comes first; with a goal whose step needs the elevator we answer.

    An agent of its own, closed at the end: an agent with a pending contention
    answers every dice on the topic (the protocol names no peer), so it would
    take part in the next tests' negotiations too.
    """
    port, robot = graph
    runs = published()
    side = Ours(port, namespace="/robethichor_3")
    try:
        side.configure("A", "airport")
        assert side.client.post("/goal", json={"goal": "reach-gate"}).status_code == 200
        wait_until(lambda: node_seen(port, "/robethichor_3"), timeout=WAIT,
                   what="the node in the SDK's discovery")
        robot.wait_hears("/robethichor_3")
        robot.configure("B", "airport")
        side.dice = 1  # the ROS robot (100000) starts
        thread, theirs = robot.negotiate(100_000)
        thread.join(WAIT)

        def answered() -> list[dict]:
            return side.client.get("/negotiations").json()["negotiations"]

        [record] = wait_until(answered, timeout=WAIT, what="the agent's record of its answer")
        assert record["role"] == "responder" and record["protocol"] == "ros-compat"
        assert record["resource"] == "elevator" and record["action"] is not None
        assert theirs and theirs[0] in runs["airport", "B", "A"]
        assert (record["outcome"], record["rounds"]) in runs["airport", "A", "B"]
    finally:
        side.close()


def test_without_a_pending_contention_the_dice_waits_for_the_next_negotiation(graph):
    """As the ROS engine: a dice seen while idle is kept, and the next negotiation meets it."""
    port, robot = graph
    side = Ours(port, namespace="/robethichor_2")  # no goal: nothing pending
    try:
        side.configure("A", "hospital")
        wait_until(lambda: node_seen(port, "/robethichor_2"), timeout=WAIT,
                   what="the second node in the SDK's discovery")
        robot.wait_hears("/robethichor_2")
        robot.configure("C", "hospital")
        side.dice = 1
        thread, theirs = robot.negotiate(100_000)
        wait_until(lambda: side.transport.node.kept_dice is not None, timeout=WAIT,
                   what="the ROS robot's dice to be kept")
        assert side.client.get("/negotiations").json()["negotiations"] == []
        record = side.negotiate("robassistant_2")
        thread.join(WAIT)
        runs = published()
        assert record["role"] == "initiator" and record["starter"] == "robassistant_2"
        assert (record["outcome"], record["rounds"]) in runs["hospital", "A", "C"]
        assert theirs and theirs[0] in runs["hospital", "C", "A"]
    finally:
        side.close()


# -- the real process ---------------------------------------------------------------------


@contextlib.contextmanager
def agent_process(port: int) -> Iterator[tuple[dict, Path, Callable[[], str]]]:
    """``robethichor agent --ros-compat`` on loopback; yields (readiness, token file, stderr)."""
    folder = Path(tempfile.mkdtemp(prefix="robethichor-compat-"))
    token = folder / "token"
    token.write_text(TOKEN)
    token.chmod(0o600)
    log = folder / "stderr.log"
    with log.open("wb") as err:
        process = subprocess.Popen(
            [sys.executable, "-m", "robethichor", "agent", "--name", "compat",
             "--http", "127.0.0.1:0", "--token-file", str(token), "--log-level", "warning",
             "--ros-compat", "--router", f"tcp/127.0.0.1:{port}", "--namespace", "/compat",
             "--ros-distro", "jazzy", "--timeout", "20"],
            stdout=subprocess.PIPE, stderr=err, stdin=subprocess.DEVNULL,
            env={**os.environ, "TMPDIR": str(folder)})
    lines: list[bytes] = []
    reader = threading.Thread(target=lambda: lines.append(process.stdout.readline()), daemon=True)
    reader.start()
    try:
        reader.join(READY_S)
        assert lines and lines[0], f"no readiness line: {log.read_text()[-2000:]}"
        yield json.loads(lines[0]), token, lambda: log.read_text(errors="replace")
    finally:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(5)
        for path in folder.iterdir():
            path.unlink()
        folder.rmdir()


def test_the_agent_process_warns_shows_the_mode_and_negotiates(graph):
    port, robot = graph
    runs = published()
    with agent_process(port) as (ready, _, stderr):
        assert ready["protocol"] == "ros-compat"
        assert "--ros-compat" in stderr() and "unauthenticated" in stderr()
        client = httpx.Client(base_url=ready["http"], timeout=30,
                              headers={"Authorization": f"Bearer {TOKEN}"})
        with client:
            health = client.get("/health").json()
            assert health["authenticated"] is False and health["protocol"] == "ros-compat"
            folder = SIMULATION / "personas" / "A"
            for route, path in (("/profile", folder / "ethic_profiles.json"),
                                ("/status", folder / "user_status_airport.json"),
                                ("/context", SIMULATION / "airport" / "context.json")):
                assert client.put(route, content=path.read_bytes(),
                                  headers={"Content-Type": "application/json"}
                                  ).status_code == 200
            wait_until(lambda: node_seen(port, "/compat"), timeout=WAIT,
                       what="the process's node in the SDK's discovery")
            robot.wait_hears("/compat")
            robot.configure("B", "airport")
            # The process draws its dice at random in 1..100000: the ROS robot's 100000
            # makes it the receiver (unless it draws 100000 too, one chance in 100000).
            thread, theirs = robot.negotiate(100_000)
            response = client.post("/negotiations", json={"peer": "robassistant_2"})
            thread.join(WAIT)
            record = response.json()
            assert record["protocol"] == "ros-compat" and record["authenticated"] is False
            assert (record["outcome"], record["rounds"]) in runs["airport", "A", "B"]
            assert theirs and theirs[0] in runs["airport", "B", "A"]
