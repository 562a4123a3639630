"""One negotiation between two agents over an unreliable network, as a pure state machine.

The session wraps one :class:`~robethichor.negotiation.Negotiator` and adds what
the network needs: a handshake, retransmission, bad-input filtering, timeouts
and the hard-ethics fallback. Like h11 it does no I/O and never reads a clock:
it consumes events (``start``, ``receive``/``receive_data``, ``tick``,
``peer_lost``, each with the caller's ``now``) and returns the envelopes to
send. The Zenoh adapter and the fault-injection transport drive the same code.

Handshake
---------
The initiator I sends ``HELLO(arrival_I, commit = sha256(nonce_I))``; the
responder R answers ``HELLO(arrival_R, nonce_R)``; I opens its commitment with
``REVEAL(nonce_I)``. The starter is the parity of
``sha256(name_1, nonce_1, name_2, nonce_2)`` with the two agents ordered by
name. I committed before seeing ``nonce_R`` and R chose ``nonce_R`` without
seeing ``nonce_I``, so neither can steer the parity (I can only refuse to
reveal, which ends in the fallback, never in I starting); the draw is a pure
function of data both hold, so there is no tie and no stall. If I starts, its
first offer travels with the REVEAL; if R starts, R sends it on the REVEAL.
Afterwards a turn is one message; the counter-offer doubles as the rejection.

Every unanswered batch is re-sent each ``retransmit`` seconds, so a lost
message costs a delay, not the negotiation; a duplicate, whatever caused it, is
recognised by its turn number (``Negotiator.expects``) and dropped. A session
that ended by sending ACCEPT or QUIT re-sends it when the peer repeats the
message it answered (the ACCEPT may have been lost); it never sends anything
else once ended.

Dropped input
-------------
Undecodable bytes, oversized messages, unknown kinds, another session's
messages, a third agent's messages, duplicates, out-of-turn messages, offers
the engine rejects (a condition disclosed twice), late messages after the end
and handshake messages that contradict earlier ones are dropped and counted per
:class:`~robethichor.transport._wire.DropReason`; nothing is raised, the
negotiation state does not change, and none of them counts as progress (junk
cannot keep a dead negotiation alive past its timeout).

Safety: at most one party proceeds
----------------------------------
A party's :class:`Decision` is PROCEED in exactly two cases:

(a) it is WINNER, which the engine only declares on *receiving* ACCEPT;
(b) it ended without agreement (QUIT, a timeout, the peer's liveliness lost),
    holds *both* arrival times, and first-come-first-served favours it:
    ``(my_arrival, my_name) < (peer_arrival, peer_name)``.

A party that *sends* ACCEPT is LOSER at that moment and ends: it never
receives anything again, never times out into (b), and its decision is WAIT.
Now suppose both A and B proceed.

* Both by (a): each received ACCEPT, so each sent one, so each is LOSER with
  WAIT — contradiction.
* A by (a), B by (b): A received ACCEPT, which only B sends (messages from any
  other sender are dropped), so B sent ACCEPT and decided WAIT — contradiction.
* Both by (b): both hold the same two arrival times (each side's time is fixed
  in its HELLO, a HELLO that differs from the first one is dropped, and JSON
  carries floats exactly) and the names differ, so the strict order
  ``(arrival, name)`` favours exactly one of them — contradiction.

A party that lacks the peer's arrival time (its HELLO never came) decides WAIT
in every non-agreement case. The argument uses no timing assumption: delays,
losses, duplicates, reordering, a crashed or frozen peer and a cut network only
change *which* case applies. (The reference system declares itself winner on
any timeout, so both robots can proceed; this one cannot.) With no fault, both
sides follow the engine to its end and hold the same arrival times, so the
outcomes are complementary and exactly one party proceeds.

Bounded time: every entry point first checks the deadlines, so a session ends
at the latest ``overall_timeout`` after ``start`` (and ``turn_timeout`` after
the last progress), whatever the peer does, as long as the caller keeps
calling ``tick`` at :meth:`Session.next_deadline`.

Privacy: when the session ends it drops the engine (with every condition the
peer disclosed) and its own party; what stays is the :class:`SessionResult`
handed to the caller (whose transcript, from the engine, records received
offers by size only), its own last message, the number of the peer's last
turn and the handshake data.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from robethichor._errors import RobEthiChorError
from robethichor.negotiation._messages import Kind, Message, Outcome
from robethichor.transport._wire import (
    MAX_ENVELOPE_BYTES,
    DropReason,
    Envelope,
    WireKind,
    decode,
    valid_name,
)

__all__ = [
    "Decision",
    "EndReason",
    "Session",
    "SessionConfig",
    "SessionResult",
    "SessionRole",
    "commitment",
    "draw_starter",
    "first_come",
]

_TO_KIND = {WireKind(kind.value): kind for kind in Kind}
_TO_WIRE = {kind: wire for wire, kind in _TO_KIND.items()}
_PROTOCOL_KINDS = frozenset({WireKind.OFFER, WireKind.EMPTY, WireKind.QUIT, WireKind.ACCEPT})
_TERMINAL = frozenset({Kind.ACCEPT, Kind.QUIT})


class Decision(StrEnum):
    """What the robot does with the contended resource once the session has ended."""

    PROCEED = "proceed"
    WAIT = "wait"


class EndReason(StrEnum):
    """Why a session ended."""

    AGREEMENT = "agreement"
    NO_AGREEMENT = "no-agreement"
    TIMEOUT = "timeout"
    DEADLINE = "deadline"
    PEER_LOST = "peer-lost"


class SessionRole(StrEnum):
    """Who sent the first HELLO."""

    INITIATOR = "initiator"
    RESPONDER = "responder"


@dataclass(frozen=True, slots=True)
class SessionConfig:
    """Timing of a session, in the caller's time unit (seconds for the Zenoh adapter).

    ``turn_timeout`` bounds the wait for the peer's next message,
    ``overall_timeout`` the whole session from ``start``; ``retransmit`` is the
    period at which an unanswered batch is re-sent (keep it well below
    ``turn_timeout`` so that one lost message does not end the session).
    """

    turn_timeout: float = 2.0
    overall_timeout: float = 10.0
    retransmit: float = 0.25
    max_envelope_bytes: int = MAX_ENVELOPE_BYTES

    def __post_init__(self) -> None:
        for name in ("turn_timeout", "overall_timeout", "retransmit"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"SessionConfig.{name} must be a positive number, got {value!r}")


@dataclass(frozen=True)
class SessionResult:
    """How a session ended for one party.

    ``outcome`` is the engine's outcome, ``None`` when the negotiation did not
    reach its end (timeout, peer lost). ``decision`` is what the robot does;
    ``fallback`` says it came from first-come-first-served rather than from an
    agreement. ``first_come`` names the party FCFS favours, ``None`` when this
    side never learnt the peer's arrival time. ``starter_is_me`` is ``None``
    when the starter was never drawn. ``dropped`` counts dropped input per
    :class:`DropReason` value up to the end.
    """

    session_id: str
    me: str
    peer: str
    outcome: Outcome | None
    decision: Decision
    fallback: bool
    reason: EndReason
    rounds: int
    starter_is_me: bool | None
    transcript: tuple[Any, ...]
    dropped: dict[str, int]
    first_come: str | None
    started_at: float
    ended_at: float


def commitment(nonce: bytes) -> str:
    """The hex SHA-256 an initiator sends in its HELLO before revealing ``nonce``."""
    return hashlib.sha256(nonce).hexdigest()


def draw_starter(name_a: str, nonce_a: str, name_b: str, nonce_b: str) -> str:
    """The starter, from both agents' names and hex nonces; symmetric in the two agents.

    Ordering by name makes both sides hash the same bytes; parity of the last
    byte picks the first or the second name.
    """
    (n1, x1), (n2, x2) = sorted(((name_a, nonce_a), (name_b, nonce_b)))
    digest = hashlib.sha256(
        b"robethichor-starter\0" + n1.encode() + b"\0" + bytes.fromhex(x1) + n2.encode()
        + b"\0" + bytes.fromhex(x2)
    ).digest()
    return n1 if digest[-1] % 2 == 0 else n2


def first_come(name_a: str, arrival_a: float, name_b: str, arrival_b: float) -> str:
    """The agent first-come-first-served favours: earlier arrival, then smaller name."""
    return name_a if (arrival_a, name_a) < (arrival_b, name_b) else name_b


def _new_negotiator(party: Any, strategy: Any, starts: bool, peer: str) -> Any:
    """The engine's state machine; imported late so the wire layer loads without it."""
    from robethichor.negotiation import Negotiator

    return Negotiator(party, strategy=strategy, starts=starts, peer=peer)


