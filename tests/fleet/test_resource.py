"""``robethichor resource``: the resource's controller on real Zenoh, on loopback.

A router on a kernel-chosen loopback port, the resource (in this process, or
the ``robethichor resource`` command as a subprocess) and robots that are
plain Zenoh clients speaking signed statements with the pure ``Lessee``, so
what is tested is the resource's side: the roster it fixes, the proofs it
takes, the order it computes, the grants it makes, and what it refuses.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh
from agent_support import first_line, free_port
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from robethichor.fleet import ResourceNode, client_config, open_router
from robethichor.negotiation import (
    Accept,
    Basis,
    Done,
    Grant,
    GrantConfig,
    Lessee,
    Order,
    Request,
    Roster,
    rank,
)
from robethichor.transport import (
    DropReason,
    Identity,
    TrustStore,
    new_identity,
    open_frame,
    resource_inbox,
    resource_outbox,
    seal,
)

pytestmark = [pytest.mark.network, pytest.mark.slow]

LIFT = "lift"


class Robot:
    """A robot reduced to its grant side: signed requests, the ``Lessee``, what it hears.

    ``poll`` (called by the site's poller thread) asks again while waiting and
    ends a hold after ``use_for`` or before the lease ends, whichever is first,
    then releases (or, with ``release=False``, goes silent as a crashed robot).
    """

    def __init__(self, identity: Identity, trust: TrustStore, endpoint: str, *,
                 use_for: float = 0.05, release: bool = True) -> None:
        self.name = identity.name
        self.identity, self.trust = identity, trust
        self.lessee = Lessee(self.name, LIFT, seq_base=time.time_ns() // 1000, margin=0.2,
                             poll=0.05)
        self.use_for, self.releases = use_for, release
        self.heard: list[object] = []
        self.holds: list[tuple[float, float, int]] = []  # (start, end, fencing), monotonic
        self.holding: tuple[float, float, int] | None = None  # (start, stop by, fencing)
        self.changed = threading.Condition()
        self.session = zenoh.open(client_config([endpoint]))
        for key in (resource_outbox(LIFT), resource_outbox(LIFT, self.name)):
            self.session.declare_subscriber(key, self._on_sample)

    def send(self, statement: object, *signers: Identity) -> None:
        frame = seal(statement, *(signers or (self.identity,)))
        self.session.put(resource_inbox(LIFT, self.name), frame)

    def request(self) -> None:
        with self.changed:
            self.send(self.lessee.request(time.monotonic()))

    def _on_sample(self, sample: zenoh.Sample) -> None:
        statement = open_frame(sample.payload.to_bytes(), self.trust)
        with self.changed:
            self.heard.append(statement)
            now = time.monotonic()
            if isinstance(statement, Grant) and self.holding is None \
                    and self.lessee.on_grant(statement, now):
                until = self.lessee.until or now
                self.holding = (now, min(now + self.use_for, until), statement.fencing)
            self.changed.notify_all()

    def poll(self) -> None:
        with self.changed:
            now = time.monotonic()
            if self.holding is not None and now >= self.holding[1]:
                start, _, fencing = self.holding
                self.holds.append((start, now, fencing))  # stopped using it, then released
                self.holding = None
                release = self.lessee.release(now)
                if release is not None and self.releases:
                    self.send(release)
                self.changed.notify_all()
            elif self.holding is None and self.lessee.due(now):
                self.send(self.lessee.request(now))

    def wait(self, kind: type, timeout: float = 15.0) -> object:
        """The first statement of ``kind`` this robot heard (within ``timeout``)."""
        with self.changed:
            found: list[object] = []
            ok = self.changed.wait_for(
                lambda: found.extend(s for s in self.heard if isinstance(s, kind)) or found,
                timeout=timeout)
            assert ok, f"{self.name} heard no {kind.__name__}: {self.heard}"
            return found[0]

    def wait_holds(self, count: int, timeout: float = 15.0) -> None:
        with self.changed:
            assert self.changed.wait_for(lambda: len(self.holds) >= count, timeout=timeout), \
                f"{self.name} held {len(self.holds)} times: {self.heard}"

    def close(self) -> None:
        self.session.close()


def _no_overlap(robots: list[Robot]) -> list[tuple[float, float, int]]:
    holds = sorted(h for r in robots for h in r.holds)
    for (_, end, _), (start, _, _) in zip(holds, holds[1:], strict=False):
        assert end <= start, "two robots held the lift at once"
    return holds


@pytest.fixture
def site(tmp_path: Path):
    """Keys for the lift and robots A, B, C (M's key is trusted by nobody), and a router."""
    keys = tmp_path / "keys"
    trust_dir = tmp_path / "trust"
    trust_dir.mkdir()
    for name in (LIFT, "A", "B", "C"):
        _, pub = new_identity(name, keys)
        (trust_dir / pub.name).write_bytes(pub.read_bytes())
    identities = {n: Identity.load(keys / f"{n}.key", name=n) for n in (LIFT, "A", "B", "C")}
    identities["M"] = Identity("M", Ed25519PrivateKey.generate())
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_router([endpoint])
    robots: list[Robot] = []
    stop = threading.Event()

    def poller() -> None:
        while not stop.wait(0.01):
            for made in list(robots):
                made.poll()

    thread = threading.Thread(target=poller, daemon=True)
    thread.start()

    def robot(name: str, **kwargs: object) -> Robot:
        made = Robot(identities[name], TrustStore.load(trust_dir), endpoint, **kwargs)
        robots.append(made)
        return made

    yield {"keys": keys, "trust": trust_dir, "endpoint": endpoint, "id": identities,
           "robot": robot}
    stop.set()
    thread.join(timeout=5)
    for made in robots:
        made.close()
    router.close()


def _node(site: dict, **kwargs: object) -> ResourceNode:
    """The controller in this process, with a fresh state file: it grants at once (without
    one it would first wait a whole lease, which the kill -9 test below is about)."""
    config = kwargs.pop("config", GrantConfig(window=0.3, decide=3.0, lease=1.5, stale=1.0))
    return ResourceNode(LIFT, site["id"][LIFT], TrustStore.load(site["trust"]),
                        [site["endpoint"]], config=config,
                        state=site["keys"] / f"{LIFT}.sqlite", **kwargs)


def _done(roster: Roster, *robots: Robot) -> None:
    """Each robot says its pairs in the round are over, as an agent does once its
    sessions end: the round is decided now, not at its deadline (``decide``)."""
    members = [name for name, _ in roster.members]
    for robot in robots:
        robot.send(Done(LIFT, roster.round, robot.name,
                        tuple(n for n in members if n != robot.name)))


def _wait_subscribed(node: ResourceNode, robot: Robot) -> None:
    """Ask until the resource hears: a new subscriber needs a moment to reach the router."""
    deadline = time.monotonic() + 10
    while not node.controller.last_seq.get(robot.name):
        assert time.monotonic() < deadline, "the resource never heard the robot"
        robot.request()
        time.sleep(0.05)


def test_a_round_of_three_is_ordered_by_proven_concessions_and_first_come(site) -> None:
    """C beat B (B's own signed ACCEPT); A–B and A–C are unproven: first come decides."""
    with _node(site) as node:
        a, b, c = (site["robot"](n) for n in "ABC")
        _wait_subscribed(node, a)
        for robot in (b, c):
            robot.request()
        roster = b.wait(Roster)
        assert {n for n, _ in roster.members} == {"A", "B", "C"}
        b.send(Accept(LIFT, roster.round, winner="C", loser="B", rounds=3, starter="B"))
        _done(roster, a, b, c)  # after B's ACCEPT, on the same key: it arrives first
        orders = [r.wait(Order) for r in (a, b, c)]
        for robot in (a, b, c):
            robot.wait_holds(1)
    order = orders[0]
    assert all(o == order for o in orders), "every robot heard the same signed order"
    edges = {(e.first, e.second): e.basis for e in order.outcomes}
    assert edges[("C", "B")] is Basis.AGREEMENT
    first_come = sorted(order.arrivals, key=lambda n: (order.arrivals[n], n))
    for (x, y), basis in edges.items():
        if (x, y) != ("C", "B"):
            assert basis is Basis.FIRST_COME and first_come.index(x) < first_come.index(y)
    # docs/multilateral.md's ranking, recomputed by any robot from the outcome bits alone
    assert order.order == rank(list(order.arrivals), order.arrivals, order.outcomes)[0]
    holds = _no_overlap([a, b, c])
    assert [h[2] for h in holds] == sorted({h[2] for h in holds}), "fencing grows per grant"
    assert [holder for _, holder, _ in node.grants] == list(order.order), "granted in order"


def test_forged_and_replayed_statements_decide_nothing(site) -> None:
    """A key-less peer, a trusted robot speaking for others, a replay: all dropped."""
    with _node(site) as node:
        a, b = site["robot"]("A"), site["robot"]("B")
        _wait_subscribed(node, a)
        replay = seal(Request(LIFT, "A", a.lessee.seq), site["id"]["A"])
        m, b_key = site["id"]["M"].key, site["id"]["B"].key
        # a key-less peer (M is in nobody's trust folder) asks, as itself and as B
        a.session.put(resource_inbox(LIFT, "M"), seal(Request(LIFT, "M", 1), Identity("M", m)))
        a.session.put(resource_inbox(LIFT, "B"), seal(Request(LIFT, "B", 1), Identity("B", m)))
        b.request()
        roster = a.wait(Roster)
        assert {n for n, _ in roster.members} == {"A", "B"}
        # B, trusted, claims that A conceded and grants itself the lift: neither is B's to sign
        b.session.put(resource_inbox(LIFT, "B"), seal(
            Accept(LIFT, roster.round, winner="B", loser="A", rounds=1, starter="A"),
            Identity("A", b_key)))
        fake = Grant(LIFT, roster.round, "B", 2**62, b.lessee.seq, 60.0)
        b.session.put(resource_outbox(LIFT, "B"), seal(fake, Identity(LIFT, b_key)))
        a.session.put(resource_inbox(LIFT, "A"), replay)
        _done(roster, a, b)  # each after its own robot's forgeries and replay, on its key
        order = a.wait(Order)
        a.wait_holds(1)
        b.wait_holds(1)
    assert node.dropped.get("untrusted", 0) >= 1, node.dropped
    assert node.dropped.get("unauthenticated", 0) >= 2, node.dropped
    assert node.controller.dropped.get("stale-request", 0) >= 1, node.controller.dropped
    assert {e.basis for e in order.outcomes} == {Basis.FIRST_COME}, "the forged ACCEPT counted"
    assert all(h[2] != fake.fencing for h in b.holds), "B used a grant it signed itself"
    assert DropReason.UNAUTHENTICATED in b.heard
    assert "M" not in order.arrivals
    _no_overlap([a, b])


def _cli(site: dict, state: Path | None) -> subprocess.Popen:
    args = [sys.executable, "-m", "robethichor", "resource", "--name", LIFT,
            "--identity", str(site["keys"] / f"{LIFT}.key"), "--trust", str(site["trust"]),
            "--connect", site["endpoint"], "--window", "0.2", "--lease", "1.5"]
    if state is not None:
        args += ["--state", str(state)]
    process = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**os.environ, "PYTHONUNBUFFERED": "1"})
    line = first_line(process, what=f"resource {LIFT}")
    assert line.startswith(f"resource {LIFT} ready"), (line, process.stderr.read())
    return process


