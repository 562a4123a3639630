"""A fleet behind a Zenoh router: 24 robots in two host processes, 5 resources at once.

Besides: a round whose first holder crashes, and three late robots whose round at
one resource opens only when the first round there is over.

A real ``robethichor router`` subprocess on a kernel-chosen loopback port, two
``robethichor fleet`` host processes (each robot its own Zenoh client
session), rounds of 4-5 robots per resource spread over both processes, plus
one round whose first holder crashes while holding. Everything is bounded in
time and stopped in ``finally``. Latency and memory are printed, not asserted.
"""

from __future__ import annotations

import json
import random
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest
from agent_support import free_port

from robethichor import GradedSet, StatusCondition
from robethichor.fleet import RobotSpec, dump_spec, fleet_identities
from robethichor.negotiation import (
    BROADCAST,
    Party,
    QueueKind,
    QueueMessage,
    negotiate_multilateral,
)

POOL = [f"urn:cond:f{i}" for i in range(10)]
SIZES = {"lift-1": 4, "lift-2": 5, "lift-3": 5, "door-1": 5, "door-2": 5}



def _party(rng: random.Random, name: str) -> Party:
    weights = {t: rng.randint(-2, 5) for t in POOL}
    terms = rng.sample(POOL, rng.randint(1, 5))
    return Party(name, GradedSet(weights), [StatusCondition(t, i, disclosable=rng.random() > 0.1)
                                            for i, t in enumerate(terms, start=1)])


def _specs(rng: random.Random) -> list[RobotSpec]:
    specs = []
    for resource, k, round_id in [*((r, k, "round-1") for r, k in SIZES.items()),
                                  ("lift-crash", 3, "round-1"), ("lift-1", 3, "round-2")]:
        names = [f"{resource}.{round_id}.r{i}" for i in range(k)]
        roster = {name: round(rng.uniform(0, 10), 3) for name in names}
        specs += [RobotSpec(name, _party(rng, name), resource, round_id, roster, hold=0.02)
                  for name in names]
    return specs


def _key_files(names: list[str], folder: Path) -> dict[str, Path]:
    """One identity per robot, as ``robethichor identity new`` writes them; the folder
    (with every robot's public-key line) is also the fleet's trust folder."""
    from robethichor.transport import new_identity

    return {name: new_identity(name, folder)[0] for name in names}


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(5)


