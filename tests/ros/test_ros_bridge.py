"""``ros-bridge`` live: a real Zenoh router on 127.0.0.1, zenoh-ros2-sdk playing the ROS robot.

The SDK is an independent implementation of rmw_zenoh's conventions: it
computes its own type hashes from the definitions it is given, writes its own
attachments and parses liveliness tokens with its own discovery. So a message
crossing between it and the bridge shows that key expressions, hashes, CDR and
attachments agree, and its ``get_topic_names_and_types`` reading the bridge's
tokens shows that graph tools see the bridge as a node.

Expectations are the ROS code's rules applied to the test's own input (the
Ethics Manager's ``json.dumps(profile[location])``, the Context Manager's
``json.dumps(status)``), never stored results.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import zenoh_ros2_sdk as sdk
from agent_support import first_line
from ros_support import (
    EMPTY_REQUEST,
    STRING_DEFINITION,
    USER_STATUS_RESPONSE,
    USER_STATUS_SERVICE,
    GraphTokens,
    Inbox,
    close_sdk_session,
    free_port,
    wait_until,
    zenoh_router,
)

from robethichor.ros import BridgeConfig, RosBridge, RosReasoner, load_bridge_domain

pytestmark = [pytest.mark.network, pytest.mark.slow]

SIMULATION = Path(__file__).parent.parent / "data" / "replication" / "simulation"
BAD = Path(__file__).parent.parent / "data" / "bad"
PERSONAS = sorted(p.name for p in (SIMULATION / "personas").iterdir())
NS = "/robot_a"
STRING = "std_msgs/msg/String"
WAIT = 15.0


def persona_text(persona: str, name: str) -> str:
    return (SIMULATION / "personas" / persona / name).read_text()


class RosSide:
    """The robot's other nodes, as zenoh-ros2-sdk endpoints in namespace ``ns``."""

    def __init__(self, port: int, ns: str, *, type_hash: str | None = None) -> None:
        common = {"msg_definition": STRING_DEFINITION, "router_port": port,
                  "type_hash": type_hash}
        self.inbox = {name: Inbox() for name in ("active_profile", "current_context",
                                                 "robethichor/report")}
        self.subscribers = [
            sdk.ROS2Subscriber(f"{ns}/{name}", STRING, inbox, node_name="negotiation_manager",
                               **common)
            for name, inbox in self.inbox.items()
        ]
        self.publishers = {
            name: sdk.ROS2Publisher(f"{ns}/{name}", STRING, node_name="connector_node", **common)
            for name in ("ethic_profile", "user_status", "monitored_properties")
        }
        self.client = sdk.ROS2ServiceClient(
            f"{ns}/user_status_service", USER_STATUS_SERVICE, request_definition=EMPTY_REQUEST,
            response_definition=USER_STATUS_RESPONSE, router_port=port, timeout=5.0,
            type_hash=type_hash,
        )

    def publish(self, topic: str, text: str) -> None:
        self.publishers[topic].publish(data=text)

    def user_status(self) -> str | None:
        response = self.client.call()
        return None if response is None else response.data

    def close(self) -> None:
        for endpoint in [*self.subscribers, *self.publishers.values(), self.client]:
            endpoint.close()


def _connected(side: RosSide, bridge: RosBridge) -> None:
    """Wait until data flows both ways (declarations have reached the router)."""
    def probe() -> bool:
        side.publish("monitored_properties", '{"probe": 1}')
        return bridge.stats.received["monitored_properties"] > 0
    wait_until(probe, timeout=WAIT, what="the bridge to receive from the ROS side", every=0.2)


@pytest.fixture(scope="module")
def graph():
    """A router, a Jazzy bridge in /robot_a, and the ROS side; torn down in order."""
    domain = load_bridge_domain()
    with zenoh_router() as port:
        reasoner = RosReasoner(domain, name=NS)
        config = BridgeConfig(router=(f"tcp/127.0.0.1:{port}",), namespace=NS, distro="jazzy")
        with RosBridge(reasoner, config) as bridge:
            side = RosSide(port, NS)
            try:
                _connected(side, bridge)
                yield port, bridge, side, domain
            finally:
                side.close()
                close_sdk_session()


