"""Two groups at one resource never hold at once, whatever their rosters and round ids.

The roster of a round is given, not agreed (docs/fleet.md, "Admission"): a careless
operator can hand two groups rosters for one resource that do not know each other.
These tests play that operator against a real Zenoh router on 127.0.0.1:

* a group with a *later* round id already holds when robots of an *earlier* round id
  arrive (rounds are meant to run in the order of their ids, so the earlier group
  used to open at once, beside the holder);
* two disjoint rosters for the *same* round open at the same moment, with the
  liveliness subscriptions slowed down so that neither group sees the other's tokens
  before it opens (the propagation race).

Both ended with two holders before admission went through a liveliness query taken
after the robot's own token is declared. The hold intervals are on the machine's
one monotonic clock (all robots run in this process).
"""

from __future__ import annotations

import random
import threading
import time
from collections import deque
from typing import Any

import pytest
from agent_support import free_port

from robethichor import GradedSet, StatusCondition
from robethichor.fleet import FleetHost, RobotSpec, Token, decide, group_key, open_router
from robethichor.negotiation import Party

POOL = [f"urn:cond:a{i}" for i in range(6)]



def _party(rng: random.Random, name: str) -> Party:
    weights = {t: rng.randint(-2, 5) for t in POOL}
    terms = rng.sample(POOL, rng.randint(1, 4))
    return Party(name, GradedSet(weights), [StatusCondition(t, i) for i, t in
                                            enumerate(terms, start=1)])


def _group(rng: random.Random, names: list[str], round_id: str, hold: float) -> list[RobotSpec]:
    roster = {name: float(i) for i, name in enumerate(names)}
    return [RobotSpec(n, _party(rng, n), "lift", round_id, roster, hold=hold) for n in names]


def _overlaps(results: list[dict[str, Any]]) -> list[tuple[str, str]]:
    """Pairs of robots whose hold intervals overlap (an unreleased hold lasts forever)."""
    held = [(r["entered"], r["exited"] if r["exited"] is not None else float("inf"), r["name"])
            for r in results if r["entered"] is not None]
    return [(a, b) for i, (s1, e1, a) in enumerate(held) for (s2, e2, b) in held[i + 1:]
            if s1 < e2 and s2 < e1]


def _run_in_thread(host: FleetHost, timeout: float, out: list) -> threading.Thread:
    thread = threading.Thread(target=lambda: out.extend(host.run(timeout=timeout)))
    thread.start()
    return thread


@pytest.mark.slow  # seconds
@pytest.mark.network
def test_an_earlier_round_id_arriving_while_a_later_round_holds_waits_for_it() -> None:
    """Round "r2" holds the lift; robots handed round "r1" arrive only now.

    By the round-order rule "r1" goes before "r2", but "r2" never saw "r1" (it was
    not there) and is already holding. "r1" must wait until "r2" has left.
    """
    rng = random.Random(21)
    late_id = _group(rng, ["A", "B"], "r2", hold=0.8)
    early_id = _group(rng, ["C", "D"], "r1", hold=0.05)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_router([endpoint])
    first = second = None
    out_first: list[dict[str, Any]] = []
    thread = None
    try:
        first = FleetHost(late_id, [endpoint], linger=0.2)
        thread = _run_in_thread(first, 20, out_first)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not any(r.member.holding for r in first.robots):
            time.sleep(0.01)
        assert any(r.member.holding for r in first.robots), "round r2 never held"
        second = FleetHost(early_id, [endpoint], linger=0.2)
        out_second = second.run(timeout=20)
        thread.join(30)
    finally:
        for host in (first, second):
            if host is not None:
                host.close()
        if thread is not None:
            thread.join(30)
        router.close()
    results = out_first + out_second
    assert len(results) == 4
    assert _overlaps(results) == [], "two robots held the lift at once"
    assert all(r["served"] for r in results), [(r["name"], r["absent"]) for r in results]
    r2_end = max(r["exited"] for r in out_first)
    assert min(r["entered"] for r in out_second) > r2_end