@pytest.mark.network
@pytest.mark.slow
def test_twenty_four_robots_behind_a_router_at_five_resources(tmp_path: Path) -> None:
    rng = random.Random(12)
    specs = _specs(rng)
    # The crash round: the robot the in-memory order puts first crashes once it holds.
    crash_round = [s for s in specs if s.resource == "lift-crash"]  # one round
    crash_order = negotiate_multilateral(
        [s.party for s in crash_round], arrivals=[s.roster[s.name] for s in crash_round],
        starters="first").order
    specs = [RobotSpec(s.name, s.party, s.resource, s.round_id, s.roster, s.hold,
                       crash_when_holding=s.name == crash_order[0]) for s in specs]
    # every robot signs with its own identity and trusts the fleet's trust folder
    trust = tmp_path / "identities"
    keys = _key_files([s.name for s in specs], trust)
    assert sum(1 for s in specs if s.resource in SIZES and s.round_id == "round-1") == 24
    hosts = [specs[0::2], specs[1::2]]  # every round spans both processes
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen([sys.executable, "-m", "robethichor", "router", "--listen",
                               endpoint], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    processes: list[subprocess.Popen] = []
    try:
        line = router.stdout.readline() if router.stdout else ""
        assert "router listening" in line, router.stderr.read() if router.stderr else line
        outs = []
        for index, hosted in enumerate(hosts):
            spec_path = tmp_path / f"host{index}.json"
            spec_path.write_text(json.dumps(dump_spec(hosted, keys=keys, trust=trust)))
            out = tmp_path / f"out{index}.json"
            outs.append(out)
            processes.append(subprocess.Popen(
                [sys.executable, "-m", "robethichor", "fleet", str(spec_path), "--connect",
                 endpoint, "--timeout", "40", "--out", str(out)],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        began = time.monotonic()
        for process in processes:
            _, err = process.communicate(timeout=90)
            assert process.returncode == 0, err
        wall = time.monotonic() - began
        payloads = [json.loads(out.read_text()) for out in outs]
    finally:
        for process in [*processes, router]:
            _stop(process)
    results = [r for p in payloads for r in p["robots"]]
    assert len(results) == len(specs)
    by_round: dict[tuple[str, str], list[dict]] = {}
    for result in results:
        by_round.setdefault((result["resource"], result["round"]), []).append(result)
    view_latency, handover = [], []
    for (resource, round_id), group in by_round.items():
        live = [r for r in group if not r["crashed"]]
        views = {tuple(r["view"]) for r in live}
        assert len(views) == 1, f"{resource}: live robots disagree: {views}"
        (view,) = views
        assert all(r["served"] for r in live), f"{resource}: a live robot was never served"
        members = [s for s in specs if s.resource == resource and s.round_id == round_id]
        expected = negotiate_multilateral(
            [s.party for s in members], arrivals=[s.roster[s.name] for s in members],
            starters="first").order
        if resource == "lift-crash":
            # the crashed robot (it had reported) is dropped and the rest keep the
            # agreed order: a death removes a robot, it never reorders the living
            (crashed,) = [r["name"] for r in group if r["crashed"]]
            assert crashed == expected[0]
            assert view == tuple(n for n in expected if n != crashed)
            assert not any(r["fallback"] for r in live)
        else:
            assert view == expected, f"{resource}: {view} != in-memory {expected}"
        # never two holders: the hold intervals, on the machine's one monotonic clock
        intervals = sorted((r["entered"], r["exited"] if r["exited"] is not None
                            else r["entered"], r["name"]) for r in group if r["entered"])
        for (_, end, a), (start, _, b) in zip(intervals, intervals[1:], strict=False):
            assert start >= end, f"{resource}: {b} held before {a} released"
            handover.append(start - end)
        if resource != "lift-crash":
            assert [name for _, _, name in intervals] == list(expected)
        view_latency += [r["view_at"] - r["started"] for r in live]
    # The late robots' round at lift-1 opened only after the first round had ended.
    first_end = max(r["exited"] for r in by_round["lift-1", "round-1"])
    assert min(r["entered"] for r in by_round["lift-1", "round-2"]) > first_end
    memory = [p["memory"]["per_robot_kib"] for p in payloads]
    print(f"\nfleet: {len(results)} robots, 2 host processes, {wall:.1f} s wall; order agreed "
          f"p50 {statistics.median(view_latency) * 1e3:.1f} ms, p99 "
          f"{_percentile(view_latency, 0.99) * 1e3:.1f} ms; hand-over p50 "
          f"{statistics.median(handover) * 1e3:.1f} ms, p99 "
          f"{_percentile(handover, 0.99) * 1e3:.1f} ms; memory per robot "
          f"{', '.join(f'{m / 1024:.1f}' for m in memory)} MiB (per host)")


def test_a_robot_cannot_speak_for_another_or_alter_a_signed_frame() -> None:
    from robethichor.negotiation import encode_queue

    fleet = fleet_identities(["A", "B"])
    outsider = fleet_identities(["M"])["M"]  # its own key, not in the fleet's trust store
    a, b = fleet["A"], fleet["B"]
    grant = QueueMessage(QueueKind.GRANT, "r1", "A", "B")
    assert b.open(a.seal(grant)) == grant
    frame = a.seal(grant)
    altered = frame.replace(b'"B"', b'"A"')  # the same signature over another body
    assert altered != frame and b.open(altered) is None
    # B signs a frame that claims to come from A: the signature is not A's
    assert a.open(b.seal(grant)) is None
    # an outsider, and unsigned JSON, are refused alike
    assert a.open(outsider.seal(QueueMessage(QueueKind.RELEASE, "r1", "M", BROADCAST))) is None
    assert a.open(outsider.seal(grant)) is None
    assert a.open(encode_queue(grant)) is None


def test_fleet_and_router_refuse_bad_input_with_a_clear_message(tmp_path, capsys) -> None:
    from robethichor.cli import main

    endpoint = ["--connect", "tcp/127.0.0.1:9"]
    assert main(["fleet", str(tmp_path / "none.json"), *endpoint]) == 2
    assert "no such fleet spec file" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["fleet", str(bad), *endpoint]) == 2
    assert "bad.json" in capsys.readouterr().err
    two = _specs(random.Random(1))[:2]
    keys = _key_files([s.name for s in two], tmp_path / "ids")
    spec = dump_spec(two, keys=keys, trust=tmp_path / "ids")
    del spec["robots"][0]["identity"]
    unsigned = tmp_path / "unsigned.json"
    unsigned.write_text(json.dumps(spec))
    assert main(["fleet", str(unsigned), *endpoint]) == 2
    assert "'identity'" in capsys.readouterr().err
    assert main(["fleet", str(unsigned)]) == 2  # no router to connect to
    assert main(["router"]) == 2
    assert main(["router", "--listen", "7447"]) == 2
    assert "Zenoh endpoint" in capsys.readouterr().err


@pytest.mark.network
def test_a_router_on_a_busy_port_is_a_runtime_failure(capsys) -> None:
    import socket

    from robethichor.cli import main

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["router", "--listen", f"tcp/127.0.0.1:{port}"]) == 3
    assert "cannot start the router" in capsys.readouterr().err


@pytest.mark.slow  # seconds
@pytest.mark.network
def test_the_routers_acl_lets_each_robot_use_only_its_own_keys(tmp_path: Path, capsys) -> None:
    """Router with user/password authentication and the fleet ACL (``fleet-acl``)."""
    import zenoh

    from robethichor.cli import main
    from robethichor.fleet import FleetHost, client_config

    rng = random.Random(4)
    names = ["A", "B", "C"]
    roster = {name: float(i) for i, name in enumerate(names)}
    signers = fleet_identities(names)
    specs = [RobotSpec(name, _party(rng, name), "lift", "r1", roster, signer=signers[name],
                       zenoh={"transport/auth/usrpwd/user": name,
                              "transport/auth/usrpwd/password": f"pw-{name}"})
             for name in names]
    spec_path = tmp_path / "spec.json"
    spec_path.write_text(json.dumps(dump_spec(specs)))
    assert main(["fleet-acl", str(spec_path)]) == 0
    acl = tmp_path / "acl.json"
    acl.write_text(capsys.readouterr().out)
    users = tmp_path / "users.txt"
    users.write_text("".join(f"{n}:pw-{n}\n" for n in names) + "mallory:pw-m\n")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen([sys.executable, "-m", "robethichor", "router", "--listen",
                               endpoint, "--users", str(users), "--acl", str(acl)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sessions = []
    host = None
    try:
        assert "router listening" in (router.stdout.readline() if router.stdout else "")

        def client(user: str, password: str) -> zenoh.Session:
            session = zenoh.open(client_config([endpoint], zenoh_options={
                "transport/auth/usrpwd/user": user, "transport/auth/usrpwd/password": password}))
            sessions.append(session)
            return session

        with pytest.raises(zenoh.ZError):
            client("A", "wrong")  # a wrong password does not even connect
        mallory, b = client("mallory", "pw-m"), client("B", "pw-B")
        snooped: list[bytes] = []
        b.declare_subscriber("robethichor/fleet/lift/to/A", lambda s: snooped.append(1))
        heard: list[bytes] = []
        mallory.declare_subscriber("robethichor/fleet/**",
                                   lambda s: heard.append(bytes(s.payload)))
        host = FleetHost(specs, [endpoint])
        for _ in range(10):  # an authenticated client that is no robot
            mallory.put("robethichor/fleet/lift/all", b"junk")
        results = host.run(timeout=20)
    finally:
        if host is not None:
            host.close()
        for session in sessions:
            session.close()
        _stop(router)
    expected = negotiate_multilateral([s.party for s in specs], arrivals=[0.0, 1.0, 2.0],
                                      starters="first").order
    for result in results:
        assert tuple(result["view"]) == expected and result["served"]
        assert "unauthenticated" not in result["dropped"], "mallory's puts reached a robot"
    assert snooped == [], "robot B listened to robot A's messages"
    assert set(heard) <= {b"junk"}, "mallory heard the fleet"  # only its own puts


@pytest.mark.slow  # seconds
@pytest.mark.network
def test_robots_given_different_rosters_for_one_round_never_hold_together() -> None:
    """The roster is given, not agreed: a mismatch must never give two holders.

    Lift "r1": A and B hold one roster, C and D another for the same round (two
    operators, one typo). Admission orders the two groups by roster digest: one
    group runs, then the other (tests/test_fleet_admission.py has the races). Door
    "r1": E and F name each other but with different arrival times, so each is in
    a group the other is not in: neither ever opens (a stall, never two holders).
    """
    from robethichor.fleet import FleetHost, open_router, roster_digest

    rng = random.Random(9)
    ab, cd = {"A": 0.0, "B": 1.0}, {"C": 0.0, "D": 1.0}
    assert roster_digest({"E": 0.0, "F": 1.0}) != roster_digest({"E": 0.0, "F": 2.0})
    lift = [RobotSpec(n, _party(rng, n), "lift", "r1", ab) for n in ab] + \
        [RobotSpec(n, _party(rng, n), "lift", "r1", cd) for n in cd]
    door = [RobotSpec("E", _party(rng, "E"), "door", "r1", {"E": 0.0, "F": 1.0}),
            RobotSpec("F", _party(rng, "F"), "door", "r1", {"E": 0.0, "F": 2.0})]
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_router([endpoint])
    host = None
    try:
        host = FleetHost(lift + door, [endpoint], linger=0.2)
        results = {r["name"]: r for r in host.run(timeout=8, present_timeout=3)}
    finally:
        if host is not None:
            host.close()
        router.close()
    first, second = sorted([ab, cd], key=roster_digest)
    for name in "ABCD":
        result = results[name]
        assert result["served"] and result["exited"] is not None, name
    # the group whose roster digest sorts first went first; the other saw it as foreign
    assert max(results[n]["exited"] for n in first) < min(results[n]["entered"] for n in second)
    for name in second:
        assert set(results[name]["foreign"]) == set(first)
    for name in "EF":
        result = results[name]
        assert result["started"] is None and result["entered"] is None
        assert result["view"] is None and not result["served"]
        assert result["absent"] == ["F" if name == "E" else "E"]