class Session:
    """One side of one negotiation session (see the module docstring for the protocol).

    Create it with :meth:`initiator` or :meth:`responder`, call :meth:`start`,
    then feed it input and ticks; publish every envelope it returns. It has
    ended when :attr:`result` is not ``None``.
    """

    def __init__(
        self,
        *,
        role: SessionRole,
        me: str,
        peer: str,
        session_id: str,
        party: Any,
        strategy: Any = None,
        arrival_time: float,
        nonce: bytes,
        config: SessionConfig | None = None,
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
        self._party = party
        self._strategy = strategy
        self._arrival = arrival
        self._nonce = nonce.hex()
        self._cfg = config or SessionConfig()
        self._dropped: dict[str, int] = {reason.value: 0 for reason in DropReason}
        self._started_at: float | None = None
        self._last_progress = 0.0
        self._last_sent = 0.0
        self._peer_arrival: float | None = None
        self._peer_commit: str | None = None
        self._peer_nonce: str | None = None
        self._starter: str | None = None
        self._machine: Any = None
        self._peer_seq = 0
        self._pending: list[Envelope] = []
        self._terminal: Envelope | None = None
        self._result: SessionResult | None = None

    @classmethod
    def initiator(
        cls, *, me: str, peer: str, session_id: str, party: Any, strategy: Any = None,
        arrival_time: float, nonce: bytes, config: SessionConfig | None = None,
    ) -> Session:
        """The side that asks for the negotiation (sends the first HELLO)."""
        return cls(role=SessionRole.INITIATOR, me=me, peer=peer, session_id=session_id,
                   party=party, strategy=strategy, arrival_time=arrival_time, nonce=nonce,
                   config=config)

    @classmethod
    def responder(
        cls, *, me: str, peer: str, session_id: str, party: Any, strategy: Any = None,
        arrival_time: float, nonce: bytes, config: SessionConfig | None = None,
    ) -> Session:
        """The side that answers a HELLO (create it when the HELLO arrives, then ``start``)."""
        return cls(role=SessionRole.RESPONDER, me=me, peer=peer, session_id=session_id,
                   party=party, strategy=strategy, arrival_time=arrival_time, nonce=nonce,
                   config=config)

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
    def handshake_complete(self) -> bool:
        """Whether this side holds both arrival times (the FCFS fallback is possible)."""
        return self._peer_arrival is not None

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
        if self._role is SessionRole.INITIATOR:
            hello = self._envelope(
                WireKind.HELLO, 0, {"a": self._arrival, "c": commitment(bytes.fromhex(self._nonce))}
            )
            return self._send([hello], now)
        return []

    def receive_data(self, data: bytes, now: float) -> list[Envelope]:
        """Bytes from the network: decoded, checked, then as :meth:`receive`."""
        env = decode(data, max_size=self._cfg.max_envelope_bytes)
        if isinstance(env, DropReason):
            self._drop(env)
            return self.tick(now)
        return self.receive(env, now)

    def receive(self, env: Envelope, now: float) -> list[Envelope]:
        """One decoded envelope; returns what to send (possibly nothing)."""
        out = self.tick(now)
        if env.session != self._sid:
            self._drop(DropReason.WRONG_SESSION)
            return out
        if env.sender != self._peer or env.receiver != self._me:
            self._drop(DropReason.THIRD_PARTY)
            return out
        if self._started_at is None:
            self._drop(DropReason.OUT_OF_TURN)
            return out
        if self._result is not None:
            return out + self._after_end(env)
        try:
            if env.kind is WireKind.HELLO:
                return out + self._on_hello(env, now)
            if env.kind is WireKind.REVEAL:
                return out + self._on_reveal(env, now)
            if env.kind in _PROTOCOL_KINDS:
                return out + self._on_protocol(env, now)
        except (KeyError, TypeError, ValueError):
            # A hand-built envelope that ``decode`` would have refused; the
            # handlers check before they change anything.
            pass
        self._drop(DropReason.MALFORMED)
        return out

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

    # -- handshake --------------------------------------------------------------------

    def _on_hello(self, env: Envelope, now: float) -> list[Envelope]:
        payload = env.payload
        expected_key = "c" if self._role is SessionRole.RESPONDER else "x"
        if expected_key not in payload:
            self._drop(DropReason.BAD_HANDSHAKE)
            return []
        if self._peer_arrival is not None:
            same = payload["a"] == self._peer_arrival and payload[expected_key] == (
                self._peer_commit if expected_key == "c" else self._peer_nonce
            )
            self._drop(DropReason.DUPLICATE if same else DropReason.BAD_HANDSHAKE)
            return []
        self._peer_arrival = payload["a"]
        self._progress(now)
        if self._role is SessionRole.RESPONDER:
            self._peer_commit = payload["c"]
            reply = self._envelope(WireKind.HELLO, 0, {"a": self._arrival, "x": self._nonce})
            return self._send([reply], now)
        self._peer_nonce = payload["x"]
        out = [self._envelope(WireKind.REVEAL, 0, {"x": self._nonce})]
        out += self._begin_negotiation()
        return self._send(out, now) if not self.finished else out

    def _on_reveal(self, env: Envelope, now: float) -> list[Envelope]:
        if self._role is not SessionRole.RESPONDER:
            self._drop(DropReason.BAD_HANDSHAKE)
            return []
        if self._peer_commit is None:
            self._drop(DropReason.OUT_OF_TURN)
            return []
        nonce = env.payload["x"]
        if self._peer_nonce is not None:
            same = nonce == self._peer_nonce
            self._drop(DropReason.DUPLICATE if same else DropReason.BAD_HANDSHAKE)
            return []
        if commitment(bytes.fromhex(nonce)) != self._peer_commit:
            self._drop(DropReason.BAD_HANDSHAKE)
            return []
        self._peer_nonce = nonce
        self._progress(now)
        out = self._begin_negotiation()
        if self.finished:
            return out
        # Nothing of ours is awaiting an answer unless we start.
        self._pending = []
        return self._send(out, now) if out else []

    def _begin_negotiation(self) -> list[Envelope]:
        assert self._peer_nonce is not None
        self._starter = draw_starter(self._me, self._nonce, self._peer, self._peer_nonce)
        starts = self._starter == self._me
        self._machine = _new_negotiator(self._party, self._strategy, starts, self._peer)
        if not starts:
            return []
        first = self._machine.start()
        out = [self._wrap(first)]
        if first.kind in _TERMINAL:
            self._terminal = out[0]
        if getattr(self._machine, "finished", False):
            self._finish_from_engine(self._last_progress)
        return out

    # -- negotiation ------------------------------------------------------------------

    def _on_protocol(self, env: Envelope, now: float) -> list[Envelope]:
        if self._machine is None:
            self._drop(DropReason.OUT_OF_TURN)
            return []
        if env.seq <= self._peer_seq:
            self._drop(DropReason.DUPLICATE)
            return []
        msg = Message(
            kind=_TO_KIND[env.kind],
            turn=env.seq,
            added=tuple(env.payload.get("d", ())),
            size=env.payload.get("z", 0),
        )
        if not self._machine.expects(msg):
            self._drop(DropReason.OUT_OF_TURN)
            return []
        try:
            reply = self._machine.receive(msg)
        except RobEthiChorError:
            # e.g. a term disclosed twice: the engine rejects it and keeps no trace.
            self._drop(DropReason.INVALID)
            return []
        self._peer_seq = env.seq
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

    def _after_end(self, env: Envelope) -> list[Envelope]:
        """Input after the end: re-send our ACCEPT/QUIT if the peer repeats what it answered."""
        if (
            self._terminal is not None
            and env.kind in _PROTOCOL_KINDS
            and env.seq == self._peer_seq
            and env.seq > 0
        ):
            self._drop(DropReason.DUPLICATE)
            return [self._terminal]
        self._drop(DropReason.LATE)
        return []

    # -- helpers ----------------------------------------------------------------------

    def _envelope(self, kind: WireKind, seq: int, payload: dict[str, Any]) -> Envelope:
        return Envelope(self._sid, self._me, self._peer, seq, kind, payload)

    def _wrap(self, msg: Message) -> Envelope:
        kind = _TO_WIRE[Kind(msg.kind)]
        payload: dict[str, Any] = {"z": msg.size}
        if kind is WireKind.OFFER:
            payload["d"] = list(msg.added)
        return self._envelope(kind, msg.turn, payload)

    def _send(self, out: Sequence[Envelope], now: float) -> list[Envelope]:
        self._pending = list(out)
        self._last_sent = now
        return list(out)

    def _progress(self, now: float) -> None:
        self._last_progress = now

    def _drop(self, reason: DropReason) -> None:
        self._dropped[reason.value] += 1

    def _finish_from_engine(self, now: float) -> None:
        outcome = self._machine.outcome
        reason = EndReason.NO_AGREEMENT if outcome is Outcome.NO_AGREEMENT else EndReason.AGREEMENT
        self._finish(reason, now, outcome=outcome)

    def _finish(self, reason: EndReason, now: float, *, outcome: Outcome | None = None) -> None:
        favoured = (
            None
            if self._peer_arrival is None
            else first_come(self._me, self._arrival, self._peer, self._peer_arrival)
        )
        if outcome is Outcome.WINNER:
            decision, fallback = Decision.PROCEED, False
        elif outcome is Outcome.LOSER:
            decision, fallback = Decision.WAIT, False
        else:
            fallback = True
            decision = Decision.PROCEED if favoured == self._me else Decision.WAIT
        machine = self._machine
        if machine is not None and outcome is None:
            machine.abort()  # the engine drops the peer's terms now
        self._result = SessionResult(
            session_id=self._sid,
            me=self._me,
            peer=self._peer,
            outcome=outcome,
            decision=decision,
            fallback=fallback,
            reason=reason,
            rounds=int(getattr(machine, "rounds", 0)) if machine is not None else 0,
            starter_is_me=None if self._starter is None else self._starter == self._me,
            transcript=tuple(getattr(machine, "transcript", ())) if machine is not None else (),
            dropped=dict(self._dropped),
            first_come=favoured,
            started_at=self._started_at if self._started_at is not None else now,
            ended_at=now,
        )
        # Forget the engine (and with it every condition the peer disclosed) and
        # everything that was waiting for an answer.
        self._machine = None
        self._party = None
        self._strategy = None
        self._pending = []
