"""All of one agent's sessions, as a pure state machine: who talks to whom, and when.

Why these rules live together: they decide jointly whether a frame may touch
a session (crossing, deferral, one established session per peer), so they
are read, and tested, as one set. What a HELLO may cost before any session
exists (trust, signature budget, per-peer rate, freshness, replayed ids) is
the pure filter in ``_admission``; the values crossing this module's border
are in ``_mux_types``.

The :class:`Multiplexer` holds every session of one agent and takes every
decision that is not about a single session: which HELLO opens a session,
which is a replay or a flood, which of two crossed HELLOs both robots keep,
when a HELLO must wait for the running session to end, how long an ended
session keeps answering repeats and which session ids are remembered as
closed. Like :class:`~robethichor.transport._session.Session` it does no I/O
and reads no clock: events in (``negotiate``, ``receive``, ``tick``,
``peer_lost``, ``peer_seen``), :class:`Out` back (frames to publish and
sessions that ended). The Zenoh adapter and the fault-injection transport
drive the same code.

Per peer it keeps at most one *established* session (one whose peer has
authenticated: our initiator after the signed answer, a responder after the
MAC'd REVEAL), at most one of our own initiator sessions still waiting for an
answer, and a few responder sessions waiting for their REVEAL ("pending"). A
pending session can be a replay or a stale HELLO, so it blocks nothing.

Rules, with ``me`` and ``peer`` the two names:

1. ``negotiate(peer)`` joins the established or our own waiting session with
   ``peer``, if there is one; otherwise it starts our own, whose HELLO names
   the session we last ended with ``peer`` (``previous``).
2. A valid HELLO from ``peer``:

   * while a session with ``peer`` is established: if the HELLO names that
     session as ``previous``, the peer has ended it and the HELLO waits until
     ours ends too; otherwise it is stale or replayed and is dropped
     (``superseded``);
   * while our own HELLO is unanswered (crossed HELLOs): the session the
     smaller name initiated is the one both keep. If ``peer < me`` we also
     answer as a pending responder (keeping our own); otherwise the HELLO is
     dropped (the peer will answer ours);
   * otherwise it opens a pending responder session.

3. When our own session is answered while we have answered one of the
   peer's (both HELLOs crossed and were both answered), the smaller name's
   session wins: if that is the peer's, ours is dropped before its REVEAL
   leaves. Otherwise our own session becomes established and every pending
   responder of that peer is dropped; when a pending responder gets its
   REVEAL, it becomes established, every other pending one of that peer is
   dropped, and our own unanswered session (if any) is dropped and its callers
   join the established one.

Hence both robots end up reporting one session per contention: a robot never
receives "wait" from its own session and "proceed" from its answer to the
peer for the same contention.

Flood and replay control, before any session is touched: a HELLO must be
signed, addressed to us and of the initiator's form; a retransmission of a
HELLO we hold goes to its session; any other passes ``Admission.admit``
(``replay``, ``untrusted``, ``rate-limited``, ``unauthenticated``); data for
an unknown session id is dropped (``unknown-session``, or ``late`` for one
that is closed). A pending responder whose REVEAL never comes ends
silently (counted ``unconfirmed``): it never reaches the Mission Controller and
never evicts a genuine record.
"""

from __future__ import annotations

import os
import uuid
from collections import OrderedDict
from collections.abc import Callable, Sequence

from robethichor.transport import _auth
from robethichor.transport._admission import Admission, Limits
from robethichor.transport._frames import TAG_BYTES, FrameKind, join_frame, split_frame
from robethichor.transport._mux_types import (
    Answer,
    Channel,
    Ended,
    Out,
    Provider,
    Refusal,
    Request,
    Send,
)
from robethichor.transport._session import Session
from robethichor.transport._session_types import SessionConfig, SessionRole
from robethichor.transport._wire import DropReason, Envelope, WireKind, decode

__all__ = ["Multiplexer"]

_NO_DROPS = {reason.value: 0 for reason in DropReason}
#: A HELLO inbox takes signed HELLOs only (bare ones in ``--insecure`` mode).
_HELLO_FRAMES = frozenset({FrameKind.SIGNED, FrameKind.TICKET})
_INSECURE = frozenset({FrameKind.BARE})