def test_graph_tools_see_the_bridge_with_its_topics_and_service(graph):
    port, _, _, _ = graph
    expected_topics = {f"{NS}/{t}" for t in ("ethic_profile", "user_status",
                                             "monitored_properties", "current_context",
                                             "active_profile", "robethichor/report")}

    def topics():
        found = dict(sdk.get_topic_names_and_types(router_port=port, timeout=1.0))
        return found if expected_topics <= set(found) else None

    found = wait_until(topics, timeout=WAIT, what="the bridge's topics in discovery")
    assert all(found[t] == [STRING] for t in expected_topics)
    # Each discovery call is one liveliness query; a query may see part of the graph.
    def publisher_info():
        info = sdk.get_topic_info(f"{NS}/active_profile", router_port=port, timeout=1.0,
                                  verbose=True)
        ours = [p for p in (info.publishers if info else ())
                if p.node_name == "robethichor_reasoner"]
        return ours or None

    ours = wait_until(publisher_info, timeout=WAIT, what="the bridge as active_profile's publisher")
    assert [(p.node_namespace, p.topic_type) for p in ours] == [(NS, STRING)]
    assert ours[0].type_hash.startswith("RIHS01_")
    services = wait_until(
        lambda: dict(sdk.get_service_names_and_types(router_port=port, timeout=1.0)),
        timeout=WAIT, what="services in discovery")
    assert services[f"{NS}/user_status_service"] == [USER_STATUS_SERVICE]
    service = wait_until(
        lambda: (info := sdk.get_service_info(f"{NS}/user_status_service", router_port=port,
                                              timeout=1.0, verbose=True)) and info.servers
        and info, timeout=WAIT, what="the service's server")
    assert service.server_count == 1
    assert service.servers[0].type_hash.startswith("RIHS01_")


def test_every_persona_and_context_gets_what_the_ros_ethics_manager_would_publish(graph):
    _, _, side, _ = graph
    active = side.inbox["active_profile"]
    for persona in PERSONAS:
        profile = persona_text(persona, "ethic_profiles.json")
        side.publish("ethic_profile", profile)
        for scenario in ("airport", "hospital"):
            status = persona_text(persona, f"user_status_{scenario}.json")
            side.publish("user_status", status)
            context = json.loads((SIMULATION / scenario / "context.json").read_text())
            side.publish("monitored_properties", json.dumps(context))
            expected = json.dumps(json.loads(profile)[context["location"]])
            active.wait(lambda m, e=expected: bool(m) and m[-1] == e, timeout=WAIT,
                        what=f"active_profile of {persona} at the {scenario}")
            expected_status = json.dumps(json.loads(status))
            wait_until(lambda e=expected_status: side.user_status() == e, timeout=WAIT,
                       what=f"user_status_service of {persona} at the {scenario}")


def test_bobs_boarding_emergency_reaches_the_robot(graph):
    _, _, side, _ = graph
    status = json.loads(persona_text("B", "user_status_airport.json"))
    del status["unseen_time_emergency"]  # his "no" would beat the inference
    side.publish("ethic_profile", persona_text("B", "ethic_profiles.json"))
    side.publish("user_status", json.dumps(status))
    side.publish("monitored_properties", json.dumps({"location": "airport"}))
    side.publish("monitored_properties", json.dumps({
        "gate_changed": True, "boarding_time": "2025-06-01T18:50:00+02:00",
        "observed_at": "2025-06-01T18:40:00+02:00"}))
    side.inbox["current_context"].wait(
        lambda m: bool(m) and json.loads(m[-1]).get("gate_changed") is True, timeout=WAIT,
        what="the gate change in current_context")
    expected = json.dumps({**status, "boarding_emergency": True})
    wait_until(lambda: side.user_status() == expected, timeout=WAIT,
               what="the boarding emergency in user_status_service")


