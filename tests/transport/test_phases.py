"""The session's phase table (robethichor.transport._phases), pure and exhaustive.

Every (role, phase, event) is either allowed, moving to a named phase, or
refused with a named ``DropReason``; the table has no third answer and no
gap. Then the same table, seen through a real session: each refused event,
fed as a genuine authenticated frame, changes nothing and is counted under
the table's reason.
"""

from __future__ import annotations

import itertools

import pytest

from robethichor.transport import DropReason, SessionRole
from robethichor.transport._phases import ALLOWED, REFUSED, Event, Phase, step

INI, RES = SessionRole.INITIATOR, SessionRole.RESPONDER
ROLE_PHASES = {
    INI: [Phase.IDLE, Phase.HELLO_SENT, Phase.NEGOTIATING, Phase.ENDED],
    RES: [Phase.IDLE, Phase.AWAITING_HELLO, Phase.ANSWERED, Phase.NEGOTIATING, Phase.ENDED],
}
EXPECTED_ALLOWED = {
    (INI, Phase.HELLO_SENT, Event.ANSWER): Phase.NEGOTIATING,
    (INI, Phase.NEGOTIATING, Event.TURN): Phase.NEGOTIATING,
    (RES, Phase.AWAITING_HELLO, Event.HELLO): Phase.ANSWERED,
    (RES, Phase.ANSWERED, Event.REVEAL): Phase.NEGOTIATING,
    (RES, Phase.NEGOTIATING, Event.TURN): Phase.NEGOTIATING,
}


def _cells():
    for role, phases in ROLE_PHASES.items():
        yield from itertools.product([role], phases, Event)


def test_exactly_five_events_are_allowed_and_each_moves_where_the_protocol_says():
    assert dict(ALLOWED) == EXPECTED_ALLOWED
    for cell, target in EXPECTED_ALLOWED.items():
        assert step(*cell) is target


@pytest.mark.parametrize("cell", [c for c in _cells() if c not in EXPECTED_ALLOWED],
                         ids=lambda c: "-".join(map(str, c)))
def test_every_other_event_is_refused_with_a_named_reason(cell):
    reason = step(*cell)
    assert isinstance(reason, DropReason), cell
    assert REFUSED[cell] is reason
    role, phase, event = cell
    if phase is Phase.IDLE:
        assert reason is DropReason.OUT_OF_TURN
    elif phase is Phase.ENDED:
        assert reason is DropReason.LATE
    elif (role, event) in ((INI, Event.HELLO), (INI, Event.REVEAL), (RES, Event.ANSWER)):
        assert reason is DropReason.BAD_HANDSHAKE  # the other role's message
    else:
        assert reason in (DropReason.DUPLICATE, DropReason.OUT_OF_TURN)


def test_the_table_has_no_gap_and_no_overlap():
    cells = set(_cells())
    assert set(ALLOWED) | set(REFUSED) == cells
    assert not set(ALLOWED) & set(REFUSED)
    # A phase a role never has refuses everything.
    assert step(RES, Phase.HELLO_SENT, Event.ANSWER) is DropReason.OUT_OF_TURN
    assert step(INI, Phase.ANSWERED, Event.REVEAL) is DropReason.OUT_OF_TURN


def test_handshake_repeats_are_duplicates_and_early_input_is_out_of_turn():
    assert step(INI, Phase.NEGOTIATING, Event.ANSWER) is DropReason.DUPLICATE
    assert step(RES, Phase.ANSWERED, Event.HELLO) is DropReason.DUPLICATE
    assert step(RES, Phase.NEGOTIATING, Event.REVEAL) is DropReason.DUPLICATE
    assert step(INI, Phase.HELLO_SENT, Event.TURN) is DropReason.OUT_OF_TURN
    assert step(RES, Phase.ANSWERED, Event.TURN) is DropReason.OUT_OF_TURN
    assert step(RES, Phase.AWAITING_HELLO, Event.REVEAL) is DropReason.OUT_OF_TURN


# -- the same table, through a real (--insecure) session ---------------------------------

P = "https://w3id.org/robethichor/paper#"


def _pair():
    from robethichor._model import GradedSet, StatusCondition
    from robethichor.negotiation import Party
    from robethichor.transport import Session, SessionConfig

    weights = GradedSet({P + "injured": 5, P + "lost": 1})
    alice = Party("alice", weights, (StatusCondition(P + "injured", 1),))
    bob = Party("bob", weights, (StatusCondition(P + "lost", 1),))
    common = {"session_id": "s1", "config": SessionConfig(), "tasks": (P + "t",),
              "wall_offset": 100.0}
    ini = Session.initiator(me="alice", peer="bob", party=alice, arrival_time=1.0,
                            nonce=bytes(range(32)), **common)
    res = Session.responder(me="bob", peer="alice", party=bob, arrival_time=2.0,
                            nonce=bytes(range(1, 33)), **common)
    return ini, res


def _env(sender, receiver, kind, seq, payload):
    from robethichor.transport import Envelope, WireKind

    return Envelope("s1", sender, receiver, seq, WireKind(kind), payload)


def test_a_session_walks_the_table_and_refuses_out_of_phase_input_without_moving():
    ini, res = _pair()
    offer = _env("alice", "bob", "offer", 1, {"d": [P + "injured"], "z": 1})
    # Before start, nothing is taken.
    assert res.phase is Phase.IDLE and res.receive(offer, 0.0) == []
    assert res.dropped["out-of-turn"] == 1
    (hello,) = ini.start(0.0)
    res.start(0.0)
    assert (ini.phase, res.phase) == (Phase.HELLO_SENT, Phase.AWAITING_HELLO)
    # A REVEAL before the HELLO, a turn before the handshake: out of turn, no move.
    reveal_early = _env("alice", "bob", "reveal", 0, {"x": "0" * 64, "b": 1.0})
    assert res.receive(reveal_early, 0.01) == [] and res.receive(offer, 0.02) == []
    assert res.dropped["out-of-turn"] == 3 and res.phase is Phase.AWAITING_HELLO
    (answer,) = res.receive(hello, 0.1)
    assert res.phase is Phase.ANSWERED
    # The same HELLO again is a duplicate; the initiator never takes a HELLO or a REVEAL.
    assert res.receive(hello, 0.11) == [] and res.dropped["duplicate"] == 1
    assert ini.receive(hello.__class__(hello.session, "bob", "alice", 0, hello.kind,
                                       hello.payload), 0.12) == []
    assert ini.dropped["bad-handshake"] == 1 and ini.phase is Phase.HELLO_SENT
    out = ini.receive(answer, 0.2)
    assert ini.phase is Phase.NEGOTIATING
    # The responder's answer again: a duplicate, still negotiating.
    assert ini.receive(answer, 0.21) == [] and ini.dropped["duplicate"] == 1
    reveal = out[0]
    res.receive(reveal, 0.3)
    assert res.phase is Phase.NEGOTIATING
    assert res.receive(reveal, 0.31) == [] and res.dropped["duplicate"] == 2
    # Play to the end; then everything is late.
    queue = [(res, e) for e in out[1:]]
    now = 0.4
    while queue:
        target, env = queue.pop(0)
        other = ini if target is res else res
        now += 0.01
        queue += [(other, e) for e in target.receive(env, now)]
    assert ini.phase is res.phase is Phase.ENDED
    before = res.dropped["late"]
    assert res.receive(_env("alice", "bob", "offer", 99, {"d": [P + "x"], "z": 1}), now) == []
    assert res.dropped["late"] == before + 1
