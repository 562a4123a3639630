"""One negotiation between two agents over a hostile network, as a pure state machine.

What lives where: the phases and which input each takes are one table
(``_phases``, consulted before any handler runs); frames are laid out by the
one codec (``_frames``); the handshake's arithmetic (commitment, starter
draw, bounded arrivals, first come) is ``_handshake``; configuration and
results are plain values in ``_session_types``; keys and frames of one
session are its ``_channel.SecureChannel``; what the robot does at the end is
``_decision.decide``. The class itself is three layers: its fields and
queries (``_session_state.SessionState``), the engine's turns and the end
(``_session_turns.SessionTurns``), and here the events, the dispatch through
the phase table and the handshake.

The session wraps one :class:`~robethichor.negotiation.Negotiator` and adds what
the network needs: an authenticated handshake, a MAC on every later message,
retransmission, bad-input filtering, timeouts and the hard-ethics fallback.
Like h11 it does no I/O and never reads a clock: it consumes events
(``start``, ``receive``/``receive_data``, ``tick``, ``peer_lost``, each with
the caller's ``now``) and returns the envelopes to send, each carrying its
frame in ``Envelope.data``. The multiplexer (``_mux``), the Zenoh adapter and
the fault-injection transport drive the same code.

Handshake and arrival bounds: three messages (signed HELLO, signed answer,
MAC'd REVEAL), a committed starter draw, and each side's bound on the other's
claimed arrival; described in ``_handshake``, where their arithmetic is.

Retransmission and bad input
----------------------------
Every unanswered batch is re-sent each ``retransmit`` seconds; a duplicate is
recognised by its turn number and dropped. A session that ended by sending
ACCEPT, QUIT or a refusal's REVEAL re-sends it when the peer repeats the
message it answered. Undecodable, oversized, unauthenticated (bad or missing
signature or MAC), out-of-turn, duplicate, late and contradicting messages are
dropped and counted per :class:`~robethichor.transport._wire.DropReason`; none
changes the state or counts as progress.

Safety: at most one party proceeds. The rule, and why it holds without any
timing assumption, is ``_decision.decide`` (a pure function of how the
session ended); this module only guarantees its inputs: an ACCEPT counts
only when the peer's MAC holds, and a message contradicting an earlier one
is dropped, so both sides hold the same arrival pair.

Bounded time: every entry point first checks the deadlines, so a session ends
at the latest ``overall_timeout`` after ``start``, whatever the peer does.

Privacy: when the session ends it drops the engine (with every condition the
peer disclosed), its own party and its ephemeral key; the session's MAC keys
stay only while it lingers to answer repeats (they open nothing else).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from typing import Any  # JSON payloads as json.loads gives them, checked in _wire

from robethichor.negotiation import Decision, Party, Strategy
from robethichor.transport._auth import SessionAuth
from robethichor.transport._frames import Frame, FrameKind, frame_body, split_frame
from robethichor.transport._handshake import bound_arrival, commitment
from robethichor.transport._phases import Event, Phase, step
from robethichor.transport._session_turns import SessionTurns
from robethichor.transport._session_types import EndReason, SessionConfig, SessionRole
from robethichor.transport._wire import (
    DropReason,
    Envelope,
    WireKind,
    decode_turn,
    encode,
    turn_proof,
)

__all__ = ["Decision", "Session"]  # Decision: the engine's, re-exported for the results

#: The frames a session takes: authenticated, or bare in ``--insecure`` mode.
_SECURE = frozenset({FrameKind.SIGNED, FrameKind.MAC, FrameKind.TURN})
_INSECURE = frozenset({FrameKind.BARE})
# Looked up on every message: an enum attribute costs ten times a global.
_TURN_FRAME, _TURN = FrameKind.TURN, Event.TURN


def _event(env: Envelope) -> Event | None:
    """The phase table's event for a decoded envelope (``None``: a HELLO of no form)."""
    if env.kind is WireKind.HELLO:
        payload = env.payload
        return Event.HELLO if "c" in payload else Event.ANSWER if "x" in payload else None
    return Event.REVEAL if env.kind is WireKind.REVEAL else Event.TURN


