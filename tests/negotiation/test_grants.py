"""The resource's pure controller (negotiation/_grants.py): rosters, proofs, order, grants.

Every test drives ``ResourceController`` with explicit times; nothing sleeps.
"""

from __future__ import annotations

from itertools import combinations, permutations

import pytest
from paper_personas import persona

from robethichor.negotiation import (
    GRANT_TRANSITIONS,
    Accept,
    Agreement,
    Basis,
    Done,
    Grant,
    GrantConfig,
    GrantPhase,
    Lessee,
    Order,
    PairOutcome,
    Persist,
    Release,
    Request,
    ResourceController,
    Roster,
    Send,
    negotiate,
    negotiate_multilateral,
    rank,
)

CFG = GrantConfig(window=0.2, decide=1.0, lease=2.0, stale=1.0)


def sent(effects: list, kind: type) -> list:
    return [e.statement for e in effects if isinstance(e, Send) and isinstance(e.statement, kind)]


def open_round(controller: ResourceController, names: list[str], t0: float = 0.0) -> Roster:
    for i, name in enumerate(names):
        controller.receive(Request("lift", name, 1), t0 + 0.01 * i)
    rosters = sent(controller.tick(t0 + CFG.window), Roster)
    assert len(rosters) == 1
    return rosters[0]


def poll(controller: ResourceController, names: list[str], now: float) -> list:
    """The waiting robots' heartbeats (a new seq each), as a Lessee sends them."""
    out = []
    for name in names:
        seq = controller.last_seq.get(name, 0) + 1
        out += controller.receive(Request("lift", name, seq), now)
    return out


def test_roster_is_the_requests_within_the_window_in_arrival_order():
    c = ResourceController("lift", CFG)
    c.receive(Request("lift", "B", 1), 0.0)
    c.receive(Request("lift", "A", 1), 0.05)
    out = c.receive(Request("lift", "C", 1), 0.3)  # after the window: next round
    roster = sent(out, Roster)[0]
    assert [m[0] for m in roster.members] == ["B", "A"]
    assert roster.arrivals == {"B": 0.0, "A": 0.05}
    assert c.member_of["C"].id != roster.round


def test_a_lone_robot_is_granted_after_the_window_without_negotiating():
    c = ResourceController("lift", CFG)
    c.receive(Request("lift", "A", 7), 0.0)
    out = c.tick(0.2)
    assert sent(out, Order)[0].order == ("A",)
    grant = sent(out, Grant)[0]
    assert (grant.holder, grant.fencing, grant.seq, grant.lease) == ("A", 1, 7, 2.0)
    # persisted before it is sent
    kinds = [type(e) for e in out]
    assert kinds.index(Persist) < max(i for i, e in enumerate(out)
                                      if isinstance(e, Send) and isinstance(e.statement, Grant))


def test_proven_concession_orders_the_pair_and_unproven_pairs_are_first_come():
    c = ResourceController("lift", CFG)
    roster = open_round(c, ["A", "B", "C"])
    c.receive(Accept("lift", roster.round, "C", "A", 3, "A"), 0.3)  # A conceded to C
    poll(c, ["A", "B", "C"], 1.0)
    out = c.tick(0.2 + CFG.decide)
    order = sent(out, Order)[0]
    edges = {(e.first, e.second): e.basis for e in order.outcomes}
    assert edges == {("C", "A"): Basis.AGREEMENT, ("A", "B"): Basis.FIRST_COME,
                     ("B", "C"): Basis.FIRST_COME}
    # the cycle C > A > B > C: ranked pairs keeps the agreement and A > B
    assert order.order == ("C", "A", "B")
    assert order.order == rank(roster.arrivals, roster.arrivals, order.outcomes)[0]
    assert sent(out, Grant)[0].holder == "C"


