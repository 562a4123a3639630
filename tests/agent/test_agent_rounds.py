"""k-party rounds at a resource, from the agents' side: real Zenoh on loopback, real HTTP.

The resource is ``robethichor resource``'s controller (``ResourceNode``) on
its own Zenoh session, with real signed frames; the robots are ordinary agents, in
this process (``AgentHost``) or as ``robethichor agent`` subprocesses driven
over their REST API. What they must show: every robot learns one order, the
order of ``robethichor negotiate`` for the same users, each place with its
reason; one holder at a time, measured from the robots' own holding
intervals; a release hands the resource on; nothing forged makes a robot hold.
"""

from __future__ import annotations

import contextlib
import json
import threading
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import zenoh
from agent_support import READY_S, AgentProcess, configure, wait_for
from rounds_support import (
    LIFT,
    keys,
    loopback_resource,
    multilateral_order,
    overlaps,
    persona_documents,
    robot,
    router,
)

from robethichor._errors import InputError
from robethichor.agent import AgentHost, DocumentKind, HostedRobot, Visit, load_fleet_spec
from robethichor.audit import read_file, verify
from robethichor.fleet import client_config
from robethichor.negotiation import Grant, Order, Roster
from robethichor.ontology import load_domain
from robethichor.transport import Identity, TrustStore, new_identity, seal

pytestmark = [pytest.mark.filterwarnings("ignore::DeprecationWarning"),
              pytest.mark.network, pytest.mark.slow]  # routers, hosts and agent processes


def documents(letter: str):
    docs = persona_documents(letter)
    return tuple((DocumentKind(kind), Path(docs[kind])) for kind in ("profile", "status",
                                                                      "context"))


def expected_order(letters: list[str]) -> list[str]:
    return multilateral_order([robot(x) for x in letters], {robot(x): x for x in letters})


@contextlib.contextmanager
def hosted(letters: list[str], endpoint: str, trust: Path, found: dict[str, Path],
           visits: dict[str, tuple[Visit, ...]], **options) -> Iterator[AgentHost]:
    store = TrustStore.load(trust)
    robots = [HostedRobot(name=robot(x), identity=Identity.load(found[robot(x)], name=robot(x)),
                          documents=documents(x), visits=visits.get(x, ()))
              for x in letters]
    host = AgentHost(robots, domain=load_domain(None), trust=store, connect=[endpoint],
                     timeout=10.0, **options)
    try:
        host.configure()
        yield host
    finally:
        host.close()


def test_robots_at_a_resource_learn_one_order_the_multilateral_one_and_hold_in_turn():
    letters = ["A", "B", "C"]
    names = [robot(x) for x in letters]
    holds: list[tuple[str, float, float]] = []
    lock = threading.Lock()

    def on_hold(name, _record, hold):
        if hold.end is not None:
            with lock:
                holds.append((name, hold.start, hold.end))

    visits = {x: (Visit(LIFT, at=0.05 * i, use_for=0.05),) for i, x in enumerate(letters)}
    with keys([*names, LIFT]) as (trust, found), router() as endpoint, \
            loopback_resource(LIFT, found[LIFT], trust, endpoint, window=0.6) as resource, \
            hosted(letters, endpoint, trust, found, visits, on_hold=on_hold) as host:
        rounds = host.run(timeout=40)
    answers = {name: rounds[name][0] for name in names}
    expected = expected_order(letters)
    for name, answer in answers.items():
        assert answer["state"] == "done", answer
        assert answer["order"] == expected
        assert answer["place"] == expected.index(name) + 1
        assert [p["name"] for p in answer["places"]] == expected
        assert all(p["reason"] for p in answer["places"])
        assert [m["name"] for m in answer["roster"]] == names  # arrived in that order
        assert len(answer["holds"]) == 1 and answer["holds"][0]["ended"] == "used"
    # the losers' signed concessions reached the resource: the reasons name agreements
    assert any("by agreement" in p["reason"] for p in answers[names[0]]["places"])
    # one holder at a time, from the robots' own intervals, in the order's order
    assert overlaps([(start, end) for _, start, end in holds]) == 0
    assert [name for name, _, _ in sorted(holds, key=lambda h: h[1])] == expected
    assert [holder for _, holder, _ in resource.grants] == expected