class Session(SessionTurns):
    """One side of one negotiation session (see the module docstring for the protocol).

    Create it with :meth:`initiator` or :meth:`responder`, call :meth:`start`,
    then feed it input and ticks; publish every envelope's ``data`` it returns.
    It has ended when :attr:`result` is not ``None``.

    ``auth`` (our identity and the trust store) turns authentication on;
    ``None`` is the ``--insecure`` mode, in which frames are bare JSON. A
    responder is created with the ``party`` the robot chose for the
    initiator's tasks, or with ``refusal`` (a reason) and no party.
    """

    @classmethod
    def initiator(
        cls,
        *,
        me: str,
        peer: str,
        session_id: str,
        party: Party,
        strategy: Strategy | None = None,
        arrival_time: float,
        nonce: bytes,
        config: SessionConfig | None = None,
        auth: SessionAuth | None = None,
        tasks: Sequence[str] = (),
        previous: str = "",
        peer_seen: float | None = None,
        wall_offset: float = 0.0,
        ephemeral: bytes | None = None,
        round: tuple[str, str] | None = None,
        vocabulary: Sequence[tuple[str, str]] = (),
    ) -> Session:
        """The side that asks for the negotiation (sends the first HELLO).

        ``previous`` names the session this robot last ended with ``peer``;
        ``round`` ``(resource, round id)`` makes the loser sign its concession.
        """
        return cls(role=SessionRole.INITIATOR, me=me, peer=peer, session_id=session_id,
                   party=party, strategy=strategy, arrival_time=arrival_time, nonce=nonce,
                   config=config, auth=auth, tasks=tasks, previous=previous,
                   peer_seen=peer_seen, wall_offset=wall_offset, ephemeral=ephemeral,
                   round=round, vocabulary=vocabulary)

    @classmethod
    def responder(
        cls,
        *,
        me: str,
        peer: str,
        session_id: str,
        party: Party | None,
        strategy: Strategy | None = None,
        arrival_time: float,
        nonce: bytes,
        config: SessionConfig | None = None,
        auth: SessionAuth | None = None,
        tasks: Sequence[str] = (),
        peer_seen: float | None = None,
        wall_offset: float = 0.0,
        refusal: str | None = None,
        ephemeral: bytes | None = None,
        vocabulary: Sequence[tuple[str, str]] = (),
    ) -> Session:
        """The side that answers a HELLO (create it when the HELLO arrives, then ``start``).

        With ``refusal`` (a reason) and no ``party`` it answers only to refuse;
        the round, if any, is the one the initiator's HELLO names.
        """
        return cls(role=SessionRole.RESPONDER, me=me, peer=peer, session_id=session_id,
                   party=party, strategy=strategy, arrival_time=arrival_time, nonce=nonce,
                   config=config, auth=auth, tasks=tasks, peer_seen=peer_seen,
                   wall_offset=wall_offset, refusal=refusal, ephemeral=ephemeral,
                   vocabulary=vocabulary)

    # -- events -----------------------------------------------------------------------

    def start(self, now: float) -> list[Envelope]:
        """Start the clocks; the initiator's HELLO (the responder sends nothing yet)."""
        if self._started_at is not None:
            raise RuntimeError("session already started")
        self._started_at = self._last_progress = self._last_sent = now
        self._phase = Phase.AWAITING_HELLO
        if self._role is SessionRole.INITIATOR:
            self._phase = Phase.HELLO_SENT
            payload: dict[str, Any] = {
                "a": self._arrival, "c": commitment(bytes.fromhex(self._nonce)),
                "T": list(self._tasks), "q": self._previous, "w": now + self._wall,
            }
            ephemeral = self._channel.ephemeral_public()
            if ephemeral is not None:
                payload["e"], payload["tk"] = ephemeral, 1
            if self._round is not None:
                payload["k"] = list(self._round)
            if self._vocabulary:
                payload["o"] = [list(pair) for pair in self._vocabulary]
            hello = self._channel.signed(WireKind.HELLO, payload)
            self._hello_1 = frame_body(hello.data)
            return self._send([hello], now)
        return []

    def receive_data(self, data: bytes, now: float) -> list[Envelope]:
        """Bytes from the network: authenticated, decoded, checked, then handled."""
        out = self.tick(now)
        frame = split_frame(data, _SECURE if self._auth is not None else _INSECURE,
                            max_size=self._cfg.max_envelope_bytes)
        if isinstance(frame, DropReason):
            self._drop(frame)
            return out
        if frame.kind is _TURN_FRAME:
            reply = self._receive_turn(frame, now)
            return out + reply if out else reply
        opened = self._channel.open(frame, (self._hello_1, self._hello_2))
        if isinstance(opened, DropReason):
            self._drop(opened)
            return out
        return out + self._handle(opened, now) if out else self._handle(opened, now)

    def receive(self, env: Envelope, now: float) -> list[Envelope]:
        """One envelope: its frame (``env.data``) when it has one, else as it is.

        An envelope without a frame is unauthenticated: only ``--insecure``
        sessions accept one (tests build them by hand).
        """
        if env.data:
            return self.receive_data(env.data, now)
        out = self.tick(now)
        if self._auth is not None:
            self._drop(DropReason.UNAUTHENTICATED)
            return out
        return out + self._handle((env, encode(env)), now)

    def tick(self, now: float) -> list[Envelope]:
        """Let time pass: ends the session on a timeout, re-sends an unanswered batch."""
        if self._result is not None or self._started_at is None:
            return []
        if now >= self._started_at + self._cfg.overall_timeout:
            self._finish(EndReason.DEADLINE, now)
            return []
        if now >= self._last_progress + self._cfg.turn_timeout:
            self._finish(EndReason.TIMEOUT, now)
            return []
        if self._pending and now >= self._last_sent + self._cfg.retransmit:
            return self._send(list(self._pending), now)
        return []

    def peer_lost(self, now: float) -> list[Envelope]:
        """The peer's liveliness is gone (crash, cut, frozen past its lease): end now."""
        if self._result is None and self._started_at is not None:
            self._finish(EndReason.PEER_LOST, now)
        return []

    # -- frames -----------------------------------------------------------------------

    def _receive_turn(self, frame: Frame, now: float) -> list[Envelope]:
        """A binary turn frame: MAC over our view of the names and the body, then the turn.

        The MAC is checked before anything is parsed; it binds the session,
        sender and receiver (``turn_prefix``), so the checks ``_handle`` makes
        on a JSON envelope's names hold here by construction.
        """
        body = frame.body
        if not self._channel.turn_ok(frame):
            self._drop(DropReason.UNAUTHENTICATED)
            return []
        turn = decode_turn(body)
        if isinstance(turn, DropReason):
            self._drop(turn)
            return []
        kind, seq, added, size = turn
        moved = step(self._role, self._phase, _TURN)
        if type(moved) is DropReason:
            return self._refused(moved, _TURN, kind, seq, body)
        return self._on_turn(kind, seq, added, size, now, turn_proof(body))

    # -- dispatch ---------------------------------------------------------------------

    def _handle(self, opened: tuple[Envelope, bytes], now: float) -> list[Envelope]:
        env, body = opened
        if env.session != self._sid:
            self._drop(DropReason.WRONG_SESSION)
            return []
        if env.sender != self._peer or env.receiver != self._me:
            self._drop(DropReason.THIRD_PARTY)
            return []
        event = _event(env)
        if event is None:
            self._drop(DropReason.BAD_HANDSHAKE)  # a HELLO of neither side's form
            return []
        moved = step(self._role, self._phase, event)
        if type(moved) is DropReason:
            return self._refused(moved, event, env.kind, env.seq, body)
        try:
            if event is Event.HELLO:
                return self._on_hello(env, body, now)
            if event is Event.ANSWER:
                return self._on_answer(env, body, now)
            if event is Event.REVEAL:
                return self._on_reveal(env, body, now)
            return self._on_protocol(env, now)
        except (KeyError, TypeError, ValueError):
            # A hand-built envelope that ``decode`` would have refused; the
            # handlers check before they change anything.
            pass
        self._drop(DropReason.MALFORMED)
        return []

    # -- handshake --------------------------------------------------------------------

    def _received_wall(self, now: float) -> float:
        return now + self._wall

    def _on_hello(self, env: Envelope, body: bytes, now: float) -> list[Envelope]:
        """The initiator's HELLO (responder, ``AWAITING_HELLO``): answer it, or drop it."""
        payload = env.payload
        if tuple(payload["T"]) != self._tasks or (self._auth is not None) != ("e" in payload):
            self._drop(DropReason.BAD_HANDSHAKE)
            return []
        if "k" in payload and self._auth is not None:
            # The round the initiator names: its round ids are the resource's own,
            # unguessable before its roster, and it takes a proof only from two
            # members of that round, so naming one is no lever.
            self._round = (payload["k"][0], payload["k"][1])
        self._peer_vocabulary = tuple((i, v) for i, v in payload.get("o", ()))
        self._peer_tickets = "tk" in payload
        self._phase = Phase.ANSWERED
        return self._answer(env, body, now)

    def _on_answer(self, env: Envelope, body: bytes, now: float) -> list[Envelope]:
        """The responder's HELLO (initiator, ``HELLO_SENT``): the peer is authenticated."""
        payload = env.payload
        assert self._hello_1 is not None
        if payload["h"] != hashlib.sha256(self._hello_1).hexdigest() or (
            (self._auth is not None) != ("e" in payload)
        ):
            self._drop(DropReason.BAD_HANDSHAKE)
            return []
        self._hello_2 = body
        self._peer_vocabulary = tuple((i, v) for i, v in payload.get("o", ()))
        self._peer_tickets = "tk" in payload
        self._channel.derive(payload.get("e"), self._hello_1, body)
        self._authenticated = True
        self._phase = Phase.NEGOTIATING
        self._progress(now)
        self._peer_nonce = payload["x"]
        self._bound_me = payload["b"]
        self._bound_peer = bound_arrival(payload["a"], first_seen=self._peer_seen,
                                         received=self._received_wall(now))
        reveal = self._channel.sealed(WireKind.REVEAL, 0, {"x": self._nonce, "b": self._bound_peer})
        if "r" in payload:
            self._refusal = payload["r"]
            self._terminal = reveal
            self._finish(EndReason.REFUSED, now)
            return [reveal]
        out = [reveal, *self._begin_negotiation()]
        return self._send(out, now) if not self.finished else out

    def _answer(self, hello: Envelope, body: bytes, now: float) -> list[Envelope]:
        """The responder's HELLO: our nonce and key, the initiator's bounded arrival."""
        payload = hello.payload
        self._hello_1 = body
        self._peer_commit = payload["c"]
        self._bound_peer = bound_arrival(payload["a"], first_seen=self._peer_seen,
                                         received=self._received_wall(now))
        self._progress(now)
        reply: dict[str, Any] = {"a": self._arrival, "x": self._nonce,
                                 "h": hashlib.sha256(body).hexdigest(), "b": self._bound_peer}
        ephemeral = self._channel.ephemeral_public()
        if ephemeral is not None:
            reply["e"], reply["tk"] = ephemeral, 1
        if self._refusal is not None:
            reply["r"] = self._refusal
        if self._vocabulary:
            reply["o"] = [list(pair) for pair in self._vocabulary]
        answer = self._channel.signed(WireKind.HELLO, reply)
        self._hello_2 = frame_body(answer.data)
        self._channel.derive(payload.get("e"), body, self._hello_2)
        return self._send([answer], now)

    def _on_reveal(self, env: Envelope, body: bytes, now: float) -> list[Envelope]:
        """The initiator's REVEAL (responder, ``ANSWERED``): it opens its commitment."""
        assert self._peer_commit is not None
        nonce = env.payload["x"]
        # The initiator may only move our arrival later (its bound), never earlier.
        if commitment(bytes.fromhex(nonce)) != self._peer_commit or (
            env.payload["b"] < self._arrival
        ):
            self._drop(DropReason.BAD_HANDSHAKE)
            return []
        self._peer_nonce = nonce
        self._reveal = body
        self._bound_me = env.payload["b"]
        self._authenticated = True
        self._phase = Phase.NEGOTIATING
        self._progress(now)
        self._pending = []
        if self._refusal is not None:
            self._finish(EndReason.REFUSED, now)
            return []
        out = self._begin_negotiation()
        if self.finished:
            return out
        return self._send(out, now) if out else []

    def _refused(self, reason: DropReason, event: Event, kind: WireKind, seq: int,
                 body: bytes) -> list[Envelope]:
        """Input the phase table refuses, counted; a repeat after the end is answered."""
        if reason is DropReason.LATE:
            return self._after_end(kind, seq, body)
        if reason is DropReason.DUPLICATE:
            taken = {Event.HELLO: self._hello_1, Event.ANSWER: self._hello_2,
                     Event.REVEAL: self._reveal}.get(event)
            if taken is not None and body != taken:
                reason = DropReason.BAD_HANDSHAKE  # contradicts what this side took
        self._drop(reason)
        return []
