"""The older liveliness-admitted fleet runtime (``FleetHost``) behind a Zenoh router.

``robethichor fleet`` now hosts ordinary agents (tests/test_fleet_agents.py);
what stays here are the router's own checks and the older runtime's signing,
ACL and roster tests while that runtime exists.
"""

from __future__ import annotations

import json
import random
import subprocess
import sys
from pathlib import Path

import pytest
from agent_support import free_port

from robethichor import GradedSet, StatusCondition
from robethichor.fleet import RobotSpec, dump_spec, fleet_identities
from robethichor.negotiation import (
    Party,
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