def test_a_robot_alone_at_the_resource_learns_its_order_of_one_and_holds():
    """A round of one has no roster: the order alone puts the robot in it (it waited forever)."""
    visits = {"A": (Visit(LIFT, use_for=0.05),)}
    with keys([robot("A"), LIFT]) as (trust, found), router() as endpoint, \
            loopback_resource(LIFT, found[LIFT], trust, endpoint, window=0.2) as resource, \
            hosted(["A"], endpoint, trust, found, visits) as host:
        (answer,) = host.run(timeout=20)[robot("A")]
    assert answer["state"] == "done", answer
    assert answer["order"] == [robot("A")] and answer["place"] == 1
    assert [m["name"] for m in answer["roster"]] == [robot("A")]
    assert len(answer["holds"]) == 1 and answer["holds"][0]["ended"] == "used"
    assert [holder for _, holder, _ in resource.grants] == [robot("A")]


def test_hosted_robots_keep_their_records_as_standalone_agents_do(tmp_path):
    """With a state folder every hosted robot keeps a records file: its pairwise
    negotiation, co-signed with its peer, and its hold with the resource's grant,
    which ``audit verify`` checks against the trust folder."""
    letters = ["A", "B"]
    names = [robot(x) for x in letters]
    state = tmp_path / "state"
    visits = {x: (Visit(LIFT, at=0.05 * i, use_for=0.05),) for i, x in enumerate(letters)}
    with keys([*names, LIFT]) as (trust, found), router() as endpoint, \
            loopback_resource(LIFT, found[LIFT], trust, endpoint, window=0.6), \
            hosted(letters, endpoint, trust, found, visits, state=state) as host:
        rounds = host.run(timeout=40)
        assert all(rounds[name][0]["state"] == "done" for name in names), rounds
        for name in names:
            records = host.agents[name].records
            assert records is not None
            wait_for(lambda r=records: r.store.links(kind="outcome"), timeout=30,
                     what=f"{name}'s co-signed outcome")
        paths = {name: host.records_path(name) for name in names}
        store = TrustStore.load(trust)
    for name, path in paths.items():
        assert path == state / f"{name}.records.sqlite" and path.is_file()
        robot_name, links = read_file(path)
        assert robot_name == name
        kinds = [link.kind for link in links]
        assert "negotiation" in kinds and "outcome" in kinds, kinds
        holds = [link.data() for link in links if link.kind == "round"]
        assert holds and all("grant" in body for body in holds)
        verdict = verify(path, store)
        assert verdict.ok, verdict.problems
        assert verdict.outcomes >= 1


def test_a_fleet_spec_says_where_its_robots_keep_their_records(tmp_path):
    """``robethichor fleet``'s state folder: the spec's "state", by default its own folder;
    a file there is refused with a message naming the key."""
    with keys([robot("A")]) as (trust, found):
        spec = tmp_path / "fleet.json"
        entry = {"trust": str(trust),
                 "robots": [{"name": robot("A"), "identity": str(found[robot("A")])}]}
        spec.write_text(json.dumps(entry))
        assert load_fleet_spec(spec).state == tmp_path
        spec.write_text(json.dumps({**entry, "state": "records"}))
        assert load_fleet_spec(spec).state == tmp_path / "records"
        (tmp_path / "taken").write_text("not a folder")
        spec.write_text(json.dumps({**entry, "state": "taken"}))
        with pytest.raises(InputError, match="'state'"):
            load_fleet_spec(spec)


