"""One negotiation between two agents over a hostile network, as a pure state machine.

What lives where: the phases and which input each takes are one table
(``_phases``, consulted before any handler runs); frames are laid out by the
one codec (``_frames``); the handshake's arithmetic (commitment, starter
draw, bounded arrivals, first come) is ``_handshake``; configuration and
results are plain values in ``_session_types``. The safety rule (never PROCEED
without the peer's authenticated accept) is checked here, where every phase ends.

The session wraps one :class:`~robethichor.negotiation.Negotiator` and adds what
the network needs: an authenticated handshake, a MAC on every later message,
retransmission, bad-input filtering, timeouts and the hard-ethics fallback.
Like h11 it does no I/O and never reads a clock: it consumes events
(``start``, ``receive``/``receive_data``, ``tick``, ``peer_lost``, each with
the caller's ``now``) and returns the envelopes to send, each carrying its
frame in ``Envelope.data``. The multiplexer (``_mux``), the Zenoh adapter and
the fault-injection transport drive the same code.

Handshake
---------
Three messages, in the spirit of a signed Diffie-Hellman (SIGMA / Noise XX
with static keys known in advance):

1. I -> R ``HELLO(arrival_I, commit = sha256(nonce_I), tasks, previous, e_I)``,
   signed with I's Ed25519 identity;
2. R -> I ``HELLO(arrival_R, nonce_R, h = sha256(HELLO_1), bound_I, e_R)``,
   signed with R's identity (``r = reason`` added when R refuses);
3. I -> R ``REVEAL(nonce_I, bound_R)``, MAC'd with the new session key.

Both sides derive ``HKDF(X25519(e_I, e_R), salt = sha256(HELLO_1 || HELLO_2))``,
one HMAC key per direction; every later message is MAC'd over its body, which
names the session, sender, receiver and sequence number (the REVEAL, as JSON),
or over ``turn_prefix(session, sender, receiver)`` and a binary turn body that
holds the sequence number (the turns: names bound by the MAC, not sent). The initiator knows
the responder is live and genuine on message 2 (signed over the hash of a
HELLO with a fresh commitment and key); the responder knows it of the
initiator on message 3, the first message only the holder of ``e_I`` can
MAC. A captured or replayed HELLO therefore never completes: the replaying
party cannot produce message 3. Until its peer has proved itself this way, a
session is *unauthenticated*: it never decides PROCEED, and the multiplexer
never reports it to the Mission Controller.

The starter is the parity of ``sha256(name_1, nonce_1, name_2, nonce_2)``
with the two agents ordered by name. I committed before seeing ``nonce_R``
and R chose ``nonce_R`` without seeing ``nonce_I``, so neither can steer it.
If I starts, its first offer travels with the REVEAL; if R starts, R sends it
on the REVEAL. A turn is one message; the counter-offer is the rejection.

One task set: the initiator's contended tasks travel in message 1, which it
signs; the responder negotiates about exactly those (its multiplexer asks the
robot for a party for them) or refuses with a reason, in message 2. A refusal
is confirmed by the REVEAL like any handshake, so both sides end REFUSED with
the same reason and the same tasks.

Arrival times, bounded
----------------------
A claimed arrival time never wins the fallback by itself. Each side bounds
the other's claim by what it observed: never earlier than when it first saw
the peer (``peer_seen``, e.g. its liveliness token, or the robot's own
perception), never later than the moment the claim arrived (no arrival in the
future). The wall clock is ``now + wall_offset``. R bounds I's claim and sends
the bound in message 2; I bounds R's claim and sends it in message 3. Both then
use the same pair ``(bound_I, bound_R)``: they agree even though each bounded
with its own observations.

Retransmission and bad input
----------------------------
Every unanswered batch is re-sent each ``retransmit`` seconds; a duplicate is
recognised by its turn number and dropped. A session that ended by sending
ACCEPT, QUIT or a refusal's REVEAL re-sends it when the peer repeats the
message it answered. Undecodable, oversized, unauthenticated (bad or missing
signature or MAC), out-of-turn, duplicate, late and contradicting messages are
dropped and counted per :class:`~robethichor.transport._wire.DropReason`; none
changes the state or counts as progress.

Safety: at most one party proceeds
----------------------------------
A party's :class:`Decision` is PROCEED in exactly two cases, and only once its
peer is authenticated:

(a) it is WINNER, which the engine only declares on *receiving* ACCEPT;
(b) it ended without agreement (QUIT, a timeout, the peer's liveliness lost),
    holds the agreed arrival pair, and first-come-first-served favours it:
    ``(bound_me, me) < (bound_peer, peer)``.

A party that *sends* ACCEPT is LOSER and ends: it never times out into (b).
Suppose both A and B proceed. Both by (a): each received an ACCEPT, which only
the peer can MAC, so each sent one and is LOSER — contradiction. A by (a), B by
(b): B sent ACCEPT and decided WAIT — contradiction. Both by (b): both hold the
same pair (the initiator fixes it on message 2, the responder adopts it on
message 3, and a message contradicting an earlier one is dropped), so the
strict order favours exactly one — contradiction. No timing assumption is
used; a forged, replayed or mutated message fails its MAC or signature and is
dropped like a lost one. With no fault, both follow the engine to its end.

Bounded time: every entry point first checks the deadlines, so a session ends
at the latest ``overall_timeout`` after ``start``, whatever the peer does.

Privacy: when the session ends it drops the engine (with every condition the
peer disclosed), its own party and its ephemeral key; the session's MAC keys
stay only while it lingers to answer repeats (they open nothing else).
"""