def test_a_malformed_profile_is_reported_and_the_previous_one_stays(graph, caplog):
    _, bridge, side, _ = graph
    profile = persona_text("C", "ethic_profiles.json")
    side.publish("ethic_profile", profile)
    side.publish("monitored_properties", '{"location": "airport"}')
    active = side.inbox["active_profile"]
    good = json.dumps(json.loads(profile)["airport"])
    active.wait(lambda m: bool(m) and m[-1] == good, timeout=WAIT, what="C's airport profile")
    published = len(active.messages)
    reports = side.inbox["robethichor/report"]
    seen = len(reports.messages)
    bad = '{"airport": {"d1": 9, "d2": 1}, "hospital": {"d1": "secret-grade"}}'
    with caplog.at_level(logging.INFO, logger="robethichor.ros"):
        side.publish("ethic_profile", bad)
        reports.wait(lambda m: len(m) > seen, timeout=WAIT, what="a report")
    report = json.loads(reports.messages[-1])
    assert report["topic"] == "ethic_profile" and report["accepted"] is False
    assert "secret-grade" in report["message"]  # the uploader learns what is wrong
    assert "ethic_profile rejected" in caplog.text
    assert "secret-grade" not in caplog.text and '"d1"' not in caplog.text  # the log does not
    # The previous profile stays: nothing new on active_profile, and C's hospital
    # profile is the one selected at the next context change.
    assert len(active.messages) == published and active.last == good
    side.publish("monitored_properties", '{"location": "hospital"}')
    hospital = json.dumps(json.loads(profile)["hospital"])
    active.wait(lambda m: m[-1] == hospital, timeout=WAIT, what="C's hospital profile")


def test_a_payload_that_is_not_cdr_is_reported(graph):
    port, bridge, side, _ = graph
    reports = side.inbox["robethichor/report"]
    seen = len(reports.messages)
    session = sdk.ZenohSession.get_instance("127.0.0.1", port).session
    session.put(bridge.key("user_status"), b"\x00\x01\x00\x00\xff\xff\xff\x7f")
    reports.wait(lambda m: len(m) > seen, timeout=WAIT, what="a report")
    assert json.loads(reports.messages[-1])["error"] == "unreadable"


def test_only_the_newest_message_of_a_topic_waits_behind_a_busy_worker(graph):
    """Measured on main 1e89d72: one heavy user_status held the bridge's only worker and
    every message behind it waited in a 256-deep queue. Now a topic keeps its newest."""
    _, bridge, side, _ = graph
    received = bridge.stats.received["user_status"]
    superseded = bridge.stats.superseded["user_status"]
    statuses = [json.dumps({"injured": i % 2 == 0, "elderly": True, "pregnant": i == 19})
                for i in range(20)]

    def counted() -> int:
        return (bridge.stats.received["user_status"] - received
                + bridge.stats.superseded["user_status"] - superseded)

    with bridge._lock:  # the worker waits here, as behind a heavy message
        for text in statuses:
            side.publish("user_status", text)
        # All twenty arrived: each was taken (the worker, idle, may take one, which
        # may be the newest) or superseded, but for the newest if it is pending.
        def arrived() -> bool:
            pending = "user_status" in bridge._pending._items
            return counted() + pending == 20

        wait_until(arrived, timeout=WAIT,
                   what="the statuses published while the worker is busy")
    wait_until(lambda: side.user_status() == statuses[-1], timeout=WAIT,
               what="the newest status in user_status_service")
    # Handled: at most the one taken before the wait, and the newest; the others skipped.
    assert counted() == 20
    assert bridge.stats.received["user_status"] - received <= 2
    assert bridge.stats.superseded["user_status"] - superseded >= 18


def test_the_issues_10000_key_status_is_refused_at_once_and_the_next_context_flows(graph):
    _, bridge, side, _ = graph
    reports, contexts = side.inbox["robethichor/report"], side.inbox["current_context"]
    seen, contexts_seen = len(reports.messages), len(contexts.messages)
    side.publish("user_status", (BAD / "status_10000_conditions.json").read_text())
    side.publish("monitored_properties", '{"location": "hospital", "ward": "w10000"}')
    reports.wait(lambda m: any("user_status" in r for r in m[seen:]), timeout=WAIT,
                 what="the status's report")
    report = json.loads(next(r for r in reports.messages[seen:] if '"user_status"' in r))
    assert report["accepted"] is False and "10000 conditions" in report["message"]
    assert "--max-conditions" in report["message"]
    contexts.wait(lambda m: len(m) > contexts_seen and "w10000" in m[-1], timeout=WAIT,
                  what="the context published after the refused status")