def test_forged_rosters_orders_and_grants_never_make_a_robot_hold():
    """A robot with a trusted key, and a key-less peer, speak as the resource: all dropped."""
    with keys([robot("A"), robot("B"), LIFT]) as (trust, found), router() as endpoint, \
            hosted(["A"], endpoint, trust, found, {}) as host:
        agent = host.agents[robot("A")]
        rounds = agent.rounds
        assert rounds is not None
        joined: dict = {}
        waiting = threading.Thread(target=lambda: joined.update(  # left below, by release
            agent.join(LIFT, timeout=READY_S)), daemon=True)
        waiting.start()
        insider = Identity.load(found[robot("B")], name=robot("B"))
        stranger_dir = trust.parent / "stranger"
        stranger_dir.mkdir()
        stranger_key, _ = new_identity(LIFT, stranger_dir / "lift")  # not the trusted lift key
        stranger = Identity.load(stranger_key, name=LIFT)
        me = robot("A")
        grant = Grant(LIFT, "9.1", me, 10**12, 10**15, 60.0)
        roster = Roster(LIFT, "9.1", ((me, 0.0),), 5.0)
        order = Order(LIFT, "9.1", ((me, 0.0),), (), (me,))
        session = zenoh.open(client_config([endpoint]))
        try:
            wait_for(lambda: rounds.records(), timeout=10, what="the robot's request")
            for statement in (roster, order, grant):
                body = seal(statement, stranger)  # the resource's name, the wrong key
                session.put(f"robethichor/resource/{LIFT}/out", body)
                session.put(f"robethichor/resource/{LIFT}/out/{me}", body)
                # a trusted robot's own signature on the resource's statement
                forged = bytearray(seal(statement, stranger))
                forged[2:66] = insider.sign(b"robethichor-statement-v1\n" + bytes(forged[66:]))
                session.put(f"robethichor/resource/{LIFT}/out/{me}", bytes(forged))
            # Every forgery reached the robot while it waited in its round, and was dropped.
            wait_for(lambda: sum(agent.statements_dropped().values()) >= 9, timeout=READY_S,
                     what="the nine forged statements")
            assert rounds.holding() == []
            rounds.release(LIFT)  # it leaves its round before its turn
            waiting.join(15)
        finally:
            session.close()
        assert joined["state"] == "left" and not joined["holds"] and not joined["order"]
        assert rounds.holding() == []
        assert sum(agent.statements_dropped().values()) == 9


def paired_app(agent: AgentProcess) -> httpx.Client:
    """A browser-like client paired with ``agent``'s companion app (the operator's code)."""
    url = agent.expect(agent.http().get("/pairing"))["url"]
    code = url.split("code=", 1)[1]
    client = httpx.Client(base_url=agent.url, timeout=30.0)
    answer = client.post("/app/pair", data={"code": code})
    assert answer.status_code == 303, answer.text
    return client


@pytest.fixture(scope="module")
def lift_agents():
    """Three ``robethichor agent`` processes (A, B, C at the airport), a router, a resource."""
    letters = ["A", "B", "C"]
    names = [robot(x) for x in letters]
    with keys([*names, LIFT]) as (trust, found), router() as endpoint, \
            loopback_resource(LIFT, found[LIFT], trust, endpoint, window=0.8,
                              lease=60.0) as resource:  # each holds until it releases
        agents: list[AgentProcess] = []
        try:
            for name in names:
                agents.append(AgentProcess(name, connect=[endpoint], identity=found[name],
                                           trust=trust, ready_timeout=None,
                                           args=["--log-level", "warning"]))
            for agent, letter in zip(agents, letters, strict=True):
                agent.wait_ready(READY_S)
                configure(agent, letter, "airport")
            yield agents, resource
        finally:
            for agent in agents:
                agent.stop()