class Multiplexer:
    """Every session of agent ``name`` (see the module docstring).

    ``auth`` ``None`` is ``--insecure``: bare frames, nobody verified.
    ``random`` supplies nonces and ephemeral keys, ``new_id`` session ids
    (both seeded in simulations); ``wall_offset`` turns ``now`` into
    wall-clock seconds for the arrival bounds.
    """

    def __init__(
        self,
        *,
        name: str,
        auth: _auth.SessionAuth | None,
        config: SessionConfig | None = None,
        limits: Limits | None = None,
        random: Callable[[int], bytes] = os.urandom,
        new_id: Callable[[], str] = lambda: uuid.uuid4().hex,
        wall_offset: float = 0.0,
    ) -> None:
        self.name = name
        self._auth = auth
        self._config = config or SessionConfig()
        self._responder_config = self._config
        self._limits = limits or Limits()
        self._random = random
        self._new_id = new_id
        self._admission = Admission(auth, self._limits, wall_offset=wall_offset)
        #: (ontology, version) pairs every HELLO of ours names (docs/interop.md).
        self.vocabulary: tuple[tuple[str, str], ...] = ()
        self._provider: Provider | None = None
        self._sessions: dict[str, Session] = {}
        self._tokens: dict[str, list[object]] = {}
        self._own: dict[str, Session] = {}
        self._established: dict[str, Session] = {}
        self._pending: dict[str, dict[str, Session]] = {}
        self._ended: OrderedDict[str, tuple[Session, float]] = OrderedDict()
        self._last_ended: dict[str, str] = {}
        self._deferred: dict[str, list[Envelope]] = {}
        self._seen: dict[str, float] = {}
        self._dropped: dict[str, int] = dict(_NO_DROPS)
        self._dropped.update({"refused": 0, "unconfirmed": 0})
        #: Sessions an event touched since the last deadline query; kept only once a
        #: driver asks ``touched_deadline`` (a harness that never does keeps nothing).
        self._touched: dict[str, Session] | None = None

    # -- configuration and state ------------------------------------------------------

    @property
    def wall_offset(self) -> float:
        """Seconds from ``now`` to the wall clock (arrival bounds, HELLO freshness)."""
        return self._admission.wall_offset

    @property
    def authenticated(self) -> bool:
        return self._auth is not None

    def serve(self, provider: Provider, *, config: SessionConfig | None = None) -> None:
        """Answer HELLOs from now on; ``provider(peer, tasks)`` gives our side or refuses."""
        self._provider = provider
        if config is not None:
            self._responder_config = config

    @property
    def dropped(self) -> dict[str, int]:
        """Input dropped before (or instead of) reaching a session, per reason."""
        return dict(self._dropped)

    def running(self) -> list[Session]:
        return list(self._sessions.values())

    @property
    def idle(self) -> bool:
        """No session running and none lingering: nothing will happen without input."""
        return not self._sessions and not self._ended

    def next_deadline(self) -> float | None:
        """The earliest moment ``tick`` has something to do (every session looked at)."""
        if self._touched:
            self._touched.clear()
        deadlines = [d for s in self._sessions.values() if (d := s.next_deadline()) is not None]
        if self._ended:
            deadlines.append(next(iter(self._ended.values()))[1])
        return min(deadlines) if deadlines else None

    def touched_deadline(self) -> float | None:
        """The earliest deadline of the sessions events touched since the last call.

        Why: only those sessions' deadlines can have moved since ``next_deadline``
        (an untouched session's did not), so a driver that keeps the earliest
        deadline it knows need not look at every session after every message; with
        nine sessions at once (a robot in a round of ten) that scan was the
        costliest part of a turn after the engine's.
        """
        touched = self._touched
        if touched is None:
            self._touched = {}
            return self.next_deadline()
        deadlines = [d for s in touched.values() if (d := s.next_deadline()) is not None]
        touched.clear()
        if self._ended:
            deadlines.append(next(iter(self._ended.values()))[1])
        return min(deadlines) if deadlines else None

    def knows(self, peer: str) -> bool:
        """Whether ``peer`` may negotiate with us at all (in the trust store, or insecure)."""
        return self._admission.knows(peer)

    def peer_seen(self, peer: str, wall: float) -> None:
        """The first moment (wall clock) this robot saw ``peer``: its arrival's lower bound.

        Only robots we could negotiate with are remembered (a flood of made-up
        liveliness tokens costs no memory), and at most ``closed_memory`` of them.
        """
        if self.knows(peer) and len(self._seen) < self._limits.closed_memory:
            self._seen.setdefault(peer, wall)

    def saw(self, peer: str, wall: float) -> None:
        """The robot's own perception first saw ``peer`` at ``wall``: replaces the bound."""
        if self.knows(peer):
            self._seen[peer] = wall

    # -- events -----------------------------------------------------------------------

    def negotiate(self, request: Request, now: float) -> Out:
        """Rule 1: join the session with the peer, or start our own."""
        peer = request.peer
        running = self._established.get(peer) or self._own.get(peer)
        if running is not None and not running.finished:
            self._tokens.setdefault(running.session_id, []).append(request.token)
            return Out()
        sid = self._new_id()
        session = Session.initiator(
            me=self.name, peer=peer, session_id=sid, party=request.party,
            strategy=request.strategy, arrival_time=request.arrival, nonce=self._random(32),
            config=request.config, auth=self._auth, tasks=request.tasks,
            previous=self._last_ended.get(peer, ""), peer_seen=self._seen.get(peer),
            wall_offset=self.wall_offset, ephemeral=self._ephemeral(), round=request.round,
            vocabulary=self.vocabulary,
        )
        self._sessions[sid] = session
        self._tokens[sid] = [request.token]
        self._own[peer] = session
        return self._after(session, session.start(now), now)

    def receive(self, channel: Channel, key_sid: str, data: bytes, now: float) -> Out:
        """A frame from the network, on our HELLO inbox or on session ``key_sid``'s key."""
        if channel is Channel.HELLO:
            return self._on_hello_frame(data, now)
        session = self._lookup(key_sid)
        if session is None:
            self._count(DropReason.LATE if self._admission.closed(key_sid)
                        else DropReason.UNKNOWN_SESSION)
            return Out()
        return self._feed(session, data, now)

    def peer_lost(self, peer: str, now: float) -> Out:
        out = Out()
        for session in list(self._sessions.values()):
            if session.peer == peer and not session.finished:
                out.extend(self._after(session, session.peer_lost(now), now))
        return out

    def tick(self, now: float) -> Out:
        out = Out()
        for session in list(self._sessions.values()):
            deadline = session.next_deadline()
            if deadline is not None and deadline <= now and session.session_id in self._sessions:
                out.extend(self._after(session, session.tick(now), now))
        while self._ended and next(iter(self._ended.values()))[1] <= now:
            sid, _ = self._ended.popitem(last=False)
            self._remember_closed(sid)
        return out

    # -- HELLOs -----------------------------------------------------------------------

    def _on_hello_frame(self, data: bytes, now: float) -> Out:
        max_size = self._config.max_envelope_bytes
        frame = split_frame(data, _HELLO_FRAMES if self._auth is not None else _INSECURE,
                            max_size=max_size)
        if isinstance(frame, DropReason):
            self._count(frame)
            return Out()
        signature, body, tag = frame.proof, frame.body, None
        if frame.kind is FrameKind.TICKET:
            # The session sees the plain signed HELLO; admission alone reads the ticket.
            tag, signature = signature[:TAG_BYTES], signature[TAG_BYTES:]
            data = join_frame(FrameKind.SIGNED, signature, body)
        env = decode(body, max_size=max_size)
        if isinstance(env, DropReason):
            self._count(env)
            return Out()
        if env.kind is not WireKind.HELLO or "c" not in env.payload:
            self._count(DropReason.OUT_OF_TURN)
            return Out()
        if env.receiver != self.name or env.sender == self.name:
            self._count(DropReason.THIRD_PARTY)
            return Out()
        known = self._lookup(env.session)
        if known is not None:
            # A retransmission of a HELLO we hold (the session checks it is the same).
            if known.peer != env.sender:
                self._count(DropReason.THIRD_PARTY)
                return Out()
            return self._feed(known, bytes(data), now)
        refused = self._admission.admit(env, signature, body, now, tag=tag)
        if refused is not None:
            self._count(refused)
            return Out()
        # Verified: from now on this id is never answered twice.
        env = Envelope(env.session, env.sender, env.receiver, env.seq, env.kind, env.payload,
                       bytes(data))
        return self._on_hello(env, now)

    def _on_hello(self, hello: Envelope, now: float) -> Out:
        """Rule 2 for a verified HELLO."""
        peer = hello.sender
        established = self._established.get(peer)
        if established is not None and not established.finished:
            if hello.payload["q"] == established.session_id:
                waiting = self._deferred.setdefault(peer, [])
                if len(waiting) < self._limits.deferred_per_peer:
                    waiting.append(hello)
                else:
                    self._count(DropReason.BUSY)
                return Out()
            self._count(DropReason.SUPERSEDED)
            self._remember_closed(hello.session)
            return Out()
        own = self._own.get(peer)
        if own is not None and not own.finished and not (peer < self.name):
            # Crossed HELLOs: ours (the smaller name's) is the one both keep.
            self._count(DropReason.SUPERSEDED)
            self._remember_closed(hello.session)
            return Out()
        pending = self._pending.setdefault(peer, {})
        if len(pending) >= self._limits.pending_per_peer or (
            sum(len(p) for p in self._pending.values()) >= self._limits.pending_total
        ):
            self._count(DropReason.BUSY)
            return Out()
        answer = self._answer(peer, tuple(hello.payload["T"]))
        if answer is None:
            return Out()
        if isinstance(answer, Answer):
            # With a session of our own for the same contention, the same robot's claim.
            party, strategy, refusal = answer.party, answer.strategy, None
            arrival = own.arrival if own is not None else answer.arrival
        else:
            party, strategy, refusal, arrival = None, None, answer.reason, 0.0
        session = Session.responder(
            me=self.name, peer=peer, session_id=hello.session, party=party, strategy=strategy,
            arrival_time=arrival, nonce=self._random(32), config=self._responder_config,
            auth=self._auth, tasks=tuple(hello.payload["T"]), peer_seen=self._seen.get(peer),
            wall_offset=self.wall_offset, refusal=refusal, ephemeral=self._ephemeral(),
            vocabulary=self.vocabulary,
        )
        self._sessions[hello.session] = session
        pending[hello.session] = session
        out = session.start(now) + session.receive_data(hello.data, now)
        return self._after(session, out, now)

    def _answer(self, peer: str, tasks: tuple[str, ...]) -> Answer | Refusal | None:
        """Our side for a responder session: the robot's answer or refusal for ``tasks``.

        ``None``: nobody serves (no session at all, counted ``refused``).
        """
        provider = self._provider
        if provider is None:
            self._count("refused")
            return None
        try:
            answer = provider(peer, tasks)
        except Exception as error:  # a robot's bug is a refusal, not a crash
            answer = Refusal(
                f"the robot failed to prepare the negotiation ({type(error).__name__})")
        if not isinstance(answer, Answer | Refusal):
            answer = Refusal("the robot failed to prepare the negotiation (no answer)")
        if isinstance(answer, Refusal):
            self._count("refused")
        return answer

    def _feed(self, session: Session, data: bytes, now: float) -> Out:
        """A frame for a known session; drops by an ended (lingering) one count here,
        since its result, with its counters, has already been handed over."""
        if not session.finished:
            return self._after(session, session.receive_data(data, now), now)
        before = session.dropped
        out = self._after(session, session.receive_data(data, now), now)
        for reason, count in session.dropped.items():
            if count > before.get(reason, 0):
                self._count_many(reason, count - before.get(reason, 0))
        return out

    # -- bookkeeping after every session event ---------------------------------------

    def _after(self, session: Session, envs: Sequence[Envelope], now: float) -> Out:
        """Publish ``envs``, apply rule 3 when ``session`` got established, report its end."""
        touched = self._touched
        if touched is not None:
            touched[session.session_id] = session
        peer = session.peer
        if self._established.get(peer) is session and not session.finished:
            # The common case, a turn of a running session: nothing to decide.
            return Out(sends=[self._send(session, env) for env in envs])
        sid = session.session_id
        if session.authenticated and self._established.get(peer) is not session and (
            sid in self._sessions
        ):
            pending = self._pending.get(peer)
            if session.role is SessionRole.INITIATOR and pending and peer < self.name:
                # We answered the peer's crossed HELLO, and the smaller name's
                # session is the one both keep: ours is dropped before its REVEAL
                # leaves, so the peer can never establish it.
                chosen = next(reversed(pending))
                self._tokens.setdefault(chosen, []).extend(self._tokens.pop(sid, []))
                self._own.pop(peer, None)
                self._discard(sid)
                return Out()
        out = Out(sends=[self._send(session, env) for env in envs])
        if session.authenticated and self._established.get(peer) is not session and (
            sid in self._sessions
        ):
            self._establish(session, now, out)
        if session.finished and self._sessions.get(sid) is session:
            self._end(session, now, out)
        return out

    def _establish(self, session: Session, now: float, out: Out) -> None:
        peer, sid = session.peer, session.session_id
        self._established[peer] = session
        for other_sid in list(self._pending.get(peer, {})):
            if other_sid != sid:
                # Callers that joined a pending session (a stale one, say) join this one.
                self._tokens.setdefault(sid, []).extend(self._tokens.pop(other_sid, []))
                self._discard(other_sid)
        self._pending.pop(peer, None)
        own = self._own.get(peer)
        if own is session:
            del self._own[peer]
        elif own is not None:
            # Our unanswered HELLO lost the crossing: its callers join this session.
            self._tokens.setdefault(sid, []).extend(self._tokens.pop(own.session_id, []))
            self._discard(own.session_id)
            del self._own[peer]

    def _discard(self, sid: str) -> None:
        """Forget a superseded session without reporting it."""
        session = self._sessions.pop(sid, None)
        if session is None:
            return
        pending = self._pending.get(session.peer)
        if pending is not None:
            pending.pop(sid, None)
        if session.role is SessionRole.RESPONDER and not session.authenticated:
            self._count(DropReason.SUPERSEDED)
        self._absorb(session.dropped)
        self._tokens.pop(sid, None)
        self._remember_closed(sid)

    def _end(self, session: Session, now: float, out: Out) -> None:
        result = session.result
        assert result is not None
        sid, peer = session.session_id, session.peer
        del self._sessions[sid]
        tokens = tuple(self._tokens.pop(sid, []))
        if self._own.get(peer) is session:
            del self._own[peer]
        pending = self._pending.get(peer)
        if pending is not None:
            pending.pop(sid, None)
        was_established = self._established.get(peer) is session
        if was_established:
            del self._established[peer]
            self._last_ended[peer] = sid
        ticket = session.ticket
        if ticket is not None and result.authenticated and result.outcome is not None:
            self._admission.remember_ticket(peer, ticket)  # both sides proved themselves
        # Stay reachable for a while to re-send our ACCEPT, QUIT or REVEAL if it was lost.
        self._ended[sid] = (session, now + self._limits.linger)
        if result.authenticated or tokens:
            out.ended.append(Ended(result, tokens))
        else:
            # Never reported: what it dropped counts here, or nobody would see it.
            self._count("unconfirmed")
            self._absorb(result.dropped)
        if was_established:
            for hello in self._deferred.pop(peer, []):
                out.extend(self._on_hello(hello, now))

    def _send(self, session: Session, env: Envelope) -> Send:
        if env.kind is WireKind.HELLO and session.role is SessionRole.INITIATOR:
            return Send(Channel.HELLO, env.receiver, env.session,
                        self._admission.ticketed(env.receiver, env.data))
        return Send(Channel.SESSION, env.receiver, env.session, env.data)

    def _lookup(self, sid: str) -> Session | None:
        session = self._sessions.get(sid)
        if session is None and sid in self._ended:
            session = self._ended[sid][0]
        return session

    def _remember_closed(self, sid: str) -> None:
        self._admission.close(sid)

    def _absorb(self, dropped: dict[str, int]) -> None:
        for reason, count in dropped.items():
            if count:
                self._count_many(reason, count)

    def _count(self, reason: DropReason | str) -> None:
        self._count_many(reason, 1)

    def _count_many(self, reason: DropReason | str, count: int) -> None:
        key = str(reason)
        self._dropped[key] = self._dropped.get(key, 0) + count

    def _ephemeral(self) -> bytes | None:
        return self._random(32) if self._auth is not None else None