def test_the_order_is_decided_as_soon_as_every_pair_is_proven():
    c = ResourceController("lift", CFG)
    roster = open_round(c, ["A", "B"])
    out = c.receive(Agreement("lift", roster.round, "B", "A", 2, "A"), 0.25)
    assert sent(out, Order)[0].order == ("B", "A")


def test_a_pair_both_robots_are_done_with_is_first_come_without_waiting():
    c = ResourceController("lift", CFG)
    roster = open_round(c, ["A", "B", "C"])
    c.receive(Accept("lift", roster.round, "C", "B", 2, "B"), 0.25)  # B conceded to C
    c.receive(Done("lift", roster.round, "B", ("A", "C")), 0.26)
    c.receive(Done("lift", roster.round, "C", ("A", "B")), 0.27)
    assert not sent(c.tick(0.28), Order)  # A has not said it is done with B and C
    out = c.receive(Done("lift", roster.round, "A", ("B", "C")), 0.29)
    order = sent(out, Order)[0]  # long before the deadline (0.2 + 1.0)
    edges = {(e.first, e.second): e.basis for e in order.outcomes}
    assert edges == {("A", "B"): Basis.FIRST_COME, ("A", "C"): Basis.FIRST_COME,
                     ("C", "B"): Basis.AGREEMENT}
    assert order.order == ("A", "C", "B")


def test_a_done_of_another_round_or_a_stranger_is_dropped():
    c = ResourceController("lift", CFG)
    roster = open_round(c, ["A", "B"])
    c.receive(Done("lift", "old.1", "A", ("B",)), 0.25)
    c.receive(Done("lift", roster.round, "Z", ("A",)), 0.25)
    c.receive(Done("lift", roster.round, "A", ("B",)), 0.25)
    assert c.dropped == {"not-this-round": 2}
    assert not sent(c.tick(0.3), Order)  # B is not done yet


def test_concessions_both_ways_fall_back_to_first_come():
    c = ResourceController("lift", CFG)
    roster = open_round(c, ["A", "B", "C"])
    c.receive(Accept("lift", roster.round, "B", "A", 1, "A"), 0.25)
    c.receive(Accept("lift", roster.round, "A", "B", 1, "A"), 0.26)
    order = sent(c.tick(1.2), Order)[0]
    assert order.outcomes[0] == PairOutcome("A", "B", Basis.FIRST_COME, 0, "A")
    assert order.order == ("A", "B", "C")


def test_proofs_of_another_round_or_strangers_are_dropped():
    c = ResourceController("lift", CFG)
    roster = open_round(c, ["A", "B"])
    c.receive(Accept("lift", "old.1", "B", "A", 1, "A"), 0.25)
    c.receive(Accept("lift", roster.round, "B", "Z", 1, "B"), 0.25)
    c.receive(Accept("other", roster.round, "B", "A", 1, "A"), 0.25)
    assert c.dropped == {"not-this-round": 2, "wrong-resource": 1}
    assert sent(c.tick(0.2 + CFG.decide), Order)[0].order == ("A", "B")


def test_one_holder_at_a_time_release_and_expiry_pass_it_on_fencing_grows():
    c = ResourceController("lift", CFG)
    roster = open_round(c, ["A", "B", "C"])
    poll(c, ["A", "B", "C"], 1.0)
    grants = sent(c.tick(0.2 + CFG.decide), Grant)
    assert [g.holder for g in grants] == ["A"]
    for name in ("B", "C"):  # keep the waiting robots alive
        c.receive(Request("lift", name, 3), 1.5)
    out = c.receive(Release("lift", "A", grants[0].fencing, 5), 1.6)
    b = sent(out, Grant)[0]
    assert (b.holder, b.fencing) == ("B", 2)
    c.receive(Request("lift", "C", 4), 3.0)
    assert sent(c.tick(1.6 + CFG.lease - 0.01), Grant) == []  # B's lease still runs
    c_grant = sent(c.tick(1.6 + CFG.lease), Grant)[0]
    assert (c_grant.holder, c_grant.fencing, c_grant.seq) == ("C", 3, 4)
    assert roster.round == c_grant.round