@pytest.mark.parametrize("keep_state", [True, False], ids=["state", "no-state"])
def test_after_kill_9_the_resource_never_grants_twice_and_fencing_still_grows(
        site, tmp_path: Path, keep_state: bool) -> None:
    """A holds the lift and goes silent; the resource is killed and restarted; B asks.

    B's grant comes only after A's lease is over (the state file's grant, or
    one full lease without state), with a higher fencing number.
    """
    state = tmp_path / "lift.sqlite" if keep_state else None
    a = site["robot"]("A", use_for=60.0, release=False)  # holds to its lease's end
    b = site["robot"]("B")
    first = _cli(site, state)
    try:
        a.request()
        grant_a = a.wait(Grant)
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=10)
        second = _cli(site, state)
        try:
            b.request()
            b.wait_holds(1, timeout=20)
            a.wait_holds(1)
        finally:
            second.send_signal(signal.SIGTERM)
            assert second.wait(timeout=10) == 0
    finally:
        if first.poll() is None:
            first.kill()
    _no_overlap([a, b])
    assert b.holds[0][2] > grant_a.fencing


def test_bad_input_is_a_clear_message_and_a_documented_exit_code(site, tmp_path, capsys) -> None:
    from robethichor.cli import main

    def run(**given: str) -> int:
        options = {"--name": LIFT, "--identity": str(site["keys"] / f"{LIFT}.key"),
                   "--trust": str(site["trust"]), "--connect": site["endpoint"], **given}
        return main(["resource", *(x for item in options.items() for x in item)])

    (tmp_path / "zc.json").write_text("[1]")
    cases = [
        ({"--trust": str(tmp_path / "nowhere")}, "trust folder does not exist"),
        ({"--name": "A"}, "binds another key to 'A'"),  # the lift's key under A's name
        ({"--identity": str(tmp_path / "none.key")}, "cannot read the identity"),
        ({"--lease": "nan"}, "--lease"),
        ({"--lease": "-1"}, "--lease must be in"),
        ({"--window": "0"}, "--window must be in"),
        ({"--connect": "127.0.0.1"}, "Zenoh endpoint"),
        ({"--name": "lift/1"}, "not a resource name"),
        ({"--zenoh-config": str(tmp_path / "zc.json")}, "JSON object"),
    ]
    for given, message in cases:
        assert run(**given) == 2, given
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, (given, err)