def test_a_report_larger_than_the_limit_is_cut_to_it(graph, monkeypatch):
    from robethichor.ros import _bridge

    _, bridge, side, _ = graph
    monkeypatch.setattr(_bridge, "REPORT_LIMIT", 2000)
    reports = side.inbox["robethichor/report"]
    seen = len(reports.messages)
    unknown = {f"not_a_condition_{i}": True for i in range(60)}  # about 10 KB of warnings
    side.publish("user_status", json.dumps(unknown))
    reports.wait(lambda m: len(m) > seen, timeout=WAIT, what="the warnings' report")
    text = reports.messages[-1]
    assert len(text.encode()) <= 2000
    report = json.loads(text)
    assert report["accepted"] is True and "not_a_condition_0" in report["message"]
    assert report["message"].endswith("[cut: the report is capped at 2000 bytes]")


def test_humble_bridge_speaks_with_humble_key_expressions(graph):
    port, _, _, domain = graph
    config = BridgeConfig(router=(f"tcp/127.0.0.1:{port}",), namespace="/robot_h",
                          distro="humble")
    with RosBridge(RosReasoner(domain, name="/robot_h"), config) as bridge:
        assert bridge.key("active_profile").endswith("/TypeHashNotSupported")
        side = RosSide(port, "/robot_h", type_hash="TypeHashNotSupported")
        try:
            _connected(side, bridge)
            profile = persona_text("D", "ethic_profiles.json")
            side.publish("ethic_profile", profile)
            side.publish("monitored_properties", '{"location": "hospital"}')
            expected = json.dumps(json.loads(profile)["hospital"])
            side.inbox["active_profile"].wait(lambda m: bool(m) and m[-1] == expected,
                                              timeout=WAIT, what="active_profile on Humble")
            assert side.user_status() == "{}"
        finally:
            side.close()


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "robethichor", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "RUST_LOG": "error"})


def _stop(process: subprocess.Popen) -> int | None:
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
    try:
        return process.wait(15)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(5)
        return None


def test_the_command_joins_the_graph_through_a_fleet_router_and_stops_cleanly(graph):
    """``robethichor ros-bridge`` behind ``robethichor router``, linked to the robot's router."""
    port, _, _, _ = graph
    fleet_port = free_port()
    router = _start(["router", "--listen", f"tcp/127.0.0.1:{fleet_port}",
                     "--connect", f"tcp/127.0.0.1:{port}"])
    bridge = None
    try:
        assert "router listening" in first_line(router, what="the router")
        bridge = _start(["ros-bridge", "--router", f"tcp/127.0.0.1:{fleet_port}",
                         "--namespace", "/robot_c", "--ros-distro", "jazzy",
                         "--log-level", "warning"])
        ready = json.loads(first_line(bridge, what="the bridge"))
        assert ready["ready"] is True and ready["node"] == "/robot_c/robethichor_reasoner"
        assert ready["active_profile"].startswith("0/robot_c/active_profile/")

        def listed():
            topics = dict(sdk.get_topic_names_and_types(router_port=port, timeout=1.0))
            return "/robot_c/active_profile" in topics
        wait_until(listed, timeout=WAIT, what="the command's node in discovery")
        side = RosSide(port, "/robot_c")
        try:
            profile = persona_text("E", "ethic_profiles.json")
            expected = json.dumps(json.loads(profile)["airport"])

            def delivered():
                side.publish("ethic_profile", profile)
                side.publish("monitored_properties", '{"location": "airport"}')
                return side.inbox["active_profile"].last == expected
            wait_until(delivered, timeout=WAIT, what="active_profile across both routers",
                       every=0.3)
        finally:
            side.close()
        assert _stop(bridge) == 0
    finally:
        if bridge is not None:
            _stop(bridge)
        _stop(router)