@pytest.mark.slow  # seconds
@pytest.mark.network
def test_two_disjoint_rosters_for_one_round_opened_at_once_never_hold_together(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Two operators, one round id, two rosters {A, B} and {C, D}, opened at one moment.

    The seam: liveliness *subscription* events about robots outside a robot's roster
    are withheld, as if Zenoh's propagation were slow, so neither group learns of
    the other from its subscription before it opens. Admission must not depend on
    that timing.
    """
    from robethichor.fleet import _zenoh

    original = _zenoh.FleetRobot._on_alive

    def slow_propagation(self: Any, sample: Any) -> None:
        parts = str(sample.key_expr).split("/alive/", 1)[1].split("/")
        name = parts[2] if len(parts) > 2 else parts[-1]  # <round>[/<digest>]/<name>[/kind]
        if name in self.spec.roster:
            original(self, sample)

    monkeypatch.setattr(_zenoh.FleetRobot, "_on_alive", slow_propagation)
    rng = random.Random(22)
    groups = [_group(rng, ["A", "B"], "r1", hold=0.3), _group(rng, ["C", "D"], "r1", hold=0.3)]
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_router([endpoint])
    hosts: list[FleetHost] = []
    outs: list[list[dict[str, Any]]] = [[], []]
    threads: list[threading.Thread] = []
    try:
        hosts = [FleetHost(group, [endpoint], linger=0.2) for group in groups]
        threads = [_run_in_thread(host, 20, out) for host, out in zip(hosts, outs, strict=True)]
        for thread in threads:
            thread.join(40)
    finally:
        for host in hosts:
            host.close()
        for thread in threads:
            thread.join(30)
        router.close()
    results = outs[0] + outs[1]
    assert len(results) == 4
    assert _overlaps(results) == [], ("two robots held the lift at once", [
        (r["name"], r["started"], r["entered"], r["exited"], r["lost"]) for r in results])
    # one group after the other: both are served, none stalls
    assert all(r["served"] for r in results), [(r["name"], r["absent"]) for r in results]


# -- the admission rule on its own (pure) ------------------------------------------------

def _t(group: str, name: str, kind: str = "alive") -> Token:
    round_id, digest = group.split("#")
    return Token(round_id, digest, name, kind)


def test_admission_orders_groups_and_joins_a_group_that_has_opened() -> None:
    """The split a smaller group's late robot can cause, and how rule 1 closes it.

    Group "r2#b" = {Y1, Y2}, group "r1#a" = {X} (X's round id sorts first).
    """
    b = {"Y1": 0.0, "Y2": 1.0}
    y1 = _t("r2#b", "Y1")
    y2 = _t("r2#b", "Y2")
    x = _t("r1#a", "X")
    # Y2 looks before X's token reached the router: nobody in the way, it opens
    assert decide("Y2", "r2", "b", b, {"alive"}, [y1, y2]).open
    # Y1 looks after X's token arrived but before Y2's "open" marker: it yields
    seen = decide("Y1", "r2", "b", b, {"alive"}, [y1, y2, x])
    assert seen.declare == ("yield",) and not seen.open and seen.blocking == ("X",)
    # X sees Y2 here without "yield" (it opened): X waits for it to leave
    waits = decide("X", "r1", "a", {"X": 0.0}, {"alive"},
                   [x, y1, _t("r2#b", "Y1", "yield"), y2, _t("r2#b", "Y2", "open")])
    assert not waits.open and waits.blocking == ("Y2",)
    # Y1 sees Y2's "open": it drops its yield, and on a fresh look joins
    later = [x, y1, _t("r2#b", "Y1", "yield"), y2, _t("r2#b", "Y2", "open")]
    step = decide("Y1", "r2", "b", b, {"alive", "yield"}, later)
    assert step.undeclare == ("yield",) and not step.open
    joined = decide("Y1", "r2", "b", b, {"alive"}, [x, y1, y2, _t("r2#b", "Y2", "open")])
    assert joined.open and joined.declare == ("open",)
    # had Y2 died meanwhile, Y1 would see no "open" marker and yield again, and X,
    # seeing only a yielding Y1, goes first
    assert decide("Y1", "r2", "b", b, {"alive"}, [x, y1]).declare == ("yield",)
    assert decide("X", "r1", "a", {"X": 0.0}, {"alive"},
                  [x, y1, _t("r2#b", "Y1", "yield")]).open


def test_admission_waits_for_its_roster_strangers_and_unyielded_larger_groups() -> None:
    ab = {"A": 0.0, "B": 1.0}
    a, b = _t("r1#d", "A"), _t("r1#d", "B")
    assert decide("A", "r1", "d", ab, {"alive"}, [a]).blocking == ("B",)
    assert decide("A", "r1", "d", ab, {"alive"}, [a, b]).open
    # a stranger claiming our group, or a larger group that has not yielded, blocks
    assert decide("A", "r1", "d", ab, {"alive"}, [a, b, _t("r1#d", "M")]).blocking == ("M",)
    assert decide("A", "r1", "d", ab, {"alive"}, [a, b, _t("r1#e", "C")]).blocking == ("C",)
    assert decide("A", "r1", "d", ab, {"alive"},
                  [a, b, _t("r1#e", "C"), _t("r1#e", "C", "yield")]).open
    # a smaller group (digest "c" < "d") makes us yield; once it is gone we drop the yield
    assert decide("A", "r1", "d", ab, {"alive"}, [a, b, _t("r1#c", "Z")]).declare == ("yield",)
    assert decide("A", "r1", "d", ab, {"alive", "yield"}, [a, b]).undeclare == ("yield",)
    # round ids sort naturally: r2 before r10, whatever the digests
    assert group_key("r2", "z") < group_key("r10", "a")


def _schedule(seed: int) -> tuple[bool, bool]:
    """One seeded interleaving of 2-4 groups at one resource against a model router.

    The router is one table of tokens; each robot's declarations, undeclarations and
    queries reach it in the order the robot sent them, at times the schedule picks;
    a query's answer is the table when the query is handled, and the robot decides
    on it later. Robots arrive at random steps, may crash (their tokens vanish at
    once), and a robot that opened leaves only after all of its group opened (a
    round needs every live member). Returns (two groups open at once, stalled).
    """
    rng = random.Random(seed)
    robots: list[dict[str, Any]] = []
    for g in range(rng.randint(2, 4)):
        round_id, digest = rng.choice(["r1", "r2", "r10"]), f"d{g}"
        names = [f"g{g}m{i}" for i in range(rng.randint(1, 4))]
        robots += [{"name": n, "group": (round_id, digest), "roster": names, "queue": deque(),
                    "answer": None, "held": set(), "arrive": rng.randint(0, 80),
                    "arrived": False, "opened": False, "left": False,
                    "speed": rng.choice([1, 1, 3, 10]), "stay": rng.randint(1, 30)}
                   for n in names]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for robot in robots:
        groups.setdefault(robot["group"], []).append(robot)
    crashy = rng.random() < 0.5
    table: set[Token] = set()
    for step in range(30_000):
        if all(r["left"] for r in robots):
            break
        r = rng.choice(robots)
        if r["left"] and not r["queue"]:
            continue  # a robot that left still has its undeclarations on the way
        if not r["arrived"]:
            if step >= r["arrive"]:
                r["arrived"], r["held"] = True, {"alive"}
                r["queue"].extend([("declare", "alive"), ("query", "")])
            continue
        group = groups[r["group"]]
        actions = ["router"] * r["speed"] if r["queue"] else []
        if r["answer"] is not None:
            actions.append("decide")
        if r["opened"] and not r["left"] and all(x["opened"] or x["left"] for x in group):
            r["stay"] -= 1
            if r["stay"] <= 0:
                actions.append("leave")
        if crashy and not r["left"] and rng.random() < (0.03 if r["opened"] else 0.003):
            actions = ["crash"]
        if not actions:
            continue
        action = rng.choice(actions)
        if action == "router":
            op, kind = r["queue"].popleft()
            token = Token(*r["group"], r["name"], kind or "alive")
            if op == "declare":
                table.add(token)
            elif op == "undeclare":
                table.discard(token)
            else:
                r["answer"] = frozenset(table)
        elif action == "decide":
            decision = decide(r["name"], *r["group"], r["roster"], r["held"], r["answer"])
            r["answer"] = None
            for kind in decision.undeclare:
                r["held"].discard(kind)
                r["queue"].append(("undeclare", kind))
            for kind in decision.declare:
                r["held"].add(kind)
                r["queue"].append(("declare", kind))
            if decision.open:
                r["opened"] = True
                if len({x["group"] for x in robots if x["opened"] and not x["left"]}) > 1:
                    return True, False
            else:
                r["queue"].append(("query", ""))
        elif action == "leave":
            r["left"] = True
            r["queue"].extend(("undeclare", kind) for kind in sorted(r["held"]))
        else:  # crash: the router drops the robot's tokens, nothing more is sent
            r["left"] = True
            r["queue"].clear()
            table -= {t for t in table if t.name == r["name"]}
    return False, not crashy and not all(r["left"] for r in robots)


def test_admission_never_lets_two_groups_open_at_once_over_seeded_schedules() -> None:
    """200 seeded interleavings: never two groups open at once; without crashes, none stalls.

    The model can fail (checked by hand, swapping ``decide``): with the old rule
    (open when the roster is here and no earlier round is) 24 of these 200
    schedules had two groups open at once; without rule 5 (wait for a larger group
    to yield) 23; without rule 1 (join) none overlapped but 2 stalled.
    """
    outcomes = [_schedule(seed) for seed in range(200)]
    assert [seed for seed, (overlap, _) in enumerate(outcomes) if overlap] == []
    assert [seed for seed, (_, stalled) in enumerate(outcomes) if stalled] == []