from __future__ import annotations

import hashlib
import math
import struct
from collections.abc import Sequence
from typing import Any

from robethichor._errors import RobEthiChorError
from robethichor.negotiation import (
    Accept,
    Decision,
    Kind,
    Message,
    Negotiator,
    Outcome,
    Party,
    ProtocolError,
    Strategy,
)
from robethichor.transport import _auth
from robethichor.transport._frames import Frame, FrameKind, frame_body, join_frame, split_frame
from robethichor.transport._handshake import bound_arrival, commitment, draw_starter, first_come
from robethichor.transport._phases import Event, Phase, step
from robethichor.transport._session_types import (
    EndReason,
    SessionConfig,
    SessionResult,
    SessionRole,
)
from robethichor.transport._statements import signed_data, statement_signature
from robethichor.transport._wire import (
    DropReason,
    Envelope,
    WireKind,
    decode,
    decode_turn,
    encode,
    encode_after,
    encode_turn,
    envelope_head,
    turn_prefix,
    turn_proof,
    valid_name,
)

__all__ = [
    "Decision",
    "EndReason",
    "Session",
    "SessionConfig",
    "SessionResult",
    "SessionRole",
    "bound_arrival",
    "commitment",
    "draw_starter",
    "first_come",
]

_TO_KIND = {WireKind(kind.value): kind for kind in Kind}
_TO_WIRE = {kind: wire for wire, kind in _TO_KIND.items()}
_PROTOCOL_KINDS = frozenset({WireKind.OFFER, WireKind.EMPTY, WireKind.QUIT, WireKind.ACCEPT})
_TERMINAL = frozenset({Kind.ACCEPT, Kind.QUIT})
#: Every drop counter at zero (copied per session: iterating the enum costs more).
_NO_DROPS = {reason.value: 0 for reason in DropReason}
#: The frames a session takes: authenticated, or bare in ``--insecure`` mode.
_SECURE = frozenset({FrameKind.SIGNED, FrameKind.MAC, FrameKind.TURN})
_INSECURE = frozenset({FrameKind.BARE})


def _new_negotiator(party: Party, strategy: Strategy | None, starts: bool,
                    peer: str) -> Negotiator:
    return Negotiator(party, strategy=strategy, starts=starts, peer=peer)


