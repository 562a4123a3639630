"""``robethichor fleet``: several ordinary agents in one process, joining rounds at a resource.

Two ``robethichor fleet`` processes host three agents each (the same ``Agent``
``robethichor agent`` serves over REST, each with its own identity and
authenticated Zenoh session); a router and the lift's controller run in the
test. The six robots join one round; every robot learns the order of
``robethichor negotiate`` for the same users in the roster's arrival order,
and the robots' own holding intervals, on the machine's one monotonic clock,
never overlap.
"""

from __future__ import annotations

import json

import pytest
from agent_support import READY_S
from rounds_support import (
    LIFT,
    Fleet,
    keys,
    loopback_resource,
    multilateral_order,
    overlaps,
    persona_documents,
    robot,
    router,
    write_spec,
)

pytestmark = pytest.mark.network


@pytest.mark.slow  # two fleet processes and a router
def test_two_fleet_processes_host_agents_that_share_one_round_one_holder_at_a_time(tmp_path):
    letters = "ABCDEF"
    names = [robot(x) for x in letters]
    letter_of = {robot(x): x for x in letters}
    with keys([*names, LIFT]) as (trust, found), router() as endpoint, \
            loopback_resource(LIFT, found[LIFT], trust, endpoint, window=1.5) as resource:
        fleets = []
        try:
            for host in range(2):
                robots = [{"name": robot(x), "identity": str(found[robot(x)]),
                           **persona_documents(x),
                           "visits": [{"resource": LIFT, "at": 0.08 * i, "use_for": 0.05}]}
                          for i, x in enumerate(letters) if i % 2 == host]
                spec = write_spec(tmp_path / f"host{host}.json", trust, robots)
                fleets.append(Fleet(spec, [endpoint], timeout=60,
                                    out=tmp_path / f"out{host}.json"))
            for fleet in fleets:
                fleet.wait_ready(READY_S)
            for fleet in fleets:
                fleet.go()
            results = [fleet.result(90) for fleet in fleets]
        finally:
            for fleet in fleets:
                fleet.stop()
        grants = [holder for _, holder, _ in resource.grants]
    rounds = {name: records[0] for result in results for name, records in result["robots"].items()}
    assert sorted(rounds) == names
    (roster,) = {tuple(m["name"] for m in r["roster"]) for r in rounds.values()}
    expected = multilateral_order(list(roster), letter_of)
    for name, record in rounds.items():
        assert record["state"] == "done", record
        assert record["order"] == expected and record["place"] == expected.index(name) + 1
        assert len(record["places"]) == 6 and all(p["reason"] for p in record["places"])
    intervals = [(h["start"], h["end"]) for r in rounds.values() for h in r["holds"]]
    assert len(intervals) == 6 and overlaps(intervals) == 0
    assert grants == expected
    assert all(result["memory"]["per_robot_kib"] >= 0 for result in results)


def test_fleet_refuses_bad_input_with_a_clear_message(tmp_path, capsys):
    from robethichor.cli import main

    endpoint = ["--connect", "tcp/127.0.0.1:9"]
    assert main(["fleet", str(tmp_path / "none.json"), *endpoint]) == 2
    assert "no such fleet spec file" in capsys.readouterr().err
    assert main(["fleet", str(tmp_path / "none.json"), *endpoint, "--events"]) == 2
    assert "give --out" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["fleet", str(bad), *endpoint]) == 2
    assert "bad.json" in capsys.readouterr().err
    with keys(["robot-a"]) as (trust, found):
        entry = {"name": "robot-a", **persona_documents("A")}
        spec = write_spec(tmp_path / "keyless.json", trust, [entry])
        assert main(["fleet", str(spec), *endpoint]) == 2
        assert "robot robot-a: 'identity'" in capsys.readouterr().err
        entry["identity"] = str(found["robot-a"])
        entry["visits"] = [{"resource": "lift 1"}]
        spec = write_spec(tmp_path / "visit.json", trust, [entry])
        assert main(["fleet", str(spec), *endpoint]) == 2
        assert "a visit is" in capsys.readouterr().err
        entry["visits"] = [{"resource": LIFT, "use_for": float("nan")}]
        spec.write_text(json.dumps({"trust": str(trust), "robots": [entry]}))
        assert main(["fleet", str(spec), *endpoint]) == 2
        assert "'use_for' must be seconds" in capsys.readouterr().err
        assert main(["fleet", str(spec)]) == 2  # no router to connect to
        assert "--connect" in capsys.readouterr().err


def test_fleet_acl_covers_every_robot_and_resource_of_the_spec(tmp_path, capsys):
    from robethichor.cli import main

    with keys(["robot-a", "robot-b"]) as (trust, found):
        robots = [{"name": n, "identity": str(found[n]),
                   "visits": [{"resource": r} for r in rs]}
                  for n, rs in (("robot-a", ["lift-1", "door-1"]), ("robot-b", ["lift-1"]))]
        spec = write_spec(tmp_path / "spec.json", trust, robots)
        assert main(["fleet-acl", str(spec)]) == 0
    acl = json.loads(capsys.readouterr().out)
    subjects = {s["id"] for s in acl["subjects"]}
    assert subjects == {"robot-a", "robot-b", "lift-1", "door-1"}
    puts = {r["id"]: r["key_exprs"] for r in acl["rules"] if r["messages"] == ["put"]
            and r["flows"] == ["ingress"]}
    assert "robethichor/resource/door-1/in/robot-a" in puts["robot-a:put"]
    assert not any("door-1" in k for k in puts["robot-b:put"])
