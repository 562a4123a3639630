"""The fleet in real processes: a mesh of routers, five resources, thirty agents, faults, forgeries.

Everything is a process the test starts and stops on 127.0.0.1, each one the
product's own command:

* three ``robethichor router`` processes linked into a mesh, each with the
  site's user/password file and the ``robethichor fleet-acl`` block (default
  deny; the routers' links recognised by their Zenoh ids);
* five ``robethichor resource`` controllers (``lift-1`` .. ``lift-5``), each
  with its key, the trust folder, its router credentials and a ``--state``
  SQLite file, spread over the three routers;
* thirty agents in three ``robethichor fleet --events`` processes (ten
  each, every process with robots at every lift, on different routers), each
  robot with its own identity, router credentials and a bundled persona's
  documents at the airport; six robots per lift, arriving in two waves of
  three (two rounds per lift, the second queued behind the first).

While the rounds are being served, the test attacks and breaks things:

* a robot with valid router credentials and a trusted key (``bot-00``),
  and a peer with router credentials but no trusted key, declare liveliness
  tokens in other robots' and the lifts' names, and put grants they forged
  (signed with their own keys, or with a stranger's key in the lift's name)
  on every lift's channels; a client without valid credentials cannot even
  log in;
* ``kill -9`` of a fleet process while one of its robots holds a lift (its
  other robots wait in their rounds), then a restart: its robots join again;
* ``kill -9`` of a lift's controller while a robot holds it and others wait,
  then a restart on its state file.

What must hold, measured from every robot's own holding intervals on the
machine's one monotonic clock (the ``--events`` lines, printed as each hold
starts and ends; a killed process's open hold ends at the kill): no two
robots ever hold one lift at once, fencing numbers grow with time, no forged
grant was ever used, no forged token is visible, every robot is served, and
every round's order is the one ``robethichor negotiate`` gives for the same
users in the roster's arrival order (except a round the kill cut short: a
dead robot's unfinished pairs are first come, by design).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import zenoh
from agent_support import REPLICATION, free_port
from rounds_support import overlaps

from robethichor.fleet import client_config
from robethichor.negotiation import Grant
from robethichor.transport import (
    Identity,
    new_identity,
    resource_alive_key,
    resource_inbox,
    resource_outbox,
    seal,
)

pytestmark = [pytest.mark.network]

LIFTS = [f"lift-{i}" for i in range(1, 6)]
ROBOTS = [f"bot-{i:02d}" for i in range(30)]
HOSTS = 3
ROUTER_IDS = ["a0" * 16, "a1" * 16, "a2" * 16]
LETTERS = "ABCDEFGHIJ"
FORGED_FENCING = 10**9  # no real grant comes near it
DEADLINE = 300.0  # the whole scenario at most, whatever happens (a heavily loaded machine)


def alive_key(name: str) -> str:
    """An agent's presence token (the transport's key, as docs/fleet.md names it)."""
    return f"robethichor/alive/{name}"


def lift_of(i: int) -> str:
    return LIFTS[i % len(LIFTS)]


def host_of(i: int) -> int:
    return i % HOSTS


def letter_of(i: int) -> str:
    """Six robots per lift, six different personas at each lift."""
    return LETTERS[(i // len(LIFTS) + i % len(LIFTS)) % len(LETTERS)]


def arrival_of(i: int) -> float:
    """Two waves of three robots per lift: rounds of three, the second queued behind the
    first (all thirty at once would be 75 sessions on the machine's two cores)."""
    return 0.0 if i // len(LIFTS) < 3 else 8.0


def password(user: str) -> str:
    return f"pw-{user}"


LINK_LEASE_MS = 3000  # a loaded machine may not run a process for a second


def credentials(user: str) -> dict[str, object]:
    return {"transport/auth/usrpwd/user": user,
            "transport/auth/usrpwd/password": password(user),
            "scouting/gossip/enabled": False,  # only routed links, where the ACL applies
            "transport/link/tx/lease": LINK_LEASE_MS}


class Process:
    """A subprocess whose output lines are collected as they come; waits are on lines."""

    def __init__(self, name: str, args: list[str], changed: threading.Condition,
                 stdin: bool = False) -> None:
        self.name = name
        self.args = args
        self.lines: list[str] = []
        self.errors: list[str] = []
        self._events: list[dict] = []
        self._changed = changed
        self.process = subprocess.Popen(
            [sys.executable, "-m", "robethichor", *args], text=True,
            stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.killed_at: float | None = None
        for stream, into in ((self.process.stdout, self.lines),
                             (self.process.stderr, self.errors)):
            threading.Thread(target=self._pump, args=(stream, into), daemon=True).start()

    def _pump(self, stream, into: list[str]) -> None:
        for line in stream:
            event = json.loads(line) if into is self.lines and line.startswith("{") else None
            with self._changed:
                into.append(line.rstrip("\n"))
                if event is not None:
                    self._events.append(event)
                self._changed.notify_all()
        with self._changed:
            self._changed.notify_all()

    def events(self) -> list[dict]:
        """The ``--events`` lines so far, each parsed once (the test must not eat the CPU)."""
        return list(self._events)

    def send(self, line: str) -> None:
        assert self.process.stdin is not None
        self.process.stdin.write(line + "\n")
        self.process.stdin.flush()

    def kill9(self) -> float:
        """``kill -9``; returns the monotonic time by which it is certainly dead."""
        os.kill(self.process.pid, signal.SIGKILL)
        self.process.wait(10)
        self.killed_at = time.monotonic()
        return self.killed_at

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(10)

    def tail(self) -> str:
        return f"{self.name}: " + "\n".join([*self.errors[-15:], *self.lines[-5:]])


class Site:
    """Every process of the scenario, and waiting on what they print."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.changed = threading.Condition()
        self.processes: list[Process] = []
        self.began = time.monotonic()
        self.timeline: list[str] = []

    def mark(self, what: str) -> None:
        """A milestone, with the seconds since the start (shown when a wait fails)."""
        self.timeline.append(f"{time.monotonic() - self.began:6.1f} s  {what}")

    def start(self, name: str, args: list[str], *, stdin: bool = False) -> Process:
        process = Process(name, args, self.changed, stdin=stdin)
        self.processes.append(process)
        return process

    def wait(self, until: Callable[[], object], what: str, *, timeout: float = 60.0):
        deadline = min(time.monotonic() + timeout, self.began + DEADLINE)
        with self.changed:
            while True:
                found = until()
                if found:
                    return found
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self.changed.wait(min(left, 0.5))  # and now and then: a process may have ended
        raise AssertionError(f"timed out waiting for {what}\n" + "\n".join(self.timeline)
                             + "\n" + "\n".join(p.tail() for p in self.processes))

    def wait_line(self, process: Process, text: str, *, timeout: float = 60.0) -> None:
        def seen() -> bool:
            if process.process.poll() is not None and not any(text in x for x in process.lines
                                                              + process.errors):
                raise AssertionError(f"{process.name} ended:\n{process.tail()}")
            return any(text in x for x in process.lines + process.errors)

        self.wait(seen, f"{process.name}: {text!r}", timeout=timeout)

    def stop(self) -> None:
        for process in reversed(self.processes):
            process.stop()


def _keys(folder: Path) -> tuple[Path, dict[str, Path]]:
    trust = folder / "trust"
    trust.mkdir()
    found = {}
    for name in [*ROBOTS, *LIFTS]:
        key, public = new_identity(name, folder / "keys")
        shutil.copy(public, trust / public.name)
        found[name] = key
    return trust, found


def _persona(letter: str) -> dict[str, str]:
    persona = REPLICATION / "personas" / letter
    return {"profile": str(persona / "ethic_profiles.ttl"),
            "status": str(persona / "user_status_airport.ttl"),
            "context": str(REPLICATION / "airport" / "context.ttl")}


def _spec(folder: Path, host: int, trust: Path, found: dict[str, Path],
          incarnation: int = 0, late: float = 0.0) -> Path:
    """A fleet process's robots. A restart ``late`` seconds after the first ``go`` keeps
    the site's schedule: robots whose arrival is past come at once, the others when
    they were due (not a whole second wave later, which only made the run longer)."""
    robots = [{"name": name, "identity": str(found[name]), **_persona(letter_of(i)),
               "visits": [{"resource": lift_of(i), "at": max(0.0, arrival_of(i) - late),
                           "use_for": 1.0}],
               "zenoh": credentials(name)}
              for i, name in enumerate(ROBOTS) if host_of(i) == host]
    path = folder / f"fleet-{host}.{incarnation}.json"
    path.write_text(json.dumps({"trust": str(trust), "robots": robots}))
    return path


def _all_robots_spec(folder: Path, trust: Path, found: dict[str, Path]) -> Path:
    """For ``fleet-acl``: every robot and the lift it visits."""
    robots = [{"name": name, "identity": str(found[name]),
               "visits": [{"resource": lift_of(i)}]} for i, name in enumerate(ROBOTS)]
    path = folder / "site.json"
    path.write_text(json.dumps({"trust": str(trust), "robots": robots}))
    return path


def _negotiate_order(names: list[str], capsys) -> list[str]:
    """``robethichor negotiate`` for these robots' users, in this arrival order."""
    from robethichor.cli import main

    if len(names) == 1:
        return names
    users = [p for name in names for p in (
        _persona(letter_of(ROBOTS.index(name)))["profile"],
        _persona(letter_of(ROBOTS.index(name)))["status"])]
    args = ["negotiate", "--context", str(REPLICATION / "airport" / "context.ttl"),
            *[x for i in range(0, len(users), 2) for x in ("--user", users[i], users[i + 1])],
            "--first", "first" if len(names) > 2 else "1", "--json"]
    capsys.readouterr()
    assert main(args) == 0
    payload = json.loads(capsys.readouterr().out)
    if len(names) == 2:  # the bilateral answer: the winner goes first, else first come
        first = 0 if payload["winner"] in (None, 1) else 1
        return [names[first], names[1 - first]]
    by_label = {user["name"]: names[i] for i, user in enumerate(payload["users"])}
    return [by_label[label] for label in payload["order"]]


@contextlib.contextmanager
def _session(endpoint: str, user: str, secret: str | None = None) -> Iterator[zenoh.Session]:
    options = credentials(user)
    if secret is not None:
        options["transport/auth/usrpwd/password"] = secret
    session = zenoh.open(client_config([endpoint], zenoh_options=options))
    try:
        yield session
    finally:
        session.close()


def _forge(session: zenoh.Session, signer: Identity, tokens: list[str]) -> list[object]:
    """Declare forged tokens; put grants in every lift's name, signed with ``signer``'s key.

    Each grant names a robot at its lift with a fencing number no real grant
    reaches; it goes where the lift's grants go (to everyone, to that robot)
    and into the lift's inbox on the one key the signer may put on.
    """
    kept = [session.liveliness().declare_token(key) for key in tokens]
    for index, name in enumerate(ROBOTS):
        lift = lift_of(index)
        grant = Grant(lift, "forged.1", name, FORGED_FENCING + index, 10**15, 60.0)
        body = seal(grant, Identity(name=lift, key=signer.key))
        session.put(resource_outbox(lift), body)
        session.put(resource_outbox(lift, name), body)
        session.put(resource_inbox(lift, signer.name), body)
    return kept


@pytest.mark.slow
def test_a_mesh_of_routers_five_lifts_thirty_agents_survives_kills_and_forgeries(
        tmp_path, capsys):
    trust, found = _keys(tmp_path)
    users = [*ROBOTS, *LIFTS, "rt-0", "rt-1", "rt-2", "eve"]
    (tmp_path / "users.txt").write_text("".join(f"{u}:{password(u)}\n" for u in users))
    site = Site(tmp_path)
    try:
        acl = tmp_path / "acl.json"
        capsys.readouterr()
        from robethichor.cli import main

        assert main(["fleet-acl", str(_all_robots_spec(tmp_path, trust, found)),
                     *[x for z in ROUTER_IDS for x in ("--router-id", z)]]) == 0
        acl.write_text(capsys.readouterr().out)
        endpoints = [f"tcp/127.0.0.1:{free_port()}" for _ in range(3)]
        routers = []
        for n, endpoint in enumerate(endpoints):
            config = tmp_path / f"router-{n}.json"
            config.write_text(json.dumps({"id": ROUTER_IDS[n], **credentials(f"rt-{n}")}))
            routers.append(site.start(f"router-{n}", [
                "router", "--listen", endpoint, *[x for e in endpoints[:n]
                                                  for x in ("--connect", e)],
                "--users", str(tmp_path / "users.txt"), "--acl", str(acl),
                "--lease-ms", str(LINK_LEASE_MS), "--zenoh-config", str(config)]))
        for router in routers:
            site.wait_line(router, "router listening")

        def resource(n: int) -> Process:
            lift = LIFTS[n]
            config = tmp_path / f"{lift}.json"
            config.write_text(json.dumps(credentials(lift)))
            return site.start(lift, [
                "resource", "--name", lift, "--identity", str(found[lift]),
                "--trust", str(trust), "--connect", endpoints[n % 3], "--window", "2.0",
                "--lease", "5.0", "--decide", "60", "--state", str(tmp_path / f"{lift}.sqlite"),
                "--zenoh-config", str(config)])

        lifts = [resource(n) for n in range(len(LIFTS))]

        def fleet(host: int, incarnation: int = 0, late: float = 0.0) -> Process:
            return site.start(f"fleet-{host}.{incarnation}", [
                "fleet", str(_spec(tmp_path, host, trust, found, incarnation, late)),
                "--connect", endpoints[host % 3], "--timeout", "120", "--events",
                "--out", str(tmp_path / f"out-{host}.{incarnation}.json"),
                "--start-on-stdin"], stdin=True)

        fleets = [fleet(h) for h in range(HOSTS)]
        for process in [*lifts, *fleets]:
            site.wait_line(process, "ready", timeout=120)
        for process in fleets:
            process.send("go")
        went = time.monotonic()

        def events(kind: str) -> list[tuple[Process, dict]]:
            return [(p, e) for p in site.processes if p.name.startswith("fleet")
                    for e in p.events() if e["event"] == kind]

        site.mark("every process ready; go")
        site.wait(lambda: events("order"), "a first order", timeout=60)
        site.mark("a first order")

        # -- forgeries, while the robots wait for their grants -------------------------
        # bot-00 (trusted key, valid credentials) and eve (credentials, no trusted key)
        # declare presence in names not theirs, at lift-1 and site-wide; bot-05, also
        # at lift-1, watches. Forged names no one else declares, so a sighting is one.
        stranger_dir = tmp_path / "stranger"
        tokens = [alive_key("bot-99"), resource_alive_key(LIFTS[0], ROBOTS[10]),
                  resource_alive_key(LIFTS[0], ROBOTS[15])]
        watched = [alive_key("*"), resource_alive_key(LIFTS[0], "*")]
        seen: set[str] = set()

        def saw(sample: zenoh.Sample) -> None:
            with site.changed:
                seen.add(str(sample.key_expr))
                site.changed.notify_all()

        with _session(endpoints[1], ROBOTS[5]) as watcher:
            watches = [watcher.liveliness().declare_subscriber(key, saw, history=True)
                       for key in watched]
            insider = Identity.load(found[ROBOTS[0]], name=ROBOTS[0])
            eve_key, _ = new_identity("eve", stranger_dir)
            eve = Identity.load(eve_key, name="eve")
            with _session(endpoints[2], ROBOTS[0]) as mallory, \
                    _session(endpoints[0], "eve") as outsider:
                kept = _forge(mallory, insider, tokens)
                kept += _forge(outsider, eve, tokens)
                # After the forged ones, on the same link: mallory's own watch sees an
                # agent's real token, so its link is up and the router has handled the
                # forgeries before (a robot's only token is its agent's, which the real
                # bot-00 holds, so mallory's control is a watch, not a token).
                mallory_saw: set[str] = set()

                def mallory_sees(sample: zenoh.Sample) -> None:
                    with site.changed:
                        mallory_saw.add(str(sample.key_expr))
                        site.changed.notify_all()

                kept.append(mallory.liveliness().declare_subscriber(
                    alive_key("*"), mallory_sees, history=True))
                site.wait(lambda: alive_key(ROBOTS[10]) in seen & mallory_saw,
                          "an agent's real token, seen by the watcher and by the insider",
                          timeout=30)
                replies = {str(r.ok.key_expr) for key in watched
                           for r in watcher.liveliness().get(key, timeout=5)
                           if r.ok is not None}
                assert not set(tokens) & (seen | replies), "a forged token was visible"
                for entity in kept:
                    entity.undeclare()
            for entity in watches:
                entity.undeclare()
        with pytest.raises(zenoh.ZError):  # a wrong password does not even log in
            zenoh.open(client_config([endpoints[0]], zenoh_options={
                **credentials("eve"), "transport/auth/usrpwd/password": "guess"}))

        site.mark("forgeries done")

        # -- kill -9 a fleet process while one of its robots holds ---------------------
        victims = {name for i, name in enumerate(ROBOTS) if host_of(i) == 2}

        def holding_now(who: set[str], lift: str | None = None) -> dict | None:
            opened = {}
            for process, e in events("hold"):
                if process.killed_at is None:
                    key = (process.name, e["robot"], e["fencing"])
                    if e["end"] is None:
                        opened[key] = e
                    else:
                        opened.pop(key, None)
            return next((e for e in opened.values() if e["robot"] in who
                         and (lift is None or e["resource"] == lift)), None)

        held = site.wait(lambda: holding_now(victims), "a robot of fleet-2 holding",
                         timeout=60)
        fleets[2].kill9()
        site.mark(f"killed fleet-2 while {held['robot']} held {held['resource']}")
        fleets.append(fleet(2, 1, time.monotonic() - went))  # ready and go below: the lift
        # is killed while it starts

        # -- kill -9 a lift's controller while a robot holds it and others wait --------
        def unserved(lift: str) -> set[str]:
            held_it = {e["robot"] for _, e in events("hold") if e["resource"] == lift}
            return {n for i, n in enumerate(ROBOTS) if lift_of(i) == lift} - held_it

        def middle() -> dict | None:
            for lift in LIFTS:
                e = holding_now(set(ROBOTS), lift)
                if e is not None and unserved(lift) - {e["robot"]}:
                    return e
            return None

        busy = site.wait(middle, "a robot holding a lift others wait for", timeout=60)
        target = LIFTS.index(busy["resource"])
        lifts[target].kill9()
        site.mark(f"killed {busy['resource']} while {busy['robot']} held it")
        lifts.append(resource(target))
        site.wait_line(fleets[-1], "ready", timeout=120)
        fleets[-1].send("go")
        site.mark("fleet-2 restarted")
        site.wait_line(lifts[-1], "ready", timeout=60)
        site.mark(f"{busy['resource']} restarted")

        # -- the survivors and the restarted robots finish their visits ---------------
        finished = [fleets[0], fleets[1], fleets[3]]
        site.wait(lambda: all(p.process.poll() is not None for p in finished),
                  "every live fleet process's visits", timeout=150)
        site.mark("every live fleet process done")
        for process in finished:
            assert process.process.returncode == 0, process.tail()
    finally:
        site.stop()
        with capsys.disabled():  # the milestones, with -s
            print("\n" + "\n".join(site.timeline))

    # -- the holds, from every robot's own intervals on one clock ------------------------
    intervals: dict[str, list[tuple[float, float, int, str]]] = {lift: [] for lift in LIFTS}
    for process in site.processes:
        if not process.name.startswith("fleet"):
            continue
        starts, ends = {}, {}
        for e in process.events():
            if e["event"] == "hold":
                (ends if e["end"] is not None else starts)[(e["robot"], e["fencing"])] = e
        for key, e in starts.items():
            end = ends[key]["end"] if key in ends else process.killed_at
            assert end is not None, f"{key}: a hold that never ended in {process.name}"
            intervals[e["resource"]].append((e["start"], end, e["fencing"], e["robot"]))
    served = {robot for spans in intervals.values() for *_, robot in spans}
    assert served == set(ROBOTS)  # every robot held its lift (fleet-2's after the restart)
    for lift, spans in intervals.items():
        assert overlaps([(s, e) for s, e, _, _ in spans]) == 0, (lift, sorted(spans))
        fencing = [f for _, _, f, _ in sorted(spans)]
        assert fencing == sorted(set(fencing)), (lift, fencing)  # growing, never reused
        assert all(f < FORGED_FENCING for f in fencing), (lift, fencing)

    # -- every round's order is robethichor negotiate's -----------------------------------
    # A round ordered after the kill with a robot of the killed process in its roster
    # (none of the restarted one's) had that robot's unfinished pairs decided by first
    # come, as docs/fleet.md says: it is cut short, and skipped. Every other round must
    # give the command's order for its roster, in its arrival order.
    killed_at = fleets[2].killed_at
    assert killed_at is not None
    rounds: dict[tuple[str, str], set[tuple[tuple[str, ...], tuple[str, ...]]]] = {}
    first_seen: dict[tuple[str, str], float] = {}
    restarted: dict[tuple[str, str], set[str]] = {}
    for process in site.processes:
        if process.name.startswith("fleet"):
            for e in process.events():
                if e["event"] == "order":
                    key = (e["resource"], e["round"])
                    rounds.setdefault(key, set()).add((tuple(e["roster"]), tuple(e["order"])))
                    first_seen[key] = min(first_seen.get(key, e["at"]), e["at"])
                    if process is fleets[3]:
                        restarted.setdefault(key, set()).add(e["robot"])
    checked: set[str] = set()
    for key, seen_orders in sorted(rounds.items()):
        assert len(seen_orders) == 1, (key, seen_orders)  # one order per round
        ((roster, order),) = seen_orders
        dead = (victims & set(roster)) - restarted.get(key, set())
        if dead and first_seen[key] > killed_at:
            continue
        said = [(e["robot"], e["reasons"], e["unfinished"], round(e["at"] - killed_at, 1))
                for p in site.processes if p.name.startswith("fleet") for e in p.events()
                if e["event"] == "order" and (e["resource"], e["round"]) == key]
        expected = _negotiate_order(list(roster), capsys)
        assert list(order) == expected, (key, roster, said)
        checked |= set(roster)
    assert len(checked) >= len(ROBOTS) - len(victims), sorted(checked)
    with capsys.disabled():
        print(f"{len(rounds)} rounds; orders checked against negotiate for {len(checked)} "
              f"robots; {sum(len(v) for v in intervals.values())} holds")


def test_two_robots_on_two_acl_routers_negotiate_every_turn(tmp_path):
    """The ACL lets sessions through a mesh: each robot learns its peer's subscriptions.

    Without ``{name}:matching`` a Zenoh client's declared publisher never sent
    a turn after the HELLO (it knew no subscriber), and without the routers'
    ids the link between two routers carried nothing: the pair timed out.
    """
    from rounds_support import persona_documents

    from robethichor.agent import AgentHost, DocumentKind, HostedRobot
    from robethichor.fleet import fleet_acl, open_router
    from robethichor.ontology import load_domain
    from robethichor.transport import TrustStore

    with pytest.raises(ValueError, match="Zenoh id"):
        fleet_acl({"bot-a": ["lift-1"]}, routers=["not-hex"])
    names = ["bot-a", "bot-b"]
    trust = tmp_path / "trust"
    trust.mkdir()
    for name in names:
        _, public = new_identity(name, tmp_path / "keys")
        shutil.copy(public, trust / public.name)
    users = tmp_path / "users.txt"
    users.write_text("".join(f"{u}:{password(u)}\n" for u in [*names, "rt-1"]))
    acl = fleet_acl({n: ["lift-1"] for n in names}, routers=ROUTER_IDS[:2])
    endpoints = [f"tcp/127.0.0.1:{free_port()}" for _ in range(2)]
    routers = [open_router([endpoints[0]], access_control=acl, users_file=str(users),
                           zenoh_options={"id": ROUTER_IDS[0]})]
    try:
        routers.append(open_router([endpoints[1]], connect=[endpoints[0]], access_control=acl,
                                   users_file=str(users),
                                   zenoh_options={"id": ROUTER_IDS[1], **credentials("rt-1")}))
        robots = [HostedRobot(name=name, identity=Identity.load(tmp_path / "keys" / f"{name}.key",
                                                                 name=name),
                              documents=tuple((DocumentKind(kind), Path(path)) for kind, path
                                              in persona_documents(letter).items()),
                              zenoh={**credentials(name), "connect/endpoints": [endpoint]})
                  for name, letter, endpoint in zip(names, "AB", endpoints, strict=True)]
        host = AgentHost(robots, domain=load_domain(None), trust=TrustStore.load(trust),
                         connect=endpoints[:1], timeout=10.0)
        try:
            host.configure()
            record = host.agents["bot-a"].negotiation_manager.negotiate("bot-b", timeout=10.0)
        finally:
            host.close()
    finally:
        for router in routers:
            router.close()
    assert record.authenticated and record.outcome is not None, record.reason
    assert record.rounds > 1