def _event(env: Envelope) -> Event | None:
    """The phase table's event for a decoded envelope (``None``: a HELLO of no form)."""
    if env.kind is WireKind.HELLO:
        payload = env.payload
        return Event.HELLO if "c" in payload else Event.ANSWER if "x" in payload else None
    return Event.REVEAL if env.kind is WireKind.REVEAL else Event.TURN


class Session:
    """One side of one negotiation session (see the module docstring for the protocol).

    Create it with :meth:`initiator` or :meth:`responder`, call :meth:`start`,
    then feed it input and ticks; publish every envelope's ``data`` it returns.
    It has ended when :attr:`result` is not ``None``.

    ``auth`` (our identity and the trust store) turns authentication on;
    ``None`` is the ``--insecure`` mode, in which frames are bare JSON. A
    responder is created with the ``party`` the robot chose for the
    initiator's tasks, or with ``refusal`` (a reason) and no party.
    """

    def __init__(
        self,
        *,
        role: SessionRole,
        me: str,
        peer: str,
        session_id: str,
        party: Party | None,
        strategy: Strategy | None = None,
        arrival_time: float,
        nonce: bytes,
        config: SessionConfig | None = None,
        auth: _auth.SessionAuth | None = None,
        tasks: Sequence[str] = (),
        previous: str = "",
        peer_seen: float | None = None,
        wall_offset: float = 0.0,
        refusal: str | None = None,
        ephemeral: bytes | None = None,
        round: tuple[str, str] | None = None,
    ) -> None:
        if not (valid_name(me) and valid_name(peer) and valid_name(session_id)):
            raise ValueError("agent names and session ids must match [A-Za-z0-9_.-]{1,64}")
        if me == peer:
            raise ValueError(f"an agent cannot negotiate with itself ({me!r})")
        if len(nonce) != 32:
            raise ValueError("the nonce must be 32 random bytes")
        arrival = float(arrival_time)
        if not math.isfinite(arrival):
            raise ValueError(f"arrival_time must be finite, got {arrival_time!r}")
        self._role = role
        self._me = me
        self._peer = peer
        self._sid = session_id
        head = envelope_head(session_id, me, peer)
        assert head is not None  # the names were checked above
        self._head = head
        self._party = party
        self._strategy = strategy
        self._arrival = arrival
        self._nonce = nonce.hex()
        self._cfg = config or SessionConfig()
        self._auth = auth
        self._tasks = tuple(sorted(tasks))
        self._previous = previous
        self._peer_seen = peer_seen
        self._wall = wall_offset
        self._refusal = refusal
        # (resource, round id): this session is one pair of a resource's round, and its
        # loser signs its concession (only with identities: a MAC proves nothing to a third)
        if round is not None and not all(valid_name(n) for n in round):
            raise ValueError(f"not a (resource, round) pair of names: {round!r}")
        self._round = tuple(round) if round is not None and auth is not None else None
        self._concession: bytes | None = None
        self._eph = _auth.ephemeral_key(ephemeral) if auth is not None else None
        self._keys: tuple[_auth.MacKey, _auth.MacKey] | None = None  # (send, receive)
        # The same two keys with the turn prefix of each direction absorbed.
        self._turn_keys: tuple[_auth.MacKey, _auth.MacKey] | None = None
        self._dropped: dict[str, int] = dict(_NO_DROPS)
        self._started_at: float | None = None
        self._last_progress = 0.0
        self._last_sent = 0.0
        self._hello_1: bytes | None = None  # body of the initiator's HELLO
        self._hello_2: bytes | None = None  # body of the responder's HELLO
        self._peer_commit: str | None = None
        self._peer_nonce: str | None = None
        self._bound_me: float | None = None
        self._bound_peer: float | None = None
        self._authenticated = False
        self._phase = Phase.IDLE
        self._reveal: bytes | None = None  # body of the initiator's REVEAL
        self._starter: str | None = None
        self._machine: Negotiator | None = None
        self._peer_seq = 0
        self._pending: list[Envelope] = []
        self._terminal: Envelope | None = None
        self._result: SessionResult | None = None

    @classmethod
    def initiator(cls, **kwargs: Any) -> Session:
        """The side that asks for the negotiation (sends the first HELLO)."""
        return cls(role=SessionRole.INITIATOR, **kwargs)

    @classmethod
    def responder(cls, **kwargs: Any) -> Session:
        """The side that answers a HELLO (create it when the HELLO arrives, then ``start``)."""
        return cls(role=SessionRole.RESPONDER, **kwargs)

    # -- read-only state --------------------------------------------------------------

    @property
    def session_id(self) -> str:
        return self._sid

    @property
    def me(self) -> str:
        return self._me

    @property
    def peer(self) -> str:
        return self._peer

    @property
    def role(self) -> SessionRole:
        return self._role

    @property
    def tasks(self) -> tuple[str, ...]:
        return self._tasks

    @property
    def arrival(self) -> float:
        """The arrival time this side claims."""
        return self._arrival

    @property
    def phase(self) -> Phase:
        """Where this side is (``_phases``): what input it takes next."""
        return self._phase

    @property
    def result(self) -> SessionResult | None:
        """The end of the session for this side; ``None`` while it runs."""
        return self._result

    @property
    def finished(self) -> bool:
        return self._result is not None

    @property
    def dropped(self) -> dict[str, int]:
        """Dropped input so far, per :class:`DropReason` value (a copy)."""
        return dict(self._dropped)

    @property
    def authenticated(self) -> bool:
        """Whether the peer has proved itself in this session (see the module docstring)."""
        return self._authenticated

    @property
    def handshake_complete(self) -> bool:
        """Whether this side holds the agreed arrival pair (the FCFS fallback is possible)."""
        return self._bound_me is not None and self._bound_peer is not None

    def next_deadline(self) -> float | None:
        """When :meth:`tick` must be called next; ``None`` once ended."""
        if self._result is not None or self._started_at is None:
            return None
        deadline = min(
            self._started_at + self._cfg.overall_timeout,
            self._last_progress + self._cfg.turn_timeout,
        )
        if self._pending:
            deadline = min(deadline, self._last_sent + self._cfg.retransmit)
        return deadline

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
            if self._eph is not None:
                payload["e"] = _auth.ephemeral_public(self._eph).hex()
            if self._round is not None:
                payload["k"] = list(self._round)
            hello = self._signed(WireKind.HELLO, payload)
            self._hello_1 = frame_body(hello.data)
            return self._send([hello], now)
        return []

    def receive_data(self, data: bytes, now: float) -> list[Envelope]:
        """Bytes from the network: authenticated, decoded, checked, then handled."""
        out = self.tick(now)
        frame = split_frame(data, _SECURE if self._auth is not None else _INSECURE,
                            max_size=self._cfg.max_envelope_bytes)
        if type(frame) is not Frame:
            self._drop(frame)  # type: ignore[arg-type]
            return out
        if frame.kind is FrameKind.TURN:
            reply = self._receive_turn(frame, now)
            return out + reply if out else reply
        opened = self._open(frame)
        if type(opened) is not tuple:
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

    def _open(self, frame: Frame) -> tuple[Envelope, bytes] | DropReason:
        """Check a JSON frame's signature or MAC, then decode its body."""
        body = frame.body
        if frame.kind is FrameKind.MAC and (
                self._keys is None or not self._keys[1].check(body, frame.proof)):
            return DropReason.UNAUTHENTICATED  # checked before any parsing
        env = decode(body, max_size=self._cfg.max_envelope_bytes)
        if frame.kind is FrameKind.BARE or isinstance(env, DropReason):
            return env if isinstance(env, DropReason) else (env, body)
        if frame.kind is FrameKind.MAC:
            return DropReason.BAD_HANDSHAKE if env.kind is WireKind.HELLO else (env, body)
        # A signed frame: only a HELLO is signed, and only ours to answer.
        if env.kind is not WireKind.HELLO:
            return DropReason.UNAUTHENTICATED
        if env.sender != self._peer or env.receiver != self._me or env.session != self._sid:
            return DropReason.THIRD_PARTY if env.session == self._sid else (
                DropReason.WRONG_SESSION)
        if body in (self._hello_1, self._hello_2):
            return env, body  # verified before: a repeat costs no signature check
        assert self._auth is not None
        if not self._auth.verify_peer(self._peer, frame.proof, body):
            return DropReason.UNAUTHENTICATED
        return env, body

    def _receive_turn(self, frame: Frame, now: float) -> list[Envelope]:
        """A binary turn frame: MAC over our view of the names and the body, then the turn.

        The MAC is checked before anything is parsed; it binds the session,
        sender and receiver (``turn_prefix``), so the checks ``_handle`` makes
        on a JSON envelope's names hold here by construction.
        """
        keys = self._turn_keys
        body = frame.body
        if keys is None or not keys[1].check(body, frame.proof):
            self._drop(DropReason.UNAUTHENTICATED)
            return []
        turn = decode_turn(body)
        if type(turn) is not tuple:
            self._drop(turn)  # type: ignore[arg-type]
            return []
        kind, seq, added, size = turn
        moved = step(self._role, self._phase, Event.TURN)
        if type(moved) is DropReason:
            return self._refused(moved, Event.TURN, kind, seq, body)
        return self._on_turn(kind, seq, added, size, now, turn_proof(body))

    def _signed(self, kind: WireKind, payload: dict[str, Any]) -> Envelope:
        body = encode_after(self._head, 0, kind, payload)
        if self._auth is not None:
            body = join_frame(FrameKind.SIGNED, self._auth.identity.sign(body), body)
        return Envelope(self._sid, self._me, self._peer, 0, kind, payload, body)

    def _sealed(self, kind: WireKind, seq: int, payload: dict[str, Any]) -> Envelope:
        """Our envelope with its frame: the body, MAC'd with our direction's key."""
        body = encode_after(self._head, seq, kind, payload)
        if self._auth is not None:
            assert self._keys is not None
            body = join_frame(FrameKind.MAC, self._keys[0].tag(body), body)
        return Envelope(self._sid, self._me, self._peer, seq, kind, payload, body)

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
        self._derive(payload.get("e"))
        self._authenticated = True
        self._phase = Phase.NEGOTIATING
        self._progress(now)
        self._peer_nonce = payload["x"]
        self._bound_me = payload["b"]
        self._bound_peer = bound_arrival(payload["a"], first_seen=self._peer_seen,
                                         received=self._received_wall(now))
        reveal = self._sealed(WireKind.REVEAL, 0, {"x": self._nonce, "b": self._bound_peer})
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
        if self._eph is not None:
            reply["e"] = _auth.ephemeral_public(self._eph).hex()
        if self._refusal is not None:
            reply["r"] = self._refusal
        answer = self._signed(WireKind.HELLO, reply)
        self._hello_2 = frame_body(answer.data)
        self._derive(payload.get("e"))
        return self._send([answer], now)

    def _derive(self, peer_ephemeral: str | None) -> None:
        if self._eph is None or peer_ephemeral is None:
            return
        assert self._hello_1 is not None and self._hello_2 is not None
        transcript = hashlib.sha256(self._hello_1 + self._hello_2).digest()
        i2r, r2i = _auth.derive_keys(self._eph, bytes.fromhex(peer_ephemeral), transcript)
        send, receive = (i2r, r2i) if self._role is SessionRole.INITIATOR else (r2i, i2r)
        self._keys = (_auth.MacKey(send), _auth.MacKey(receive))
        self._turn_keys = (
            _auth.MacKey(send, turn_prefix(self._sid, self._me, self._peer)),
            _auth.MacKey(receive, turn_prefix(self._sid, self._peer, self._me)),
        )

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

    def _begin_negotiation(self) -> list[Envelope]:
        assert self._peer_nonce is not None
        self._starter = draw_starter(self._me, self._nonce, self._peer, self._peer_nonce)
        starts = self._starter == self._me
        assert self._party is not None  # only a refusing responder has none, and never gets here
        self._machine = machine = _new_negotiator(self._party, self._strategy, starts, self._peer)
        if not starts:
            return []
        first = self._machine.start()
        out = [self._wrap(first)]
        if first.kind in _TERMINAL:
            self._terminal = out[0]
        if machine.finished:
            self._finish_from_engine(self._last_progress)
        return out

    # -- negotiation ------------------------------------------------------------------

    def _on_protocol(self, env: Envelope, now: float) -> list[Envelope]:
        payload = env.payload
        proof = bytes.fromhex(payload["g"]) if "g" in payload else None
        return self._on_turn(env.kind, env.seq, tuple(payload.get("d", ())),
                             payload.get("z", 0), now, proof)

    def _on_turn(self, kind: WireKind, seq: int, added: tuple[str, ...], size: int,
                 now: float, proof: bytes | None = None) -> list[Envelope]:
        """One protocol turn from the authenticated (or ``--insecure``) peer."""
        assert self._machine is not None  # NEGOTIATING: the engine runs
        if seq <= self._peer_seq:
            self._drop(DropReason.DUPLICATE)
            return []
        if kind is WireKind.ACCEPT and self._round is not None:
            # In a round, an acceptance counts only with the loser's signed concession:
            # the proof this robot, the winner, forwards to the resource.
            if proof is None or not self._concession_ok(seq - 1, proof):
                self._drop(DropReason.INVALID)
                return []
        msg = Message(_TO_KIND[kind], seq, added, size)
        try:
            # One check, not two: ``receive`` refuses exactly what ``expects``
            # would, with a ProtocolError and no change of state.
            reply = self._machine.receive(msg)
        except ProtocolError:
            self._drop(DropReason.OUT_OF_TURN)
            return []
        except RobEthiChorError:
            # e.g. a term disclosed twice: the engine rejects it and keeps no trace.
            self._drop(DropReason.INVALID)
            return []
        self._peer_seq = seq
        if kind is WireKind.ACCEPT and self._round is not None:
            self._concession = proof
        self._progress(now)
        out: list[Envelope] = []
        if reply is not None:
            out = [self._wrap(reply)]
            if reply.kind in _TERMINAL:
                self._terminal = out[0]
        if self._machine.finished:
            self._finish_from_engine(now)
            self._last_sent = now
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

    def _after_end(self, kind: WireKind, seq: int, body: bytes) -> list[Envelope]:
        """Input after the end: re-send our last word if the peer repeats what it answered."""
        repeated = (
            kind in _PROTOCOL_KINDS and seq == self._peer_seq and seq > 0
        ) or (
            # A refusal's REVEAL answers the responder's HELLO.
            kind is WireKind.HELLO and body == self._hello_2
            and self._role is SessionRole.INITIATOR
        )
        if self._terminal is not None and repeated:
            self._drop(DropReason.DUPLICATE)
            return [self._terminal]
        self._drop(DropReason.LATE)
        return []

    # -- helpers ----------------------------------------------------------------------

    def _wrap(self, msg: Message) -> Envelope:
        kind = _TO_WIRE[msg.kind]
        proof = b""
        if kind is WireKind.ACCEPT and self._round is not None:
            proof = self._concede(msg.turn - 1)
        keys = self._turn_keys
        if keys is not None:
            try:
                body = encode_turn(msg.turn, kind, msg.size, msg.added, proof)
            except struct.error:
                pass  # a field beyond the binary format's range: the JSON frame below
            else:
                payload = ({"z": msg.size, "d": list(msg.added)} if kind is WireKind.OFFER
                           else {"z": msg.size})
                return Envelope(self._sid, self._me, self._peer, msg.turn, kind, payload,
                                join_frame(FrameKind.TURN, keys[0].tag(body), body))
        if kind is WireKind.OFFER:
            return self._sealed(kind, msg.turn, {"z": msg.size, "d": list(msg.added)})
        if proof:
            return self._sealed(kind, msg.turn, {"z": msg.size, "g": proof.hex()})
        return self._sealed(kind, msg.turn, {"z": msg.size})

    def _accept_statement(self, winner: str, loser: str, rounds: int) -> Accept:
        """The ``Accept`` the loser of this round's pair signs (robethichor.negotiation)."""

        assert self._round is not None and self._starter is not None
        return Accept(self._round[0], self._round[1], winner=winner, loser=loser,
                      rounds=rounds, starter=self._starter)

    def _concede(self, rounds: int) -> bytes:
        """Our signature on our concession: we are the loser, the peer the winner."""
        assert self._auth is not None
        accept = self._accept_statement(self._peer, self._me, rounds)
        self._concession = statement_signature(accept, self._auth.identity)
        return self._concession

    def _concession_ok(self, rounds: int, proof: bytes) -> bool:
        """Whether ``proof`` is the peer's signature on its concession to us."""
        assert self._auth is not None
        if self._starter is None:
            return False
        accept = self._accept_statement(self._me, self._peer, rounds)
        return self._auth.verify_peer(self._peer, proof, signed_data(accept))

    def _send(self, out: Sequence[Envelope], now: float) -> list[Envelope]:
        self._pending = list(out)
        self._last_sent = now
        return list(out)

    def _progress(self, now: float) -> None:
        self._last_progress = now

    def _drop(self, reason: DropReason) -> None:
        self._dropped[reason.value] += 1

    def _finish_from_engine(self, now: float) -> None:
        assert self._machine is not None
        outcome = self._machine.outcome
        reason = EndReason.NO_AGREEMENT if outcome is Outcome.NO_AGREEMENT else EndReason.AGREEMENT
        self._finish(reason, now, outcome=outcome)

    def _finish(self, reason: EndReason, now: float, *, outcome: Outcome | None = None) -> None:
        self._phase = Phase.ENDED
        agreed = self._authenticated and self.handshake_complete
        favoured = None
        if agreed and reason is not EndReason.REFUSED:
            assert self._bound_me is not None and self._bound_peer is not None
            favoured = first_come(self._me, self._bound_me, self._peer, self._bound_peer)
        if outcome is Outcome.WINNER and self._authenticated:
            decision, fallback = Decision.PROCEED, False
        elif outcome is Outcome.LOSER:
            decision, fallback = Decision.WAIT, False
        elif reason is EndReason.REFUSED:
            decision, fallback = Decision.WAIT, False
        else:
            fallback = True
            decision = Decision.PROCEED if favoured == self._me else Decision.WAIT
        machine = self._machine
        if machine is not None and outcome is None:
            machine.abort()  # the engine drops the peer's terms now
        if self._role is SessionRole.INITIATOR:
            arrivals = None if not agreed else (self._bound_me, self._bound_peer)
        else:
            arrivals = None if not agreed else (self._bound_peer, self._bound_me)
        self._result = SessionResult(
            session_id=self._sid,
            me=self._me,
            peer=self._peer,
            outcome=outcome,
            decision=decision,
            fallback=fallback,
            reason=reason,
            rounds=machine.rounds if machine is not None else 0,
            starter_is_me=None if self._starter is None else self._starter == self._me,
            transcript=machine.transcript if machine is not None else (),
            dropped=dict(self._dropped),
            first_come=favoured,
            started_at=self._started_at if self._started_at is not None else now,
            ended_at=now,
            role=self._role,
            authenticated=self._authenticated,
            tasks=self._tasks,
            refusal=self._refusal,
            arrivals=arrivals,  # type: ignore[arg-type]
            round=self._round,  # type: ignore[arg-type]
            concession=self._concession if outcome in (Outcome.WINNER, Outcome.LOSER)
            else None,
        )
        # Forget the engine (and with it every condition the peer disclosed), the
        # session keys and everything that was waiting for an answer.
        self._machine = None
        self._party = None
        self._strategy = None
        self._pending = []
        self._eph = None

