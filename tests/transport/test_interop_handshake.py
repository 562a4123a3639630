"""Each robot names the ontologies it speaks in its signed HELLO (docs/interop.md).

Both sides' (ontology IRI, version IRI) pairs travel inside the HELLOs, so they
are covered by the signatures and the key derivation; each side's result holds
its own and the peer's. A HELLO whose list is malformed is dropped like any
malformed HELLO, and a side that names none is an empty list (an older peer).
"""

from __future__ import annotations

import random

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from robethichor._model import GradedSet, StatusCondition
from robethichor.negotiation import Party
from robethichor.transport import (
    Identity,
    Session,
    SessionAuth,
    SessionConfig,
    TrustStore,
)

P = "https://w3id.org/robethichor/paper#"
V1 = (("https://example.org/interop/hospital", "https://example.org/interop/hospital/1.0"),
      ("https://w3id.org/robethichor/core", "https://w3id.org/robethichor/core/0.1.0"))
V2 = (("https://example.org/interop/hospital", "https://example.org/interop/hospital/2.0"),
      ("https://example.org/unversioned", ""))
KEYS = {name: Ed25519PrivateKey.generate() for name in ("ada", "ben")}
TRUST = TrustStore({n: [k.public_key()] for n, k in KEYS.items()})


def _party(name: str, term: str) -> Party:
    return Party(name, GradedSet({P + term: 1}), (StatusCondition(P + term, 1),))


def _sessions(first: tuple, second: tuple) -> tuple[Session, Session]:
    rng = random.Random(7)
    # The wall clock is now + 100: both arrivals are in the past.
    common = {"session_id": "s1", "config": SessionConfig(), "tasks": (P + "t1",),
              "wall_offset": 100.0}
    ini = Session.initiator(me="ada", peer="ben", party=_party("ada", "injured"),
                            arrival_time=1.0, nonce=rng.randbytes(32),
                            auth=SessionAuth(Identity("ada", KEYS["ada"]), TRUST),
                            ephemeral=rng.randbytes(32), vocabulary=first, **common)
    res = Session.responder(me="ben", peer="ada", party=_party("ben", "elderly"),
                            arrival_time=2.0, nonce=rng.randbytes(32),
                            auth=SessionAuth(Identity("ben", KEYS["ben"]), TRUST),
                            ephemeral=rng.randbytes(32), vocabulary=second, **common)
    return ini, res


def _run(ini: Session, res: Session) -> None:
    queue = [(res, e) for e in ini.start(0.0)]
    res.start(0.0)
    now = 0.0
    while queue:
        target, env = queue.pop(0)
        now += 0.001
        other = ini if target is res else res
        queue.extend((other, e) for e in target.receive(env, now))


def test_both_hellos_carry_the_ontologies_and_versions() -> None:
    ini, res = _sessions(V1, V2)
    _run(ini, res)
    assert ini.result is not None and res.result is not None
    assert ini.result.authenticated and res.result.authenticated
    assert (ini.result.vocabulary, ini.result.peer_vocabulary) == (V1, V2)
    assert (res.result.vocabulary, res.result.peer_vocabulary) == (V2, V1)


def test_a_side_that_names_none_is_an_empty_list() -> None:
    ini, res = _sessions((), V2)
    _run(ini, res)
    assert res.result is not None and res.result.peer_vocabulary == ()
    assert ini.result is not None and ini.result.peer_vocabulary == V2


def test_a_malformed_list_is_a_malformed_hello() -> None:
    twice = (V1[0], V1[0])  # one ontology named twice
    ini, res = _sessions(twice, V2)
    _run(ini, res)
    assert res.result is None and not ini.finished  # nothing answered; the initiator waits
    assert {k: v for k, v in res.dropped.items() if v} == {"malformed": 1}