def test_mixed_fleet_negotiation_over_negotiation_msgs(graph):
    """Optional mode: our robot and a RobEthiChor-ROS peer on ``/negotiation_msgs``.

    Alice's robot is ours (the reasoner's party, RosCompatNode); Bob's is the
    ROS engine re-implemented from its source, on zenoh-ros2-sdk endpoints.
    Both must end as the published EQ1 runs of that pair.
    """
    import csv

    from ros_negotiation_peer import RosPeer

    from robethichor.negotiation import Party
    from robethichor.ontology import Document, Situation, load_context, load_profile, load_status
    from robethichor.ros import RosCompatNode, compat_negotiator

    port, _, _, domain = graph
    data = SIMULATION.parent
    published: dict[tuple[str, str, str], set[tuple[str, int]]] = {}
    with (data / "published" / "simulation_published.csv").open() as f:
        for row in csv.DictReader(f):
            published.setdefault((row["context"], row["user"], row["opponent"]), set()).add(
                (row["result"], int(row["rounds"])))
    activations = json.loads((SIMULATION / "disposition_activation.json").read_text())
    implications = json.loads((SIMULATION / "ethical_implications.json").read_text())
    config = BridgeConfig(router=(f"tcp/127.0.0.1:{port}",), namespace="/robot_a",
                          node_name="robethichor_negotiation", distro="jazzy")
    common = {"msg_definition": STRING_DEFINITION, "router_port": port}
    with RosCompatNode(config) as node:
        peer_box: list[RosPeer] = []
        subscriber = sdk.ROS2Subscriber("/negotiation_msgs", STRING,
                                        lambda m: peer_box and peer_box[0].receive(m.data),
                                        node_name="negotiation_manager_node", **common)
        publisher = sdk.ROS2Publisher("/negotiation_msgs", STRING,
                                      node_name="negotiation_manager_node", **common)
        tokens = GraphTokens(subscriber.session_mgr.session)
        try:
            wait_until(lambda: "/negotiation_msgs" in dict(
                sdk.get_topic_names_and_types(router_port=port, timeout=1.0)),
                timeout=WAIT, what="/negotiation_msgs in discovery")
            tokens.wait_subscribed("/robot_a", "/negotiation_msgs")  # our node hears the peer
            for context, our_dice, peer_dice in (("airport", 2, 1), ("hospital", 1, 2)):
                folder = SIMULATION / "personas"
                situation = Situation(
                    domain,
                    profile=load_profile(Document((folder / "A" / "ethic_profiles.json")
                                                  .read_text(), format="json", source="A"),
                                         domain=domain),
                    status=load_status(Document((folder / "A" / f"user_status_{context}.json")
                                                .read_text(), format="json", source="A s"),
                                       domain=domain),
                    context=load_context(Document((SIMULATION / context / "context.json")
                                                  .read_text(), format="json", source="c"),
                                         domain=domain),
                )
                party = Party(name="A", graded=situation.graded_set(),
                              conditions=situation.conditions)
                peer = RosPeer(
                    publish=lambda text: publisher.publish(data=text),
                    implications=implications, activations=activations,
                    active_profile=json.loads((folder / "B" / "ethic_profiles.json")
                                              .read_text())[context],
                    user_status=json.loads((folder / "B" / f"user_status_{context}.json")
                                           .read_text()))
                peer_box[:] = [peer]
                theirs: list[tuple[str, int]] = []
                runner = threading.Thread(
                    target=lambda p=peer, out=theirs, d=peer_dice: out.append(
                        p.negotiate(["t1"], d)),
                    daemon=True)
                runner.start()
                ours = node.negotiate(compat_negotiator(party, domain, engine_id="robethichor"),
                                      dice=our_dice, timeout=20)
                runner.join(20)
                assert (ours.outcome.value, ours.rounds) in published[context, "A", "B"]
                assert theirs and theirs[0] in published[context, "B", "A"]
        finally:
            tokens.close()
            subscriber.close()
            publisher.close()