def test_a_release_of_another_fencing_number_changes_nothing():
    c = ResourceController("lift", CFG)
    open_round(c, ["A", "B"])
    poll(c, ["A", "B"], 1.0)
    grant = sent(c.tick(1.2), Grant)[0]
    c.receive(Request("lift", "B", 3), 1.3)
    assert sent(c.receive(Release("lift", "A", grant.fencing + 1, 9), 1.4), Grant) == []
    assert sent(c.receive(Release("lift", "B", grant.fencing, 9), 1.4), Grant) == []
    assert c.holder == "A"


def test_a_member_gone_silent_is_skipped_when_its_turn_comes():
    c = ResourceController("lift", CFG)
    open_round(c, ["A", "B", "C"])
    poll(c, ["A", "C"], 1.0)
    first = sent(c.tick(1.2), Grant)[0]
    c.receive(Request("lift", "C", 3), 2.5)  # B said nothing since 0.01
    out = c.receive(Release("lift", "A", first.fencing, 2), 2.6)
    assert sent(out, Grant)[0].holder == "C"


def test_a_member_whose_heartbeats_lag_but_signed_its_done_is_not_skipped():
    """Under load a robot's requests can lag behind its negotiations: its own Done in
    the round says it is there, so the first in the order is granted, not skipped."""
    c = ResourceController("lift", CFG)
    roster = open_round(c, ["A", "B", "C"])  # requests at 0.00-0.02, then none
    c.receive(Done("lift", roster.round, "B", ("A", "C")), 1.10)
    c.receive(Done("lift", roster.round, "A", ("B", "C")), 1.15)
    out = c.receive(Done("lift", roster.round, "C", ("A", "B")), 1.18)
    assert sent(out, Order)[0].order == ("A", "B", "C")  # first come: no concession
    assert [g.holder for g in sent(out, Grant)] == ["A"]  # A's last request: 1.18 s ago
    # The same round decided at its deadline without A's Done: A is gone, B is served.
    skipped = ResourceController("lift", CFG)
    roster = open_round(skipped, ["A", "B", "C"])
    skipped.receive(Done("lift", roster.round, "B", ("A", "C")), 1.10)
    skipped.receive(Done("lift", roster.round, "C", ("A", "B")), 1.12)
    out = skipped.tick(0.2 + CFG.decide)
    assert sent(out, Order)[0].order == ("A", "B", "C")
    assert [g.holder for g in sent(out, Grant)] == ["B"]


def test_replayed_and_duplicate_requests_are_ignored():
    c = ResourceController("lift", CFG)
    c.receive(Request("lift", "A", 5), 0.0)
    c.receive(Request("lift", "A", 5), 0.1)
    c.receive(Request("lift", "A", 4), 0.1)
    assert c.dropped == {"stale-request": 2}


def test_requests_sent_before_a_release_do_not_rejoin():
    c = ResourceController("lift", CFG)
    c.receive(Request("lift", "A", 1), 0.0)
    grant = sent(c.tick(0.2), Grant)[0]
    c.receive(Release("lift", "A", grant.fencing, 3), 0.5)
    c.receive(Request("lift", "A", 2), 0.6)  # delayed, sent before the release
    assert "A" not in c.member_of
    c.receive(Request("lift", "A", 4), 0.7)  # asks again
    assert "A" in c.member_of


def test_a_restarted_controller_stays_quiet_then_continues_the_fencing_numbers():
    c = ResourceController("lift", CFG, epoch="2", fencing=41, quiet_until=10.0)
    assert c.phase is GrantPhase.QUIET
    c.receive(Request("lift", "A", 1), 0.0)
    assert sent(c.tick(9.99), Grant) == []
    c.receive(Request("lift", "A", 2), 9.995)
    grant = sent(c.tick(10.0), Grant)[0]
    assert (grant.fencing, grant.round) == (42, "2.1")


