"""Signed statements (transport/_statements.py): third-party checkable, never forged.

Real Ed25519 keys from ``cryptography``; the trust store is the one the
sessions use.
"""

from __future__ import annotations

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from hypothesis import given
from hypothesis import strategies as st

from robethichor.negotiation import (
    Accept,
    Agreement,
    Basis,
    Done,
    Grant,
    Order,
    PairOutcome,
    Release,
    Request,
    Roster,
)
from robethichor.transport import (
    DropReason,
    Identity,
    TrustStore,
    open_frame,
    seal,
    statement_signature,
)

NAMES = ("lift", "A", "B", "M")
KEYS = {n: Identity(n, Ed25519PrivateKey.generate()) for n in NAMES}
# M (the attacker) holds a key but is not in the trust folder of the others
TRUST = TrustStore({n: [KEYS[n].public] for n in ("lift", "A", "B")})

EXAMPLES = [
    (Request("lift", "A", 17), ("A",)),
    (Roster("lift", "3.1", (("A", 0.0), ("B", 0.05)), 5.0), ("lift",)),
    (Accept("lift", "3.1", "B", "A", 4, "A"), ("A",)),
    (Agreement("lift", "3.1", "B", "A", 4, "A"), ("B", "A")),
    (Order("lift", "3.1", (("A", 0.0), ("B", 0.05)),
           (PairOutcome("B", "A", Basis.AGREEMENT, 4, "A"),), ("B", "A")), ("lift",)),
    (Grant("lift", "3.1", "B", 12, 99, 2.0), ("lift",)),
    (Release("lift", "B", 12, 100), ("B",)),
    (Done("lift", "3.1", "A", ("B",)), ("A",)),
]


@pytest.mark.parametrize(("statement", "by"), EXAMPLES)
def test_every_statement_round_trips_signed_by_its_authors(statement, by):
    frame = seal(statement, *(KEYS[n] for n in by))
    assert open_frame(frame, TRUST) == statement


def test_a_co_signed_agreement_can_be_assembled_from_two_signatures():
    agreement = Agreement("lift", "3.1", "B", "A", 4, "A")
    halves = [statement_signature(agreement, KEYS[n]) for n in ("B", "A")]
    assert open_frame(seal(agreement, *halves), TRUST) == agreement


def test_a_robot_cannot_claim_a_win_its_peer_did_not_concede():
    # B writes "A accepted B's offer" and signs it itself: the loser's signature is missing
    claim = Accept("lift", "3.1", "B", "A", 1, "B")
    with pytest.raises(ValueError, match="signed by 'A'"):
        seal(claim, KEYS["B"])
    forged = seal(claim, statement_signature(claim, KEYS["B"]))
    assert open_frame(forged, TRUST) is DropReason.UNAUTHENTICATED
    agreement = Agreement("lift", "3.1", "B", "A", 1, "B")
    half = statement_signature(agreement, KEYS["B"])
    assert open_frame(seal(agreement, half, half), TRUST) is DropReason.UNAUTHENTICATED


def test_the_losers_accept_is_proof_whoever_forwards_it():
    accept = seal(Accept("lift", "3.1", "B", "A", 2, "A"), KEYS["A"])
    # B forwards A's frame unchanged: a third party (the resource) checks A's signature
    assert open_frame(bytes(accept), TRUST).loser == "A"


def test_forged_grants_and_strangers_are_refused():
    grant = Grant("lift", "3.1", "M", 1, 1, 2.0)
    assert open_frame(seal(grant, statement_signature(grant, KEYS["M"])), TRUST) \
        is DropReason.UNAUTHENTICATED
    assert open_frame(seal(Request("lift", "M", 1), KEYS["M"]), TRUST) is DropReason.UNTRUSTED


def test_a_changed_byte_breaks_the_signature():
    frame = bytearray(seal(Grant("lift", "3.1", "A", 5, 9, 2.0), KEYS["lift"]))
    at = frame.index(b"5,9")
    frame[at] = ord("6")
    assert open_frame(bytes(frame), TRUST) is DropReason.UNAUTHENTICATED


def test_a_statement_signature_is_no_hello_signature():
    """Domain separation: what a robot signs as a statement never verifies as raw JSON."""
    from robethichor.transport import statement_body

    request = Request("lift", "A", 3)
    signature = statement_signature(request, KEYS["A"])
    assert not TRUST.verify("A", signature, statement_body(request))


@pytest.mark.parametrize("body", [
    b'["grant","lift","3.1","A",-1,9,2.0]', b'["grant","lift","3.1","A",1,9,"x"]',
    b'["request","lift","a b",1]', b'["roster","lift","r",[["A",0],["A",1]],1]',
    b'["order","lift","r",[["A",0],["B",1]],[],["A"]]', b'["accept","lift","r","A","A",1,"A"]',
    b'["nope"]', b'{"k":1}', b'[', b'["request","lift","A",1,2]',
    b'["request","lift","A",true]', b'["grant","lift","3.1","A",1,9,NaN]',
])
def test_malformed_bodies_are_dropped(body):
    frame = bytes([ord("G"), 1]) + bytes(64) + body
    assert open_frame(frame, TRUST) is DropReason.MALFORMED


def test_oversized_frames_cost_no_parse():
    assert open_frame(b"G\x01" + bytes(200_000), TRUST) is DropReason.OVERSIZED


@given(st.binary(max_size=300))
def test_open_frame_never_raises_on_junk(junk):
    assert isinstance(open_frame(junk, TRUST), DropReason)