def test_post_negotiations_with_a_resource_joins_its_round_and_release_hands_it_on(lift_agents):
    agents, resource = lift_agents
    answers: dict[str, dict] = {}

    def join(agent: AgentProcess) -> None:
        answers[agent.name] = agent.expect(agent.http().post(
            "/negotiations", json={"resource": LIFT, "timeout": 30}))

    threads = []
    for agent in agents:  # all at once, in alphabetical order
        threads.append(threading.Thread(target=join, args=(agent,), daemon=True))
        threads[-1].start()
        wait_for(lambda a=agent: a.expect(a.http().get("/negotiations"))["rounds"],
                 timeout=20, what=f"{agent.name}'s request")
    for thread in threads:
        thread.join(60)
    order = answers[agents[0].name]["order"]
    assert order == expected_order(["A", "B", "C"])
    for agent in agents:
        answer = answers[agent.name]
        assert answer["order"] == order and answer["place"] == order.index(agent.name) + 1
        assert [p["position"] for p in answer["places"]] == [1, 2, 3]
    by_name = {agent.name: agent for agent in agents}
    first, second = by_name[order[0]], by_name[order[1]]

    def state(agent: AgentProcess) -> dict:
        return agent.expect(agent.http().get(f"/negotiations/{answers[agent.name]['id']}"))

    wait_for(lambda: state(first)["holding"], timeout=10, what="the first robot's grant")
    assert not state(second)["holding"]
    # the second robot's user sees the order and its place in the companion app
    app = paired_app(second)
    page = app.get("/app/negotiations")
    assert page.status_code == 200
    assert "Your robot&#39;s place: 2 of 3." in page.text or "Your robot's place: 2 of 3." \
        in page.text
    shown = [page.text.index(f"<strong>{name}</strong>") for name in order]
    assert shown == sorted(shown)  # first to last
    assert f'aria-current="true"><strong>{second.name}</strong> (your robot)' in page.text
    assert "It is using the resource now." not in page.text
    assert first.expect(first.http().get("/health"))["holding"] == [LIFT]
    released = first.expect(first.http().post(f"/resources/{LIFT}/release"))
    assert released["state"] == "done" and not released["holding"]
    assert released["holds"][0]["ended"] == "released"
    wait_for(lambda: state(second)["holding"], timeout=10, what="the hand-over")
    assert "It is using the resource now." in app.get("/app/negotiations/live").text
    second.expect(second.http().post(f"/resources/{LIFT}/release"))
    third = by_name[order[2]]
    wait_for(lambda: state(third)["holding"], timeout=10, what="the last hand-over")
    third.expect(third.http().post(f"/resources/{LIFT}/release"))
    intervals = [(h["start"], h["end"]) for agent in agents for h in state(agent)["holds"]]
    assert len(intervals) == 3 and overlaps(intervals) == 0
    assert [holder for _, holder, _ in resource.grants] == order
    # a release where the robot is in no round is a clear 400
    refused = first.http().post(f"/resources/{LIFT}/release")
    assert refused.status_code == 400 and LIFT in refused.text


def test_post_negotiations_without_peer_or_resource_is_refused(lift_agents):
    agents, _ = lift_agents
    response = agents[0].http().post("/negotiations", json={})
    assert response.status_code == 422  # malformed body: a schema error
    assert "peer" in response.text and "resource" in response.text
    response = agents[0].http().post("/negotiations", json={"resource": LIFT,
                                                             "strategy": "minimal"})
    assert response.status_code == 400


def test_an_order_that_arrives_after_the_robots_grant_still_reaches_its_record():
    """The order is broadcast and a grant sent to its holder, on two Zenoh
    subscriptions: the first robot in the order can get, use and release its grant
    before the order reaches it (bench_fleet's k = 10 under load, where the robot then
    waited 60 s for an order and left). The late order must still be its round's."""
    from robethichor.agent import NegotiationManager, ResourceRounds
    from robethichor.negotiation import Request, decide_pairs

    sent: list = []
    heard: list = []

    class Link:
        def send(self, resource, statement):
            sent.append(statement)

        def listen(self, resource, callback):
            heard.append(callback)

    rounds = ResourceRounds(name="A", manager=NegotiationManager(name="A", transport=None),
                            link=Link(), poll=0.05)
    answer: list = []
    try:
        joining = threading.Thread(target=lambda: answer.append(
            rounds.join("lift", timeout=10.0, use_for=0.001)))
        joining.start()
        wait_for(lambda: any(isinstance(s, Request) for s in sent), timeout=5.0,
                 what="A's request")
        request = next(s for s in sent if isinstance(s, Request))
        (deliver,) = heard
        members = (("A", 0.0), ("B", 0.01))
        deliver(Roster("lift", "1.1", members, 5.0))  # B is unreachable: first come
        deliver(Grant("lift", "1.1", "A", 1, request.seq, 2.0))  # the grant first
        wait_for(lambda: rounds.records()[0].state.value == "done", timeout=5.0,
                 what="A's use and release")
        outcomes = decide_pairs(dict(members), {})
        deliver(Order("lift", "1.1", members, outcomes, ("A", "B")))  # then the order
        joining.join(5.0)
        assert not joining.is_alive(), "join still waits for an order it was sent"
        (record,) = answer
        assert record.order == ("A", "B") and record.state.value == "done"
    finally:
        rounds.close()