def test_every_grant_phase_move_is_in_the_table():
    assert set(GRANT_TRANSITIONS.values()) <= set(GrantPhase)
    with pytest.raises(KeyError):
        GRANT_TRANSITIONS[(GrantPhase.HELD, "grant")]


def test_lessee_times_the_lease_from_its_request_and_stops_a_margin_early():
    lessee = Lessee("A", "lift", seq_base=100, margin=0.2)
    req = lessee.request(1.0)
    assert req == Request("lift", "A", 101)
    assert lessee.on_grant(Grant("lift", "0.1", "A", 1, 101, 2.0), 1.5)
    assert lessee.holding(2.79) and not lessee.holding(2.8)
    rel = lessee.release(2.0)
    assert rel == Release("lift", "A", 1, 102)
    assert not lessee.holding(2.1)
    # a replay of the same grant, a grant for another robot, an unknown request
    lessee.request(3.0)
    assert not lessee.on_grant(Grant("lift", "0.1", "A", 1, 101, 2.0), 3.1)
    assert not lessee.on_grant(Grant("lift", "0.1", "B", 2, 103, 2.0), 3.1)
    assert not lessee.on_grant(Grant("lift", "0.1", "A", 2, 999, 2.0), 3.1)
    assert lessee.on_grant(Grant("lift", "0.2", "A", 2, 103, 2.0), 3.1)


@pytest.mark.parametrize("names", [("A", "B", "C"), ("B", "E", "D", "A"),
                                   ("C", "D", "E", "F", "G")])
def test_the_resource_order_is_the_multilateral_order_of_the_same_users(names):
    """Pairwise negotiations by the paper's protocol, concessions sent to the resource:
    the resource's order is negotiate_multilateral's (docs/multilateral.md unchanged)."""
    parties = [persona(n, "airport") for n in names]
    c = ResourceController("lift", CFG)
    roster = open_round(c, list(names))
    arrivals = roster.arrivals
    for i, j in combinations(range(len(names)), 2):
        result = negotiate(parties[i], parties[j], starter=1)  # i arrived first: it starts
        if result.winner is not None:
            w, lo = (i, j) if result.winner == 1 else (j, i)
            c.receive(Accept("lift", roster.round, names[w], names[lo], result.rounds,
                             names[i]), 0.5)
    poll(c, list(names), 1.0)
    out = c.tick(0.2 + CFG.decide)
    expected = negotiate_multilateral(parties, arrivals=[arrivals[n] for n in names])
    assert sent(out, Order)[0].order == expected.order


def test_the_order_does_not_depend_on_the_order_proofs_arrive_in():
    orders = set()
    proofs = [("B", "A"), ("C", "B"), ("A", "C"), ("D", "A")]
    for perm in permutations(proofs):
        c = ResourceController("lift", CFG)
        roster = open_round(c, ["A", "B", "C", "D"])
        for w, lo in perm:
            c.receive(Accept("lift", roster.round, w, lo, 1, min(w, lo)), 0.3)
        poll(c, ["A", "B", "C", "D"], 1.0)
        orders.add(sent(c.tick(1.2), Order)[0].order)
    assert len(orders) == 1


def test_a_salted_round_id_cannot_be_guessed_before_its_roster() -> None:
    salts = iter(["9f3a0c2e", "41d2b7aa"])
    controller = ResourceController("lift", CFG, epoch="7", salt=lambda: next(salts))
    first = open_round(controller, ["A", "B"])
    assert first.round == "7.1.9f3a0c2e"
    for name in ("A", "B"):
        controller.receive(Done("lift", first.round, name, tuple({"A", "B"} - {name})), 0.3)
    # a proof naming the unsalted id, or another round's, matches nothing
    controller.receive(Accept("lift", "7.1", "A", "B", 1, "A"), 0.3)
    assert controller.dropped.get("not-this-round", 0) >= 1
