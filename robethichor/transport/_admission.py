"""Admission: may a HELLO open a session at all? A pure filter in front of the sessions.

Why a filter of its own: everything a HELLO can cost a robot before any
session exists (a dict look-up, a signature check, memory for a session id)
is decided here, from the HELLO, the trust folder, the clock reading the
caller passes and this object's own counters. It does no I/O, reads no clock
and touches no session, so its rules are tested alone
(tests/transport/test_admission.py) and the multiplexer's rules about sessions
(crossing, deferral, one established session per peer) stay about sessions.

The checks, cheapest first, each with the reason the caller counts:

1. a session id seen before (ended, superseded or refused) is a ``replay``;
2. a sender the trust folder does not know is ``untrusted``: one dict look-up,
   so a flood of made-up names costs no cryptography;
3. the global signature budget (``verify_rate`` per second, ``verify_burst``
   at once) is spent: ``rate-limited``. A HELLO whose *ticket* holds skips
   this check and takes rule 5's before its signature check (below);
4. the signature does not verify with one of the sender's keys:
   ``unauthenticated``;
5. the sender's own budget of verified HELLOs (``peer_rate``, ``peer_burst``)
   is spent: ``rate-limited`` (one trusted robot cannot starve the others);
6. the HELLO's creation time is more than ``freshness`` seconds from our wall
   clock: a ``replay`` of a capture older than any retransmission (after a
   restart forgot its id), or a clock far off.

Tickets: why a peer we know is not held back by a flood in its name. A keyless
attacker cannot sign, but it can send HELLOs in a trusted robot's name with
made-up signatures faster than the budget of rule 3 refills; each is then
refused before its check, and so is the genuine robot's HELLO, with the
probability the flood sets. So two robots that completed a session (both
reached an outcome) keep its third HKDF key, the *ticket*
(``_auth.derive_keys``), in memory; the initiator's next HELLO to that peer
carries an HMAC of its body under it (a ``T`` frame, ``_frames``). A tag that
holds proves the sender is the peer (only the two robots know the key): the
HELLO skips the global budget, not the signature check, the per-peer budget
(taken first, so a trusted robot sending ticketed HELLOs costs at most its own
budget of checks) or the freshness. A tag that does not hold costs one HMAC
and the HELLO goes the ordinary way. The verifier keeps the peer's last two
tickets, since its peer may not have seen their last session end; a restart
forgets them all (the first HELLO after it is an ordinary one). A robot that
never met a peer has no ticket for it: a first contact under such a flood
still waits on the budget (docs/zenoh-security.md).

In ``--insecure`` mode (no ``SessionAuth``) 2-4 are skipped: nobody is verified.
The closed-id memory holds at most ``closed_memory`` ids (the oldest go first);
the per-peer buckets are forgotten wholesale beyond four times that, which
only ever makes a budget fuller, never lets a HELLO past a signature check.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

from ._auth import MacKey, SessionAuth
from ._frames import FrameKind, join_frame, split_frame
from ._wire import DropReason, Envelope

__all__ = ["Admission", "Limits", "TokenBucket"]

_SIGNED = frozenset({FrameKind.SIGNED})


@dataclass
class TokenBucket:
    """``rate`` events per second on average, ``burst`` at once (pure: ``now`` given)."""

    rate: float
    burst: float
    level: float = -1.0
    at: float = 0.0

    def take(self, now: float) -> bool:
        if self.level < 0:
            self.level, self.at = self.burst, now
        self.level = min(self.burst, self.level + (now - self.at) * self.rate)
        self.at = now
        if self.level >= 1.0:
            self.level -= 1.0
            return True
        return False


@dataclass(frozen=True)
class Limits:
    """Bounds against floods: admission's (above) and the multiplexer's (``_mux``)."""

    verify_rate: float = 500.0
    verify_burst: float = 200.0
    #: Verified HELLOs per peer: far above what robots need (the experiments run
    #: about a hundred negotiations a second back to back), far below the check budget.
    peer_rate: float = 200.0
    peer_burst: float = 100.0
    pending_per_peer: int = 4
    pending_total: int = 64
    deferred_per_peer: int = 4
    linger: float = 2.0
    #: How far a HELLO's creation time may be from our clock (seconds).
    freshness: float = 60.0
    closed_memory: int = 10_000


class Admission:
    """The filter for one agent's HELLO inbox (see the module docstring).

    ``wall_offset`` turns the caller's ``now`` into wall-clock seconds, the
    clock a HELLO's creation time is written in.
    """

    def __init__(self, auth: SessionAuth | None, limits: Limits | None = None, *,
                 wall_offset: float = 0.0) -> None:
        self._auth = auth
        self.limits = limits or Limits()
        self.wall_offset = wall_offset
        self._closed: OrderedDict[str, None] = OrderedDict()
        self._verify = TokenBucket(self.limits.verify_rate, self.limits.verify_burst)
        self._per_peer: dict[str, TokenBucket] = {}
        #: peer -> its last two tickets, newest first (one MacKey each: keyed once).
        self._tickets: dict[str, tuple[MacKey, ...]] = {}

    def knows(self, peer: str) -> bool:
        """Whether ``peer`` may negotiate with us at all (trusted, or ``--insecure``)."""
        return self._auth is None or peer in self._auth.trust

    def closed(self, sid: str) -> bool:
        """Whether session id ``sid`` was used before (it is never answered again)."""
        return sid in self._closed

    def close(self, sid: str) -> None:
        """Remember ``sid`` as used, forgetting the oldest beyond ``closed_memory``."""
        self._closed[sid] = None
        while len(self._closed) > self.limits.closed_memory:
            self._closed.popitem(last=False)

    def remember_ticket(self, peer: str, key: bytes) -> None:
        """Keep ``key`` as ``peer``'s newest ticket (a session with it reached its outcome)."""
        if self._auth is None or peer not in self._auth.trust:
            return
        kept = self._tickets.get(peer, ())
        self._tickets[peer] = (MacKey(key), *kept[:1])

    def ticketed(self, peer: str, frame: bytes) -> bytes:
        """Our signed HELLO ``frame`` to ``peer``, with the ticket tag if we hold one."""
        kept = self._tickets.get(peer)
        if not kept:
            return frame
        signed = split_frame(frame, _SIGNED)
        if isinstance(signed, DropReason):  # not a signed HELLO (--insecure): as it is
            return frame
        return join_frame(FrameKind.TICKET, kept[0].tag(signed.body) + signed.proof, signed.body)

    def _ticket_holds(self, sender: str, body: bytes, tag: bytes | None) -> bool:
        if tag is None:
            return False
        return any(key.check(body, tag) for key in self._tickets.get(sender, ()))

    def _peer_budget(self, sender: str) -> TokenBucket:
        bucket = self._per_peer.get(sender)
        if bucket is None:
            if len(self._per_peer) > 4 * self.limits.closed_memory:
                self._per_peer.clear()
            bucket = self._per_peer[sender] = TokenBucket(self.limits.peer_rate,
                                                          self.limits.peer_burst)
        return bucket

    def admit(self, hello: Envelope, signature: bytes, body: bytes,
              now: float, *, tag: bytes | None = None) -> DropReason | None:
        """``None`` if ``hello`` (signed ``signature`` over ``body``) may open a session.

        ``tag``: the ticket tag of a ``T`` frame (``None`` for an ``S`` frame).
        """
        sender = hello.sender
        if hello.session in self._closed:
            return DropReason.REPLAY
        auth = self._auth
        if auth is None:
            if not self._peer_budget(sender).take(now):
                return DropReason.RATE_LIMITED
        elif sender not in auth.trust:
            return DropReason.UNTRUSTED
        elif self._ticket_holds(sender, body, tag):
            # The peer itself: its own budget bounds its signature checks, so a trusted
            # robot flooding ticketed HELLOs costs no more checks than its budget.
            if not self._peer_budget(sender).take(now):
                return DropReason.RATE_LIMITED
            if not auth.trust.verify(sender, signature, body):
                return DropReason.UNAUTHENTICATED
        else:
            if not self._verify.take(now):
                return DropReason.RATE_LIMITED
            if not auth.trust.verify(sender, signature, body):
                return DropReason.UNAUTHENTICATED
            if not self._peer_budget(sender).take(now):
                return DropReason.RATE_LIMITED
        if abs(hello.payload["w"] - (now + self.wall_offset)) > self.limits.freshness:
            return DropReason.REPLAY
        return None
