"""A session after its handshake: the engine's turns, concessions, and how it ends.

Why apart from the handshake (``_session.Session``, a subclass): once both
sides hold the agreed nonces the session is the engine's turns wrapped in
frames, and its end is one rule (``_decision.decide``) applied to one state;
none of it depends on how the peer proved itself. The handlers here run only
in ``NEGOTIATING`` (the phase table, ``_phases``, says so before they are
called), except ``_after_end``, which answers repeats once ``ENDED``.
"""

from __future__ import annotations

from collections.abc import Sequence

from robethichor._errors import RobEthiChorError
from robethichor.negotiation import (
    Accept,
    Kind,
    Message,
    Negotiator,
    Outcome,
    Party,
    ProtocolError,
    Strategy,
)

from ._decision import decide
from ._handshake import draw_starter
from ._phases import Phase
from ._session_state import SessionState
from ._session_types import EndReason, SessionResult, SessionRole
from ._wire import DropReason, Envelope, WireKind

__all__ = ["SessionTurns"]

_TO_KIND = {WireKind(kind.value): kind for kind in Kind}
_TO_WIRE = {kind: wire for wire, kind in _TO_KIND.items()}
_PROTOCOL_KINDS = frozenset({WireKind.OFFER, WireKind.EMPTY, WireKind.QUIT, WireKind.ACCEPT})
_TERMINAL = frozenset({Kind.ACCEPT, Kind.QUIT})


def _new_negotiator(party: Party, strategy: Strategy | None, starts: bool,
                    peer: str) -> Negotiator:
    return Negotiator(party, strategy=strategy, starts=starts, peer=peer)


class SessionTurns(SessionState):
    """The negotiation and the end of one session (see the module docstring)."""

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

    def _wrap(self, msg: Message) -> Envelope:
        kind = _TO_WIRE[msg.kind]
        proof = b""
        if kind is WireKind.ACCEPT and self._round is not None:
            proof = self._concede(msg.turn - 1)
        return self._channel.turn(kind, msg.turn, msg.size, msg.added, proof)

    def _accept_statement(self, winner: str, loser: str, rounds: int) -> Accept:
        """The ``Accept`` the loser of this round's pair signs (robethichor.negotiation)."""

        assert self._round is not None and self._starter is not None
        return Accept(self._round[0], self._round[1], winner=winner, loser=loser,
                      rounds=rounds, starter=self._starter)

    def _concede(self, rounds: int) -> bytes:
        """Our signature on our concession: we are the loser, the peer the winner."""
        self._concession = self._channel.concede(
            self._accept_statement(self._peer, self._me, rounds))
        return self._concession

    def _concession_ok(self, rounds: int, proof: bytes) -> bool:
        """Whether ``proof`` is the peer's signature on its concession to us."""
        if self._starter is None:
            return False
        return self._channel.concession_ok(
            self._accept_statement(self._me, self._peer, rounds), proof)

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
        me, peer = self._bound_me, self._bound_peer
        agreed = self._authenticated and self.handshake_complete
        bounds = (me, peer) if agreed and me is not None and peer is not None else None
        decision, fallback, favoured = decide(
            me=self._me, peer=self._peer, outcome=outcome, reason=reason,
            authenticated=self._authenticated, bounds=bounds)
        machine = self._machine
        if machine is not None and outcome is None:
            machine.abort()  # the engine drops the peer's terms now
        if bounds is None:
            arrivals = None
        elif self._role is SessionRole.INITIATOR:
            arrivals = bounds
        else:
            arrivals = (bounds[1], bounds[0])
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
            arrivals=arrivals,
            round=self._round,
            concession=self._concession if outcome in (Outcome.WINNER, Outcome.LOSER)
            else None,
            vocabulary=self._vocabulary,
            peer_vocabulary=self._peer_vocabulary,
        )
        # Forget the engine (and with it every condition the peer disclosed), the
        # session keys and everything that was waiting for an answer.
        self._machine = None
        self._party = None
        self._strategy = None
        self._pending = []
        self._channel.forget_ephemeral()

